// The cluster's pieces without processes: the pose framing on NATS, the subjects and bucket
// names, and the refusals of bad cluster and NATS options (docs/scale-out.md).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "posecast/server/cluster.h"
#include "posecast/server/nats_link.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {
namespace {

using ::testing::HasSubstr;

TEST(ClusterPoseTest, AFramedPoseDecodesToWhatWasEncodedWithItsBytesUntouched) {
  v1::PoseFrame base;
  base.set_actor("ann");
  base.set_sequence(42);
  for (int i = 0; i < 62; ++i) base.add_dof_values(0.01 * i);
  v1::PoseFrame globals;
  globals.add_global_transforms()->mutable_translation_m()->set_x(1.5);
  const std::string base_bytes = base.SerializeAsString();
  const std::string global_bytes = globals.SerializeAsString();
  std::string framed;
  EncodeClusterPose({.owner = "0123456789abcdef",
                     .sequence = 42,
                     .capture_ns = -5,
                     .solved_ns = 1'700'000'000'123'456'789,
                     .published_ns = 1'700'000'000'123'999'999,
                     .base = base_bytes,
                     .globals = global_bytes},
                    &framed);
  absl::StatusOr<ClusterPose> pose = DecodeClusterPose(framed);
  ASSERT_TRUE(pose.ok()) << pose.status();
  EXPECT_EQ(pose->owner, "0123456789abcdef");
  EXPECT_EQ(pose->sequence, 42u);
  EXPECT_EQ(pose->capture_ns, -5);
  EXPECT_EQ(pose->solved_ns, 1'700'000'000'123'456'789);
  EXPECT_EQ(pose->published_ns, 1'700'000'000'123'999'999);
  EXPECT_EQ(pose->base, base_bytes);
  EXPECT_EQ(pose->globals, global_bytes);
  // base + globals parse as the PoseFrame a subscriber that asked for globals gets.
  v1::PoseFrame merged;
  ASSERT_TRUE(merged.ParseFromString(std::string(pose->base) + std::string(pose->globals)));
  EXPECT_EQ(merged.sequence(), 42u);
  EXPECT_EQ(merged.dof_values_size(), 62);
  EXPECT_EQ(merged.global_transforms(0).translation_m().x(), 1.5);
}

TEST(ClusterPoseTest, APoseWithoutGlobalsHasAnEmptyGlobalsPart) {
  std::string framed;
  ClusterPose pose_in;
  pose_in.owner = "x";
  pose_in.sequence = 1;
  pose_in.base = "abc";
  EncodeClusterPose(pose_in, &framed);
  absl::StatusOr<ClusterPose> pose = DecodeClusterPose(framed);
  ASSERT_TRUE(pose.ok());
  EXPECT_EQ(pose->base, "abc");
  EXPECT_TRUE(pose->globals.empty());
}

TEST(ClusterPoseTest, MalformedFramingsAreRefusedNamingWhatIsWrong) {
  EXPECT_THAT(std::string(DecodeClusterPose("hello").status().message()),
              HasSubstr("not a posecast pose framing (5 bytes)"));
  std::string framed;
  const std::string base(100, 'b');
  ClusterPose pose_in;
  pose_in.owner = "owner";
  pose_in.sequence = 7;
  pose_in.base = base;
  EncodeClusterPose(pose_in, &framed);
  absl::StatusOr<ClusterPose> truncated = DecodeClusterPose(framed.substr(0, framed.size() - 10));
  ASSERT_FALSE(truncated.ok());
  EXPECT_EQ(truncated.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(truncated.status().message()), HasSubstr("truncated"));
  framed[0] = 'X';
  EXPECT_FALSE(DecodeClusterPose(framed).ok());
}

TEST(ClusterNamesTest, SubjectsAndBucketsStartWithTheClusterName) {
  EXPECT_EQ(PosesSubject("studio", "ann"), "studio.posecast.v1.poses.ann");
  EXPECT_EQ(FramesSubject("studio", "ann"), "studio.posecast.v1.frames.ann");
  EXPECT_EQ(AnnounceSubject("studio", "*"), "studio.posecast.v1.announce.*");
  EXPECT_EQ(TakesSubject("studio"), "studio.posecast.v1.takes");
  EXPECT_EQ(DownloadSubject("studio", "n1"), "studio.posecast.v1.takes.n1.download");
  EXPECT_EQ(BucketName("studio", "leases"), "studio-leases");
}

ClusterOptions Valid() {
  ClusterOptions o;
  o.nats.urls = {"nats://127.0.0.1:4222"};
  return o;
}

TEST(ClusterOptionsTest, ANodeWithoutNatsIsNoClusterAndNeedsNothingElse) {
  ClusterOptions o;
  o.name = "not a valid name!";
  EXPECT_FALSE(o.enabled());
  EXPECT_TRUE(ValidateClusterOptions(o).ok());
  EXPECT_TRUE(ValidateClusterOptions(Valid()).ok());
}

TEST(ClusterOptionsTest, BadOptionsAreRefusedNamingTheOption) {
  auto message = [](ClusterOptions o) {
    absl::Status s = ValidateClusterOptions(o);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    return std::string(s.message());
  };
  ClusterOptions o = Valid();
  o.name = "a.b";
  EXPECT_EQ(message(o), "--cluster 'a.b': 1-32 characters from [A-Za-z0-9_-]");
  o = Valid();
  o.role = "relay";
  EXPECT_EQ(message(o), "--role 'relay': server or edge");
  o = Valid();
  o.heartbeat_ms = 1500;
  EXPECT_THAT(message(o), HasSubstr("--heartbeat-ms 1500 must be at least 10 and at most half"));
  o = Valid();
  o.announce_ms = 5000;
  EXPECT_THAT(message(o), HasSubstr("--announce-ms 5000"));
  o = Valid();
  o.lease_ttl_ms = 50;
  EXPECT_EQ(message(o), "--lease-ttl-ms must be in [200, 60000]");
  o = Valid();
  o.kv_replicas = 7;
  EXPECT_EQ(message(o), "--kv-replicas must be in [1, 5]");
}

TEST(NatsOptionsTest, BadUrlsAndMixedCredentialsAreRefused) {
  NatsOptions o;
  EXPECT_THAT(std::string(ValidateNatsOptions(o).message()), HasSubstr("no NATS URL"));
  o.urls = {"http://x:4222"};
  EXPECT_THAT(std::string(ValidateNatsOptions(o).message()),
              HasSubstr("'http://x:4222' is not a NATS URL"));
  o.urls = {"nats://a:4222", "tls://b:4222", "c:4222"};
  EXPECT_TRUE(ValidateNatsOptions(o).ok());
  o.user = "posecast";
  EXPECT_THAT(std::string(ValidateNatsOptions(o).message()),
              HasSubstr("--nats-user and --nats-password-file go together"));
  o.password_file = "/etc/p";
  EXPECT_TRUE(ValidateNatsOptions(o).ok());
  o.creds_file = "/etc/c.creds";
  EXPECT_THAT(std::string(ValidateNatsOptions(o).message()), HasSubstr("not several"));
  o = NatsOptions();
  o.urls = {"nats://a:4222"};
  o.tls_cert_file = "c.pem";
  EXPECT_THAT(std::string(ValidateNatsOptions(o).message()),
              HasSubstr("needs both --nats-tls-cert and --nats-tls-key"));
}

TEST(NatsOptionsTest, UrlListsSplitOnCommasWithoutEmptyItems) {
  EXPECT_EQ(SplitUrls("nats://a:1, nats://b:2,,"),
            (std::vector<std::string>{"nats://a:1", "nats://b:2"}));
  EXPECT_TRUE(SplitUrls("").empty());
}

TEST(NatsLinkTest, AnUnreachableNatsIsUnavailableNamingTheUrls) {
  NatsOptions o;
  o.urls = {"nats://127.0.0.1:1"};
  o.connect_timeout_ms = 500;
  absl::StatusOr<std::unique_ptr<NatsLink>> link = NatsLink::Connect(o);
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(link.status().message()),
              HasSubstr("cannot connect to NATS at nats://127.0.0.1:1"));
}

TEST(NatsLinkTest, AnUnreadableNkeyFileIsRefusedBeforeConnecting) {
  NatsOptions o;
  o.urls = {"nats://127.0.0.1:1"};
  o.nkey_seed_file = "/nonexistent/user.nk";
  absl::StatusOr<std::unique_ptr<NatsLink>> link = NatsLink::Connect(o);
  ASSERT_FALSE(link.ok());
  EXPECT_EQ(link.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(link.status().message(), "/nonexistent/user.nk: cannot open the NATS nkey file");
}

}  // namespace
}  // namespace posecast::server
