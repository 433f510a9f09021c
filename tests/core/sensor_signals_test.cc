#include "posecast/core/sensor_signals.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/motion.h"
#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

using ::testing::HasSubstr;

// A motion on a random skeleton: `num_frames` random poses at `fps`.
Motion RandomMotion(int num_frames, double fps = 40.0, uint32_t seed = 3) {
  Motion motion;
  motion.name = "random_motion";
  motion.skeleton = posecast::testing::RandomSkeleton(seed, 9);
  motion.fps = fps;
  for (int f = 0; f < num_frames; ++f) {
    const std::vector<double> pose =
        posecast::testing::RandomPose(motion.skeleton, seed * 1000 + f % 50, 1.0);
    motion.poses.insert(motion.poses.end(), pose.begin(), pose.end());
  }
  return motion;
}

SensorLayout LayoutFor(const Skeleton& skeleton) {
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    sites[s].joint_name = skeleton.joint_name((2 * s + 1) % skeleton.num_joints());
    sites[s].offset.translation_m = Eigen::Vector3d(0.01 * s, 0.05, -0.02);
  }
  auto layout = SensorLayout::Create(skeleton, sites);
  EXPECT_TRUE(layout.ok()) << layout.status();
  return *std::move(layout);
}

SignalOptions NoiseFree() {
  SignalOptions options;
  options.position_noise_m = 0.0;
  options.orientation_noise_deg = 0.0;
  options.outlier_fraction = 0.0;
  options.dropout_fraction = 0.0;
  return options;
}

// Noise-free truth for every frame.
std::vector<SensorFrame> Truth(const Motion& motion, const SensorLayout& layout) {
  SensorModelWorkspace workspace(motion.skeleton);
  std::vector<SensorFrame> frames(motion.num_frames());
  for (int f = 0; f < motion.num_frames(); ++f) {
    EXPECT_TRUE(PredictSites(motion.skeleton, layout, motion.frame(f), &workspace, &frames[f]));
  }
  return frames;
}

struct Stats {
  double mean = 0;
  double stddev = 0;
};
Stats ComputeStats(const std::vector<double>& values) {
  Stats stats;
  for (double v : values) stats.mean += v;
  stats.mean /= values.size();
  for (double v : values) stats.stddev += (v - stats.mean) * (v - stats.mean);
  stats.stddev = std::sqrt(stats.stddev / (values.size() - 1));
  return stats;
}

// ---------------------------------------------------------------------------------------------
// Invalid inputs.

TEST(SynthesizeSignalsTest, RejectsInvalidOptions) {
  const Motion motion = RandomMotion(3);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::function<void(SignalOptions&)> change;
    std::string message;
  };
  const std::vector<Case> cases = {
      {[](SignalOptions& o) { o.position_noise_m = -0.001; },
       "SignalOptions.position_noise_m must be finite and >= 0 (got -0.001)"},
      {[&](SignalOptions& o) { o.position_noise_m = nan; },
       "SignalOptions.position_noise_m must be finite and >= 0 (got nan)"},
      {[&](SignalOptions& o) { o.position_noise_m = inf; },
       "SignalOptions.position_noise_m must be finite and >= 0 (got inf)"},
      {[](SignalOptions& o) { o.orientation_noise_deg = -1; },
       "SignalOptions.orientation_noise_deg must be finite and >= 0 (got -1)"},
      {[](SignalOptions& o) { o.outlier_fraction = -0.1; },
       "SignalOptions.outlier_fraction must be in [0, 1] (got -0.1)"},
      {[](SignalOptions& o) { o.outlier_fraction = 1.5; },
       "SignalOptions.outlier_fraction must be in [0, 1] (got 1.5)"},
      {[&](SignalOptions& o) { o.outlier_fraction = nan; },
       "SignalOptions.outlier_fraction must be in [0, 1] (got nan)"},
      {[](SignalOptions& o) { o.outlier_min_m = -0.2; },
       "SignalOptions.outlier_min_m must be finite and >= 0 (got -0.2)"},
      {[](SignalOptions& o) {
         o.outlier_min_m = 0.5;
         o.outlier_max_m = 0.2;
       },
       "SignalOptions.outlier_max_m must be finite and >= outlier_min_m (got 0.2 < 0.5)"},
      {[&](SignalOptions& o) { o.outlier_max_m = inf; },
       "SignalOptions.outlier_max_m must be finite and >= outlier_min_m"},
      {[](SignalOptions& o) { o.dropout_fraction = 1.01; },
       "SignalOptions.dropout_fraction must be in [0, 1] (got 1.01)"},
      {[](SignalOptions& o) { o.dropout_fraction = -1; },
       "SignalOptions.dropout_fraction must be in [0, 1] (got -1)"},
      {[](SignalOptions& o) { o.dropout_mean_frames = 0; },
       "SignalOptions.dropout_mean_frames must be >= 1 (got 0)"},
  };
  for (const Case& c : cases) {
    SignalOptions options;
    c.change(options);
    const auto result = SynthesizeSignals(motion, layout, options);
    ASSERT_FALSE(result.ok()) << c.message;
    EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(result.status().message(), HasSubstr(c.message));
  }
}

TEST(SynthesizeSignalsTest, RejectsLayoutOfAnotherSkeleton) {
  const Motion motion = RandomMotion(3);
  const Skeleton other = posecast::testing::RandomSkeleton(77, 5);
  const SensorLayout layout = LayoutFor(other);
  const auto result = SynthesizeSignals(motion, layout, SignalOptions());
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(
      result.status().message(),
      HasSubstr(StrCat("sensor layout was made for a skeleton with 5 joints and ", other.num_dofs(),
                       " DOFs, but motion 'random_motion' has skeleton")));
}

TEST(SynthesizeSignalsTest, RejectsBadMotion) {
  const Motion good = RandomMotion(3);
  const SensorLayout layout = LayoutFor(good.skeleton);
  {
    Motion motion = good;
    motion.fps = 0;
    const auto result = SynthesizeSignals(motion, layout, SignalOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_EQ(result.status().message(),
              "motion 'random_motion': fps must be finite and > 0 (got 0)");
  }
  {
    Motion motion = good;
    motion.fps = std::numeric_limits<double>::quiet_NaN();
    EXPECT_FALSE(SynthesizeSignals(motion, layout, SignalOptions()).ok());
  }
  {
    Motion motion = good;
    motion.poses.pop_back();
    const auto result = SynthesizeSignals(motion, layout, SignalOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_THAT(result.status().message(), HasSubstr("are not a whole number of"));
  }
  {
    Motion motion = good;
    motion.mutable_frame(2)[1] = std::numeric_limits<double>::infinity();
    const auto result = SynthesizeSignals(motion, layout, SignalOptions());
    ASSERT_FALSE(result.ok());
    EXPECT_EQ(result.status().message(), StrCat("motion 'random_motion': frame 2 DOF '",
                                                good.skeleton.dof_names()[1], "' is not finite"));
  }
}

// ---------------------------------------------------------------------------------------------
// Valid inputs.

TEST(SynthesizeSignalsTest, EmptyMotionGivesNoFrames) {
  Motion motion = RandomMotion(0);
  const auto result = SynthesizeSignals(motion, LayoutFor(motion.skeleton), SignalOptions());
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->empty());
}

TEST(SynthesizeSignalsTest, ZeroNoiseReproducesPredictSitesExactly) {
  const Motion motion = RandomMotion(60, 120.0);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  const auto frames = SynthesizeSignals(motion, layout, NoiseFree());
  ASSERT_TRUE(frames.ok()) << frames.status();
  const std::vector<SensorFrame> truth = Truth(motion, layout);
  ASSERT_EQ(frames->size(), 60u);
  for (int f = 0; f < 60; ++f) {
    EXPECT_EQ((*frames)[f].time_s, f / 120.0);
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& got = (*frames)[f].sites[s];
      const SiteReading& want = truth[f].sites[s];
      EXPECT_EQ(got.position_m, want.position_m) << "frame " << f << " site " << s;
      EXPECT_EQ(got.orientation.coeffs(), want.orientation.coeffs());
      EXPECT_TRUE(got.position_valid);
      EXPECT_TRUE(got.orientation_valid);
    }
  }
}

TEST(SynthesizeSignalsTest, GaussianNoiseStatistics) {
  const Motion motion = RandomMotion(2000);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions options = NoiseFree();
  options.position_noise_m = 0.004;
  options.orientation_noise_deg = 2.0;
  options.seed = 12345;
  const auto frames = SynthesizeSignals(motion, layout, options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const std::vector<SensorFrame> truth = Truth(motion, layout);
  const double sigma_o = DegToRad(2.0);
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<double> position_error, orientation_error;
    for (size_t f = 0; f < frames->size(); ++f) {
      for (int s = 0; s < kNumSensorSites; ++s) {
        const SiteReading& got = (*frames)[f].sites[s];
        const SiteReading& want = truth[f].sites[s];
        position_error.push_back(got.position_m[axis] - want.position_m[axis]);
        // noisy = truth · Exp(n), so the residual gives n back.
        orientation_error.push_back(OrientationResidual(want.orientation, got.orientation)[axis]);
        EXPECT_NEAR(got.orientation.norm(), 1.0, 1e-12);
      }
    }
    const Stats p = ComputeStats(position_error);
    const Stats o = ComputeStats(orientation_error);
    SCOPED_TRACE(::testing::Message() << "axis " << axis);
    // 12000 samples: the standard error of the mean is 0.009σ, of the std 0.65 %.
    EXPECT_LT(std::abs(p.mean), 0.05 * 0.004);
    EXPECT_NEAR(p.stddev, 0.004, 0.05 * 0.004);
    EXPECT_LT(std::abs(o.mean), 0.05 * sigma_o);
    EXPECT_NEAR(o.stddev, sigma_o, 0.05 * sigma_o);
  }
}

TEST(SynthesizeSignalsTest, OutlierFractionAndMagnitudes) {
  const Motion motion = RandomMotion(5000);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions options = NoiseFree();
  options.outlier_fraction = 0.2;
  options.outlier_min_m = 0.2;
  options.outlier_max_m = 0.5;
  const auto frames = SynthesizeSignals(motion, layout, options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const std::vector<SensorFrame> truth = Truth(motion, layout);
  int outliers = 0, samples = 0;
  double magnitude_sum = 0;
  Eigen::Vector3d direction_sum = Eigen::Vector3d::Zero();
  for (size_t f = 0; f < frames->size(); ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& got = (*frames)[f].sites[s];
      const SiteReading& want = truth[f].sites[s];
      ++samples;
      EXPECT_EQ(got.orientation.coeffs(), want.orientation.coeffs());  // positions only
      EXPECT_TRUE(got.position_valid);
      const Eigen::Vector3d displacement = got.position_m - want.position_m;
      const double magnitude = displacement.norm();
      if (magnitude == 0.0) continue;
      ++outliers;
      EXPECT_GE(magnitude, 0.2 - 1e-12);
      EXPECT_LE(magnitude, 0.5 + 1e-12);
      magnitude_sum += magnitude;
      direction_sum += displacement / magnitude;
    }
  }
  // 30000 samples: σ of the fraction is 0.0023; of the mean magnitude (uniform) 0.0011 m; of
  // each mean direction component (uniform on the sphere) 0.0075.
  EXPECT_NEAR(static_cast<double>(outliers) / samples, 0.2, 0.015);
  EXPECT_NEAR(magnitude_sum / outliers, 0.35, 0.006);
  EXPECT_LT((direction_sum / outliers).cwiseAbs().maxCoeff(), 0.04);
}

TEST(SynthesizeSignalsTest, FixedOutlierMagnitude) {
  const Motion motion = RandomMotion(200);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions options = NoiseFree();
  options.outlier_fraction = 1.0;
  options.outlier_min_m = options.outlier_max_m = 0.3;
  const auto frames = SynthesizeSignals(motion, layout, options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const std::vector<SensorFrame> truth = Truth(motion, layout);
  for (size_t f = 0; f < frames->size(); ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_NEAR(((*frames)[f].sites[s].position_m - truth[f].sites[s].position_m).norm(), 0.3,
                  1e-12);
    }
  }
}

// Lengths of the invalid runs of each site, and the invalid fraction.
struct DropoutSummary {
  double fraction = 0;
  double mean_run = 0;
  int runs = 0;
};
DropoutSummary SummariseDropouts(const std::vector<SensorFrame>& frames) {
  DropoutSummary summary;
  int invalid = 0;
  int run_total = 0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    bool in_run = false;
    for (const SensorFrame& frame : frames) {
      const SiteReading& reading = frame.sites[s];
      EXPECT_EQ(reading.position_valid, reading.orientation_valid);
      if (!reading.position_valid) {
        ++invalid;
        ++run_total;
        if (!in_run) ++summary.runs;
      }
      in_run = !reading.position_valid;
    }
  }
  summary.fraction = static_cast<double>(invalid) / (frames.size() * kNumSensorSites);
  summary.mean_run = summary.runs == 0 ? 0.0 : static_cast<double>(run_total) / summary.runs;
  return summary;
}

TEST(SynthesizeSignalsTest, DropoutsMatchFractionAndComeInBursts) {
  const Motion motion = RandomMotion(20000);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions options = NoiseFree();
  options.dropout_fraction = 0.1;
  options.dropout_mean_frames = 10;
  const auto frames = SynthesizeSignals(motion, layout, options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const DropoutSummary summary = SummariseDropouts(*frames);
  // ≈1200 bursts: σ of the fraction ≈ 0.004, of the mean burst length ≈ 0.3 frames.
  EXPECT_NEAR(summary.fraction, 0.1, 0.015);
  EXPECT_NEAR(summary.mean_run, 10.0, 1.5);
  // Invalid readings still carry the noise-free values (flags, not zeros, mark them).
  const std::vector<SensorFrame> truth = Truth(motion, layout);
  EXPECT_EQ((*frames)[123].sites[2].position_m, truth[123].sites[2].position_m);
}

TEST(SynthesizeSignalsTest, SingleFrameDropoutsAreIsolated) {
  const Motion motion = RandomMotion(20000);
  SignalOptions options = NoiseFree();
  options.dropout_fraction = 0.05;
  options.dropout_mean_frames = 1;
  const auto frames = SynthesizeSignals(motion, LayoutFor(motion.skeleton), options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const DropoutSummary summary = SummariseDropouts(*frames);
  EXPECT_NEAR(summary.fraction, 0.05, 0.005);
  EXPECT_NEAR(summary.mean_run, 1.0, 1e-12);  // a burst of mean length 1 is always 1 frame
}

TEST(SynthesizeSignalsTest, HighDropoutFractionWithShortBurstsIsStillMet) {
  const Motion motion = RandomMotion(20000);
  SignalOptions options = NoiseFree();
  options.dropout_fraction = 0.8;
  options.dropout_mean_frames = 2;  // cannot give 80 % with 2-frame bursts: bursts lengthen
  const auto frames = SynthesizeSignals(motion, LayoutFor(motion.skeleton), options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  const DropoutSummary summary = SummariseDropouts(*frames);
  EXPECT_NEAR(summary.fraction, 0.8, 0.03);
  EXPECT_NEAR(summary.mean_run, 4.0, 0.5);  // fraction / (1 − fraction)
}

TEST(SynthesizeSignalsTest, DropoutFractionExtremes) {
  const Motion motion = RandomMotion(300);
  SignalOptions options = NoiseFree();
  options.dropout_fraction = 1.0;
  auto frames = SynthesizeSignals(motion, LayoutFor(motion.skeleton), options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(SummariseDropouts(*frames).fraction, 1.0);
  options.dropout_fraction = 0.0;
  frames = SynthesizeSignals(motion, LayoutFor(motion.skeleton), options);
  ASSERT_TRUE(frames.ok()) << frames.status();
  EXPECT_EQ(SummariseDropouts(*frames).fraction, 0.0);
}

bool SameFrames(const std::vector<SensorFrame>& a, const std::vector<SensorFrame>& b) {
  if (a.size() != b.size()) return false;
  for (size_t f = 0; f < a.size(); ++f) {
    if (a[f].time_s != b[f].time_s) return false;
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& x = a[f].sites[s];
      const SiteReading& y = b[f].sites[s];
      if (x.position_m != y.position_m || x.orientation.coeffs() != y.orientation.coeffs() ||
          x.position_valid != y.position_valid || x.orientation_valid != y.orientation_valid) {
        return false;
      }
    }
  }
  return true;
}

TEST(SynthesizeSignalsTest, DeterministicPerSeed) {
  const Motion motion = RandomMotion(500);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions options;
  options.outlier_fraction = 0.05;
  options.dropout_fraction = 0.05;
  options.seed = 99;
  const auto a = SynthesizeSignals(motion, layout, options);
  const auto b = SynthesizeSignals(motion, layout, options);
  options.seed = 100;
  const auto c = SynthesizeSignals(motion, layout, options);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_TRUE(SameFrames(*a, *b));
  EXPECT_FALSE(SameFrames(*a, *c));
  // Every reading of the other seed has other noise.
  int same_positions = 0;
  for (size_t f = 0; f < a->size(); ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      same_positions += (*a)[f].sites[s].position_m == (*c)[f].sites[s].position_m;
    }
  }
  EXPECT_EQ(same_positions, 0);
}

TEST(SynthesizeSignalsTest, EffectsUseIndependentStreams) {
  // Switching outliers and dropouts on leaves the Gaussian noise of every sample unchanged, so
  // option sweeps compare like with like.
  const Motion motion = RandomMotion(500);
  const SensorLayout layout = LayoutFor(motion.skeleton);
  SignalOptions clean;
  clean.seed = 5;
  SignalOptions dirty = clean;
  dirty.outlier_fraction = 0.3;
  dirty.dropout_fraction = 0.3;
  const auto a = SynthesizeSignals(motion, layout, clean);
  const auto b = SynthesizeSignals(motion, layout, dirty);
  ASSERT_TRUE(a.ok() && b.ok());
  int displaced = 0;
  for (size_t f = 0; f < a->size(); ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& x = (*a)[f].sites[s];
      const SiteReading& y = (*b)[f].sites[s];
      EXPECT_EQ(x.orientation.coeffs(), y.orientation.coeffs());
      const double d = (x.position_m - y.position_m).norm();
      if (d != 0.0) {
        ++displaced;
        EXPECT_GE(d, clean.outlier_min_m - 1e-9);
      }
    }
  }
  EXPECT_GT(displaced, 0);
}

}  // namespace
}  // namespace posecast
