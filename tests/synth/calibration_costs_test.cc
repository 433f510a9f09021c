#include "posecast/synth/calibration_costs.h"

#include <ceres/ceres.h>
#include <ceres/gradient_checker.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {
namespace {

using ::testing::HasSubstr;

constexpr double kFkTol = 1e-12;
constexpr double kGradientRelTol = 1e-6;

std::vector<double> Lengths(const Skeleton& s) { return *BoneLengths(s); }

TEST(BoneLengthKinematicsTest, RejectsSkeletonWithoutAsfData) {
  const Skeleton s = testing::RandomSkeleton(3, 6);
  absl::StatusOr<BoneLengthKinematics> k = BoneLengthKinematics::Create(s);
  ASSERT_FALSE(k.ok());
  EXPECT_THAT(k.status().message(), HasSubstr("has no ASF bone data"));
}

TEST(BoneLengthKinematicsTest, MatchesForwardKinematicsForEveryJoint) {
  const Skeleton s = MakeDefaultSkeleton();
  absl::StatusOr<BoneLengthKinematics> k = BoneLengthKinematics::Create(s);
  ASSERT_TRUE(k.ok()) << k.status();
  const std::vector<double> lengths = Lengths(s);
  GlobalPose global(s);
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const std::vector<double> q = testing::RandomPose(s, seed);
    ASSERT_TRUE(ForwardKinematics(s, q, &global));
    BoneLengthKinematics::ChainState state;
    for (int j = 0; j < s.num_joints(); ++j) {
      k->Evaluate(j, q.data(), lengths.data(), &state);
      EXPECT_THAT(state.frames.back().translation_m,
                  testing::VectorNear(global.joints[j].translation_m, kFkTol))
          << s.joint_name(j);
      EXPECT_THAT(state.frames.back().rotation,
                  testing::QuaternionNear(global.joints[j].rotation, kFkTol))
          << s.joint_name(j);
    }
  }
}

TEST(BoneLengthKinematicsTest, DirectionCorrectionsMatchForwardKinematicsOfTheEditedSkeleton) {
  const Skeleton s = MakeDefaultSkeleton();
  absl::StatusOr<BoneLengthKinematics> k = BoneLengthKinematics::Create(s);
  ASSERT_TRUE(k.ok()) << k.status();
  std::vector<double> lengths = Lengths(s);
  const std::vector<Eigen::Vector3d> mean = *BoneDirections(s);
  std::vector<double> w(2 * lengths.size());
  std::vector<Eigen::Vector3d> directions(lengths.size());
  for (size_t b = 0; b < lengths.size(); ++b) {
    lengths[b] *= 1.0 + 0.01 * (b % 4);
    w[2 * b] = 0.03 * ((b % 5) - 2.0);
    w[2 * b + 1] = -0.02 * ((b % 3) - 1.0);
    directions[b] = CorrectedBoneDirection(mean[b], Eigen::Vector2d(w[2 * b], w[2 * b + 1]));
  }
  absl::StatusOr<Skeleton> edited = WithBoneGeometry(s, lengths, directions);
  ASSERT_TRUE(edited.ok()) << edited.status();
  GlobalPose global(*edited);
  const std::vector<double> q = testing::RandomPose(s, 11);
  ASSERT_TRUE(ForwardKinematics(*edited, q, &global));
  BoneLengthKinematics::ChainState state;
  for (int j = 0; j < s.num_joints(); ++j) {
    k->Evaluate(j, q.data(), lengths.data(), &state, w.data());
    EXPECT_THAT(state.frames.back().translation_m,
                testing::VectorNear(global.joints[j].translation_m, 1e-12))
        << s.joint_name(j);
  }
}

TEST(InverseLeftJacobianTest, MatchesFiniteDifferencesOfLog) {
  for (const Eigen::Vector3d& phi :
       {Eigen::Vector3d(1e-6, -2e-6, 0.5e-6), Eigen::Vector3d(0.3, -0.2, 0.5),
        Eigen::Vector3d(1.2, 1.5, -0.7)}) {
    const Eigen::Matrix3d j = InverseLeftJacobianSO3(phi);
    const Eigen::Quaterniond e(Eigen::AngleAxisd(
        phi.norm(), phi.norm() > 0 ? phi.normalized() : Eigen::Vector3d::UnitX()));
    constexpr double h = 1e-6;
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      v[c] = h;
      const Eigen::Quaterniond plus(Eigen::AngleAxisd(h, v.normalized()));
      const Eigen::Quaterniond minus(Eigen::AngleAxisd(-h, v.normalized()));
      const Eigen::Vector3d d = (OrientationResidual(Eigen::Quaterniond::Identity(), plus * e) -
                                 OrientationResidual(Eigen::Quaterniond::Identity(), minus * e)) /
                                (2 * h);
      EXPECT_THAT(Eigen::Vector3d(j.col(c)), testing::VectorNear(d, 1e-6)) << phi.transpose();
    }
  }
}

class CalibrationCostGradientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    skeleton_ = MakeDefaultSkeleton();
    absl::StatusOr<BoneLengthKinematics> k = BoneLengthKinematics::Create(skeleton_);
    ASSERT_TRUE(k.ok()) << k.status();
    kinematics_ = std::make_unique<BoneLengthKinematics>(*std::move(k));
    lengths_ = Lengths(skeleton_);
  }

  // The ProbeResults stay inside Ceres: they hold Eigen matrices allocated by the Ceres library
  // (built for baseline x86-64), whose heap alignment differs from this engine's x86-64-v3 Eigen,
  // so destroying them here would free them with the wrong allocator.
  static void ExpectGradientsMatch(const ceres::CostFunction& cost,
                                   const std::vector<const ceres::Manifold*>* manifolds,
                                   std::vector<double*> parameters) {
    ceres::NumericDiffOptions numeric;
    ceres::GradientChecker checker(&cost, manifolds, numeric);
    EXPECT_TRUE(checker.Probe(parameters.data(), kGradientRelTol, nullptr));
  }

  Skeleton skeleton_;
  std::unique_ptr<BoneLengthKinematics> kinematics_;
  std::vector<double> lengths_;
};

TEST_F(CalibrationCostGradientTest, SensorPositionCostForEverySite) {
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton_);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    std::vector<double> q = testing::RandomPose(skeleton_, seed, 1.0);
    for (SensorSite site : kAllSensorSites) {
      const int joint = layout.joint(site);
      Eigen::Vector3d t =
          layout.site(site).offset.translation_m + Eigen::Vector3d(0.01, -0.02, 0.03);
      std::unique_ptr<ceres::CostFunction> cost(SensorPositionCalibrationCost::Create(
          kinematics_.get(), joint, Eigen::Vector3d(0.1, 0.9, -0.2), 0.01));
      ExpectGradientsMatch(*cost, nullptr, {q.data(), lengths_.data(), t.data()});
    }
  }
}

TEST_F(CalibrationCostGradientTest, SensorPositionCostWithDirectionCorrections) {
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton_);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    std::vector<double> q = testing::RandomPose(skeleton_, seed, 1.0);
    std::vector<double> w(2 * lengths_.size());
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> small(-0.2, 0.2);
    for (double& v : w) v = small(rng);
    for (SensorSite site : kAllSensorSites) {
      Eigen::Vector3d t =
          layout.site(site).offset.translation_m + Eigen::Vector3d(0.01, -0.02, 0.03);
      std::unique_ptr<ceres::CostFunction> cost(SensorPositionCalibrationCost::Create(
          kinematics_.get(), layout.joint(site), Eigen::Vector3d(0.1, 0.9, -0.2), 0.01, true));
      ASSERT_EQ(cost->parameter_block_sizes().size(), 4u);
      ExpectGradientsMatch(*cost, nullptr, {q.data(), lengths_.data(), t.data(), w.data()});
    }
  }
  // w = 0 is the length-only cost.
  std::vector<double> q = testing::RandomPose(skeleton_, 8);
  std::vector<double> zero(2 * lengths_.size(), 0.0);
  Eigen::Vector3d t(0.02, 0.01, -0.03);
  const int joint = layout.joint(SensorSite::kRightHand);
  std::unique_ptr<ceres::CostFunction> with(SensorPositionCalibrationCost::Create(
      kinematics_.get(), joint, Eigen::Vector3d(0.3, 1.0, 0.1), 0.01, true));
  std::unique_ptr<ceres::CostFunction> without(SensorPositionCalibrationCost::Create(
      kinematics_.get(), joint, Eigen::Vector3d(0.3, 1.0, 0.1), 0.01));
  double a[3], b[3];
  const double* pa[] = {q.data(), lengths_.data(), t.data(), zero.data()};
  ASSERT_TRUE(with->Evaluate(pa, a, nullptr));
  ASSERT_TRUE(without->Evaluate(pa, b, nullptr));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], 1e-12);
}

TEST_F(CalibrationCostGradientTest, DirectionPriorOfALearntModel) {
  std::vector<Skeleton> subjects;
  const std::vector<Eigen::Vector3d> mean = *BoneDirections(skeleton_);
  for (int i = 0; i < 4; ++i) {
    std::vector<Eigen::Vector3d> d = mean;
    for (size_t b = 0; b < d.size(); ++b) {
      d[b] = CorrectedBoneDirection(mean[b], Eigen::Vector2d(0.02 * (i - 1.5), 0.01 * (b % 3)));
    }
    subjects.push_back(*WithBoneGeometry(skeleton_, lengths_, d));
  }
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(subjects);
  ASSERT_TRUE(model.ok()) << model.status();
  const Eigen::MatrixXd& a = model->direction_prior_matrix();
  std::unique_ptr<ceres::CostFunction> prior(
      LinearPriorCost::Create(a, Eigen::VectorXd::Zero(a.rows()), 1.0));
  std::vector<double> w(a.cols(), 0.03);
  ExpectGradientsMatch(*prior, nullptr, {w.data()});
}

TEST_F(CalibrationCostGradientTest, SensorOrientationCostNearAndFarFromTheMeasurement) {
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton_);
  ceres::QuaternionManifold quaternion;
  std::vector<const ceres::Manifold*> manifolds = {nullptr, &quaternion};
  GlobalPose global(skeleton_);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    std::vector<double> q = testing::RandomPose(skeleton_, seed, 1.0);
    ASSERT_TRUE(ForwardKinematics(skeleton_, q, &global));
    for (SensorSite site : kAllSensorSites) {
      const int joint = layout.joint(site);
      const Eigen::Quaterniond offset =
          Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, -1).normalized()));
      double r[4] = {offset.w(), offset.x(), offset.y(), offset.z()};
      const Eigen::Quaterniond predicted = global.joints[joint].rotation * offset;
      // Near a match (the case LM converges to) and 2.5 rad away.
      for (const Eigen::Quaterniond& measured :
           {Eigen::Quaterniond(predicted * Eigen::AngleAxisd(1e-3, Eigen::Vector3d::UnitY())),
            Eigen::Quaterniond(predicted *
                               Eigen::AngleAxisd(2.5, Eigen::Vector3d(0, 1, 1).normalized()))}) {
        std::unique_ptr<ceres::CostFunction> cost(
            SensorOrientationCalibrationCost::Create(kinematics_.get(), joint, measured, 0.03));
        ExpectGradientsMatch(*cost, &manifolds, {q.data(), r});
      }
    }
  }
}

TEST_F(CalibrationCostGradientTest, RotationPriorCost) {
  ceres::QuaternionManifold quaternion;
  std::vector<const ceres::Manifold*> manifolds = {&quaternion};
  const Eigen::Quaterniond nominal(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0, 1, 2).normalized()));
  std::unique_ptr<ceres::CostFunction> cost(RotationPriorCost::Create(nominal, 0.2));
  for (double angle : {1e-3, 0.3, 2.0}) {
    const Eigen::Quaterniond q =
        nominal * Eigen::AngleAxisd(angle, Eigen::Vector3d(1, -1, 0.5).normalized());
    double r[4] = {q.w(), q.x(), q.y(), q.z()};
    ExpectGradientsMatch(*cost, &manifolds, {r});
    double residuals[3];
    const double* params[] = {r};
    ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
    EXPECT_NEAR(Eigen::Vector3d(residuals[0], residuals[1], residuals[2]).norm(), angle / 0.2,
                1e-9);
  }
}

TEST_F(CalibrationCostGradientTest, LinearPriorAndPoseDeviationCosts) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd a(7, static_cast<int>(lengths_.size()));
  for (int i = 0; i < a.size(); ++i) a.data()[i] = normal(rng);
  Eigen::VectorXd b(7);
  for (int i = 0; i < 7; ++i) b[i] = normal(rng);
  std::unique_ptr<ceres::CostFunction> prior(LinearPriorCost::Create(a, b, 2.0));
  ExpectGradientsMatch(*prior, nullptr, {lengths_.data()});

  std::vector<double> q = testing::RandomPose(skeleton_, 9);
  const std::vector<double> target = skeleton_.RestPose();
  std::unique_ptr<ceres::CostFunction> deviation(
      PoseDeviationCost::Create(target, {3, 4, 10, 20}, 0.05));
  ExpectGradientsMatch(*deviation, nullptr, {q.data()});
  double residuals[4];
  const double* params[] = {q.data()};
  ASSERT_TRUE(deviation->Evaluate(params, residuals, nullptr));
  EXPECT_DOUBLE_EQ(residuals[2], (q[10] - target[10]) / 0.05);
}

TEST_F(CalibrationCostGradientTest, PositionCostValueIsTheWhitenedMisfit) {
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton_);
  std::vector<double> q = testing::RandomPose(skeleton_, 4);
  SensorModelWorkspace ws(skeleton_);
  SensorFrame frame;
  ASSERT_TRUE(PredictSites(skeleton_, layout, q, &ws, &frame));
  const SensorSite site = SensorSite::kLeftHand;
  Eigen::Vector3d t = layout.site(site).offset.translation_m;
  const Eigen::Vector3d measured = frame.sites[2].position_m + Eigen::Vector3d(0.01, 0, 0);
  std::unique_ptr<ceres::CostFunction> cost(SensorPositionCalibrationCost::Create(
      kinematics_.get(), layout.joint(site), measured, 0.005));
  double residuals[3];
  const double* params[] = {q.data(), lengths_.data(), t.data()};
  ASSERT_TRUE(cost->Evaluate(params, residuals, nullptr));
  EXPECT_NEAR(residuals[0], -2.0, 1e-9);
  EXPECT_NEAR(residuals[1], 0.0, 1e-9);
}

}  // namespace
}  // namespace posecast::synth
