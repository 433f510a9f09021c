#include "posecast/synth/skeleton_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"

namespace posecast {
namespace {

using ::testing::HasSubstr;

constexpr double kEditedAsfTolM = 1e-9;

std::vector<Skeleton> Scaled(const std::vector<double>& scales) {
  const Skeleton base = MakeDefaultSkeleton();
  std::vector<Skeleton> out;
  for (size_t i = 0; i < scales.size(); ++i) {
    std::vector<double> l = *BoneLengths(base);
    for (size_t b = 0; b < l.size(); ++b) l[b] *= scales[i] * (1.0 + 0.002 * ((b * 7 + i * 3) % 5));
    out.push_back(*WithBoneLengths(base, l));
  }
  return out;
}

TEST(BoneLengthsTest, RejectsNonAsfSkeletonsAndBadLengths) {
  const Skeleton random = testing::RandomSkeleton(2, 5);
  ASSERT_FALSE(BoneNames(random).ok());
  EXPECT_THAT(BoneNames(random).status().message(), HasSubstr("has no ASF bone data"));
  const Skeleton s = MakeDefaultSkeleton();
  std::vector<double> l = *BoneLengths(s);
  EXPECT_THAT(WithBoneLengths(s, std::vector<double>(3, 0.1)).status().message(),
              HasSubstr("has 30 bones, got 3 lengths"));
  l[2] = -0.1;
  EXPECT_THAT(WithBoneLengths(s, l).status().message(),
              HasSubstr("bone 'ltibia': expected a positive finite length"));
}

TEST(BoneLengthsTest, OwnLengthsReproduceForwardKinematicsExactly) {
  const Skeleton s = MakeDefaultSkeleton();
  ASSERT_EQ(BoneNames(s)->size(), 30u);
  EXPECT_EQ((*BoneNames(s))[0], "lhipjoint");
  absl::StatusOr<Skeleton> same = WithBoneLengths(s, *BoneLengths(s));
  ASSERT_TRUE(same.ok()) << same.status();
  GlobalPose a(s), b(*same);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    const std::vector<double> q = testing::RandomPose(s, seed);
    ASSERT_TRUE(ForwardKinematics(s, q, &a));
    ASSERT_TRUE(ForwardKinematics(*same, q, &b));
    for (int j = 0; j < s.num_joints(); ++j) {
      EXPECT_EQ(a.joints[j].translation_m, b.joints[j].translation_m) << s.joint_name(j);
    }
    for (int e = 0; e < s.num_end_sites(); ++e) EXPECT_EQ(a.end_sites_m[e], b.end_sites_m[e]);
  }
}

TEST(BoneLengthsTest, MatchesReadingAnEditedAsf) {
  const Skeleton s = MakeDefaultSkeleton();
  std::vector<double> l = *BoneLengths(s);
  for (size_t b = 0; b < l.size(); ++b) l[b] *= 0.8 + 0.03 * (b % 13);
  // Edit the lengths in the ASF text's source data only (offsets stale), then write and re-read.
  RawSkeleton raw = s.raw();
  for (size_t b = 0; b < l.size(); ++b) raw.joints[b + 1].asf->length_m = l[b];
  absl::StatusOr<Skeleton> stale = BuildSkeleton(raw);
  ASSERT_TRUE(stale.ok());
  absl::StatusOr<std::string> text = WriteAsf(*stale);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Skeleton> read = ParseAsf(*text, "edited.asf");
  ASSERT_TRUE(read.ok()) << read.status();
  absl::StatusOr<Skeleton> rebuilt = WithBoneLengths(s, l);
  ASSERT_TRUE(rebuilt.ok());
  GlobalPose a(*read), b(*rebuilt);
  const std::vector<double> q = testing::RandomPose(s, 7);
  ASSERT_TRUE(ForwardKinematics(*read, q, &a));
  ASSERT_TRUE(ForwardKinematics(*rebuilt, q, &b));
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_THAT(b.joints[j].translation_m,
                testing::VectorNear(a.joints[j].translation_m, kEditedAsfTolM));
  }
  for (int e = 0; e < s.num_end_sites(); ++e) {
    EXPECT_THAT(b.end_sites_m[e], testing::VectorNear(a.end_sites_m[e], kEditedAsfTolM));
  }
}

TEST(SkeletonModelTest, RejectsTooFewSubjectsMismatchesAndBadOptions) {
  EXPECT_THAT(SkeletonModel::Learn(Scaled({1.0})).status().message(),
              HasSubstr("at least two subjects, got 1"));
  std::vector<Skeleton> mixed = Scaled({1.0, 1.1});
  mixed.push_back(testing::RandomSkeleton(1, 4));
  EXPECT_THAT(SkeletonModel::Learn(mixed).status().message(), HasSubstr("subject 2"));
  SkeletonModelOptions bad;
  bad.explained_variance = 0;
  EXPECT_FALSE(SkeletonModel::Learn(Scaled({1.0, 1.1}), bad).ok());
}

TEST(SkeletonModelTest, TiesLeftAndRightAndPrefersThePrincipalSubspace) {
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(Scaled({0.9, 0.95, 1.0, 1.05, 1.1}));
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->num_bones(), 30);
  EXPECT_EQ(model->num_groups(), 18);                     // 12 left/right pairs tied
  EXPECT_EQ(model->group_of()[0], model->group_of()[5]);  // lhipjoint, rhipjoint
  ASSERT_GE(model->components().rows(), 1);
  auto prior = [&](const std::vector<double>& l) {
    const Eigen::Map<const Eigen::VectorXd> s(l.data(), static_cast<int>(l.size()));
    return (model->prior_matrix() * s + model->prior_offset()).squaredNorm();
  };
  const std::vector<double> mean = model->mean_lengths();
  EXPECT_NEAR(prior(mean), 0.0, 1e-18);
  std::vector<double> scaled = mean, bent = mean, asym = mean;
  for (double& v : scaled) v *= 1.05;
  bent[1] *= 1.05;  // lfemur alone
  bent[6] *= 1.05;  // rfemur alone
  asym[1] *= 1.05;  // left only
  EXPECT_LT(prior(scaled), prior(bent));
  EXPECT_LT(prior(bent), prior(asym) + prior(bent));
  EXPECT_GT(prior(asym), 0.0);
  EXPECT_NEAR(model->Coefficients(mean).norm(), 0.0, 1e-12);
}

TEST(SkeletonModelTest, SerializeParseRoundTripAndErrors) {
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(Scaled({0.9, 1.0, 1.1, 1.02}));
  ASSERT_TRUE(model.ok());
  absl::StatusOr<SkeletonModel> back = SkeletonModel::Parse(model->Serialize(), "m.json");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->bone_names(), model->bone_names());
  EXPECT_TRUE(back->prior_matrix().isApprox(model->prior_matrix(), 1e-9));
  for (int b = 0; b < model->num_bones(); ++b) {
    EXPECT_NEAR(back->mean_lengths()[b], model->mean_lengths()[b], 1e-12);
  }
  EXPECT_THAT(SkeletonModel::Parse("[1, 2", "m.json").status().message(),
              HasSubstr("m.json: expected a JSON object"));
  EXPECT_THAT(SkeletonModel::Parse("{\"format\": \"x\"}", "m.json").status().message(),
              HasSubstr("expected \"format\": \"posecast-skeleton-model\""));
  EXPECT_THAT(
      SkeletonModel::Parse("{\"format\": \"posecast-skeleton-model\", \"version\": 9}", "m.json")
          .status()
          .message(),
      HasSubstr("expected \"version\": 1"));
  EXPECT_THAT(
      SkeletonModel::Parse("{\"format\": \"posecast-skeleton-model\", \"version\": 1}", "m.json")
          .status()
          .message(),
      HasSubstr("malformed skeleton model"));
}

TEST(SkeletonModelTest, LearnsFromTheCmuSubjects) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  std::vector<Skeleton> subjects;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(data + "/cmu/subjects")) {
    if (entry.path().extension() != ".asf") continue;
    absl::StatusOr<Skeleton> s = ReadAsf(entry.path().string());
    ASSERT_TRUE(s.ok()) << s.status();
    subjects.push_back(*std::move(s));
  }
  ASSERT_GE(subjects.size(), 20u);
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(subjects);
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->num_subjects(), static_cast<int>(subjects.size()));
  EXPECT_GE(model->components().rows(), 1);
  // Femur of an adult: 0.3–0.5 m.
  EXPECT_GT(model->mean_lengths()[1], 0.3);
  EXPECT_LT(model->mean_lengths()[1], 0.5);
}

}  // namespace
}  // namespace posecast
