#include "posecast/synth/synthesizer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>
#include <utility>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_signals.h"
#include "posecast/synth/evaluation.h"

namespace posecast::synth {
namespace {

using ::testing::HasSubstr;

// A small procedural database (5 behaviours × 2 variations × 4 s at 40 fps) shared by the tests.
const MotionDatabase& SmallDatabase() {
  static const MotionDatabase* const db = [] {
    ProceduralOptions options;
    options.seconds_per_sequence = 4.0;
    options.variations_per_behaviour = 2;
    auto built = BuildDefaultDatabase(options);
    if (!built.ok()) {
      ADD_FAILURE() << built.status();
      std::abort();
    }
    return new MotionDatabase(*std::move(built));
  }();
  return *db;
}

SynthesisOptions FastOptions() {
  SynthesisOptions options;
  options.k = 16;
  options.cold_start_k = 4;
  options.knn.pca_dims = 16;
  return options;
}

std::shared_ptr<const SynthesisModel> BuildModel(const SynthesisOptions& options,
                                                 std::vector<int> excluded = {}) {
  const MotionDatabase& db = SmallDatabase();
  auto layout = SensorLayout::DefaultFor(db.skeleton());
  EXPECT_TRUE(layout.ok()) << layout.status();
  auto model = SynthesisModel::Build(db, *layout, options, excluded);
  EXPECT_TRUE(model.ok()) << model.status();
  return *model;
}

// Runs a synthesiser over a motion's signals; returns the mean joint-angle error (degrees).
double RunError(const std::shared_ptr<const SynthesisModel>& model, const Motion& truth,
                const SignalOptions& signal_options, LocalModelKind method,
                std::vector<double>* poses_out = nullptr) {
  auto layout = SensorLayout::DefaultFor(truth.skeleton);
  EXPECT_TRUE(layout.ok());
  auto signals = SynthesizeSignals(truth, *layout, signal_options);
  EXPECT_TRUE(signals.ok()) << signals.status();
  auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout, method);
  EXPECT_TRUE(synthesizer.ok()) << synthesizer.status();
  std::vector<double> poses(truth.poses.size());
  const int n = truth.num_dofs();
  for (int f = 0; f < truth.num_frames(); ++f) {
    (*synthesizer)->Step((*signals)[f], std::span<double>(poses).subspan(f * n, n));
  }
  const Metrics metrics = ComputeMetrics(truth, poses);
  if (poses_out) *poses_out = poses;
  return metrics.mean_deg;
}

TEST(SynthesizerTest, RejectsMismatchedActorSkeleton) {
  auto model = BuildModel(FastOptions());
  const Skeleton other = posecast::testing::RandomSkeleton(3, 5);
  auto layout = SensorLayout::DefaultFor(SmallDatabase().skeleton());
  auto synthesizer = Synthesizer::Create(model, other, *layout);
  ASSERT_FALSE(synthesizer.ok());
  EXPECT_THAT(synthesizer.status().message(), HasSubstr("does not match the database topology"));
}

TEST(SynthesizerTest, RejectsBadOptions) {
  SynthesisOptions options = FastOptions();
  options.k = 1;
  auto layout = SensorLayout::DefaultFor(SmallDatabase().skeleton());
  auto model = SynthesisModel::Build(SmallDatabase(), *layout, options);
  ASSERT_FALSE(model.ok());
  EXPECT_THAT(model.status().message(), HasSubstr("k must be"));
}

// A control mode's synthesiser reads only its channels: scrambling the other channel (or marking
// it invalid) leaves every pose bit-identical, cold start included; and the result still tracks.
TEST(SynthesizerTest, ControlModesNeverReadTheOtherChannel) {
  const Motion truth = SmallDatabase().ExtractMotion(1);
  auto layout = SensorLayout::DefaultFor(truth.skeleton);
  ASSERT_TRUE(layout.ok());
  auto signals = SynthesizeSignals(truth, *layout, SignalOptions{});
  ASSERT_TRUE(signals.ok()) << signals.status();
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> uniform(-3.0, 3.0);
  for (ControlMode mode : {ControlMode::kOrientation, ControlMode::kPosition}) {
    SCOPED_TRACE(std::string(ControlModeName(mode)));
    SynthesisOptions options = FastOptions();
    options.controls = mode;
    auto model = BuildModel(options);
    std::vector<SensorFrame> scrambled = *signals;
    for (SensorFrame& frame : scrambled) {
      for (SiteReading& site : frame.sites) {
        if (mode == ControlMode::kOrientation) {
          site.position_m = Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
        } else {
          site.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(
              uniform(rng), Eigen::Vector3d(uniform(rng), 1.0, 0.5).normalized()));
        }
      }
    }
    const int n = truth.num_dofs();
    std::vector<double> a(truth.poses.size()), b(truth.poses.size());
    for (const auto& [frames, poses] : {std::pair{&*signals, &a}, std::pair{&scrambled, &b}}) {
      auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout);
      ASSERT_TRUE(synthesizer.ok()) << synthesizer.status();
      for (int f = 0; f < truth.num_frames(); ++f) {
        (*synthesizer)->Step((*frames)[f], std::span<double>(*poses).subspan(f * n, n));
      }
    }
    EXPECT_EQ(a, b);
    EXPECT_LT(ComputeMetrics(truth, a).mean_deg, 10.0);
    // A synthesiser cannot use a model indexed for another mode.
    auto wrong = Synthesizer::Create(model, truth.skeleton, *layout, std::nullopt,
                                     ControlMode::kPositionOrientation);
    ASSERT_FALSE(wrong.ok());
    EXPECT_THAT(wrong.status().message(), HasSubstr("build one for pos+ori"));
  }
}

// k = 0 gives each method its validated neighbour count.
TEST(SynthesizerTest, DefaultNeighbourCountIsPerMethod) {
  SynthesisOptions options = FastOptions();
  options.k = 0;
  auto model = BuildModel(options, {2});
  const Motion truth = SmallDatabase().ExtractMotion(2);
  auto layout = SensorLayout::DefaultFor(truth.skeleton);
  auto signals = SynthesizeSignals(truth, *layout, SignalOptions{});
  ASSERT_TRUE(signals.ok()) << signals.status();
  for (LocalModelKind method : {LocalModelKind::kOurs, LocalModelKind::kLpca}) {
    auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout, method);
    ASSERT_TRUE(synthesizer.ok()) << synthesizer.status();
    std::vector<double> pose(truth.num_dofs());
    StepStats stats;
    for (int f = 0; f < 10; ++f) stats = (*synthesizer)->Step((*signals)[f], pose);
    EXPECT_FALSE(stats.cold_start);
    EXPECT_EQ(stats.neighbours, DefaultNeighbours(method)) << LocalModelName(method);
  }
  EXPECT_EQ(DefaultNeighbours(LocalModelKind::kOurs), 60);
  EXPECT_EQ(DefaultNeighbours(LocalModelKind::kPaper), 40);
}

TEST(SynthesizerTest, NoiseFreeSensorsOnDatabaseMotionReproduceIt) {
  auto model = BuildModel(FastOptions());
  const Motion truth = SmallDatabase().ExtractMotion(0);
  SignalOptions clean;
  clean.position_noise_m = 0;
  clean.orientation_noise_deg = 0;
  const double error = RunError(model, truth, clean, LocalModelKind::kOurs);
  EXPECT_LT(error, 0.5) << "degrees";
}

TEST(SynthesizerTest, HeldOutMotionIsReconstructedAndBeatsIk) {
  // Leave sequence 1 out; reconstruct it from noisy sensors.
  auto model = BuildModel(FastOptions(), {1});
  const Motion truth = SmallDatabase().ExtractMotion(1);
  SignalOptions noisy;  // IS-900-like defaults
  const double ours = RunError(model, truth, noisy, LocalModelKind::kOurs);
  const double ik = RunError(model, truth, noisy, LocalModelKind::kIk);
  EXPECT_LT(ours, 3.0);
  EXPECT_LT(ours, ik);
}

TEST(SynthesizerTest, HeadingAndFloorInvariance) {
  auto model = BuildModel(FastOptions(), {2});
  const Motion truth = SmallDatabase().ExtractMotion(2);
  Motion moved = truth;
  // Turn the whole performance 100° about Y and move it 3 m across the floor.
  const Eigen::Quaterniond turn = AxisRotation(Axis::kY, DegToRad(100));
  const auto& root = truth.skeleton.joint(0);
  const auto& slots = truth.skeleton.rotation_dofs(0);
  for (int f = 0; f < truth.num_frames(); ++f) {
    std::span<double> pose = moved.mutable_frame(f);
    Eigen::Vector3d t(pose[0], pose[1], pose[2]);
    t = turn * t + Eigen::Vector3d(3.0, 0.0, -2.0);
    pose[0] = t.x();
    pose[1] = t.y();
    pose[2] = t.z();
    Eigen::Vector3d angles;
    for (int s = 0; s < 3; ++s) angles[s] = pose[slots[s]];
    const Eigen::Quaterniond r =
        turn * root.pre_rotation * EulerToQuaternion(root.rotation_order, angles);
    const Eigen::Vector3d back =
        QuaternionToEuler(root.rotation_order, root.pre_rotation.conjugate() * r);
    for (int s = 0; s < 3; ++s) pose[slots[s]] = back[s];
  }
  SignalOptions noisy;
  const double a = RunError(model, truth, noisy, LocalModelKind::kOurs);
  const double b = RunError(model, moved, noisy, LocalModelKind::kOurs);
  EXPECT_NEAR(b, a, 0.05 * a + 0.05) << "original " << a << " moved " << b;
}

TEST(SynthesizerTest, DeterministicForAFixedSeed) {
  auto model = BuildModel(FastOptions(), {3});
  const Motion truth = SmallDatabase().ExtractMotion(3);
  SignalOptions noisy;
  noisy.seed = 17;
  std::vector<double> a, b;
  RunError(model, truth, noisy, LocalModelKind::kOurs, &a);
  RunError(model, truth, noisy, LocalModelKind::kOurs, &b);
  EXPECT_EQ(a, b);
}

TEST(SynthesizerTest, StepAllocatesNothing) {
  for (LocalModelKind method :
       {LocalModelKind::kOurs, LocalModelKind::kLpcr, LocalModelKind::kLpca, LocalModelKind::kIk}) {
    auto model = BuildModel(FastOptions());
    const Motion truth = SmallDatabase().ExtractMotion(4);
    auto layout = SensorLayout::DefaultFor(truth.skeleton);
    auto signals = SynthesizeSignals(truth, *layout, SignalOptions{});
    auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout, method);
    ASSERT_TRUE(synthesizer.ok());
    std::vector<double> pose(truth.num_dofs());
    // Warm up through the cold start, then count.
    for (int f = 0; f < 10; ++f) (*synthesizer)->Step((*signals)[f], pose);
    posecast::testing::AllocationScope scope;
    for (int f = 10; f < 60; ++f) (*synthesizer)->Step((*signals)[f], pose);
    EXPECT_EQ(scope.allocations(), 0u) << LocalModelName(method);
  }
}

TEST(SynthesizerTest, ColdStartAndRecoveryAfterResetAndDropout) {
  auto model = BuildModel(FastOptions(), {5});
  const Motion truth = SmallDatabase().ExtractMotion(5);
  auto layout = SensorLayout::DefaultFor(truth.skeleton);
  auto signals = SynthesizeSignals(truth, *layout, SignalOptions{});
  ASSERT_TRUE(signals.ok());
  // A long dropout of every site in the middle.
  const int blind_start = 60, blind_end = 110;
  for (int f = blind_start; f < blind_end; ++f) {
    for (SiteReading& site : (*signals)[f].sites) {
      site.position_valid = site.orientation_valid = false;
    }
  }
  auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout);
  ASSERT_TRUE(synthesizer.ok());
  const int n = truth.num_dofs();
  std::vector<double> poses(truth.poses.size());
  int cold = 0, prior_only = 0;
  for (int f = 0; f < truth.num_frames(); ++f) {
    if (f == 30) (*synthesizer)->Reset();
    const StepStats stats =
        (*synthesizer)->Step((*signals)[f], std::span<double>(poses).subspan(f * n, n));
    cold += stats.cold_start ? 1 : 0;
    prior_only += stats.prior_only ? 1 : 0;
    if (f == 0) {
      EXPECT_TRUE(stats.cold_start);
    }
  }
  EXPECT_EQ(prior_only, blind_end - blind_start);
  EXPECT_GE(cold, 3 * model->windows().history());  // start, reset, after the long dropout
  // Well after the dropout, tracking is back.
  Motion tail = truth;
  tail.poses.assign(truth.poses.begin() + (blind_end + 20) * n, truth.poses.end());
  const Metrics metrics =
      ComputeMetrics(tail, std::span<const double>(poses).subspan((blind_end + 20) * n));
  EXPECT_LT(metrics.mean_deg, 3.0);
}

// A site dropped for a stretch of frames: without imputation its sensor-feature entries enter
// the KNN query as zeros against full database rows, which pushes the query away from every
// window; with it they come from the sensor model on the last synthesised pose, so the query's
// distance to its nearest window stays close to the all-sites run's. Imputation changes nothing
// while every site is valid, and with random dropouts it lowers the error.
TEST(SynthesizerTest, DroppedSiteFeaturesAreImputedForTheKnnQuery) {
  const int held_out = 3;
  SynthesisOptions without = FastOptions();
  without.impute_missing_features = false;
  auto imputing = BuildModel(FastOptions(), {held_out});
  auto zeroing = BuildModel(without, {held_out});
  const Motion truth = SmallDatabase().ExtractMotion(held_out);
  auto layout = SensorLayout::DefaultFor(truth.skeleton);
  ASSERT_TRUE(layout.ok());
  auto signals = SynthesizeSignals(truth, *layout, SignalOptions{});
  ASSERT_TRUE(signals.ok()) << signals.status();
  const int n = truth.num_dofs();
  const int frames = truth.num_frames();
  const int drop_start = 40, drop_end = 120;
  ASSERT_GT(frames, drop_end);

  struct Run {
    std::vector<double> poses;
    std::vector<double> nearest_distance;
  };
  auto run = [&](const std::shared_ptr<const SynthesisModel>& model,
                 const std::vector<SensorFrame>& input) {
    Run out{std::vector<double>(truth.poses.size()), std::vector<double>(frames)};
    auto synthesizer = Synthesizer::Create(model, truth.skeleton, *layout);
    EXPECT_TRUE(synthesizer.ok()) << synthesizer.status();
    for (int f = 0; f < frames; ++f) {
      out.nearest_distance[f] = (*synthesizer)
                                    ->Step(input[f], std::span<double>(out.poses).subspan(f * n, n))
                                    .nearest_distance;
    }
    return out;
  };

  const Run all = run(imputing, *signals);
  EXPECT_EQ(all.poses, run(zeroing, *signals).poses);

  for (SensorSite site : {SensorSite::kLeftHand, SensorSite::kRightAnkle, SensorSite::kTorso}) {
    SCOPED_TRACE(std::string(SensorSiteName(site)));
    std::vector<SensorFrame> dropped = *signals;
    for (int f = drop_start; f < drop_end; ++f) {
      SiteReading& reading = dropped[f].sites[static_cast<int>(site)];
      reading.position_valid = reading.orientation_valid = false;
    }
    const Run with_imputation = run(imputing, dropped);
    const Run with_zeros = run(zeroing, dropped);
    double gap_imputed = 0.0, gap_zeros = 0.0;
    for (int f = drop_start; f < drop_end; ++f) {
      gap_imputed += std::abs(with_imputation.nearest_distance[f] - all.nearest_distance[f]);
      gap_zeros += std::abs(with_zeros.nearest_distance[f] - all.nearest_distance[f]);
    }
    EXPECT_LT(gap_imputed, 0.25 * gap_zeros);
  }

  SignalOptions bursts;
  bursts.dropout_fraction = 0.25;
  auto dropped = SynthesizeSignals(truth, *layout, bursts);
  ASSERT_TRUE(dropped.ok()) << dropped.status();
  const double error_imputed = ComputeMetrics(truth, run(imputing, *dropped).poses).mean_deg;
  const double error_zeros = ComputeMetrics(truth, run(zeroing, *dropped).poses).mean_deg;
  EXPECT_LT(error_imputed, error_zeros);
}

TEST(EvaluationTest, ComputeMetricsOfKnownOffsets) {
  const Motion truth = SmallDatabase().ExtractMotion(0);
  std::vector<double> poses = truth.poses;
  const int n = truth.num_dofs();
  const auto lfemur = truth.skeleton.FindDof("lfemur.rx");
  ASSERT_TRUE(lfemur);
  int rotation_dofs = 0;
  for (const Dof& d : truth.skeleton.dofs()) rotation_dofs += IsRotation(d.type) ? 1 : 0;
  for (int f = 0; f < truth.num_frames(); ++f) poses[f * n + *lfemur] += DegToRad(6.0);
  std::vector<double> per_frame;
  const Metrics metrics = ComputeMetrics(truth, poses, &per_frame);
  EXPECT_EQ(metrics.frames, truth.num_frames());
  EXPECT_NEAR(metrics.mean_deg, 6.0 / rotation_dofs, 1e-9);
  EXPECT_NEAR(per_frame[7], 6.0 / rotation_dofs, 1e-9);
  // The whole error sits in that DOF.
  ASSERT_EQ(metrics.dof_deg.size(), static_cast<size_t>(n));
  for (int d = 0; d < n; ++d) {
    EXPECT_NEAR(metrics.dof_deg[d], d == *lfemur ? 6.0 : 0.0, 1e-9) << d;
  }
  EXPECT_GT(metrics.mpjpe_cm, 0.0);
  EXPECT_GT(metrics.mpjre_deg, 0.0);
  EXPECT_NEAR(metrics.quality.jerk_m_s3, metrics.truth_quality.jerk_m_s3,
              0.5 * metrics.truth_quality.jerk_m_s3);
  // Identity reconstruction: all zero.
  const Metrics exact = ComputeMetrics(truth, truth.poses);
  EXPECT_NEAR(exact.mean_deg, 0.0, 1e-9);
  EXPECT_NEAR(exact.mpjpe_cm, 0.0, 1e-12);
}

TEST(EvaluationTest, EvaluateRunsEveryMethodOnTheSameSignals) {
  const MotionDatabase& db = SmallDatabase();
  std::vector<EvalSequence> tests;
  for (int s : {0, 3}) {
    EvalSequence test;
    test.name = db.sequence(s).name;
    test.label = db.sequence(s).label;
    test.truth = db.ExtractMotion(s);
    test.truth.poses.resize(60 * test.truth.num_dofs());
    test.db_sequence = s;
    tests.push_back(std::move(test));
  }
  EvalOptions options;
  options.leave_one_out = true;
  options.synthesis = FastOptions();
  options.controls = {ControlMode::kPositionOrientation, ControlMode::kOrientation};
  auto report = Evaluate(db, tests, options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_EQ(report->results.size(), 10u);  // 5 methods × 2 control modes
  EXPECT_EQ(report->test_frames, 120);
  EXPECT_EQ(report->db_poses, db.num_frames());
  for (const MethodResult& r : report->results) {
    EXPECT_EQ(r.overall.frames, 120);
    EXPECT_EQ(r.by_label.size(), 2u);
    EXPECT_GT(r.fps, 0.0);
    double label_mean = 0;
    for (const auto& [label, m] : r.by_label) label_mean += m.mean_deg / 2;
    EXPECT_NEAR(r.mean_over_labels, label_mean, 1e-12);
    // The per-DOF errors average (over the rotation DOFs) to mean_deg.
    ASSERT_EQ(r.overall.dof_deg.size(), report->dof_names.size());
    double dof_sum = 0.0;
    int rotations = 0;
    for (size_t d = 0; d < r.overall.dof_deg.size(); ++d) {
      if (!report->dof_is_rotation[d]) continue;
      dof_sum += r.overall.dof_deg[d];
      ++rotations;
    }
    EXPECT_NEAR(dof_sum / rotations, r.overall.mean_deg, 1e-9);
  }
  EXPECT_EQ(report->dof_names[0], "root.tx");
  EXPECT_FALSE(report->dof_is_rotation[0]);
}

}  // namespace
}  // namespace posecast::synth
