// The service's RPC behaviour, on the real PoseCastService and Engine serving gRPC in the test
// process (InProcessServer, tests/server/service_fixture.h; the embedded procedural default
// database): every subscriber that keeps up gets every frame in order, a stalled one loses only
// its own, 64 subscribers on one actor, a Subscribe request that does not parse, actors and the
// skeleton of the default database, calibration without a skeleton model, WatchStats, and who may
// do what with tokens. What only the process shows is in server_integration_test.cc (e2e_test).
#include <gmock/gmock.h>
#include <grpcpp/impl/client_unary_call.h>
#include <grpcpp/impl/rpc_method.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"
#include "tests/server/server_test_util.h"
#include "tests/server/service_fixture.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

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

// One server for the suite, as posecast-server --workers 2 (ServerProcess's).
class ServiceRpcTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    InProcessServerOptions options;
    options.engine.workers = 2;
    server_ = new InProcessServer(std::move(options));
    if (server_->ok()) channel_ = InsecureChannel(server_->address());
  }
  static void TearDownTestSuite() {
    channel_.reset();
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override {
    ASSERT_TRUE(server_ != nullptr && server_->ok());
    stub_ = Stub(channel_);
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

  inline static InProcessServer* server_ = nullptr;
  inline static std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

TEST_F(ServiceRpcTest, EverySubscriberThatKeepsUpGetsEveryFrameInOrder) {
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

  // A pose is counted as synthesised after it has been handed to every subscriber's queue, so a
  // subscriber may hold the last pose a moment before the count shows it: ask until it does.
  v1::ActorInfo info;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  do {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::GetActorRequest request;
    request.set_actor(actor);
    ASSERT_TRUE(stub_->GetActor(&context, request, &info).ok());
    if (info.frames_synthesized() >= static_cast<uint64_t>(n)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  } while (std::chrono::steady_clock::now() < deadline);
  EXPECT_EQ(info.frames_received(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.frames_synthesized(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.frames_dropped(), 0u);
  EXPECT_EQ(info.last_sequence(), static_cast<uint64_t>(n));
  EXPECT_EQ(info.num_dofs(), kNumDofs);
}

TEST_F(ServiceRpcTest, StalledSubscriberLosesOnlyItsOwnFrames) {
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
  std::string metrics = server_->metrics().RenderPrometheus();
  EXPECT_GE(MetricValue(metrics, "posecast_frames_missed_total"), static_cast<double>(missed));
}

// Subscribe is a raw method on the server (shared pose encoding): a request that is not a
// SubscribeRequest is refused with INVALID_ARGUMENT, and the server goes on serving.
TEST_F(ServiceRpcTest, SubscribeRefusesARequestThatDoesNotParse) {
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
      channel_.get(),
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

TEST_F(ServiceRpcTest, SixtyFourSubscribersOnOneActorAllReceiveEverything) {
  const std::string actor = "crowd";
  const int n = 40;
  std::vector<std::unique_ptr<Subscriber>> subscribers;
  for (int i = 0; i < 64; ++i) {
    subscribers.push_back(std::make_unique<Subscriber>(stub_.get(), SubscribeTo(actor, 1024)));
  }
  ASSERT_TRUE(WaitSubscribers(stub_.get(), actor, 64));
  EXPECT_GE(MetricValue(server_->metrics().RenderPrometheus(), "posecast_subscribers"), 64);
  PublishLockstep(SimulatedFrames(actor, n), subscribers.front().get());
  for (auto& s : subscribers) {
    ASSERT_TRUE(s->WaitFor(n));
    ExpectEveryFrameInOrder(s->received(), n);
  }
}

TEST_F(ServiceRpcTest, ActorsAndSkeletonDescribeTheDefaultDatabase) {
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

// The embedded database carries the CMU subjects' skeleton model (server/data/README.md), so
// calibration starts on it; a database file of one skeleton without a skeleton model says how to
// enable it (--skeleton-model) (tests/server/calibration_integration_test.cc covers a calibrating
// server).
TEST_F(ServiceRpcTest, CalibrationWithoutASkeletonModelNamesTheFix) {
  {
    grpc::ClientContext create_context;
    Prepare(&create_context, "");
    v1::CreateActorRequest create;
    create.set_actor("calibratable");
    v1::ActorInfo created;
    ASSERT_TRUE(stub_->CreateActor(&create_context, create, &created).ok());
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::StartCalibrationRequest request;
    request.set_actor("calibratable");
    v1::StartCalibrationResponse response;
    grpc::Status status = stub_->StartCalibration(&context, request, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(response.poses_size(), 8);
    grpc::ClientContext cancel_context;
    Prepare(&cancel_context, "");
    v1::CancelCalibrationRequest cancel;
    cancel.set_session_id(response.session_id());
    v1::CancelCalibrationResponse cancelled;
    EXPECT_TRUE(stub_->CancelCalibration(&cancel_context, cancel, &cancelled).ok());
  }
  TempDir dir;
  absl::StatusOr<MotionDatabase> db = BuildDefaultDatabase();
  ASSERT_TRUE(db.ok()) << db.status();
  MotionDatabaseBuilder one;  // the embedded default as a file: one skeleton, no model
  ASSERT_TRUE(one.AddAll(*db).ok());
  ASSERT_TRUE(one.WriteFile(dir.File("one.pcdb")).ok());
  InProcessServerOptions options;  // posecast-server --db one.pcdb --workers 1
  options.db_path = dir.File("one.pcdb");
  InProcessServer server(std::move(options));
  ASSERT_TRUE(server.ok());
  auto stub = server.Stub();
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::StartCalibrationRequest request;
  request.set_actor("explicit");
  v1::StartCalibrationResponse response;
  grpc::Status status = stub->StartCalibration(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(status.error_message(), HasSubstr("--skeleton-model FILE"));
  grpc::ClientContext context2;
  Prepare(&context2, "");
  v1::CalibrationResult result;
  EXPECT_EQ(
      stub->FinishCalibration(&context2, v1::FinishCalibrationRequest(), &result).error_code(),
      grpc::StatusCode::NOT_FOUND);
}

TEST_F(ServiceRpcTest, WatchStatsStreamsLiveFigures) {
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

// ---------------------------------------------------------------------------------------------
// The token matrix, on a server that only knows explicitly created actors.

constexpr char kAdmin[] = "admin-token-0123456789";
constexpr char kViewer[] = "viewer-token-0123456789";
constexpr char kAlice[] = "alice-publish-token-0123";

class ServiceTokenTest : public ::testing::Test {
 protected:
  // As posecast-server --tokens FILE --no-auto-create.
  static void SetUpTestSuite() {
    InProcessServerOptions options;
    options.tokens = StrCatTokens("admin ", kAdmin, "\nviewer ", kViewer,
                                  "  # dashboards\npublish ", kAlice, " alice ghost\n");
    options.engine.auto_create_actors = false;
    server_ = new InProcessServer(std::move(options));
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  template <typename... T>
  static std::string StrCatTokens(const T&... parts) {
    std::string out;
    (out.append(parts), ...);
    return out;
  }
  void SetUp() override {
    ASSERT_TRUE(server_ != nullptr && server_->ok());
    stub_ = server_->Stub();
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

  inline static InProcessServer* server_ = nullptr;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

TEST_F(ServiceTokenTest, TokenMatrix) {
  const std::string before = server_->metrics().RenderPrometheus();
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
  const std::string after = server_->metrics().RenderPrometheus();
  auto delta = [&](const std::string& reason) {
    std::string sample = "posecast_rejects_total{reason=\"" + reason + "\"}";
    return MetricValue(after, sample) - MetricValue(before, sample);
  };
  EXPECT_EQ(delta("unauthenticated"), 5);
  EXPECT_EQ(delta("permission_denied"), 7);
  EXPECT_EQ(delta("unknown_actor"), 1);
}

}  // namespace
}  // namespace posecast::testing
