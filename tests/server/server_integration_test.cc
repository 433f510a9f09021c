// Integration tests: the real posecast-server process on loopback, driven with the generated
// stubs (tests/server/server_test_util.h). One shared server serves most tests; auth, TLS and
// shutdown get their own.
#include <gmock/gmock.h>
#include <grpcpp/impl/client_unary_call.h>
#include <grpcpp/impl/rpc_method.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>

#include "posecast/core/procedural.h"
#include "posecast/core/str_cat.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;
using HealthStatus = grpc::health::v1::HealthCheckResponse;

constexpr int kNumDofs = 62;  // the default CMU-topology skeleton
constexpr int kNumJoints = 31;

std::unique_ptr<v1::PoseCast::Stub> Stub(const std::shared_ptr<grpc::Channel>& channel) {
  return v1::PoseCast::NewStub(channel);
}

// Polls GetActor until the actor has `n` subscribers (subscriptions are registered
// asynchronously after the client starts the call).
bool WaitSubscribers(v1::PoseCast::Stub* stub, const std::string& actor, int n,
                     const std::string& token = "") {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    grpc::ClientContext context;
    Prepare(&context, token);
    v1::GetActorRequest request;
    request.set_actor(actor);
    v1::ActorInfo info;
    if (stub->GetActor(&context, request, &info).ok() && info.subscribers() == n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

v1::SubscribeRequest SubscribeTo(const std::string& actor, uint32_t queue_size = 0,
                                 bool globals = false) {
  v1::SubscribeRequest request;
  request.set_actor(actor);
  request.set_queue_size(queue_size);
  request.set_include_global_transforms(globals);
  request.set_wait_for_actor(true);
  return request;
}

// Sequences 1..n exactly, in order, nothing missed, and the subscription's running totals.
void ExpectEveryFrameInOrder(const std::vector<Subscriber::Received>& got, int n) {
  ASSERT_EQ(static_cast<int>(got.size()), n);
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(got[i].sequence, static_cast<uint64_t>(i + 1)) << "frame " << i;
    EXPECT_EQ(got[i].missed, 0u) << "frame " << i;
    EXPECT_EQ(got[i].delivered_total, static_cast<uint64_t>(i + 1)) << "frame " << i;
    EXPECT_EQ(got[i].missed_total, 0u) << "frame " << i;
  }
}

class ServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess({});
    if (!server_->started()) return;
    channel_ = new std::shared_ptr<grpc::Channel>(InsecureChannel(server_->address()));
    first_health_ = CheckHealth(channel_->get(), "");
    first_ready_body_ = HttpGet(server_->metrics_port(), "/readyz", &first_ready_status_);
    serving_ = WaitServing(channel_->get(), std::chrono::seconds(60));
  }
  static void TearDownTestSuite() {
    delete channel_;
    delete server_;
  }
  void SetUp() override {
    ASSERT_TRUE(server_->started());
    ASSERT_TRUE(serving_) << server_->log();
    stub_ = Stub(*channel_);
  }

  // Publishes frames in lockstep with `lead`: the next frame leaves once `lead` has the previous
  // pose, so synthesis never falls behind and no frame is superseded in the input queue.
  void PublishLockstep(const std::vector<v1::SensorFrame>& frames, Subscriber* lead) {
    Publisher publisher(stub_.get());
    for (const v1::SensorFrame& f : frames) {
      v1::PublishAck ack;
      ASSERT_TRUE(publisher.Send(f, &ack));
      ASSERT_TRUE(ack.accepted()) << ack.message();
      ASSERT_TRUE(lead->WaitFor(f.sequence())) << "no pose for sequence " << f.sequence();
    }
    EXPECT_TRUE(publisher.Finish().ok());
  }

  static ServerProcess* server_;
  static std::shared_ptr<grpc::Channel>* channel_;
  static HealthStatus::ServingStatus first_health_;
  static std::string first_ready_body_;
  static int first_ready_status_;
  static bool serving_;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

ServerProcess* ServerTest::server_ = nullptr;
std::shared_ptr<grpc::Channel>* ServerTest::channel_ = nullptr;
HealthStatus::ServingStatus ServerTest::first_health_ = HealthStatus::UNKNOWN;
std::string ServerTest::first_ready_body_;
int ServerTest::first_ready_status_ = 0;
bool ServerTest::serving_ = false;

TEST_F(ServerTest, HealthIsNotServingWhileLoadingThenServing) {
  // The ports are published before the default database and synthesis model are built (which
  // takes seconds), so the first probe sees the loading state.
  EXPECT_EQ(first_health_, HealthStatus::NOT_SERVING);
  EXPECT_EQ(first_ready_status_, 503);
  EXPECT_EQ(first_ready_body_, "loading\n");
  EXPECT_EQ(CheckHealth(channel_->get(), ""), HealthStatus::SERVING);
  EXPECT_EQ(CheckHealth(channel_->get(), "posecast.v1.PoseCast"), HealthStatus::SERVING);
  int status = 0;
  EXPECT_EQ(HttpGet(server_->metrics_port(), "/readyz", &status), "ready\n");
  EXPECT_EQ(status, 200);
  EXPECT_EQ(MetricValue(HttpGet(server_->metrics_port(), "/metrics"), "posecast_ready"), 1);
}

TEST_F(ServerTest, EverySubscriberThatKeepsUpGetsEveryFrameInOrder) {
  const std::string actor = "inorder";
  const int n = 60;
  Subscriber plain(stub_.get(), SubscribeTo(actor));
  Subscriber with_globals(stub_.get(), SubscribeTo(actor, 0, /*globals=*/true));
  Subscriber third(stub_.get(), SubscribeTo(actor, 8));
  ASSERT_TRUE(WaitSubscribers(stub_.get(), actor, 3));
  PublishLockstep(SimulatedFrames(actor, n), &plain);
  ASSERT_TRUE(with_globals.WaitFor(n));
  ASSERT_TRUE(third.WaitFor(n));

  for (Subscriber* s : {&plain, &with_globals, &third}) ExpectEveryFrameInOrder(s->received(), n);
  for (const Subscriber::Received& r : plain.received()) {
    EXPECT_EQ(r.dofs, kNumDofs);
    EXPECT_EQ(r.globals, 0);
    const v1::StageTimestamps& t = r.timestamps;
    EXPECT_GT(t.capture_ns(), 0);
    EXPECT_LE(t.received_ns(), t.dequeued_ns());
    EXPECT_LE(t.dequeued_ns(), t.solved_ns());
    EXPECT_LE(t.solved_ns(), t.sent_ns());
  }
  for (const Subscriber::Received& r : with_globals.received()) EXPECT_EQ(r.globals, kNumJoints);

  grpc::ClientContext context;
  Prepare(&context, "");
  v1::GetActorRequest request;
  request.set_actor(actor);
  v1::ActorInfo info;
  ASSERT_TRUE(stub_->GetActor(&context, request, &info).ok());
  EXPECT_EQ(info.frames_received(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.frames_synthesized(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.frames_dropped(), 0u);
  EXPECT_EQ(info.last_sequence(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.num_dofs(), kNumDofs);
}

TEST_F(ServerTest, StalledSubscriberLosesOnlyItsOwnFrames) {
  const std::string actor = "stall";
  const int n = 300;
  // A tiny HTTP/2 window makes the stalled client's transport stop accepting data at once, so
  // the server's queue for it fills.
  grpc::ChannelArguments small_window;
  small_window.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  small_window.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  small_window.SetInt("grpc.use_local_subchannel_pool", 1);
  auto stalled_stub = Stub(InsecureChannel(server_->address(), small_window));
  Subscriber stalled(stalled_stub.get(), SubscribeTo(actor, 4), "", /*start_paused=*/true);
  Subscriber fast_a(stub_.get(), SubscribeTo(actor));
  Subscriber fast_b(stub_.get(), SubscribeTo(actor, 16));
  ASSERT_TRUE(WaitSubscribers(stub_.get(), actor, 3));
  PublishLockstep(SimulatedFrames(actor, n), &fast_a);
  ASSERT_TRUE(fast_b.WaitFor(n));
  ExpectEveryFrameInOrder(fast_a.received(), n);
  ExpectEveryFrameInOrder(fast_b.received(), n);

  stalled.Resume();
  ASSERT_TRUE(stalled.WaitFor(n));
  std::vector<Subscriber::Received> got = stalled.received();
  uint64_t missed = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    missed += got[i].missed;
    // Each subscriber's own fields travel in its own suffix of the shared pose encoding: the
    // stalled subscriber's counts are its own while the fast ones (above) saw none missed.
    EXPECT_EQ(got[i].delivered_total, i + 1) << "at " << i;
    EXPECT_EQ(got[i].missed_total, missed) << "at " << i;
    EXPECT_GT(got[i].timestamps.sent_ns(), 0) << "at " << i;
    if (i > 0) {
      EXPECT_LT(got[i - 1].sequence, got[i].sequence);
      // The missed count says exactly how many poses were skipped since the previous one.
      EXPECT_EQ(got[i].sequence - got[i - 1].sequence - 1, got[i].missed) << "at " << i;
    }
  }
  EXPECT_GT(missed, 0u);
  EXPECT_LT(got.size(), static_cast<size_t>(n));
  EXPECT_EQ(got.size() + missed, static_cast<size_t>(n));
  std::string metrics = HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_GE(MetricValue(metrics, "posecast_frames_missed_total"), static_cast<double>(missed));
}

// Subscribe is a raw method on the server (shared pose encoding): a request that is not a
// SubscribeRequest is refused with INVALID_ARGUMENT, and the server goes on serving.
TEST_F(ServerTest, SubscribeRefusesARequestThatDoesNotParse) {
  // Field 1 (actor) claims 16 bytes but only 3 follow.
  const std::string garbage(
      "\x0a\x10"
      "abc",
      5);
  grpc::Slice slice(garbage.data(), garbage.size());
  grpc::ByteBuffer request(&slice, 1);
  grpc::ByteBuffer response;
  grpc::ClientContext context;
  Prepare(&context, "");
  // A unary call on the streaming method: the server's status is all that comes back.
  grpc::Status status = grpc::internal::BlockingUnaryCall<grpc::ByteBuffer, grpc::ByteBuffer>(
      channel_->get(),
      grpc::internal::RpcMethod("/posecast.v1.PoseCast/Subscribe",
                                grpc::internal::RpcMethod::NORMAL_RPC),
      &context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_EQ(status.error_message(), "Subscribe: the request is not a posecast.v1.SubscribeRequest");

  Subscriber after(stub_.get(), SubscribeTo("after-garbage"));
  ASSERT_TRUE(WaitSubscribers(stub_.get(), "after-garbage", 1));
  PublishLockstep(SimulatedFrames("after-garbage", 3), &after);
  ExpectEveryFrameInOrder(after.received(), 3);
}

TEST_F(ServerTest, SixtyFourSubscribersOnOneActorAllReceiveEverything) {
  const std::string actor = "crowd";
  const int n = 40;
  std::vector<std::unique_ptr<Subscriber>> subscribers;
  for (int i = 0; i < 64; ++i) {
    subscribers.push_back(std::make_unique<Subscriber>(stub_.get(), SubscribeTo(actor, 1024)));
  }
  ASSERT_TRUE(WaitSubscribers(stub_.get(), actor, 64));
  EXPECT_GE(MetricValue(HttpGet(server_->metrics_port(), "/metrics"), "posecast_subscribers"), 64);
  PublishLockstep(SimulatedFrames(actor, n), subscribers.front().get());
  for (auto& s : subscribers) {
    ASSERT_TRUE(s->WaitFor(n));
    ExpectEveryFrameInOrder(s->received(), n);
  }
}

TEST_F(ServerTest, BadFramesAreRejectedByReasonCountedAndTheStreamGoesOn) {
  const std::string actor = "badinput";
  std::vector<v1::SensorFrame> frames = SimulatedFrames(actor, 4);
  const std::string before = HttpGet(server_->metrics_port(), "/metrics");
  auto count = [](const std::string& text, const std::string& reason) {
    return MetricValue(text, "posecast_rejects_total{reason=\"" + reason + "\"}");
  };

  Publisher publisher(stub_.get());
  v1::PublishAck ack;
  ASSERT_TRUE(publisher.Send(frames[1], &ack));  // sequence 2
  EXPECT_TRUE(ack.accepted()) << ack.message();

  struct Case {
    std::string name;
    v1::SensorFrame frame;
    v1::RejectReason reason;
    std::string message;
  };
  std::vector<Case> cases;
  {
    v1::SensorFrame f = frames[2];
    f.mutable_sites(1)->mutable_position_m()->set_y(std::numeric_limits<double>::quiet_NaN());
    cases.push_back({"nan position", f, v1::REJECT_REASON_NON_FINITE,
                     "site 1 (torso): position is not finite"});
  }
  {
    v1::SensorFrame f = frames[2];
    f.mutable_sites(3)->mutable_orientation()->set_x(std::numeric_limits<double>::infinity());
    cases.push_back({"inf orientation", f, v1::REJECT_REASON_NON_FINITE,
                     "site 3 (right_hand): orientation is not finite"});
  }
  {
    v1::SensorFrame f = frames[2];
    f.mutable_sites()->RemoveLast();
    cases.push_back(
        {"five sites", f, v1::REJECT_REASON_WRONG_SITE_COUNT, "expected 6 sites, got 5"});
  }
  {
    v1::SensorFrame f = frames[2];
    v1::Quat* q = f.mutable_sites(2)->mutable_orientation();
    q->set_w(0.5);
    q->set_x(0);
    q->set_y(0);
    q->set_z(0);
    cases.push_back({"non-unit quaternion", f, v1::REJECT_REASON_NON_UNIT_QUATERNION,
                     "site 2 (left_hand): orientation |q| = 0.5"});
  }
  cases.push_back({"repeated sequence", frames[1], v1::REJECT_REASON_DUPLICATE_SEQUENCE,
                   "sequence 2 was already accepted"});
  cases.push_back({"stale sequence", frames[0], v1::REJECT_REASON_STALE_SEQUENCE,
                   "sequence 1 is older than the last accepted 2"});
  {
    v1::SensorFrame f = frames[2];
    f.set_actor("bad name!");
    cases.push_back({"bad actor name", f, v1::REJECT_REASON_INVALID_ACTOR_NAME,
                     "actor name must be 1-64 characters"});
  }
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    ASSERT_TRUE(publisher.Send(c.frame, &ack));
    EXPECT_FALSE(ack.accepted());
    EXPECT_EQ(ack.reason(), c.reason);
    EXPECT_THAT(ack.message(), HasSubstr(c.message));
    EXPECT_EQ(ack.sequence(), c.frame.sequence());
  }
  {
    // An invalid component's values are ignored.
    v1::SensorFrame f = frames[2];
    f.mutable_sites(4)->set_position_valid(false);
    f.mutable_sites(4)->mutable_position_m()->set_x(std::numeric_limits<double>::quiet_NaN());
    ASSERT_TRUE(publisher.Send(f, &ack));
    EXPECT_TRUE(ack.accepted()) << ack.message();
  }
  ASSERT_TRUE(publisher.Send(frames[3], &ack));
  EXPECT_TRUE(ack.accepted()) << ack.message();
  EXPECT_TRUE(publisher.Finish().ok());

  const std::string after = HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_EQ(count(after, "non_finite") - count(before, "non_finite"), 2);
  EXPECT_EQ(count(after, "wrong_site_count") - count(before, "wrong_site_count"), 1);
  EXPECT_EQ(count(after, "non_unit_quaternion") - count(before, "non_unit_quaternion"), 1);
  EXPECT_EQ(count(after, "duplicate_sequence") - count(before, "duplicate_sequence"), 1);
  EXPECT_EQ(count(after, "stale_sequence") - count(before, "stale_sequence"), 1);
  EXPECT_EQ(count(after, "invalid_actor_name") - count(before, "invalid_actor_name"), 1);
  EXPECT_THAT(after, HasSubstr("# TYPE posecast_end_to_end_seconds histogram"));
  EXPECT_THAT(after, HasSubstr("posecast_solve_seconds_bucket{le=\"+Inf\"}"));
}

TEST_F(ServerTest, OversizedFrameEndsTheStreamWithResourceExhaustedAndTheServerGoesOn) {
  const std::string before = HttpGet(server_->metrics_port(), "/metrics");
  std::vector<v1::SensorFrame> frames = SimulatedFrames("oversized", 2);
  {
    Publisher publisher(stub_.get());
    v1::SensorFrame big = frames[0];
    big.set_actor(std::string(20000, 'a'));
    v1::PublishAck ack;
    EXPECT_FALSE(publisher.Send(big, &ack));
    grpc::Status status = publisher.Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_THAT(status.error_message(), HasSubstr("exceeds the limit of 16384 bytes"));
  }
  {
    // Beyond gRPC's own 1 MiB receive limit.
    Publisher publisher(stub_.get());
    v1::SensorFrame huge = frames[0];
    huge.set_actor(std::string(2 << 20, 'a'));
    v1::PublishAck ack;
    EXPECT_FALSE(publisher.Send(huge, &ack));
    EXPECT_EQ(publisher.Finish().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  Publisher publisher(stub_.get());
  v1::PublishAck ack;
  ASSERT_TRUE(publisher.Send(frames[1], &ack));
  EXPECT_TRUE(ack.accepted());
  EXPECT_TRUE(publisher.Finish().ok());
  const std::string after = HttpGet(server_->metrics_port(), "/metrics");
  EXPECT_EQ(MetricValue(after, "posecast_rejects_total{reason=\"oversized\"}") -
                MetricValue(before, "posecast_rejects_total{reason=\"oversized\"}"),
            1);
}

TEST_F(ServerTest, ActorsAndSkeletonDescribeTheDefaultDatabase) {
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::CreateActorRequest request;
    request.set_actor("explicit");
    v1::ActorInfo info;
    ASSERT_TRUE(stub_->CreateActor(&context, request, &info).ok());
    EXPECT_EQ(info.name(), "explicit");
    EXPECT_EQ(info.frames_received(), 0u);
  }
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::CreateActorRequest request;
    request.set_actor("explicit");
    v1::ActorInfo info;
    EXPECT_EQ(stub_->CreateActor(&context, request, &info).error_code(),
              grpc::StatusCode::ALREADY_EXISTS);
  }
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::ListActorsResponse list;
    ASSERT_TRUE(stub_->ListActors(&context, v1::ListActorsRequest(), &list).ok());
    std::vector<std::string> names;
    for (const v1::ActorInfo& a : list.actors()) names.push_back(a.name());
    EXPECT_THAT(names, ::testing::Contains("explicit"));
    EXPECT_TRUE(std::is_sorted(names.begin(), names.end()));
  }
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::GetActorRequest request;
    request.set_actor("nobody");
    v1::ActorInfo info;
    grpc::Status status = stub_->GetActor(&context, request, &info);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(status.error_message(), "no actor named 'nobody'");
  }
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::SubscribeRequest request;
    request.set_actor("nobody");
    auto reader = stub_->Subscribe(&context, request);
    v1::PoseFrame frame;
    EXPECT_FALSE(reader->Read(&frame));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
  }
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::GetSkeletonRequest request;
  request.set_actor("explicit");
  v1::SkeletonInfo skeleton;
  ASSERT_TRUE(stub_->GetSkeleton(&context, request, &skeleton).ok());
  EXPECT_EQ(skeleton.actor(), "explicit");
  ASSERT_EQ(skeleton.joints_size(), kNumJoints);
  ASSERT_EQ(skeleton.dofs_size(), kNumDofs);
  ASSERT_EQ(skeleton.rest_pose_size(), kNumDofs);
  EXPECT_EQ(skeleton.joints(0).name(), "root");
  EXPECT_EQ(skeleton.joints(0).parent(), -1);
  EXPECT_EQ(skeleton.dofs(0).name(), "root.tx");
  EXPECT_EQ(skeleton.dofs(0).type(), v1::DOF_TYPE_TX);
  int dof_total = 0;
  for (int j = 0; j < skeleton.joints_size(); ++j) {
    const v1::Joint& joint = skeleton.joints(j);
    EXPECT_LT(joint.parent(), j);
    EXPECT_EQ(joint.first_dof(), dof_total) << joint.name();
    EXPECT_NE(joint.rotation_order(), v1::EULER_ORDER_UNSPECIFIED);
    EXPECT_GE(joint.bone_length_m(), 0.0);
    dof_total += joint.dof_count();
  }
  EXPECT_EQ(dof_total, kNumDofs);
  ASSERT_EQ(skeleton.sensor_layout().sites_size(), 6);
  EXPECT_EQ(skeleton.sensor_layout().sites(0).site(), v1::SENSOR_SITE_HEAD);
  EXPECT_EQ(skeleton.sensor_layout().sites(0).joint(), "head");
  EXPECT_EQ(skeleton.sensor_layout().sites(4).joint(), "ltibia");
  EXPECT_FALSE(skeleton.calibration().calibrated());
}

// The embedded database has one skeleton and this server no --skeleton-model: calibration says
// how to enable it (tests/server/calibration_integration_test.cc covers a calibrating server).
TEST_F(ServerTest, CalibrationWithoutASkeletonModelNamesTheFix) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::StartCalibrationRequest request;
  request.set_actor("explicit");
  v1::StartCalibrationResponse response;
  grpc::Status status = stub_->StartCalibration(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(status.error_message(), HasSubstr("--skeleton-model FILE"));
  grpc::ClientContext context2;
  Prepare(&context2, "");
  v1::CalibrationResult result;
  EXPECT_EQ(
      stub_->FinishCalibration(&context2, v1::FinishCalibrationRequest(), &result).error_code(),
      grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServerTest, WatchStatsStreamsLiveFigures) {
  const std::string actor = "watched";
  Subscriber lead(stub_.get(), SubscribeTo(actor));
  ASSERT_TRUE(WaitSubscribers(stub_.get(), actor, 1));
  PublishLockstep(SimulatedFrames(actor, 10), &lead);
  grpc::ClientContext context;
  Prepare(&context, "", std::chrono::seconds(10));
  v1::WatchStatsRequest request;
  request.set_interval_ms(100);
  request.set_include_actors(true);
  auto reader = stub_->WatchStats(&context, request);
  v1::ServerStats stats;
  ASSERT_TRUE(reader->Read(&stats));
  ASSERT_TRUE(reader->Read(&stats));
  EXPECT_TRUE(stats.serving());
  EXPECT_GE(stats.frames_in(), 10u);
  EXPECT_GE(stats.actors(), 1);
  EXPECT_EQ(stats.workers(), 2);
  ASSERT_EQ(stats.stages_size(), 5);
  EXPECT_EQ(stats.stages(4).stage(), "end_to_end");
  EXPECT_NEAR(stats.interval_s(), 0.1, 0.09);
  bool found = false;
  for (const v1::ActorInfo& a : stats.actor_stats()) found |= a.name() == actor;
  EXPECT_TRUE(found);
  context.TryCancel();
  reader->Finish();
}

TEST(ServerFlags, RefusesANonLoopbackListenerWithoutTokens) {
  std::string output;
  int code = RunServerToExit({"--listen", "0.0.0.0:0", "--metrics-listen", "off"}, &output);
  EXPECT_EQ(code, 1);
  EXPECT_THAT(output, HasSubstr("refusing to listen on non-loopback address 0.0.0.0:0 without "
                                "--tokens; pass --insecure"));
}

TEST(ServerFlags, RejectsBadFlagsAndBadTokenFiles) {
  std::string output;
  EXPECT_EQ(RunServerToExit({"--bogus"}, &output), 2);
  EXPECT_THAT(output, HasSubstr("unknown flag '--bogus'"));
  EXPECT_EQ(RunServerToExit({"--workers", "x"}, &output), 2);
  EXPECT_THAT(output, HasSubstr("--workers: expected an integer, got 'x'"));
  EXPECT_EQ(RunServerToExit({"--input-queue", "0"}, &output), 2);
  EXPECT_THAT(output, HasSubstr("--input-queue: expected a value in [1, 64], got 0"));
  EXPECT_EQ(RunServerToExit({"--tokens-watch-s", "5"}, &output), 1);
  EXPECT_THAT(output, HasSubstr("--tokens-watch-s needs --tokens"));
  EXPECT_EQ(RunServerToExit({"--tls-cert", "a.pem"}, &output), 1);
  EXPECT_THAT(output, HasSubstr("--tls-cert and --tls-key must be given together"));
  TempDir dir;
  WriteFile(dir.File("tokens"), "# ops\nadmin 0123456789abcdef0123\nwizard 0123456789abcdef9999\n");
  EXPECT_EQ(RunServerToExit({"--tokens", dir.File("tokens"), "--listen", "127.0.0.1:0",
                             "--metrics-listen", "off"},
                            &output),
            1);
  EXPECT_THAT(output, HasSubstr(dir.File("tokens") +
                                ":3: expected 'admin', 'viewer' or 'publish', got 'wizard'"));
}

// ---------------------------------------------------------------------------------------------
// The token matrix, on a server that only knows explicitly created actors.

constexpr char kAdmin[] = "admin-token-0123456789";
constexpr char kViewer[] = "viewer-token-0123456789";
constexpr char kAlice[] = "alice-publish-token-0123";

class AuthServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    WriteFile(dir_->File("tokens"),
              StrCatTokens("admin ", kAdmin, "\nviewer ", kViewer, "  # dashboards\npublish ",
                           kAlice, " alice ghost\n"));
    server_ = new ServerProcess({"--tokens", dir_->File("tokens"), "--no-auto-create"});
    if (!server_->started()) return;
    channel_ = new std::shared_ptr<grpc::Channel>(InsecureChannel(server_->address()));
    serving_ = WaitServing(channel_->get(), std::chrono::seconds(60));
  }
  static void TearDownTestSuite() {
    delete channel_;
    delete server_;
    delete dir_;
  }
  template <typename... T>
  static std::string StrCatTokens(const T&... parts) {
    std::string out;
    (out.append(parts), ...);
    return out;
  }
  void SetUp() override {
    ASSERT_TRUE(server_->started());
    ASSERT_TRUE(serving_) << server_->log();
    stub_ = Stub(*channel_);
  }
  grpc::Status CreateActor(const std::string& token, const std::string& name) {
    grpc::ClientContext context;
    Prepare(&context, token);
    v1::CreateActorRequest request;
    request.set_actor(name);
    v1::ActorInfo info;
    return stub_->CreateActor(&context, request, &info);
  }
  grpc::Status List(const std::string& token) {
    grpc::ClientContext context;
    Prepare(&context, token);
    v1::ListActorsResponse response;
    return stub_->ListActors(&context, v1::ListActorsRequest(), &response);
  }
  // Publishes one frame; returns the stream's status and the ack (if one came).
  grpc::Status PublishOne(const std::string& token, const std::string& actor, uint64_t seq,
                          v1::PublishAck* ack) {
    Publisher publisher(stub_.get(), token);
    v1::SensorFrame frame = SimulatedFrames(actor, 1).front();
    frame.set_sequence(seq);
    bool got = publisher.Send(frame, ack);
    grpc::Status status = publisher.Finish();
    if (!got) ack->Clear();
    return status;
  }
  grpc::Status SubscribeStatus(const std::string& token, const std::string& actor) {
    grpc::ClientContext context;
    Prepare(&context, token, std::chrono::milliseconds(500));
    v1::SubscribeRequest request;
    request.set_actor(actor);
    auto reader = stub_->Subscribe(&context, request);
    v1::PoseFrame frame;
    while (reader->Read(&frame)) {
    }
    return reader->Finish();
  }

  static TempDir* dir_;
  static ServerProcess* server_;
  static std::shared_ptr<grpc::Channel>* channel_;
  static bool serving_;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

TempDir* AuthServerTest::dir_ = nullptr;
ServerProcess* AuthServerTest::server_ = nullptr;
std::shared_ptr<grpc::Channel>* AuthServerTest::channel_ = nullptr;
bool AuthServerTest::serving_ = false;

TEST_F(AuthServerTest, TokenMatrix) {
  const std::string before = HttpGet(server_->metrics_port(), "/metrics");
  // No token and a wrong token: UNAUTHENTICATED everywhere.
  grpc::Status none = List("");
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(none.error_message(), HasSubstr("missing 'authorization: Bearer <token>'"));
  grpc::Status wrong = List("wrong-token-000000000");
  EXPECT_EQ(wrong.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(wrong.error_message(), "unknown token");
  v1::PublishAck ack;
  EXPECT_EQ(PublishOne("", "alice", 1, &ack).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(PublishOne("wrong-token-000000000", "alice", 1, &ack).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(SubscribeStatus("", "alice").error_code(), grpc::StatusCode::UNAUTHENTICATED);

  // Creating actors: admin only.
  EXPECT_EQ(CreateActor(kViewer, "alice").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(CreateActor(kAlice, "alice").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  ASSERT_TRUE(CreateActor(kAdmin, "alice").ok());
  ASSERT_TRUE(CreateActor(kAdmin, "bob").ok());

  // Publishing: the actor's publish token or admin; never a viewer; not another actor.
  grpc::Status status = PublishOne(kAlice, "alice", 1, &ack);
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_TRUE(ack.accepted()) << ack.message();
  status = PublishOne(kAlice, "bob", 1, &ack);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(status.error_message(), "this token may not publish actor 'bob'");
  EXPECT_EQ(PublishOne(kViewer, "alice", 2, &ack).error_code(),
            grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(PublishOne(kAdmin, "bob", 1, &ack).ok());
  EXPECT_TRUE(ack.accepted());
  // Alice's token may also publish "ghost", which was never created: a per-frame reject.
  EXPECT_TRUE(PublishOne(kAlice, "ghost", 1, &ack).ok());
  EXPECT_FALSE(ack.accepted());
  EXPECT_EQ(ack.reason(), v1::REJECT_REASON_UNKNOWN_ACTOR);
  EXPECT_THAT(ack.message(), HasSubstr("actor 'ghost' does not exist"));

  // Viewing: viewer and admin; a publish token may not list or subscribe.
  EXPECT_TRUE(List(kViewer).ok());
  EXPECT_TRUE(List(kAdmin).ok());
  EXPECT_EQ(List(kAlice).error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(SubscribeStatus(kAlice, "alice").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(SubscribeStatus(kViewer, "alice").error_code(), grpc::StatusCode::DEADLINE_EXCEEDED)
      << "a viewer's subscription stays open until its deadline";
  EXPECT_EQ(SubscribeStatus(kAdmin, "alice").error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  {
    // A publish token may read its own actor's skeleton, not another's.
    grpc::ClientContext context;
    Prepare(&context, kAlice);
    v1::GetSkeletonRequest request;
    request.set_actor("alice");
    v1::SkeletonInfo skeleton;
    EXPECT_TRUE(stub_->GetSkeleton(&context, request, &skeleton).ok());
    grpc::ClientContext context2;
    Prepare(&context2, kAlice);
    request.set_actor("bob");
    EXPECT_EQ(stub_->GetSkeleton(&context2, request, &skeleton).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }
  const std::string after = HttpGet(server_->metrics_port(), "/metrics");
  auto delta = [&](const std::string& reason) {
    std::string sample = "posecast_rejects_total{reason=\"" + reason + "\"}";
    return MetricValue(after, sample) - MetricValue(before, sample);
  };
  EXPECT_EQ(delta("unauthenticated"), 5);
  EXPECT_EQ(delta("permission_denied"), 7);
  EXPECT_EQ(delta("unknown_actor"), 1);
}

// ---------------------------------------------------------------------------------------------
// TLS with client certificates.

bool MakeCertificate(const TempDir& dir, const std::string& name) {
  std::string cmd =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      dir.File(name + ".key") + " -out " + dir.File(name + ".crt") + " > /dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

TEST(TlsServerTest, ServesTlsAndRequiresClientCertificates) {
  TempDir dir;
  ASSERT_TRUE(MakeCertificate(dir, "server")) << "openssl is needed (scripts/setup.sh)";
  ASSERT_TRUE(MakeCertificate(dir, "client"));
  ServerProcess server({"--tls-cert", dir.File("server.crt"), "--tls-key", dir.File("server.key"),
                        "--tls-client-ca", dir.File("client.crt")});
  ASSERT_TRUE(server.started());
  const std::string target = "localhost:" + std::to_string(server.grpc_port());

  grpc::SslCredentialsOptions with_cert;
  with_cert.pem_root_certs = ReadFile(dir.File("server.crt"));
  with_cert.pem_private_key = ReadFile(dir.File("client.key"));
  with_cert.pem_cert_chain = ReadFile(dir.File("client.crt"));
  auto channel = grpc::CreateChannel(target, grpc::SslCredentials(with_cert));
  ASSERT_TRUE(WaitServing(channel.get(), std::chrono::seconds(60))) << server.log();
  auto stub = Stub(channel);
  {
    const std::string actor = "secure";
    Subscriber lead(stub.get(), SubscribeTo(actor));
    ASSERT_TRUE(WaitSubscribers(stub.get(), actor, 1));
    Publisher publisher(stub.get());
    for (const v1::SensorFrame& f : SimulatedFrames(actor, 5)) {
      v1::PublishAck ack;
      ASSERT_TRUE(publisher.Send(f, &ack));
      EXPECT_TRUE(ack.accepted());
      ASSERT_TRUE(lead.WaitFor(f.sequence()));
    }
    EXPECT_TRUE(publisher.Finish().ok());
    ExpectEveryFrameInOrder(lead.received(), 5);
  }
  auto unary_status = [](const std::shared_ptr<grpc::Channel>& ch) {
    grpc::ClientContext context;
    Prepare(&context, "", std::chrono::seconds(5));
    v1::ListActorsResponse response;
    return Stub(ch)->ListActors(&context, v1::ListActorsRequest(), &response);
  };
  EXPECT_TRUE(unary_status(channel).ok());
  grpc::SslCredentialsOptions without_cert;
  without_cert.pem_root_certs = with_cert.pem_root_certs;
  EXPECT_EQ(
      unary_status(grpc::CreateChannel(target, grpc::SslCredentials(without_cert))).error_code(),
      grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(unary_status(InsecureChannel(target)).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(server.Stop(), 0);
}

// ---------------------------------------------------------------------------------------------

// --mirror-db: the model learns from the default database and its mirror image (twice the
// windows, said in the log), and the server synthesises from it like any other.
TEST(MirrorDbServerTest, LearnsFromTheMirrorImagesAndSynthesises) {
  ServerProcess server({"--mirror-db"});
  ASSERT_TRUE(server.started());
  auto channel = InsecureChannel(server.address());
  ASSERT_TRUE(WaitServing(channel.get(), std::chrono::seconds(60))) << server.log();
  absl::StatusOr<MotionDatabase> db = BuildDefaultDatabase();
  ASSERT_TRUE(db.ok()) << db.status();
  int64_t windows = 0;
  for (const SequenceInfo& info : db->sequences())
    windows += std::max<int64_t>(0, info.num_frames - 3);
  EXPECT_THAT(server.log(),
              HasSubstr(StrCat(": ", 2 * windows, " windows (with the mirror images)")));
  auto stub = Stub(channel);
  const std::string actor = "mirrored";
  const int n = 20;
  Subscriber lead(stub.get(), SubscribeTo(actor));
  ASSERT_TRUE(WaitSubscribers(stub.get(), actor, 1));
  Publisher publisher(stub.get());
  for (const v1::SensorFrame& f : SimulatedFrames(actor, n)) {
    v1::PublishAck ack;
    ASSERT_TRUE(publisher.Send(f, &ack));
    ASSERT_TRUE(ack.accepted()) << ack.message();
    ASSERT_TRUE(lead.WaitFor(f.sequence()));
  }
  EXPECT_TRUE(publisher.Finish().ok());
  ExpectEveryFrameInOrder(lead.received(), n);
  for (const Subscriber::Received& r : lead.received()) EXPECT_EQ(r.dofs, kNumDofs);
}

TEST(ShutdownTest, SigtermDrainsSubscribersAndExitsCleanly) {
  ServerProcess server({"--log-json"});
  ASSERT_TRUE(server.started());
  auto channel = InsecureChannel(server.address());
  ASSERT_TRUE(WaitServing(channel.get(), std::chrono::seconds(60))) << server.log();
  auto stub = Stub(channel);
  const std::string actor = "drain";
  Subscriber lead(stub.get(), SubscribeTo(actor, 64));
  ASSERT_TRUE(WaitSubscribers(stub.get(), actor, 1));
  Publisher publisher(stub.get());
  for (const v1::SensorFrame& f : SimulatedFrames(actor, 8)) {
    v1::PublishAck ack;
    ASSERT_TRUE(publisher.Send(f, &ack));
    ASSERT_TRUE(lead.WaitFor(f.sequence()));
  }
  EXPECT_EQ(server.Stop(), 0);
  grpc::Status publish_status = publisher.Finish();
  EXPECT_EQ(publish_status.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(publish_status.error_message(), "the server is shutting down");
  EXPECT_TRUE(lead.WaitEnd(std::chrono::seconds(10)).ok());
  ExpectEveryFrameInOrder(lead.received(), 8);
  std::string log = server.log();
  EXPECT_THAT(log, HasSubstr("\"msg\":\"serving:"));
  EXPECT_THAT(log, HasSubstr("\"msg\":\"stopped: 8 frames in, 8 poses out\""));
}

}  // namespace
}  // namespace posecast::testing
