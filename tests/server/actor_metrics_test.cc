// Integration tests of the per-actor Prometheus series (posecast_actor_*{actor}) and of
// posecast_ready during the SIGTERM drain, against the real posecast-server process.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <limits>
#include <string>
#include <thread>

#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

std::string ActorSample(const std::string& family, const std::string& actor) {
  return family + "{actor=\"" + actor + "\"}";
}

v1::SubscribeRequest SubscribeTo(const std::string& actor, uint32_t queue_size = 0) {
  v1::SubscribeRequest request;
  request.set_actor(actor);
  request.set_queue_size(queue_size);
  request.set_wait_for_actor(true);
  return request;
}

// Polls /metrics until `sample` has `value` (or 20 s pass); returns the last value seen.
double WaitMetric(int port, const std::string& sample, double value) {
  double seen = -1;
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    seen = MetricValue(HttpGet(port, "/metrics"), sample);
    if (seen == value) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return seen;
}

TEST(ActorMetricsTest, PerActorSeriesCountEachActorsOwnFramesPublishersAndSubscribers) {
  ServerProcess server({});
  ASSERT_TRUE(server.started());
  auto channel = InsecureChannel(server.address());
  ASSERT_TRUE(WaitServing(channel.get(), std::chrono::seconds(60))) << server.log();
  auto stub = v1::PoseCast::NewStub(channel);
  const int port = server.metrics_port();

  // The families are declared before any actor exists (so dashboards find them), with no samples.
  const std::string empty = HttpGet(port, "/metrics");
  EXPECT_THAT(empty, HasSubstr("# TYPE posecast_actor_frames_in_total counter"));
  EXPECT_THAT(empty, HasSubstr("# TYPE posecast_actor_publishers gauge"));
  EXPECT_THAT(empty, Not(HasSubstr("posecast_actor_frames_in_total{")));

  // alpha: one subscriber, 20 good frames in lockstep with it, then two rejects (a NaN position
  // and a repeated sequence). beta: no subscriber, 7 good frames. gamma: only a NaN frame.
  Subscriber lead(stub.get(), SubscribeTo("alpha"));
  ASSERT_EQ(WaitMetric(port, ActorSample("posecast_actor_subscribers", "alpha"), 1), 1);
  Publisher alpha(stub.get());
  const std::vector<v1::SensorFrame> alpha_frames = SimulatedFrames("alpha", 21);
  v1::PublishAck ack;
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(alpha.Send(alpha_frames[i], &ack));
    ASSERT_TRUE(ack.accepted()) << ack.message();
    ASSERT_TRUE(lead.WaitFor(alpha_frames[i].sequence()));
  }
  v1::SensorFrame nan = alpha_frames[20];
  nan.mutable_sites(0)->mutable_position_m()->set_x(std::numeric_limits<double>::quiet_NaN());
  ASSERT_TRUE(alpha.Send(nan, &ack));
  EXPECT_EQ(ack.reason(), v1::REJECT_REASON_NON_FINITE);
  ASSERT_TRUE(alpha.Send(alpha_frames[19], &ack));
  EXPECT_EQ(ack.reason(), v1::REJECT_REASON_DUPLICATE_SEQUENCE);

  Publisher beta(stub.get());
  for (const v1::SensorFrame& f : SimulatedFrames("beta", 7)) {
    ASSERT_TRUE(beta.Send(f, &ack));
    ASSERT_TRUE(ack.accepted()) << ack.message();
  }
  Publisher gamma(stub.get());
  v1::SensorFrame gamma_nan = SimulatedFrames("gamma", 1)[0];
  gamma_nan.mutable_sites(2)->mutable_position_m()->set_z(std::numeric_limits<double>::infinity());
  ASSERT_TRUE(gamma.Send(gamma_nan, &ack));
  EXPECT_EQ(ack.reason(), v1::REJECT_REASON_NON_FINITE);

  const std::string text = HttpGet(port, "/metrics");
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_frames_in_total", "alpha")), 20);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_frames_in_total", "beta")), 7);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_frames_rejected_total", "alpha")), 2);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_frames_rejected_total", "beta")), 0);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_poses_total", "alpha")), 20);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_publishers", "alpha")), 1);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_publishers", "beta")), 1);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_subscribers", "alpha")), 1);
  EXPECT_EQ(MetricValue(text, ActorSample("posecast_actor_subscribers", "beta")), 0);
  // A frame that creates no actor is not attributed: gamma has no series at all.
  EXPECT_THAT(text, Not(HasSubstr("actor=\"gamma\"")));
  // The per-actor counters add up to the server's.
  EXPECT_EQ(MetricValue(text, "posecast_frames_in_total"), 27);
  EXPECT_EQ(MetricValue(text, "posecast_rejects_total{reason=\"non_finite\"}"), 2);
  EXPECT_EQ(MetricValue(text, "posecast_rejects_total{reason=\"duplicate_sequence\"}"), 1);

  // A publisher that goes away leaves its actor (and the actor's counters) with 0 publishers.
  EXPECT_TRUE(alpha.Finish().ok());
  EXPECT_EQ(WaitMetric(port, ActorSample("posecast_actor_publishers", "alpha"), 0), 0);
  EXPECT_EQ(MetricValue(HttpGet(port, "/metrics"),
                        ActorSample("posecast_actor_frames_in_total", "alpha")),
            20);
  EXPECT_EQ(
      MetricValue(HttpGet(port, "/metrics"), ActorSample("posecast_actor_publishers", "beta")), 1);
  lead.Close();
  EXPECT_EQ(WaitMetric(port, ActorSample("posecast_actor_subscribers", "alpha"), 0), 0);
  EXPECT_TRUE(beta.Finish().ok());
  EXPECT_TRUE(gamma.Finish().ok());
}

TEST(ActorMetricsTest, ReadyDropsToZeroAndReadyzSaysDrainingOnceTheDrainBegins) {
  // The drain lasts until the stalled subscriber below is cancelled at the grace deadline.
  ServerProcess server({"--shutdown-grace-ms", "4000"});
  ASSERT_TRUE(server.started());
  auto channel = InsecureChannel(server.address());
  ASSERT_TRUE(WaitServing(channel.get(), std::chrono::seconds(60))) << server.log();
  auto stub = v1::PoseCast::NewStub(channel);
  const int port = server.metrics_port();
  int status = 0;
  EXPECT_EQ(HttpGet(port, "/readyz", &status), "ready\n");
  EXPECT_EQ(status, 200);
  EXPECT_EQ(MetricValue(HttpGet(port, "/metrics"), "posecast_ready"), 1);

  // A subscriber whose transport accepts no data holds poses in its server queue, so the drain
  // (which writes out what is queued) cannot finish before the grace deadline.
  grpc::ChannelArguments small_window;
  small_window.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  small_window.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  small_window.SetInt("grpc.use_local_subchannel_pool", 1);
  auto stalled_stub = v1::PoseCast::NewStub(InsecureChannel(server.address(), small_window));
  Subscriber stalled(stalled_stub.get(), SubscribeTo("drain", 4), "", /*start_paused=*/true);
  Subscriber lead(stub.get(), SubscribeTo("drain"));
  ASSERT_EQ(WaitMetric(port, ActorSample("posecast_actor_subscribers", "drain"), 2), 2);
  {
    Publisher publisher(stub.get());
    for (const v1::SensorFrame& f : SimulatedFrames("drain", 60)) {
      v1::PublishAck ack;
      ASSERT_TRUE(publisher.Send(f, &ack));
      ASSERT_TRUE(lead.WaitFor(f.sequence()));
    }
    EXPECT_TRUE(publisher.Finish().ok());
  }

  std::future<int> exit_code = std::async(std::launch::async, [&] { return server.Stop(); });
  double ready = -1;
  std::string readyz;
  int readyz_status = 0;
  auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    std::string text = HttpGet(port, "/metrics");
    if (text.empty()) break;  // the server stopped its metrics endpoint: the drain is over
    ready = MetricValue(text, "posecast_ready");
    if (ready == 0) {
      readyz = HttpGet(port, "/readyz", &readyz_status);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(ready, 0) << "posecast_ready did not drop during the drain";
  EXPECT_EQ(readyz_status, 503);
  EXPECT_EQ(readyz, "draining\n");
  stalled.Resume();
  EXPECT_EQ(exit_code.get(), 0) << server.log();
}

}  // namespace
}  // namespace posecast::testing
