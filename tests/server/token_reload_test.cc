// posecast-server reloads its --tokens file on SIGHUP, against the real process: new tokens work
// at once, removed ones are refused, and the streams opened with them end at their next frame
// (Publish, Subscribe, WatchStats) with UNAUTHENTICATED — or PERMISSION_DENIED where the token
// stays but its grant no longer covers the stream — while the other streams go on; a file that
// does not load changes nothing and says why. Counted in posecast_token_reloads_total.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <string>
#include <thread>

#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

constexpr char kAdmin[] = "reload-admin-token-000000001";
constexpr char kViewer[] = "reload-viewer-token-00000001";     // removed by the reload
constexpr char kWatcher[] = "reload-watcher-token-0000001";    // removed by the reload
constexpr char kKept[] = "reload-kept-viewer-token-0001";      // in both files
constexpr char kPublisher[] = "reload-publish-token-0000001";  // alice, then only bob
constexpr char kNew[] = "reload-new-viewer-token-00001";       // added by the reload

grpc::Status List(v1::PoseCast::Stub* stub, const std::string& token) {
  grpc::ClientContext context;
  Prepare(&context, token);
  v1::ListActorsResponse response;
  return stub->ListActors(&context, v1::ListActorsRequest(), &response);
}

TEST(TokenReloadTest, SighupReplacesTheTokensAndEndsTheStreamsOfRemovedOnes) {
  TempDir dir;
  const std::string tokens = dir.File("tokens");
  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer " + kViewer + "\nviewer " +
                        kWatcher + "\nviewer " + kKept + "\npublish " + kPublisher + " alice\n");
  ServerProcess server({"--tokens", tokens, "--workers", "1"});
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  {
    grpc::ClientContext context;
    Prepare(&context, kAdmin);
    v1::CreateActorRequest request;
    request.set_actor("alice");
    v1::ActorInfo info;
    ASSERT_TRUE(stub->CreateActor(&context, request, &info).ok());
  }

  // Streams opened with the first file's tokens.
  const std::vector<v1::SensorFrame> frames = SimulatedFrames("alice", 20);
  Publisher publisher(stub.get(), kPublisher);
  v1::PublishAck ack;
  ASSERT_TRUE(publisher.Send(frames[0], &ack));
  EXPECT_TRUE(ack.accepted()) << ack.message();
  v1::SubscribeRequest subscribe;
  subscribe.set_actor("alice");
  Subscriber revoked_subscriber(stub.get(), subscribe, kViewer);
  Subscriber kept_subscriber(stub.get(), subscribe, kKept);
  grpc::ClientContext watch_context;
  Prepare(&watch_context, kWatcher);
  v1::WatchStatsRequest watch;
  watch.set_interval_ms(100);
  auto watcher = stub->WatchStats(&watch_context, watch);
  v1::ServerStats stats;
  ASSERT_TRUE(watcher->Read(&stats));
  ASSERT_TRUE(publisher.Send(frames[1], &ack));
  ASSERT_TRUE(revoked_subscriber.WaitFor(2)) << server.log();
  ASSERT_TRUE(kept_subscriber.WaitFor(2)) << server.log();

  // The second file: viewer and watcher removed, the publisher now only for bob, a new viewer.
  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer " + kKept + "\nviewer " + kNew +
                        "\npublish " + kPublisher + " bob\n");
  server.Signal(SIGHUP);
  ASSERT_TRUE(server.WaitForLog("tokens reloaded from " + tokens + ": 4 tokens")) << server.log();

  EXPECT_TRUE(List(stub.get(), kNew).ok());
  EXPECT_TRUE(List(stub.get(), kKept).ok());
  EXPECT_EQ(MetricValue(HttpGet(server.metrics_port(), "/metrics"), "posecast_tokens_stale"), 0);
  grpc::Status gone = List(stub.get(), kViewer);
  EXPECT_EQ(gone.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(gone.error_message(), "unknown token");

  // The publisher's next frame ends its stream: its token stays, but not for alice.
  EXPECT_FALSE(publisher.Send(frames[2], &ack));
  grpc::Status published = publisher.Finish();
  EXPECT_EQ(published.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(published.error_message(), "this token may not publish actor 'alice'");
  // The admin publishes on; the removed viewer's subscription ends at the next pose, the kept
  // one receives it.
  Publisher admin(stub.get(), kAdmin);
  for (size_t i = 3; i < frames.size(); ++i) ASSERT_TRUE(admin.Send(frames[i], &ack));
  grpc::Status ended = revoked_subscriber.WaitEnd(std::chrono::seconds(10));
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(ended.error_message(), "the token was revoked (the server reloaded its tokens file)");
  for (const Subscriber::Received& r : revoked_subscriber.received()) EXPECT_LE(r.sequence, 2u);
  EXPECT_TRUE(kept_subscriber.WaitFor(frames.size())) << server.log();
  while (watcher->Read(&stats)) {
  }
  grpc::Status watched = watcher->Finish();
  EXPECT_EQ(watched.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(watched.error_message(), "the token was revoked (the server reloaded its tokens file)");

  // A file that does not load changes nothing.
  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer short\n");
  server.Signal(SIGHUP);
  ASSERT_TRUE(server.WaitForLog("tokens not reloaded: " + tokens + ":2:")) << server.log();
  EXPECT_THAT(server.log(), HasSubstr("the previous 4 tokens stay in force"));
  EXPECT_TRUE(List(stub.get(), kNew).ok());
  const std::string metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_EQ(MetricValue(metrics, "posecast_token_reloads_total{result=\"ok\"}"), 1);
  EXPECT_EQ(MetricValue(metrics, "posecast_token_reloads_total{result=\"error\"}"), 1);
  EXPECT_EQ(MetricValue(metrics, "posecast_tokens_stale"), 1);
  EXPECT_TRUE(admin.Finish().ok());
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

// --tokens-watch-s: a changed file is reloaded without a signal (a Kubernetes Secret being
// refreshed); a file that does not load is tried once, not on every check, until it changes.
TEST(TokenReloadTest, TheWatchReloadsAChangedFileWithoutASignal) {
  TempDir dir;
  const std::string tokens = dir.File("tokens");
  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer " + kViewer + "\n");
  ServerProcess server({"--tokens", tokens, "--tokens-watch-s", "1", "--workers", "1"});
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  EXPECT_EQ(List(stub.get(), kNew).error_code(), grpc::StatusCode::UNAUTHENTICATED);

  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer " + kNew + "\n");
  ASSERT_TRUE(server.WaitForLog("tokens file " + tokens + " changed")) << server.log();
  ASSERT_TRUE(server.WaitForLog("tokens reloaded from " + tokens + ": 2 tokens")) << server.log();
  EXPECT_TRUE(List(stub.get(), kNew).ok());
  EXPECT_EQ(List(stub.get(), kViewer).error_code(), grpc::StatusCode::UNAUTHENTICATED);

  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer short\n");
  ASSERT_TRUE(server.WaitForLog("tokens not reloaded: " + tokens + ":2:")) << server.log();
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // two more checks
  std::string metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_EQ(MetricValue(metrics, "posecast_token_reloads_total{result=\"error\"}"), 1);
  EXPECT_EQ(MetricValue(metrics, "posecast_tokens_stale"), 1);
  EXPECT_TRUE(List(stub.get(), kNew).ok());  // the previous tokens stay in force

  WriteFile(tokens, std::string("admin ") + kAdmin + "\nviewer " + kKept + "\n");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!List(stub.get(), kKept).ok() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(List(stub.get(), kKept).ok()) << server.log();
  metrics = HttpGet(server.metrics_port(), "/metrics");
  EXPECT_EQ(MetricValue(metrics, "posecast_token_reloads_total{result=\"ok\"}"), 2);
  EXPECT_EQ(MetricValue(metrics, "posecast_tokens_stale"), 0);
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

// Without --tokens there is nothing to reload: the server says so and serves on.
TEST(TokenReloadTest, SighupWithoutATokensFileOnlyLogs) {
  ServerProcess server({"--workers", "1"});
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)));
  server.Signal(SIGHUP);
  ASSERT_TRUE(server.WaitForLog("SIGHUP: authentication is off (no --tokens), nothing to reload"));
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  EXPECT_TRUE(List(stub.get(), "").ok());
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

}  // namespace
}  // namespace posecast::testing
