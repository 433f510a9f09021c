#include "posecast/synth/solver.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/features.h"
#include "posecast/synth/local_model.h"
#include "synth/canonical_model_util.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::AllocationScope;
using ::posecast::testing::RandomPose;
using ::posecast::testing::RandomSkeleton;
using ::testing::HasSubstr;

constexpr double kRelativeCostTol = 1e-6;

using Model = fixtures::CanonicalModel;

Model DefaultModel() { return fixtures::DefaultCanonicalModel(); }

Model RandomModel(uint32_t seed, int num_joints) {
  return fixtures::RandomCanonicalModel(seed, num_joints, {seed * 13 + 5, 1, false});
}

SensorFrame Predict(const Model& model, const std::vector<double>& normalized,
                    const HeadingFrame& reference) {
  return fixtures::PredictAt(model, normalized, reference);
}

// A plausible normalised pose: standing height, joint angles within ±max_angle.
std::vector<double> TruthPose(const Model& model, uint32_t seed, double max_angle = 0.5) {
  std::vector<double> pose = RandomPose(model.canonical, seed, max_angle);
  pose[kRootTx] *= 0.2;
  pose[kRootTy] = 0.95;
  pose[kRootTz] *= 0.2;
  return pose;
}

// `offset_rad` on every rotation DOF (random sign), a quarter of it in metres on translations.
std::vector<double> Perturbed(const Model& model, const std::vector<double>& pose,
                              double offset_rad, uint32_t seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution sign;
  std::vector<double> out = pose;
  for (int d = 0; d < model.canonical.num_dofs(); ++d) {
    const double magnitude =
        IsRotation(model.canonical.dofs()[d].type) ? offset_rad : 0.25 * offset_rad;
    out[d] += sign(rng) ? magnitude : -magnitude;
  }
  return out;
}

Prior DiagonalPrior(const std::vector<double>& mean, double sigma) {
  const int n = static_cast<int>(mean.size());
  Prior prior;
  prior.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), n);
  prior.inv_sigma = Eigen::VectorXd::Constant(n, 1.0 / sigma);
  prior.sqrt_info = Eigen::MatrixXd::Zero(n, n);
  prior.sqrt_info_rows = 0;
  return prior;
}

// Adds a random low-rank dense block, as the local PCA model produces.
void AddLowRank(Prior* prior, int rows, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < prior->sqrt_info.cols(); ++c) prior->sqrt_info(r, c) = unit(rng);
  }
  prior->sqrt_info_rows = rows;
}

SensorFrame Noisy(SensorFrame frame, double position_sigma_m, double orientation_sigma_rad,
                  uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  for (SiteReading& site : frame.sites) {
    site.position_m += Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * position_sigma_m;
    const Eigen::Vector3d w =
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * orientation_sigma_rad;
    site.orientation =
        (site.orientation * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized())))
            .normalized();
  }
  return frame;
}

double MaxSiteError(const SensorFrame& a, const SensorFrame& b) {
  double worst = 0.0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    worst = std::max(worst, (a.sites[s].position_m - b.sites[s].position_m).norm());
  }
  return worst;
}

double MaxOrientationError(const SensorFrame& a, const SensorFrame& b) {
  double worst = 0.0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    worst = std::max(worst, GeodesicAngle(a.sites[s].orientation, b.sites[s].orientation));
  }
  return worst;
}

SolverOptions TightOptions(SolverBackend backend) {
  SolverOptions options;
  // The Cauchy scale these recovery tests were written for (the library default is wider).
  options.position_loss_scale = 3.0;
  options.orientation_loss_scale = 3.0;
  options.backend = backend;
  options.max_iterations = 100;
  options.function_tolerance = 1e-14;
  options.parameter_tolerance = 1e-14;
  return options;
}

// --- names ---

TEST(ControlModeTest, NamesRoundTrip) {
  EXPECT_EQ(ControlModeName(ControlMode::kPositionOrientation), "pos+ori");
  EXPECT_EQ(ControlModeName(ControlMode::kOrientation), "ori");
  EXPECT_EQ(ControlModeName(ControlMode::kPosition), "pos");
  for (const ControlMode mode :
       {ControlMode::kPositionOrientation, ControlMode::kOrientation, ControlMode::kPosition}) {
    EXPECT_EQ(ParseControlMode(ControlModeName(mode)), mode);
  }
  EXPECT_EQ(ParseControlMode("ori+pos"), std::nullopt);
  EXPECT_EQ(ParseControlMode("POS"), std::nullopt);
  EXPECT_EQ(ParseControlMode(""), std::nullopt);
}

// --- invalid input ---

class SolverValidationTest : public ::testing::Test {
 protected:
  SolverValidationTest()
      : model_(RandomModel(21, 8)),
        pose_(TruthPose(model_, 21)),
        targets_(Predict(model_, pose_, {})),
        prior_(DiagonalPrior(pose_, 0.3)),
        solver_(model_.canonical, model_.layout, SolverOptions{}) {
    input_.targets = &targets_;
    input_.prior = &prior_;
  }

  void ExpectInvalid(const SolverInput& input, std::vector<double> pose, std::string_view what) {
    const absl::Status status = solver_.Validate(input, pose);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(status.message(), HasSubstr(what));
    const std::vector<double> before = pose;
    const SolverStats stats = solver_.Solve(input, pose);
    EXPECT_FALSE(stats.valid_input);
    EXPECT_EQ(stats.iterations, 0);
    // Bitwise, so that a NaN left in place compares equal.
    EXPECT_EQ(std::memcmp(pose.data(), before.data(), pose.size() * sizeof(double)), 0);
    EXPECT_EQ(solver_.Cost(input, pose), std::numeric_limits<double>::infinity());
  }

  Model model_;
  std::vector<double> pose_;
  SensorFrame targets_;
  Prior prior_;
  PoseSolver solver_;
  SolverInput input_;
};

TEST_F(SolverValidationTest, RejectsNullTargets) {
  SolverInput input = input_;
  input.targets = nullptr;
  ExpectInvalid(input, pose_, "targets is null");
}

TEST_F(SolverValidationTest, RejectsWrongPoseSize) {
  std::vector<double> pose = pose_;
  pose.push_back(0.0);
  ExpectInvalid(input_, pose, StrCat("pose has ", pose.size(), " values, expected ", pose_.size()));
}

TEST_F(SolverValidationTest, RejectsNonFinitePose) {
  std::vector<double> pose = pose_;
  pose[7] = std::nan("");
  ExpectInvalid(input_, pose, "pose is not finite");
}

TEST_F(SolverValidationTest, RejectsMismatchedPrior) {
  Prior prior = prior_;
  prior.inv_sigma.resize(3);
  SolverInput input = input_;
  input.prior = &prior;
  ExpectInvalid(input, pose_, "prior does not match");
}

TEST_F(SolverValidationTest, RejectsNonFiniteReference) {
  SolverInput input = input_;
  input.reference.x_m = std::numeric_limits<double>::infinity();
  ExpectInvalid(input, pose_, "reference heading frame is not finite");
}

TEST_F(SolverValidationTest, RejectsNonFiniteUsedTargets) {
  SensorFrame bad = targets_;
  bad.sites[3].position_m.x() = std::nan("");
  SolverInput input = input_;
  input.targets = &bad;
  ExpectInvalid(input, pose_, "site 'right_hand': target position is not finite");
  SensorFrame zero = targets_;
  zero.sites[0].orientation.coeffs().setZero();
  input.targets = &zero;
  ExpectInvalid(input, pose_, "site 'head': target orientation is not a finite rotation");
}

TEST_F(SolverValidationTest, IgnoresBadTargetsItDoesNotUse) {
  SensorFrame bad = targets_;
  bad.sites[3].position_m.x() = std::nan("");
  bad.sites[0].orientation.coeffs().setConstant(std::nan(""));
  SolverInput input = input_;
  input.targets = &bad;
  // Masked out by validity flags…
  bad.sites[3].position_valid = false;
  bad.sites[0].orientation_valid = false;
  EXPECT_TRUE(solver_.Validate(input, pose_).ok());
  // …or by the control mode.
  bad.sites[3].position_valid = true;
  input.mode = ControlMode::kOrientation;
  EXPECT_TRUE(solver_.Validate(input, pose_).ok());
  bad.sites[3].position_valid = false;
  bad.sites[0].orientation_valid = true;
  input.mode = ControlMode::kPosition;
  EXPECT_TRUE(solver_.Validate(input, pose_).ok());
  input.mode = ControlMode::kPositionOrientation;
  EXPECT_FALSE(solver_.Validate(input, pose_).ok());
}

TEST_F(SolverValidationTest, RejectsBadOptions) {
  const auto expect_rejected = [&](SolverOptions options) {
    PoseSolver solver(model_.canonical, model_.layout, options);
    const absl::Status status = solver.Validate(input_, pose_);
    EXPECT_THAT(status.message(), HasSubstr("solver options"));
    std::vector<double> pose = pose_;
    EXPECT_FALSE(solver.Solve(input_, pose).valid_input);
  };
  SolverOptions o;
  o.position_sigma_m = 0.0;
  expect_rejected(o);
  o = {};
  o.orientation_sigma_rad = -1.0;
  expect_rejected(o);
  o = {};
  o.position_loss_scale = std::nan("");
  expect_rejected(o);
  o = {};
  o.orientation_loss_scale = 0.0;
  expect_rejected(o);
  o = {};
  o.initial_lambda = 0.0;
  expect_rejected(o);
  o = {};
  o.max_iterations = -1;
  expect_rejected(o);
}

TEST(SolverTest, RejectsLayoutOfAnotherSkeleton) {
  const Model a = RandomModel(31, 7);
  const Model b = RandomModel(32, 9);
  PoseSolver solver(a.canonical, b.layout, SolverOptions{});
  std::vector<double> pose(a.canonical.num_dofs(), 0.0);
  SensorFrame targets;
  SolverInput input;
  input.targets = &targets;
  EXPECT_THAT(solver.Validate(input, pose).message(), HasSubstr("another skeleton"));
  EXPECT_FALSE(solver.Solve(input, pose).valid_input);
}

// --- the cost definition ---

// Σ ½ρ(‖r‖²) with ρ(s) = b·log(1 + s/b), b = scale², plus ½‖prior residual‖², by hand.
double ReferenceCost(const Model& model, const SolverOptions& options, const SolverInput& input,
                     const std::vector<double>& pose) {
  const SensorFrame predicted = Predict(model, pose, input.reference);
  const auto rho = [](double s, double scale) {
    return scale * scale * std::log(1.0 + s / (scale * scale));
  };
  double cost = 0.0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& target = input.targets->sites[s];
    if (input.mode != ControlMode::kOrientation && target.position_valid) {
      const double e =
          (predicted.sites[s].position_m - target.position_m).norm() / options.position_sigma_m;
      cost += 0.5 * rho(e * e, options.position_loss_scale);
    }
    if (input.mode != ControlMode::kPosition && target.orientation_valid) {
      const double e = GeodesicAngle(target.orientation, predicted.sites[s].orientation) /
                       options.orientation_sigma_rad;
      cost += 0.5 * rho(e * e, options.orientation_loss_scale);
    }
  }
  if (input.prior != nullptr) {
    const Prior& p = *input.prior;
    const Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(pose.data(), pose.size()) - p.mean;
    cost += 0.5 * p.inv_sigma.cwiseProduct(d).squaredNorm();
    if (p.sqrt_info_rows > 0)
      cost += 0.5 * (p.sqrt_info.topRows(p.sqrt_info_rows) * d).squaredNorm();
  }
  return cost;
}

TEST(SolverCostTest, MatchesDefinitionInEveryMode) {
  const Model model = DefaultModel();
  const std::vector<double> truth = TruthPose(model, 41);
  const HeadingFrame reference{0.7, -1.0, 2.5};
  const SensorFrame targets = Noisy(Predict(model, truth, reference), 0.03, 0.1, 41);
  Prior prior = DiagonalPrior(Perturbed(model, truth, 0.05, 42), 0.2);
  AddLowRank(&prior, 5, 43);
  SolverOptions options;
  options.position_loss_scale = 2.0;
  options.orientation_loss_scale = 4.0;
  PoseSolver solver(model.canonical, model.layout, options);
  const std::vector<double> pose = Perturbed(model, truth, 0.1, 44);
  for (const ControlMode mode :
       {ControlMode::kPositionOrientation, ControlMode::kOrientation, ControlMode::kPosition}) {
    SolverInput input;
    input.targets = &targets;
    input.mode = mode;
    input.prior = &prior;
    input.reference = reference;
    const double expected = ReferenceCost(model, options, input, pose);
    EXPECT_NEAR(solver.Cost(input, pose), expected, 1e-9 * expected) << ControlModeName(mode);
  }
}

// --- solving ---

class SolverBackendTest : public ::testing::TestWithParam<SolverBackend> {};

// Noise-free sensors from a known pose, a weak prior, a start 0.2 rad away on every DOF: the
// solution reproduces the readings.
TEST_P(SolverBackendTest, ReproducesNoiseFreeSensorReadings) {
  const Model model = DefaultModel();
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    SCOPED_TRACE(seed);
    const std::vector<double> truth = TruthPose(model, seed);
    const HeadingFrame reference{0.5 * seed, 0.3, -0.2 * seed};
    const SensorFrame targets = Predict(model, truth, reference);
    const Prior prior = DiagonalPrior(Perturbed(model, truth, 0.05, seed + 10), 10.0);
    std::vector<double> pose = Perturbed(model, truth, 0.2, seed + 20);
    SolverInput input;
    input.targets = &targets;
    input.prior = &prior;
    input.reference = reference;
    SolverOptions options = TightOptions(GetParam());
    options.function_tolerance = 1e-10;
    options.parameter_tolerance = 1e-10;
    PoseSolver solver(model.canonical, model.layout, options);
    const SolverStats stats = solver.Solve(input, pose);
    EXPECT_TRUE(stats.valid_input);
    EXPECT_TRUE(stats.converged);
    EXPECT_EQ(stats.sites_used, kNumSensorSites);
    EXPECT_GT(stats.initial_cost, 100.0);
    // What remains is the weak prior's pull (its mean is 1.25 cm / 0.05 rad off the truth, σ = 10)
    // on the DOFs the six sites barely see: readings are reproduced to well under 0.1 mm.
    EXPECT_LT(stats.control_cost, 1e-5);
    EXPECT_LT(stats.final_cost, 1e-3);
    const SensorFrame solved = Predict(model, pose, reference);
    EXPECT_LT(MaxSiteError(solved, targets), 1e-4);
    EXPECT_LT(MaxOrientationError(solved, targets), 1e-4);
  }
}

TEST_P(SolverBackendTest, StatsCostsAgreeWithCost) {
  const Model model = RandomModel(51, 12);
  const std::vector<double> truth = TruthPose(model, 51);
  const SensorFrame targets = Noisy(Predict(model, truth, {}), 0.01, 0.05, 51);
  Prior prior = DiagonalPrior(truth, 0.3);
  AddLowRank(&prior, 3, 52);
  std::vector<double> pose = Perturbed(model, truth, 0.15, 53);
  SolverInput input;
  input.targets = &targets;
  input.prior = &prior;
  PoseSolver solver(model.canonical, model.layout, TightOptions(GetParam()));
  const double initial = solver.Cost(input, pose);
  const SolverStats stats = solver.Solve(input, pose);
  EXPECT_NEAR(stats.initial_cost, initial, 1e-12 * initial);
  const double final_cost = solver.Cost(input, pose);
  EXPECT_NEAR(stats.final_cost, final_cost, 1e-12 * initial);
  EXPECT_NEAR(stats.control_cost + stats.prior_cost, stats.final_cost, 1e-12 * initial);
  EXPECT_GT(stats.prior_cost, 0.0);
  EXPECT_GT(stats.control_cost, 0.0);
  EXPECT_LT(stats.final_cost, stats.initial_cost);
  EXPECT_GE(stats.iterations, 1);
}

TEST_P(SolverBackendTest, NoPriorAndNoSitesLeavesPose) {
  const Model model = RandomModel(55, 6);
  std::vector<double> pose = TruthPose(model, 55);
  const std::vector<double> before = pose;
  SensorFrame targets;
  for (SiteReading& site : targets.sites) site.position_valid = site.orientation_valid = false;
  SolverInput input;
  input.targets = &targets;
  PoseSolver solver(model.canonical, model.layout, TightOptions(GetParam()));
  const SolverStats stats = solver.Solve(input, pose);
  EXPECT_TRUE(stats.valid_input);
  EXPECT_EQ(stats.sites_used, 0);
  EXPECT_EQ(stats.final_cost, 0.0);
  EXPECT_EQ(pose, before);
}

INSTANTIATE_TEST_SUITE_P(Backends, SolverBackendTest,
                         ::testing::Values(SolverBackend::kDense, SolverBackend::kCeres),
                         [](const ::testing::TestParamInfo<SolverBackend>& info) {
                           return info.param == SolverBackend::kDense ? "Dense" : "Ceres";
                         });

// Noisy sensors and an informative prior (diagonal, or with a low-rank block), on random
// skeletons and the default one: the two back ends reach the same minimum.
TEST(SolverTest, DenseAndCeresReachTheSameCost) {
  struct Case {
    uint32_t seed;
    bool default_skeleton;
    int low_rank_rows;
    ControlMode mode;
  };
  for (const Case& c :
       {Case{61, true, 0, ControlMode::kPositionOrientation},
        Case{62, true, 6, ControlMode::kPositionOrientation},
        Case{63, false, 0, ControlMode::kPositionOrientation},
        Case{64, false, 4, ControlMode::kOrientation}, Case{65, false, 0, ControlMode::kPosition},
        Case{66, true, 0, ControlMode::kPosition}}) {
    SCOPED_TRACE(c.seed);
    const Model model = c.default_skeleton ? DefaultModel() : RandomModel(c.seed, 14);
    const std::vector<double> truth = TruthPose(model, c.seed);
    const HeadingFrame reference{-2.0 + 0.3 * c.seed, 0.5, 1.0};
    const SensorFrame targets = Noisy(Predict(model, truth, reference), 0.02, 0.08, c.seed);
    Prior prior = DiagonalPrior(Perturbed(model, truth, 0.1, c.seed + 1), 0.25);
    if (c.low_rank_rows > 0) AddLowRank(&prior, c.low_rank_rows, c.seed + 2);
    const std::vector<double> start = Perturbed(model, truth, 0.15, c.seed + 3);
    SolverInput input;
    input.targets = &targets;
    input.mode = c.mode;
    input.prior = &prior;
    input.reference = reference;
    PoseSolver dense(model.canonical, model.layout, TightOptions(SolverBackend::kDense));
    PoseSolver ceres(model.canonical, model.layout, TightOptions(SolverBackend::kCeres));
    std::vector<double> dense_pose = start;
    std::vector<double> ceres_pose = start;
    const SolverStats dense_stats = dense.Solve(input, dense_pose);
    const SolverStats ceres_stats = ceres.Solve(input, ceres_pose);
    EXPECT_TRUE(dense_stats.converged);
    EXPECT_TRUE(ceres_stats.converged);
    EXPECT_NEAR(dense_stats.initial_cost, ceres_stats.initial_cost,
                1e-12 * ceres_stats.initial_cost);
    EXPECT_GT(ceres_stats.final_cost, 0.1);  // a real, non-zero minimum
    EXPECT_NEAR(dense_stats.final_cost, ceres_stats.final_cost,
                kRelativeCostTol * ceres_stats.final_cost);
  }
}

// A 40 cm position outlier on one site: the Cauchy loss keeps the solution near the truth, a
// plain least-squares solve (huge loss scale) is dragged towards the outlier.
TEST(SolverTest, CauchyLossRejectsPositionOutlier) {
  const Model model = DefaultModel();
  const std::vector<double> truth = TruthPose(model, 71);
  const HeadingFrame reference{1.0, 0.0, 0.0};
  const SensorFrame clean = Predict(model, truth, reference);
  SensorFrame targets = clean;
  const int outlier = static_cast<int>(SensorSite::kLeftHand);
  targets.sites[outlier].position_m += Eigen::Vector3d(0.4, 0.0, 0.0);
  const Prior prior = DiagonalPrior(truth, 0.05);
  SolverInput input;
  input.targets = &targets;
  input.prior = &prior;
  input.reference = reference;
  const auto error_after = [&](double loss_scale, SolverBackend backend) {
    SolverOptions options = TightOptions(backend);
    options.position_loss_scale = loss_scale;
    PoseSolver solver(model.canonical, model.layout, options);
    std::vector<double> pose = Perturbed(model, truth, 0.1, 72);
    EXPECT_TRUE(solver.Solve(input, pose).converged);
    return (Predict(model, pose, reference).sites[outlier].position_m -
            clean.sites[outlier].position_m)
        .norm();
  };
  for (const SolverBackend backend : {SolverBackend::kDense, SolverBackend::kCeres}) {
    const double robust = error_after(3.0, backend);
    const double least_squares = error_after(1e6, backend);
    EXPECT_LT(robust, 0.03);
    EXPECT_GT(least_squares, 0.1);
    EXPECT_GT(least_squares, 5.0 * robust);
  }
}

// --- control modes and validity masks ---

class SolverMaskTest : public ::testing::Test {
 protected:
  SolverMaskTest()
      : model_(DefaultModel()),
        truth_(TruthPose(model_, 81)),
        targets_(Noisy(Predict(model_, truth_, {}), 0.01, 0.05, 81)),
        prior_(DiagonalPrior(truth_, 0.2)),
        start_(Perturbed(model_, truth_, 0.1, 82)),
        solver_(model_.canonical, model_.layout, TightOptions(SolverBackend::kDense)) {}

  SolverInput Input(const SensorFrame* targets, ControlMode mode) const {
    SolverInput input;
    input.targets = targets;
    input.mode = mode;
    input.prior = &prior_;
    return input;
  }

  Model model_;
  std::vector<double> truth_;
  SensorFrame targets_;
  Prior prior_;
  std::vector<double> start_;
  PoseSolver solver_;
};

TEST_F(SolverMaskTest, ModeSelectsResiduals) {
  // Move every orientation target: the position-only cost and solution do not change.
  SensorFrame rotated = targets_;
  for (SiteReading& site : rotated.sites) {
    site.orientation =
        site.orientation * Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()));
  }
  SensorFrame moved = targets_;
  for (SiteReading& site : moved.sites) site.position_m += Eigen::Vector3d(0.05, -0.02, 0.1);

  const auto cost = [&](const SensorFrame& t, ControlMode m) {
    return solver_.Cost(Input(&t, m), start_);
  };
  EXPECT_EQ(cost(rotated, ControlMode::kPosition), cost(targets_, ControlMode::kPosition));
  EXPECT_NE(cost(rotated, ControlMode::kOrientation), cost(targets_, ControlMode::kOrientation));
  EXPECT_EQ(cost(moved, ControlMode::kOrientation), cost(targets_, ControlMode::kOrientation));
  EXPECT_NE(cost(moved, ControlMode::kPosition), cost(targets_, ControlMode::kPosition));
  // pos+ori = pos + ori − prior (each mode's cost carries the prior once).
  const double prior_only = [&] {
    SensorFrame none = targets_;
    for (SiteReading& s : none.sites) s.position_valid = s.orientation_valid = false;
    return cost(none, ControlMode::kPositionOrientation);
  }();
  EXPECT_NEAR(cost(targets_, ControlMode::kPositionOrientation),
              cost(targets_, ControlMode::kPosition) + cost(targets_, ControlMode::kOrientation) -
                  prior_only,
              1e-9);

  std::vector<double> a = start_;
  std::vector<double> b = start_;
  const SolverStats sa = solver_.Solve(Input(&targets_, ControlMode::kPosition), a);
  const SolverStats sb = solver_.Solve(Input(&rotated, ControlMode::kPosition), b);
  EXPECT_EQ(a, b);
  EXPECT_EQ(sa.sites_used, kNumSensorSites);
  EXPECT_EQ(sb.final_cost, sa.final_cost);
  std::vector<double> c = start_;
  solver_.Solve(Input(&targets_, ControlMode::kPositionOrientation), c);
  EXPECT_NE(a, c);
}

TEST_F(SolverMaskTest, DroppedSiteHasNoInfluence) {
  for (const SolverBackend backend : {SolverBackend::kDense, SolverBackend::kCeres}) {
    PoseSolver solver(model_.canonical, model_.layout, TightOptions(backend));
    SensorFrame dropped = targets_;
    const int site = static_cast<int>(SensorSite::kRightHand);
    dropped.sites[site].position_valid = false;
    dropped.sites[site].orientation_valid = false;
    SensorFrame dropped_elsewhere = dropped;
    dropped_elsewhere.sites[site].position_m += Eigen::Vector3d(1.0, 2.0, 3.0);
    dropped_elsewhere.sites[site].orientation = Eigen::Quaterniond(0, 1, 0, 0);
    std::vector<double> a = start_;
    std::vector<double> b = start_;
    const SolverStats sa = solver.Solve(Input(&dropped, ControlMode::kPositionOrientation), a);
    const SolverStats sb =
        solver.Solve(Input(&dropped_elsewhere, ControlMode::kPositionOrientation), b);
    EXPECT_EQ(sa.sites_used, kNumSensorSites - 1);
    EXPECT_EQ(a, b);
    EXPECT_EQ(sa.final_cost, sb.final_cost);
    // With the site present, its target matters.
    std::vector<double> c = start_;
    SensorFrame present = dropped_elsewhere;
    present.sites[site].position_valid = true;
    solver.Solve(Input(&present, ControlMode::kPositionOrientation), c);
    EXPECT_NE(a, c);
  }
}

TEST_F(SolverMaskTest, SitesUsedCountsSitesWithAnyResidual) {
  SensorFrame t = targets_;
  t.sites[0].position_valid = false;     // head: orientation only — still used
  t.sites[1].orientation_valid = false;  // torso: position only — still used
  t.sites[2].position_valid = t.sites[2].orientation_valid = false;  // left hand: dropped
  t.sites[3].orientation_valid = false;                              // right hand: position only
  const auto used = [&](ControlMode mode) {
    std::vector<double> pose = start_;
    return solver_.Solve(Input(&t, mode), pose).sites_used;
  };
  EXPECT_EQ(used(ControlMode::kPositionOrientation), 5);
  EXPECT_EQ(used(ControlMode::kPosition), 4);     // torso, right hand, both ankles
  EXPECT_EQ(used(ControlMode::kOrientation), 3);  // head, both ankles
}

// --- LM behaviour ---

TEST(SolverTest, DenseCostDecreasesMonotonically) {
  // The dense LM is deterministic, so a solve capped at k iterations is the first k steps of the
  // full one: its cost may never rise with k.
  const Model model = DefaultModel();
  const std::vector<double> truth = TruthPose(model, 91);
  const SensorFrame targets = Noisy(Predict(model, truth, {}), 0.01, 0.05, 91);
  const Prior prior = DiagonalPrior(Perturbed(model, truth, 0.1, 92), 0.2);
  SolverInput input;
  input.targets = &targets;
  input.prior = &prior;
  double previous = std::numeric_limits<double>::infinity();
  int decreases = 0;
  for (int k = 0; k <= 12; ++k) {
    SolverOptions options = TightOptions(SolverBackend::kDense);
    options.max_iterations = k;
    PoseSolver solver(model.canonical, model.layout, options);
    std::vector<double> pose = Perturbed(model, truth, 0.3, 93);
    const SolverStats stats = solver.Solve(input, pose);
    EXPECT_LE(stats.iterations, k);
    EXPECT_LE(stats.final_cost, previous) << k;
    EXPECT_LE(stats.final_cost, stats.initial_cost);
    if (stats.final_cost < previous) ++decreases;
    previous = stats.final_cost;
  }
  EXPECT_GE(decreases, 4);
}

TEST(SolverTest, DenseSolveDoesNotAllocate) {
  const Model model = DefaultModel();
  const std::vector<double> truth = TruthPose(model, 101);
  const SensorFrame targets = Noisy(Predict(model, truth, {}), 0.01, 0.05, 101);
  const Prior diagonal = DiagonalPrior(truth, 0.2);  // reduced system (active DOFs only)
  Prior low_rank = diagonal;                         // full system
  AddLowRank(&low_rank, 8, 102);
  SolverInput input;
  input.targets = &targets;
  input.reference = {0.3, 1.0, -1.0};
  PoseSolver solver(model.canonical, model.layout, SolverOptions{});
  std::vector<double> pose = Perturbed(model, truth, 0.1, 103);
  for (const Prior* prior : std::array<const Prior*, 2>{&diagonal, &low_rank}) {
    for (const ControlMode mode :
         {ControlMode::kPositionOrientation, ControlMode::kOrientation, ControlMode::kPosition}) {
      input.prior = prior;
      input.mode = mode;
      pose = Perturbed(model, truth, 0.1, 104);
      SolverStats stats;
      double cost = 0.0;
      {
        AllocationScope scope;
        stats = solver.Solve(input, pose);
        cost = solver.Cost(input, pose);
        EXPECT_EQ(scope.allocations(), 0u) << ControlModeName(mode);
      }
      EXPECT_GE(stats.iterations, 1);
      // Cost() runs FK without the Jacobian path, which rounds differently.
      EXPECT_NEAR(cost, stats.final_cost, 1e-12 * stats.final_cost);
    }
  }
}

TEST(SolverTest, MovedSolverKeepsWorking) {
  const Model model = RandomModel(111, 9);
  const std::vector<double> truth = TruthPose(model, 111);
  const SensorFrame targets = Predict(model, truth, {});
  const Prior prior = DiagonalPrior(truth, 0.5);
  SolverInput input;
  input.targets = &targets;
  input.prior = &prior;
  PoseSolver original(model.canonical, model.layout, TightOptions(SolverBackend::kDense));
  PoseSolver moved = std::move(original);
  std::vector<double> pose = Perturbed(model, truth, 0.1, 112);
  const SolverStats stats = moved.Solve(input, pose);
  EXPECT_LT(stats.final_cost, 1e-10);
  EXPECT_EQ(moved.options().max_iterations, 100);
}

}  // namespace
}  // namespace posecast::synth
