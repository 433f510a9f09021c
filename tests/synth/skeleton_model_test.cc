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
#include "posecast/core/rotation.h"

namespace posecast::synth {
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
      HasSubstr("expected \"version\" 1 to 2"));
  EXPECT_THAT(
      SkeletonModel::Parse("{\"format\": \"posecast-skeleton-model\", \"version\": 1}", "m.json")
          .status()
          .message(),
      HasSubstr("malformed skeleton model"));
}

constexpr double kDirectionTol = 1e-12;

// Subjects whose femurs tilt by ±angle (mirrored left/right when `mirrored`) about the forward
// axis, i.e. along e1 of their basis.
std::vector<Skeleton> TiltedFemurs(const std::vector<double>& degrees, bool mirrored) {
  const Skeleton base = MakeDefaultSkeleton();
  const std::vector<std::string> names = *BoneNames(base);
  std::vector<Skeleton> out;
  for (double deg : degrees) {
    std::vector<Eigen::Vector3d> d = *BoneDirections(base);
    for (size_t b = 0; b < names.size(); ++b) {
      if (names[b] != "lfemur" && names[b] != "rfemur") continue;
      const double sign = names[b][0] == 'r' && mirrored ? -1.0 : 1.0;
      d[b] = Eigen::AngleAxisd(DegToRad(sign * deg), Eigen::Vector3d::UnitZ()) * d[b];
    }
    out.push_back(*WithBoneGeometry(base, *BoneLengths(base), d));
  }
  return out;
}

TEST(BoneDirectionsTest, BasisIsOrthonormalAndMirrored) {
  for (const Eigen::Vector3d& d :
       {Eigen::Vector3d(0.3, -0.9, 0.1), Eigen::Vector3d(0.01, 1.0, 0.02), Eigen::Vector3d(1, 0, 0),
        Eigen::Vector3d(0, -0.2, 1)}) {
    const Eigen::Vector3d u = d.normalized();
    const Eigen::Matrix<double, 3, 2> e = BoneDirectionBasis(u);
    EXPECT_NEAR(e.col(0).dot(u), 0.0, kDirectionTol);
    EXPECT_NEAR(e.col(1).dot(u), 0.0, kDirectionTol);
    EXPECT_NEAR(e.col(0).dot(e.col(1)), 0.0, kDirectionTol);
    EXPECT_NEAR(e.col(0).norm(), 1.0, kDirectionTol);
    EXPECT_NEAR(e.col(1).norm(), 1.0, kDirectionTol);
    const Eigen::Vector3d mirror(-1, 1, 1);
    const Eigen::Matrix<double, 3, 2> m = BoneDirectionBasis(mirror.cwiseProduct(u));
    EXPECT_THAT(Eigen::Vector3d(m.col(0)),
                testing::VectorNear(-mirror.cwiseProduct(e.col(0)), kDirectionTol));
    EXPECT_THAT(Eigen::Vector3d(m.col(1)),
                testing::VectorNear(mirror.cwiseProduct(e.col(1)), kDirectionTol));
    // Gnomonic coordinates round trip.
    const Eigen::Vector2d w(0.1, -0.05);
    const Eigen::Vector3d corrected = CorrectedBoneDirection(u, w);
    EXPECT_NEAR(corrected.norm(), 1.0, kDirectionTol);
    EXPECT_THAT(BoneDirectionCoordinates(u, corrected), testing::VectorNear(w, 1e-12));
    EXPECT_NEAR(std::acos(corrected.dot(u)), std::atan(w.norm()), 1e-12);
  }
}

TEST(BoneDirectionsTest, WithBoneGeometryMatchesReadingTheWrittenAsf) {
  const Skeleton s = MakeDefaultSkeleton();
  std::vector<double> l = *BoneLengths(s);
  std::vector<Eigen::Vector3d> d = *BoneDirections(s);
  for (size_t b = 0; b < d.size(); ++b) {
    l[b] *= 0.9 + 0.02 * (b % 7);
    d[b] = CorrectedBoneDirection(d[b], Eigen::Vector2d(0.01 * (b % 5), -0.02 * (b % 3)));
  }
  absl::StatusOr<Skeleton> edited = WithBoneGeometry(s, l, d);
  ASSERT_TRUE(edited.ok()) << edited.status();
  for (size_t b = 0; b < d.size(); ++b) {
    EXPECT_THAT((*BoneDirections(*edited))[b], testing::VectorNear(d[b], kDirectionTol));
  }
  absl::StatusOr<Skeleton> read = ParseAsf(*WriteAsf(*edited), "edited.asf");
  ASSERT_TRUE(read.ok()) << read.status();
  GlobalPose a(*read), b(*edited);
  const std::vector<double> q = testing::RandomPose(s, 3);
  ASSERT_TRUE(ForwardKinematics(*read, q, &a));
  ASSERT_TRUE(ForwardKinematics(*edited, q, &b));
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_THAT(b.joints[j].translation_m,
                testing::VectorNear(a.joints[j].translation_m, kEditedAsfTolM));
  }
  d[4] = Eigen::Vector3d::Zero();
  EXPECT_THAT(WithBoneGeometry(s, l, d).status().message(),
              HasSubstr("bone 'ltoes': expected a non-zero finite direction"));
  EXPECT_THAT(WithBoneGeometry(s, l, std::vector<Eigen::Vector3d>(2)).status().message(),
              HasSubstr("got 2 directions"));
}

TEST(SkeletonModelTest, LearnsTheDirectionSpreadAndTiesLeftAndRight) {
  // Mirrored tilts: the pair average varies, the left/right difference stays at the floor.
  const std::vector<double> tilts = {-6, -3, 0, 3, 6};
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(TiltedFemurs(tilts, true));
  ASSERT_TRUE(model.ok()) << model.status();
  ASSERT_TRUE(model->has_direction_prior());
  const int femur = model->group_of()[1];
  double rms = 0;
  for (double t : tilts) rms += std::pow(std::tan(DegToRad(t)), 2) / tilts.size();
  rms = std::sqrt(rms);
  // The tilt about +Z moves the femur along Z × d: which basis axis that is (k) depends on the
  // femur's direction.
  const Eigen::Vector3d d = (*BoneDirections(model->template_skeleton()))[1];
  const Eigen::Matrix<double, 3, 2> e = BoneDirectionBasis(d);
  const int k =
      std::abs(e.col(0).dot(Eigen::Vector3d::UnitZ().cross(d).normalized())) > 0.99 ? 0 : 1;
  EXPECT_NEAR(model->direction_sd()(femur, k), rms, 1e-3);
  EXPECT_NEAR(model->direction_sd()(femur, 1 - k), SkeletonModelOptions().min_direction_sd_rad,
              1e-9);
  EXPECT_NEAR(model->direction_asymmetry_sd()(femur, k),
              SkeletonModelOptions().min_direction_asymmetry_sd_rad, 1e-3);
  EXPECT_EQ(model->direction_asymmetry_sd()(model->group_of()[10], 0), 0.0);  // lowerback
  // The prior prefers the mirrored correction over the same correction on one side only.
  const Eigen::MatrixXd& a = model->direction_prior_matrix();
  ASSERT_EQ(a.cols(), 2 * model->num_bones());
  Eigen::VectorXd both = Eigen::VectorXd::Zero(a.cols()), one = both;
  both[2 * 1 + 1] = both[2 * 6 + 1] = 0.05;  // lfemur, rfemur along e2 (S = diag(−1, 1))
  one[2 * 1 + 1] = 0.05;
  EXPECT_LT((a * both).squaredNorm(), (a * one).squaredNorm());
  EXPECT_NEAR((a * Eigen::VectorXd::Zero(a.cols())).norm(), 0.0, 0.0);

  // Unmirrored tilts are asymmetric: the difference gets the spread.
  absl::StatusOr<SkeletonModel> skew = SkeletonModel::Learn(TiltedFemurs(tilts, false));
  ASSERT_TRUE(skew.ok());
  EXPECT_GT(skew->direction_asymmetry_sd()(femur, k), 1.5 * rms);
}

TEST(SkeletonModelTest, DirectionPriorRoundTripsAndVersionOneFilesStillLoad) {
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(TiltedFemurs({-4, 1, 5}, true));
  ASSERT_TRUE(model.ok());
  absl::StatusOr<SkeletonModel> back = SkeletonModel::Parse(model->Serialize(), "m.json");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_TRUE(back->has_direction_prior());
  EXPECT_TRUE(back->direction_prior_matrix().isApprox(model->direction_prior_matrix(), 1e-9));
  // A version-1 file (before direction statistics): loads, without a direction prior.
  std::string v1 = model->Serialize();
  const size_t at = v1.find("\"version\": 2");
  ASSERT_NE(at, std::string::npos);
  v1.replace(at, 12, "\"version\": 1");
  absl::StatusOr<SkeletonModel> old = SkeletonModel::Parse(v1, "old.json");
  ASSERT_TRUE(old.ok()) << old.status();
  EXPECT_FALSE(old->has_direction_prior());
  EXPECT_EQ(old->direction_prior_matrix().rows(), 0);
  EXPECT_TRUE(old->prior_matrix().isApprox(model->prior_matrix(), 1e-9));
  // … and is written back as version 1, which loads again (found by skeleton_model_fuzzer).
  const std::string rewritten = old->Serialize();
  EXPECT_THAT(rewritten, HasSubstr("\"version\": 1"));
  absl::StatusOr<SkeletonModel> again = SkeletonModel::Parse(rewritten, "again.json");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_FALSE(again->has_direction_prior());
  // Negative or non-finite direction σs are errors naming the field.
  std::string negative = model->Serialize();
  const size_t rows = negative.find("\"direction_sd_rad\": [");
  ASSERT_NE(rows, std::string::npos);
  const size_t first = negative.find_first_of("0123456789", rows + 20);
  negative.insert(first, "-");
  EXPECT_THAT(SkeletonModel::Parse(negative, "n.json").status().message(),
              HasSubstr("expected finite, non-negative \"direction_sd_rad\""));
  // Version 2 without the fields, or with the wrong row count, is an error naming the field.
  std::string broken = model->Serialize();
  const size_t key = broken.find("\"direction_sd_rad\"");
  ASSERT_NE(key, std::string::npos);
  broken.replace(key, 18, "\"direction_sd_xxx\"");
  EXPECT_THAT(SkeletonModel::Parse(broken, "b.json").status().message(),
              HasSubstr("direction_sd_rad"));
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
  // Real subjects' bone directions spread by a few degrees (more at the hips and neck).
  ASSERT_TRUE(model->has_direction_prior());
  const Eigen::ArrayX2d sd_deg = model->direction_sd().array() * (180.0 / M_PI);
  EXPECT_GT(sd_deg.maxCoeff(), 2.0);
  EXPECT_LT(sd_deg.maxCoeff(), 20.0);
}

}  // namespace
}  // namespace posecast::synth
