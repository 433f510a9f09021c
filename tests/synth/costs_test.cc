#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "ceres/cost_function.h"
#include "core/test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/costs/prior_cost.h"
#include "posecast/synth/costs/sensor_orientation_cost.h"
#include "posecast/synth/costs/sensor_position_cost.h"
#include "posecast/synth/features.h"
#include "posecast/synth/local_model.h"
#include "synth/canonical_model_util.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::RandomPose;
using ::posecast::testing::RandomSkeleton;
using ::posecast::testing::VectorNear;

// Relative precision of the analytic vs central-difference Jacobians.
constexpr double kGradientTol = 1e-6;
constexpr double kResidualTol = 1e-12;

using Model = fixtures::CanonicalModel;

Model DefaultModel() { return fixtures::DefaultCanonicalModel(); }

Model RandomModel(uint32_t seed, int num_joints) {
  return fixtures::RandomCanonicalModel(seed, num_joints, {seed * 7 + 1, 0, true});
}

SensorFrame Predict(const Model& model, const std::vector<double>& normalized,
                    const HeadingFrame& reference) {
  return fixtures::PredictAt(model, normalized, reference);
}

HeadingFrame RandomReference(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  return {unit(rng) * 3.0, unit(rng) * 2.0, unit(rng) * 2.0};
}

// The analytic Jacobian of a one-block cost against a numeric one: central differences with one
// Richardson extrapolation step (error O(h⁴)), h = initial_step · max(|x|, 1). Within h of a
// residual angle of π a difference would cross the branch cut of Log (π ≡ −π), so orientation
// checks pass a step scaled to the margin (StepFor). An entry that is zero up to round-off
// (~1e-14 both ways, e.g. a joint axis that happens to be parallel to the site's rotation) is
// held to kZeroEntryTol in absolute terms, every other one to kGradientTol relative.
// (Not ceres::GradientChecker: its ProbeResults hold Eigen matrices the Ceres library allocates
// for baseline x86-64, which this engine's x86-64-v3 Eigen must not free; docs/performance.md
// "CPU level".)
constexpr double kZeroEntryTol = 1e-10;

void ExpectGradientOk(const ceres::CostFunction& cost, const std::vector<double>& pose,
                      double initial_step = 1e-2) {
  ASSERT_EQ(cost.parameter_block_sizes().size(), 1u);
  const int n = cost.parameter_block_sizes()[0];
  const int m = cost.num_residuals();
  ASSERT_EQ(static_cast<int>(pose.size()), n);
  std::vector<double> residuals(static_cast<size_t>(m));
  std::vector<double> analytic(static_cast<size_t>(m) * n);  // row-major, as Ceres fills it
  const double* parameters[] = {pose.data()};
  double* jacobians[] = {analytic.data()};
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), jacobians));
  std::vector<double> x = pose, plus(static_cast<size_t>(m)), minus(static_cast<size_t>(m));
  const double* shifted[] = {x.data()};
  // (f(x + h e_c) − f(x − h e_c)) / 2h for column c.
  const auto central = [&](int c, double h, std::vector<double>* out) {
    x[c] = pose[c] + h;
    ASSERT_TRUE(cost.Evaluate(shifted, plus.data(), nullptr));
    x[c] = pose[c] - h;
    ASSERT_TRUE(cost.Evaluate(shifted, minus.data(), nullptr));
    x[c] = pose[c];
    for (int r = 0; r < m; ++r) (*out)[r] = (plus[r] - minus[r]) / (2 * h);
  };
  std::vector<double> coarse(static_cast<size_t>(m)), fine(static_cast<size_t>(m));
  for (int c = 0; c < n; ++c) {
    const double h = initial_step * std::max(std::abs(pose[c]), 1.0);
    central(c, h, &coarse);
    central(c, h / 2, &fine);
    for (int r = 0; r < m; ++r) {
      const double a = analytic[static_cast<size_t>(r) * n + c];
      const double f = (4 * fine[r] - coarse[r]) / 3;
      EXPECT_LE(std::abs(a - f),
                std::max(kZeroEntryTol, kGradientTol * std::max(std::abs(a), std::abs(f))))
          << "row " << r << " col " << c << ": analytic " << a << ", numeric " << f;
    }
  }
}

// Keeps the step (≤ 1.5 · step for |x| ≤ 1.5) well below the margin to π.
double StepFor(double residual_angle) { return std::min(1e-2, 0.004 * (kPi - residual_angle)); }

Eigen::Vector3d Evaluate3(const ceres::CostFunction& cost, const std::vector<double>& pose) {
  Eigen::Vector3d r;
  const double* parameters[] = {pose.data()};
  EXPECT_TRUE(cost.Evaluate(parameters, r.data(), nullptr));
  return r;
}

Eigen::Quaterniond ExpMap(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle == 0.0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle));
}

// --- InverseLeftJacobianSO3 ---

TEST(InverseLeftJacobianSO3Test, IdentityAtZero) {
  EXPECT_TRUE(
      InverseLeftJacobianSO3(Eigen::Vector3d::Zero()).isApprox(Eigen::Matrix3d::Identity()));
}

TEST(InverseLeftJacobianSO3Test, MatchesFiniteDifferencesOfLog) {
  // d Log(Exp(ε)·Exp(φ)) / dε at ε = 0, from 1e-6 rad to just below π, across the series switch.
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  for (const double angle : {1e-6, 5e-3, 0.0099999, 0.0100001, 0.4, 1.7, 3.0, kPi - 1e-3}) {
    const Eigen::Vector3d phi = axis * angle;
    const Eigen::Quaterniond x = ExpMap(phi);
    Eigen::Matrix3d numeric;
    constexpr double kStep = 1e-6;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(k) * kStep;
      const Eigen::Vector3d plus =
          OrientationResidual(Eigen::Quaterniond::Identity(), ExpMap(e) * x);
      const Eigen::Vector3d minus =
          OrientationResidual(Eigen::Quaterniond::Identity(), ExpMap(-e) * x);
      numeric.col(k) = (plus - minus) / (2 * kStep);
    }
    EXPECT_TRUE(InverseLeftJacobianSO3(phi).isApprox(numeric, 1e-6))
        << "angle " << angle << "\n"
        << InverseLeftJacobianSO3(phi) << "\nvs\n"
        << numeric;
  }
}

TEST(InverseLeftJacobianSO3Test, ContinuousAcrossSeriesThreshold) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 3).normalized();
  const Eigen::Matrix3d below = InverseLeftJacobianSO3(axis * (1e-2 - 1e-15));
  const Eigen::Matrix3d above = InverseLeftJacobianSO3(axis * (1e-2 + 1e-15));
  EXPECT_LT((below - above).norm(), 1e-13);
}

// --- SensorEvaluationContext ---

TEST(SensorEvaluationContextTest, RefusesLayoutOfAnotherSkeleton) {
  const Model a = RandomModel(3, 6);
  const Model b = RandomModel(4, 9);
  SensorEvaluationContext context(a.canonical, b.layout);
  const std::vector<double> pose(a.canonical.num_dofs(), 0.0);
  EXPECT_FALSE(context.Evaluate(pose.data(), false));
  EXPECT_FALSE(context.Evaluate(pose.data(), true));
}

TEST(SensorEvaluationContextTest, ReferenceChangeInvalidatesCache) {
  const Model model = RandomModel(5, 8);
  const std::vector<double> pose = RandomPose(model.canonical, 11, 1.0);
  SensorEvaluationContext context(model.canonical, model.layout);
  const HeadingFrame first = RandomReference(1);
  const HeadingFrame second = RandomReference(2);
  context.SetReference(first);
  ASSERT_TRUE(context.Evaluate(pose.data(), false));
  context.SetReference(second);
  ASSERT_TRUE(context.Evaluate(pose.data(), false));
  const SensorFrame expected = Predict(model, pose, second);
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_THAT(context.predicted().sites[s].position_m,
                VectorNear(expected.sites[s].position_m, kResidualTol));
  }
}

// --- SensorPositionCost ---

TEST(SensorPositionCostTest, ResidualIsScaledPositionError) {
  const Model model = RandomModel(7, 8);
  SensorEvaluationContext context(model.canonical, model.layout);
  const HeadingFrame reference = RandomReference(7);
  context.SetReference(reference);
  const std::vector<double> pose = RandomPose(model.canonical, 7, 1.0);
  const SensorFrame predicted = Predict(model, pose, reference);
  const Eigen::Vector3d target(0.1, 1.2, -0.3);
  for (const SensorSite site : kAllSensorSites) {
    const std::unique_ptr<ceres::CostFunction> cost(
        SensorPositionCost::Create(&context, site, target, 0.02));
    EXPECT_EQ(cost->num_residuals(), 3);
    ASSERT_EQ(cost->parameter_block_sizes().size(), 1u);
    EXPECT_EQ(cost->parameter_block_sizes()[0], model.canonical.num_dofs());
    const Eigen::Vector3d expected =
        (predicted.sites[static_cast<int>(site)].position_m - target) / 0.02;
    EXPECT_THAT(Evaluate3(*cost, pose), VectorNear(expected, 1e-9));
  }
}

TEST(SensorPositionCostTest, GradientCheckOnRandomSkeletons) {
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    SCOPED_TRACE(seed);
    const Model model = RandomModel(seed, 10);
    SensorEvaluationContext context(model.canonical, model.layout);
    context.SetReference(RandomReference(seed + 100));
    const std::vector<double> pose = RandomPose(model.canonical, seed + 200, 1.2);
    for (const SensorSite site : kAllSensorSites) {
      const std::unique_ptr<ceres::CostFunction> cost(
          SensorPositionCost::Create(&context, site, Eigen::Vector3d(0.3, -0.2, 0.5), 0.01));
      ExpectGradientOk(*cost, pose);
    }
  }
}

TEST(SensorPositionCostTest, GradientCheckOnDefaultSkeleton) {
  const Model model = DefaultModel();
  ASSERT_EQ(model.canonical.num_dofs(), 62);
  SensorEvaluationContext context(model.canonical, model.layout);
  const HeadingFrame reference{2.4, 1.5, -0.7};
  context.SetReference(reference);
  std::vector<double> pose = RandomPose(model.canonical, 3, 0.6);
  pose[kRootTy] = 0.95;
  const SensorFrame predicted = Predict(model, pose, reference);
  for (const SensorSite site : kAllSensorSites) {
    // At the prediction (zero residual) and 5 cm away.
    const Eigen::Vector3d at = predicted.sites[static_cast<int>(site)].position_m;
    for (const Eigen::Vector3d& target :
         {at, Eigen::Vector3d(at + Eigen::Vector3d(0.05, 0, -0.03))}) {
      const std::unique_ptr<ceres::CostFunction> cost(
          SensorPositionCost::Create(&context, site, target, 0.003));
      ExpectGradientOk(*cost, pose);
    }
  }
}

// --- SensorOrientationCost ---

TEST(SensorOrientationCostTest, ResidualIsScaledRotationVector) {
  const Model model = RandomModel(8, 8);
  SensorEvaluationContext context(model.canonical, model.layout);
  const HeadingFrame reference = RandomReference(8);
  context.SetReference(reference);
  const std::vector<double> pose = RandomPose(model.canonical, 8, 1.0);
  const SensorFrame predicted = Predict(model, pose, reference);
  const Eigen::Vector3d phi(0.2, -0.1, 0.3);
  for (const SensorSite site : kAllSensorSites) {
    // c = q_s · Exp(φ)⁻¹  ⇒  Log(c⁻¹ q_s) = φ.
    const Eigen::Quaterniond target =
        predicted.sites[static_cast<int>(site)].orientation * ExpMap(phi).conjugate();
    const std::unique_ptr<ceres::CostFunction> cost(
        SensorOrientationCost::Create(&context, site, target, 0.05));
    EXPECT_EQ(cost->num_residuals(), 3);
    EXPECT_THAT(Evaluate3(*cost, pose), VectorNear(phi / 0.05, 1e-8));
  }
}

TEST(SensorOrientationCostTest, NormalisesTarget) {
  const Model model = RandomModel(9, 6);
  SensorEvaluationContext context(model.canonical, model.layout);
  context.SetReference({});
  const std::vector<double> pose = RandomPose(model.canonical, 9, 1.0);
  const Eigen::Quaterniond target = Eigen::Quaterniond(0.5, 0.1, -0.3, 0.2).normalized();
  Eigen::Quaterniond scaled = target;
  scaled.coeffs() *= 3.0;
  const std::unique_ptr<ceres::CostFunction> unit(
      SensorOrientationCost::Create(&context, SensorSite::kTorso, target, 0.1));
  const std::unique_ptr<ceres::CostFunction> non_unit(
      SensorOrientationCost::Create(&context, SensorSite::kTorso, scaled, 0.1));
  EXPECT_THAT(Evaluate3(*non_unit, pose), VectorNear(Evaluate3(*unit, pose), 1e-12));
}

TEST(SensorOrientationCostTest, GradientCheckOnRandomSkeletons) {
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    SCOPED_TRACE(seed);
    const Model model = RandomModel(seed, 10);
    SensorEvaluationContext context(model.canonical, model.layout);
    context.SetReference(RandomReference(seed + 300));
    const std::vector<double> pose = RandomPose(model.canonical, seed + 400, 1.2);
    const Eigen::Quaterniond target = Eigen::Quaterniond(0.3, -0.5, 0.7, 0.2).normalized();
    for (const SensorSite site : kAllSensorSites) {
      const std::unique_ptr<ceres::CostFunction> cost(
          SensorOrientationCost::Create(&context, site, target, 0.035));
      const double angle = Evaluate3(*cost, pose).norm() * 0.035;
      SCOPED_TRACE(::testing::Message()
                   << "site " << SensorSiteName(site) << ", residual angle " << angle);
      ExpectGradientOk(*cost, pose, StepFor(angle));
    }
  }
}

// Residual angles from 0 to just below π, on the default skeleton: the inverse left Jacobian
// matters most far from 0, and its series branch near 0.
TEST(SensorOrientationCostTest, GradientCheckNearZeroAndNearPi) {
  const Model model = DefaultModel();
  SensorEvaluationContext context(model.canonical, model.layout);
  const HeadingFrame reference{-1.1, 0.4, 2.0};
  context.SetReference(reference);
  std::vector<double> pose = RandomPose(model.canonical, 5, 0.6);
  pose[kRootTy] = 0.95;
  const SensorFrame predicted = Predict(model, pose, reference);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.6, 0.0, -0.8);
  for (const double angle : {0.0, 1e-7, 1e-3, 0.5, 2.0, kPi - 1e-2, kPi - 1e-4}) {
    SCOPED_TRACE(angle);
    for (const SensorSite site : kAllSensorSites) {
      const Eigen::Quaterniond target =
          predicted.sites[static_cast<int>(site)].orientation * ExpMap(axis * angle).conjugate();
      const std::unique_ptr<ceres::CostFunction> cost(
          SensorOrientationCost::Create(&context, site, target, 0.01));
      EXPECT_NEAR(Evaluate3(*cost, pose).norm() * 0.01, angle, 1e-8);
      ExpectGradientOk(*cost, pose, StepFor(angle));
    }
  }
}

// --- PriorCost ---

Prior RandomPrior(int n, int rows, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  Prior prior;
  prior.mean = Eigen::VectorXd::NullaryExpr(n, [&] { return unit(rng); });
  prior.inv_sigma =
      Eigen::VectorXd::NullaryExpr(n, [&] { return 1.0 + 5.0 * std::abs(unit(rng)); });
  prior.inv_sigma[1] = 0.0;  // "may be 0"
  prior.sqrt_info = Eigen::MatrixXd::NullaryExpr(n, n, [&] { return unit(rng); });
  prior.sqrt_info_rows = rows;
  return prior;
}

TEST(PriorCostTest, PriorIsValidRejectsEveryMismatch) {
  constexpr int kN = 5;
  const Prior good = RandomPrior(kN, 2, 1);
  EXPECT_TRUE(PriorIsValid(good, kN));
  EXPECT_FALSE(PriorIsValid(good, kN + 1));
  Prior p = good;
  p.mean.resize(kN - 1);
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.inv_sigma.resize(kN + 1);
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.mean[2] = std::nan("");
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.inv_sigma[0] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info_rows = -1;
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info_rows = kN + 1;
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info.resize(1, kN);
  EXPECT_FALSE(PriorIsValid(p, kN));  // fewer rows than sqrt_info_rows
  p = good;
  p.sqrt_info.resize(kN, kN - 1);
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info(1, 3) = std::nan("");
  EXPECT_FALSE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info(4, 3) = std::nan("");  // beyond sqrt_info_rows: unused
  EXPECT_TRUE(PriorIsValid(p, kN));
  p = good;
  p.sqrt_info_rows = 0;
  p.sqrt_info.resize(0, 0);  // a diagonal prior needs no sqrt_info storage
  EXPECT_TRUE(PriorIsValid(p, kN));
}

TEST(PriorCostTest, ResidualMatchesDefinition) {
  constexpr int kN = 7;
  const Prior prior = RandomPrior(kN, 3, 2);
  const std::unique_ptr<ceres::CostFunction> cost(PriorCost::Create(&prior));
  EXPECT_EQ(cost->num_residuals(), kN + 3);
  const Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(kN, -1.0, 2.0);
  Eigen::VectorXd r(kN + 3);
  const double* parameters[] = {x.data()};
  ASSERT_TRUE(cost->Evaluate(parameters, r.data(), nullptr));
  const Eigen::VectorXd d = x - prior.mean;
  for (int i = 0; i < kN; ++i) EXPECT_NEAR(r[i], prior.inv_sigma[i] * d[i], 1e-12);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(r[kN + k], prior.sqrt_info.row(k).dot(d), 1e-12);
}

TEST(PriorCostTest, GradientCheck) {
  for (const int rows : {0, 1, 4, 9}) {
    SCOPED_TRACE(rows);
    const Prior prior = RandomPrior(9, rows, 3 + rows);
    const std::unique_ptr<ceres::CostFunction> cost(PriorCost::Create(&prior));
    std::vector<double> x(9);
    for (int i = 0; i < 9; ++i) x[i] = 0.1 * i - 0.3;
    ExpectGradientOk(*cost, x);
  }
}

}  // namespace
}  // namespace posecast::synth
