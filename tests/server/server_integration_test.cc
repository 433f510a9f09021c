// The real posecast-server process on loopback, driven with the generated stubs
// (tests/server/server_test_util.h), for what only the process shows: health and /readyz while
// it loads, the ingest counters on /metrics, the flags and their refusals, TLS, the mirror
// database flag, SIGTERM's drain. One shared server serves most tests; TLS and shutdown get their
// own. The RPC behaviour itself (streams, subscribers, actors, skeletons, stats, the token
// matrix) is tested in-process: service_rpc_test.cc.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <thread>

#include "posecast/core/procedural.h"
#include "posecast/core/str_cat.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;
using HealthStatus = grpc::health::v1::HealthCheckResponse;

constexpr int kNumDofs = 62;  // the default CMU-topology skeleton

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
  // The cluster's flags (docs/scale-out.md).
  EXPECT_EQ(RunServerToExit({"--role", "edge"}, &output), 1);
  EXPECT_THAT(output, HasSubstr("--role edge needs --nats URL[,URL...]"));
  EXPECT_EQ(RunServerToExit({"--role", "bogus"}, &output), 1);
  EXPECT_THAT(output, HasSubstr("--role: expected server or edge, got 'bogus'"));
  EXPECT_EQ(RunServerToExit({"--nats", "foo"}, &output), 1);
  EXPECT_THAT(output, HasSubstr("--nats: 'foo' is not a NATS URL"));
  EXPECT_EQ(RunServerToExit({"--lease-ttl-ms", "5"}, &output), 2);
  EXPECT_THAT(output, HasSubstr("--lease-ttl-ms: expected a value in [200, 60000], got 5"));
  EXPECT_EQ(RunServerToExit({"--nats", "nats://127.0.0.1:4222", "--heartbeat-ms", "1500"}, &output),
            1);
  EXPECT_THAT(output, HasSubstr("--heartbeat-ms 1500 must be at least 10 and at most half of"));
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
