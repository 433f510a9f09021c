// posecast-web's pieces without a server or a browser: the wire layout (docs/web.md), the
// per-browser bounded queues, the tokens file and the flags' rules.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "access.h"
#include "feeds.h"
#include "pose_codec.h"
#include "posecast/client/web/gateway.h"
#include "posecast/v1/posecast.pb.h"
#include "proto_convert.h"

namespace posecast::client::web {
namespace {

using ::testing::HasSubstr;

template <typename T>
T At(const std::string& bytes, size_t offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  return value;
}

TEST(WebPoseCodecTest, ThePoseLayoutHasTheDocumentedOffsets) {
  Pose pose;
  pose.sequence = 1234567890123ull;
  pose.times.capture_ns = 1700000000123456789;
  pose.times.solved_ns = 1700000000223456789;
  pose.status.prior_only = false;
  pose.status.cold_start = true;
  pose.status.solver_converged = true;
  pose.status.site_missing[4] = true;
  pose.status.position_error_m = 0.0125;
  pose.status.synth_total_s = 0.004;
  pose.status.solver_iterations = 7;
  pose.missed = 3;
  pose.global_joints.resize(2);
  pose.global_joints[1].translation_m = {0.5, 1.25, -2.0};
  pose.global_joints[1].rotation = Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5);
  pose.sensors.resize(6);
  pose.sensors[2].position_m = {1.0, 2.0, 3.0};
  pose.sensors[2].orientation_valid = false;
  pose.sensors[5].position_valid = false;
  pose.sensors[5].orientation_valid = false;
  const std::string bytes = EncodePose(pose, 1700000000323456789);

  ASSERT_EQ(bytes.size(), EncodedPoseBytes(2, 6));
  EXPECT_EQ(bytes.size(), 64u + 4 * (7 * 2 + 8 * 6));
  EXPECT_EQ(At<uint32_t>(bytes, 0), 1u);
  EXPECT_EQ(At<uint16_t>(bytes, 4), 2u);
  EXPECT_EQ(At<uint16_t>(bytes, 6), 6u);
  EXPECT_EQ(At<uint64_t>(bytes, 8), 1234567890123ull);
  EXPECT_EQ(At<int64_t>(bytes, 16), 1700000000123456789);
  EXPECT_EQ(At<int64_t>(bytes, 24), 1700000000223456789);
  EXPECT_EQ(At<int64_t>(bytes, 32), 1700000000323456789);
  EXPECT_EQ(At<uint32_t>(bytes, 40), kFlagColdStart | kFlagSolverConverged);
  EXPECT_EQ(At<uint32_t>(bytes, 44), 1u << 4);
  EXPECT_FLOAT_EQ(At<float>(bytes, 48), 0.0125f);
  EXPECT_FLOAT_EQ(At<float>(bytes, 52), 0.004f);
  EXPECT_EQ(At<uint32_t>(bytes, 56), 7u);
  EXPECT_EQ(At<uint32_t>(bytes, 60), 3u);
  const size_t joint1 = 64 + 4 * 7;
  EXPECT_FLOAT_EQ(At<float>(bytes, joint1), 0.5f);
  EXPECT_FLOAT_EQ(At<float>(bytes, joint1 + 4), 1.25f);
  EXPECT_FLOAT_EQ(At<float>(bytes, joint1 + 8), -2.0f);
  EXPECT_FLOAT_EQ(At<float>(bytes, joint1 + 12), 0.5f);   // w
  EXPECT_FLOAT_EQ(At<float>(bytes, joint1 + 20), -0.5f);  // y
  const size_t sensors = 64 + 4 * 7 * 2;
  EXPECT_FLOAT_EQ(At<float>(bytes, sensors + 4 * 8 * 2), 1.0f);
  EXPECT_FLOAT_EQ(At<float>(bytes, sensors + 4 * 8 * 2 + 8), 3.0f);
  EXPECT_FLOAT_EQ(At<float>(bytes, sensors + 4 * (8 * 2 + 7)), 1.0f);  // position only
  EXPECT_FLOAT_EQ(At<float>(bytes, sensors + 4 * (8 * 0 + 7)), 3.0f);  // both
  EXPECT_FLOAT_EQ(At<float>(bytes, sensors + 4 * (8 * 5 + 7)), 0.0f);  // neither
}

TEST(WebPoseCodecTest, Base64MatchesTheRfc4648Vectors) {
  EXPECT_EQ(Base64(""), "");
  EXPECT_EQ(Base64("f"), "Zg==");
  EXPECT_EQ(Base64("fo"), "Zm8=");
  EXPECT_EQ(Base64("foo"), "Zm9v");
  EXPECT_EQ(Base64("foob"), "Zm9vYg==");
  EXPECT_EQ(Base64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(Base64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64(std::string("\xff\x00\xfe", 3)), "/wD+");
}

// The SDK addition the viewer needs: which sites are missing, and the readings the server sends
// with its global transforms (PoseFrame.sensors).
TEST(WebSdkPoseTest, MissingSitesAndSensorReadingsReachThePose) {
  v1::PoseFrame frame;
  frame.mutable_status()->add_missing_sites(v1::SENSOR_SITE_LEFT_ANKLE);
  frame.mutable_status()->add_missing_sites(v1::SENSOR_SITE_HEAD);
  for (int s = 0; s < kNumSensorSites; ++s) {
    v1::SiteReading* r = frame.add_sensors();
    r->set_position_valid(s != 4);
    r->set_orientation_valid(s != 4 && s != 1);
    r->mutable_position_m()->set_x(0.1 * s);
    r->mutable_position_m()->set_y(1.5);
    if (s == 2) {
      r->mutable_orientation()->set_w(0.0);
      r->mutable_orientation()->set_z(1.0);
    }
  }
  Pose pose;
  internal::FromProto(frame, 0, &pose);
  EXPECT_EQ(pose.status.site_missing,
            (std::array<bool, kNumSensorSites>{true, false, false, false, true, false}));
  ASSERT_EQ(pose.sensors.size(), 6u);
  EXPECT_DOUBLE_EQ(pose.sensors[3].position_m.x(), 0.3);
  EXPECT_DOUBLE_EQ(pose.sensors[3].position_m.y(), 1.5);
  EXPECT_FALSE(pose.sensors[4].position_valid);
  EXPECT_TRUE(pose.sensors[1].position_valid);
  EXPECT_FALSE(pose.sensors[1].orientation_valid);
  EXPECT_DOUBLE_EQ(pose.sensors[2].orientation.z(), 1.0);
  EXPECT_DOUBLE_EQ(pose.sensors[0].orientation.w(), 1.0);  // unset: identity
  // A frame without them (no global transforms asked for) leaves the pose's empty.
  internal::FromProto(v1::PoseFrame(), 0, &pose);
  EXPECT_TRUE(pose.sensors.empty());
  EXPECT_EQ(pose.status.site_missing, (std::array<bool, kNumSensorSites>{}));
}

SharedFrame Frame(const std::string& text) { return std::make_shared<const std::string>(text); }

TEST(WebStreamQueueTest, AFullQueueDropsTheOldestAndTellsTheBrowserHowMany) {
  StreamQueue queue(3);
  for (int i = 1; i <= 5; ++i) queue.Offer(Frame(std::to_string(i)));
  std::optional<StreamQueue::Item> a = queue.Pop(std::chrono::milliseconds(0));
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(*a->frame, "3");
  EXPECT_EQ(a->dropped_before, 2u);
  std::optional<StreamQueue::Item> b = queue.Pop(std::chrono::milliseconds(0));
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(*b->frame, "4");
  EXPECT_EQ(b->dropped_before, 0u);
  queue.Offer(Frame("6"));
  queue.Offer(Frame("7"));  // 5, 6, 7: full, nothing dropped
  queue.Offer(Frame("8"));  // drops 5
  std::optional<StreamQueue::Item> c = queue.Pop(std::chrono::milliseconds(0));
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(*c->frame, "6");
  EXPECT_EQ(c->dropped_before, 1u);
  EXPECT_EQ(queue.dropped(), 3u);
  EXPECT_EQ(queue.delivered(), 3u);
}

TEST(WebStreamQueueTest, PopTimesOutEmptyAndReturnsNothingOnceClosed) {
  StreamQueue queue(2);
  EXPECT_FALSE(queue.Pop(std::chrono::milliseconds(1)).has_value());
  queue.Offer(Frame("x"));
  queue.Close();
  EXPECT_FALSE(queue.Pop(std::chrono::milliseconds(1)).has_value());
  queue.Offer(Frame("y"));  // ignored after Close
  EXPECT_EQ(queue.dropped(), 0u);
}

TEST(WebAccessTest, TokensFileRolesAreTheServers) {
  absl::StatusOr<std::vector<TokenEntry>> entries = ParseTokens(
      "# comment\nadmin   admin-0123456789abcdef\n\nviewer viewer-0123456789abcdef  # renderer\n"
      "publish pub-0123456789abcdef01 ann bob\npublish any-0123456789abcdef01 *\n",
      "tokens");
  ASSERT_TRUE(entries.ok()) << entries.status();
  ASSERT_EQ(entries->size(), 4u);
  const Grant& admin = (*entries)[0].grant;
  const Grant& viewer = (*entries)[1].grant;
  const Grant& ann = (*entries)[2].grant;
  const Grant& any = (*entries)[3].grant;
  EXPECT_TRUE(admin.MayViewAll() && admin.MayCalibrate("zed"));
  EXPECT_TRUE(viewer.MayViewAll() && viewer.MayView("zed"));
  EXPECT_FALSE(viewer.MayCalibrate("zed"));
  EXPECT_FALSE(ann.MayViewAll());
  EXPECT_TRUE(ann.MayView("bob") && ann.MayCalibrate("ann"));
  EXPECT_FALSE(ann.MayView("zed") || ann.MayCalibrate("zed"));
  EXPECT_TRUE(any.MayCalibrate("zed") && any.MayView("zed"));
}

TEST(WebAccessTest, ABadTokensFileNamesTheLineAndWhatWasExpected) {
  EXPECT_THAT(ParseTokens("admin short\n", "t").status().message(),
              HasSubstr("t:1: expected a token of 16-512 characters, got 5"));
  EXPECT_THAT(ParseTokens("\nroot admin-0123456789abcdef\n", "t").status().message(),
              HasSubstr("t:2: expected 'admin', 'viewer' or 'publish', got 'root'"));
  EXPECT_THAT(ParseTokens("publish p-0123456789abcdef01\n", "t").status().message(),
              HasSubstr("t:1: expected 'publish <token> <actor> [actor...]'"));
  EXPECT_THAT(ParseTokens("admin a-0123456789abcdef01\nviewer a-0123456789abcdef01\n", "t")
                  .status()
                  .message(),
              HasSubstr("t:2: this token is already declared"));
}

TEST(WebAccessTest, WithoutATokensFileEveryoneIsAdmin) {
  absl::StatusOr<std::unique_ptr<AccessList>> open = AccessList::Open("");
  ASSERT_TRUE(open.ok());
  EXPECT_FALSE((*open)->enforced());
  std::optional<Grant> grant = (*open)->Find("");
  ASSERT_TRUE(grant.has_value());
  EXPECT_TRUE(grant->MayCalibrate("anyone"));
  EXPECT_THAT(AccessList::Open("/nonexistent/tokens").status().message(),
              HasSubstr("/nonexistent/tokens"));
}

TEST(WebAccessTest, LoopbackIsTheServersRule) {
  EXPECT_TRUE(IsLoopbackListen("127.0.0.1:8080"));
  EXPECT_TRUE(IsLoopbackListen("127.5.6.7:0"));
  EXPECT_TRUE(IsLoopbackListen("localhost:80"));
  EXPECT_TRUE(IsLoopbackListen("[::1]:8080"));
  EXPECT_FALSE(IsLoopbackListen("0.0.0.0:8080"));
  EXPECT_FALSE(IsLoopbackListen("192.0.2.1:8080"));
  EXPECT_FALSE(IsLoopbackListen("127.0.0.1"));
}

TEST(WebFlagsTest, ANonLoopbackListenNeedsTokensOrInsecure) {
  absl::StatusOr<GatewayOptions> refused = ParseGatewayFlags({"--listen", "0.0.0.0:8080"});
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(
      refused.status().message(),
      HasSubstr("refusing to listen on non-loopback address 0.0.0.0:8080 without --tokens"));
  EXPECT_TRUE(ParseGatewayFlags({"--listen", "0.0.0.0:8080", "--insecure"}).ok());
  absl::StatusOr<GatewayOptions> with_tokens =
      ParseGatewayFlags({"--listen", "0.0.0.0:8080", "--tokens", "/etc/posecast/tokens"});
  ASSERT_TRUE(with_tokens.ok()) << with_tokens.status();
  EXPECT_EQ(with_tokens->tokens_file, "/etc/posecast/tokens");
}

TEST(WebFlagsTest, FlagsAreParsedAndBadOnesNamed) {
  absl::StatusOr<GatewayOptions> o = ParseGatewayFlags(
      {"--server", "10.0.0.5:50051", "--queue-frames", "16", "--listen", "127.0.0.1:0"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->server, "10.0.0.5:50051");
  EXPECT_EQ(o->queue_frames, 16);
  EXPECT_EQ(o->listen, "127.0.0.1:0");
  EXPECT_EQ(GatewayOptions{}.listen, "127.0.0.1:8080");
  EXPECT_THAT(ParseGatewayFlags({"--queue-frames", "0"}).status().message(),
              HasSubstr("--queue-frames: expected 1 to 1024, got 0"));
  EXPECT_THAT(ParseGatewayFlags({"--tls-cert", "c.pem"}).status().message(),
              HasSubstr("--tls-cert and --tls-key must be given together"));
  EXPECT_THAT(ParseGatewayFlags({"--server", "nohost"}).status().message(),
              HasSubstr("--server: expected HOST:PORT, got 'nohost'"));
  EXPECT_THAT(ParseGatewayFlags({"--bogus"}).status().message(), HasSubstr("--bogus"));
  EXPECT_EQ(ParseGatewayFlags({"--help"}).status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(GatewayUsage(), HasSubstr("--tokens"));
}

}  // namespace
}  // namespace posecast::client::web
