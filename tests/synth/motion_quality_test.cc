#include "posecast/synth/motion_quality.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/synth/evaluation.h"

namespace posecast::synth {
namespace {

using ::testing::HasSubstr;

constexpr double kFps = 40.0;
constexpr double kTol = 1e-9;

// Six points, the feet of FootPoints below: left ankle, toe base, toe tip, then the right's.
constexpr int kPoints = 6;
FootPoints SixPointFeet() {
  FootPoints feet;
  feet.feet[0] = {0, 1, 2};
  feet.feet[1] = {3, 4, 5};
  return feet;
}

// Both feet planted: ankles 8 cm, toe bases 3 cm, toe tips 2 cm above y = 0.
std::vector<Eigen::Vector3d> Standing(int frames) {
  std::vector<Eigen::Vector3d> p;
  for (int f = 0; f < frames; ++f) {
    for (const double side : {-0.1, 0.1}) {
      p.emplace_back(side, 0.08, 0.0);
      p.emplace_back(side, 0.03, 0.12);
      p.emplace_back(side, 0.02, 0.18);
    }
  }
  return p;
}

// Each point moved by offset(frame).
template <typename Offset>
std::vector<Eigen::Vector3d> Moved(std::vector<Eigen::Vector3d> p, Offset offset) {
  for (size_t i = 0; i < p.size(); ++i) p[i] += offset(static_cast<int>(i / kPoints));
  return p;
}

MotionQuality Quality(const std::vector<Eigen::Vector3d>& truth,
                      const std::vector<Eigen::Vector3d>& motion) {
  return MeasureQuality(SixPointFeet(), kPoints, static_cast<int>(truth.size() / kPoints), kFps,
                        truth, motion)
      .Summary();
}

TEST(FindFootPointsTest, FindsTheJointsBelowTheAnkleSensors) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(skeleton);
  ASSERT_TRUE(layout.ok()) << layout.status();
  absl::StatusOr<FootPoints> feet = FindFootPoints(skeleton, *layout);
  ASSERT_TRUE(feet.ok()) << feet.status();
  EXPECT_EQ(skeleton.joint_name(feet->feet[0].ankle), "lfoot");
  EXPECT_EQ(skeleton.joint_name(feet->feet[0].toe_base), "ltoes");
  EXPECT_EQ(skeleton.joint_name(feet->feet[1].ankle), "rfoot");
  EXPECT_EQ(skeleton.joint_name(feet->feet[1].toe_base), "rtoes");
  const int tip = feet->feet[0].toe_tip - skeleton.num_joints();
  ASSERT_GE(tip, 0);
  EXPECT_EQ(skeleton.end_site(tip).parent, feet->feet[0].toe_base);
}

TEST(FindFootPointsTest, NamesTheSiteWhoseBoneHasNoFoot) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  absl::StatusOr<SensorLayout> nominal = SensorLayout::DefaultFor(skeleton);
  ASSERT_TRUE(nominal.ok());
  std::array<SiteAttachment, kNumSensorSites> sites = nominal->sites();
  sites[static_cast<int>(SensorSite::kRightAnkle)].joint_name = "rtoes";
  absl::StatusOr<SensorLayout> layout = SensorLayout::Create(skeleton, sites);
  ASSERT_TRUE(layout.ok()) << layout.status();
  absl::StatusOr<FootPoints> feet = FindFootPoints(skeleton, *layout);
  ASSERT_FALSE(feet.ok());
  EXPECT_THAT(feet.status().message(),
              HasSubstr("site 'right_ankle': its bone 'rtoes' has no child joint (the foot)"));
}

TEST(MotionQualityTest, TheTruthItselfHasNoSkatingPenetrationOrLag) {
  const std::vector<Eigen::Vector3d> truth = Standing(40);
  const MotionQuality q = Quality(truth, truth);
  EXPECT_NEAR(q.skating_cm_s, 0.0, kTol);
  EXPECT_NEAR(q.contact_share, 1.0, kTol);  // every foot-frame after the first
  EXPECT_NEAR(q.penetration_mean_cm, 0.0, kTol);
  EXPECT_NEAR(q.penetration_p99_cm, 0.0, kTol);
  EXPECT_NEAR(q.jerk_m_s3, 0.0, kTol);
  EXPECT_EQ(q.spike_share, 0.0);
}

TEST(MotionQualityTest, AFootSlidingAtAKnownSpeedSkatesAtThatSpeed) {
  const std::vector<Eigen::Vector3d> truth = Standing(40);
  // 0.2 m/s along x and 0.1 m/s along z: 22.36 cm/s horizontally; vertical motion is not skating.
  const std::vector<Eigen::Vector3d> sliding = Moved(truth, [](int f) {
    return Eigen::Vector3d(0.2 * f / kFps, 0.001 * (f % 2), 0.1 * f / kFps);
  });
  const MotionQuality q = Quality(truth, sliding);
  EXPECT_NEAR(q.skating_cm_s, 100.0 * std::hypot(0.2, 0.1), 1e-9);
  // A constant velocity has no jerk; the vertical wobble does.
  EXPECT_GT(q.jerk_m_s3, 0.0);
}

TEST(MotionQualityTest, OnlyTheContactPointsAndContactFramesCount) {
  // The left foot stays planted; the right one is planted for 20 frames, then lifted 10 cm
  // (in one frame: 4 m/s, no contact in frame 20 either). The reconstruction slides the right
  // foot at 0.5 m/s throughout: it skates only in the right foot's 19 contact frames.
  std::vector<Eigen::Vector3d> truth = Standing(40);
  for (int f = 20; f < 40; ++f) {
    for (int k = 3; k < 6; ++k) truth[f * kPoints + k].y() += 0.10;
  }
  std::vector<Eigen::Vector3d> right_slides = truth;
  std::vector<Eigen::Vector3d> tip_slides = truth;
  for (int f = 0; f < 40; ++f) {
    for (int k = 3; k < 6; ++k) right_slides[f * kPoints + k].x() += 0.5 * f / kFps;
    tip_slides[f * kPoints + 2].x() += 0.5 * f / kFps;
  }
  const MotionQuality right = Quality(truth, right_slides);
  EXPECT_NEAR(right.contact_share, (39.0 + 19.0) / 78.0, kTol);
  EXPECT_NEAR(right.skating_cm_s, 100.0 * (19 * 0.5) / (39 + 19), 1e-9);
  // A toe tip is no contact point: its sliding alone is no skating.
  EXPECT_NEAR(Quality(truth, tip_slides).skating_cm_s, 0.0, kTol);
}

TEST(MotionQualityTest, AFootSunkByAKnownDepthPenetratesByIt) {
  const std::vector<Eigen::Vector3d> truth = Standing(100);
  // Sunk by 1.5 cm in every frame, and by 4 cm more in 2 of the 100.
  const std::vector<Eigen::Vector3d> sunk = Moved(
      truth, [](int f) { return Eigen::Vector3d(0.0, f == 10 || f == 60 ? -0.055 : -0.015, 0.0); });
  const MotionQuality q = Quality(truth, sunk);
  EXPECT_NEAR(q.penetration_mean_cm, (98 * 1.5 + 2 * 5.5) / 100.0, 1e-9);
  EXPECT_NEAR(q.penetration_p99_cm, 5.5, 1e-9);  // the 99th of 100 ranked depths
  // One foot point alone below the floor is penetration too.
  std::vector<Eigen::Vector3d> toe = truth;
  toe[30 * kPoints + 4].y() -= 0.02;
  EXPECT_NEAR(Quality(truth, toe).penetration_mean_cm, 2.0 / 100.0, 1e-9);
  // Raised feet do not penetrate.
  const std::vector<Eigen::Vector3d> raised =
      Moved(truth, [](int) { return Eigen::Vector3d(0.0, 0.03, 0.0); });
  EXPECT_NEAR(Quality(truth, raised).penetration_p99_cm, 0.0, kTol);
}

TEST(MotionQualityTest, TheFloorIsEachPointsLevelWhileItsFootIsInContact) {
  // The truth stands for 20 frames, then 1 cm lower for 80 (the 1 cm step in one frame is
  // 40 cm/s: no contact in frame 20): the floor levels are the lower ones, so the truth does not
  // penetrate, and a reconstruction 1 cm lower throughout does in the last 80 frames.
  const std::vector<Eigen::Vector3d> truth =
      Moved(Standing(100), [](int f) { return Eigen::Vector3d(0.0, f < 20 ? 0.0 : -0.01, 0.0); });
  const TruthContacts contacts = FindTruthContacts(SixPointFeet(), kPoints, 100, kFps, truth);
  EXPECT_NEAR(contacts.floor_m[0], 0.07, kTol);
  EXPECT_NEAR(contacts.floor_m[1], 0.02, kTol);
  EXPECT_NEAR(contacts.floor_m[5], 0.01, kTol);
  EXPECT_FALSE(contacts.contact[20 * 2]);
  EXPECT_TRUE(contacts.contact[21 * 2]);
  EXPECT_NEAR(Quality(truth, truth).penetration_p99_cm, 0.0, kTol);
  const std::vector<Eigen::Vector3d> lower =
      Moved(truth, [](int) { return Eigen::Vector3d(0.0, -0.01, 0.0); });
  EXPECT_NEAR(Quality(truth, lower).penetration_p99_cm, 1.0, 1e-9);
  EXPECT_NEAR(Quality(truth, lower).penetration_mean_cm, 0.8, 1e-9);
}

TEST(MotionQualityTest, AKnownJerkIsMeasured) {
  // x(t) = j t³ / 6: the third difference of a cubic is exact.
  const std::vector<Eigen::Vector3d> truth = Standing(60);
  for (const double jerk : {2.0, 150.0}) {
    const std::vector<Eigen::Vector3d> cubic = Moved(truth, [jerk](int f) {
      const double t = f / kFps;
      return Eigen::Vector3d(jerk * t * t * t / 6.0, 0.0, 0.0);
    });
    EXPECT_NEAR(Quality(truth, cubic).jerk_m_s3, jerk, 1e-6 * jerk);
  }
  // White noise of σ per axis: E|Δ³n| = √20 σ · fps³ · E|N(0, I₃)| (≈ 1.5958).
  uint64_t state = 12345;
  const auto gaussian = [&state] {
    double sum = 0.0;  // Irwin–Hall: 12 uniforms − 6, unit variance
    for (int i = 0; i < 12; ++i) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      sum += static_cast<double>(state >> 11) / 9007199254740992.0;
    }
    return sum - 6.0;
  };
  const std::vector<Eigen::Vector3d> long_truth = Standing(4000);
  std::vector<Eigen::Vector3d> noisy = long_truth;
  for (Eigen::Vector3d& p : noisy) p += 0.003 * Eigen::Vector3d(gaussian(), gaussian(), gaussian());
  const double expected = std::sqrt(20.0) * 0.003 * kFps * kFps * kFps * 1.5958;
  const QualitySums sums = MeasureQuality(SixPointFeet(), kPoints, 4000, kFps, long_truth, noisy);
  EXPECT_NEAR(sums.Summary().jerk_m_s3, expected, 0.02 * expected);
}

// A truth that moves: each point on its own smooth path.
std::vector<Eigen::Vector3d> Swaying(int frames) {
  std::vector<Eigen::Vector3d> p = Standing(frames);
  for (int f = 0; f < frames; ++f) {
    const double t = f / kFps;
    for (int k = 0; k < kPoints; ++k) {
      p[f * kPoints + k] += Eigen::Vector3d(0.3 * std::sin(2.1 * t + k), 0.1 * std::sin(3.3 * t),
                                            0.2 * std::cos(1.3 * t + 0.5 * k));
    }
  }
  return p;
}

TEST(MotionQualityTest, LagIsTheDelayBehindTheTruth) {
  const int frames = 400;
  const std::vector<Eigen::Vector3d> truth = Swaying(frames + 3);
  const auto shifted = [&](double delay) {  // linear interpolation of the truth delay frames ago
    std::vector<Eigen::Vector3d> out;
    for (int f = 3; f < frames + 3; ++f) {
      const int whole = static_cast<int>(std::floor(delay));
      const double part = delay - whole;
      for (int k = 0; k < kPoints; ++k) {
        out.push_back((1 - part) * truth[(f - whole) * kPoints + k] +
                      part * truth[(f - whole - 1) * kPoints + k]);
      }
    }
    return out;
  };
  const std::vector<Eigen::Vector3d> reference = shifted(0.0);
  EXPECT_NEAR(Quality(reference, reference).lag_frames, 0.0, kTol);
  EXPECT_NEAR(Quality(reference, shifted(2.0)).lag_frames, 2.0, 0.02);
  EXPECT_NEAR(Quality(reference, shifted(0.5)).lag_frames, 0.5, 0.1);
  // Ahead of the truth: negative.
  EXPECT_NEAR(Quality(shifted(1.0), reference).lag_frames, -1.0, 0.02);
}

TEST(MotionQualityTest, SpikesAreCountedAgainstEachPointsTruthPercentile) {
  const int frames = 201;  // 199 acceleration samples per point: 1 of them above the p99
  const std::vector<Eigen::Vector3d> truth = Swaying(frames);
  const QualitySums own = MeasureQuality(SixPointFeet(), kPoints, frames, kFps, truth, truth);
  EXPECT_EQ(own.acceleration_samples, kPoints * 199);
  EXPECT_EQ(own.spikes, kPoints * (199 - 198));  // nearest rank: the 198th of 199 values
  // A 5 cm blip of one point in one frame makes its acceleration spike in the three frames it
  // enters (two more or three, as the point's own largest truth acceleration is among them).
  std::vector<Eigen::Vector3d> blip = truth;
  blip[100 * kPoints + 2].x() += 0.05;
  const QualitySums spiked = MeasureQuality(SixPointFeet(), kPoints, frames, kFps, truth, blip);
  EXPECT_GE(spiked.spikes, own.spikes + 2);
  EXPECT_LE(spiked.spikes, own.spikes + 3);
}

TEST(MotionQualityTest, SequencesPoolExactly) {
  const std::vector<Eigen::Vector3d> truth = Standing(50);
  const std::vector<Eigen::Vector3d> sunk =
      Moved(truth, [](int) { return Eigen::Vector3d(0.0, -0.02, 0.0); });
  QualitySums pooled = MeasureQuality(SixPointFeet(), kPoints, 50, kFps, truth, truth);
  pooled.Add(MeasureQuality(SixPointFeet(), kPoints, 50, kFps, truth, sunk));
  const MotionQuality q = pooled.Summary();
  EXPECT_NEAR(q.penetration_mean_cm, 1.0, 1e-9);  // half the frames 2 cm deep
  EXPECT_NEAR(q.penetration_p99_cm, 2.0, 1e-9);
  EXPECT_EQ(pooled.penetration_m.size(), 100u);
}

TEST(MotionQualityTest, WithoutFeetOnlyTheWholeBodyFiguresAreMeasured) {
  const std::vector<Eigen::Vector3d> truth = Swaying(60);
  const QualitySums sums = MeasureQuality(FootPoints{}, kPoints, 60, kFps, truth, truth);
  EXPECT_EQ(sums.contact_samples, 0);
  EXPECT_TRUE(sums.penetration_m.empty());
  EXPECT_GT(sums.jerk_samples, 0);
}

// Through the evaluation's forward kinematics: a standing body whose reconstruction glides and
// sinks at known rates.
TEST(MotionQualityTest, ComputeMetricsMeasuresAGlidingSinkingBody) {
  Motion truth;
  truth.skeleton = MakeDefaultSkeleton();
  truth.fps = kFps;
  const int n = truth.skeleton.num_dofs();
  const int frames = 80;
  std::vector<double> rest = truth.skeleton.RestPose();
  const int tx = *truth.skeleton.FindDof("root.tx");
  const int ty = *truth.skeleton.FindDof("root.ty");
  for (int f = 0; f < frames; ++f) truth.poses.insert(truth.poses.end(), rest.begin(), rest.end());
  std::vector<double> glide = truth.poses;
  for (int f = 0; f < frames; ++f) {
    glide[f * n + tx] += 0.25 * f / kFps;  // 25 cm/s
    glide[f * n + ty] -= 0.012;            // 1.2 cm into the floor
  }
  const Metrics metrics = ComputeMetrics(truth, glide);
  EXPECT_NEAR(metrics.quality.skating_cm_s, 25.0, 1e-6);
  EXPECT_NEAR(metrics.quality.penetration_mean_cm, 1.2, 1e-6);
  EXPECT_NEAR(metrics.quality.penetration_p99_cm, 1.2, 1e-6);
  EXPECT_NEAR(metrics.quality.jerk_m_s3, 0.0, 1e-6);
  EXPECT_NEAR(metrics.truth_quality.skating_cm_s, 0.0, kTol);
  EXPECT_NEAR(metrics.truth_quality.contact_share, 1.0, kTol);
  EXPECT_NEAR(metrics.truth_quality.penetration_p99_cm, 0.0, kTol);
}

}  // namespace
}  // namespace posecast::synth
