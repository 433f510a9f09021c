#include "posecast/synth/calibration_recording.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/rotation.h"

namespace posecast::synth {
namespace {

using ::testing::HasSubstr;

constexpr double kRoundTripTol = 1e-8;

std::string Header(int frames) {
  return "posecast-calibration-recording 1\nfps 40\n"
         "sites head torso left_hand right_hand left_ankle right_ankle\nframes " +
         std::to_string(frames) + "\n";
}

std::string FrameLine(double t, const std::string& site0 = "0 1.7 0 1 0 0 0 3") {
  std::string line = std::to_string(t) + " " + site0;
  for (int s = 1; s < kNumSensorSites; ++s) line += "  0 1 0 1 0 0 0 3";
  return line + "\n";
}

struct BadCase {
  std::string name;
  std::string text;
  std::string message;
};

TEST(CalibrationRecordingTest, RejectsMalformedInputWithLineAndExpectation) {
  const std::vector<BadCase> cases = {
      {"empty", "", "rec:1: expected 'posecast-calibration-recording 1'"},
      {"magic", "posecast-recording 1\n", "rec:1: expected 'posecast-calibration-recording 1'"},
      {"version", "posecast-calibration-recording 2\n", "rec:1: expected"},
      {"fps", "posecast-calibration-recording 1\nfps -3\n",
       "rec:2: expected 'fps' followed by a positive frame rate"},
      {"sites count", "posecast-calibration-recording 1\nfps 40\nsites head torso\n",
       "rec:3: expected 'sites' followed by the 6 site names"},
      {"site name",
       "posecast-calibration-recording 1\nfps 40\nsites head torso left_hand right_hand "
       "left_foot right_ankle\n",
       "rec:3: expected site 5 to be 'left_ankle', got 'left_foot'"},
      {"frames", Header(0).substr(0, Header(0).size() - 9) + "frames x\n",
       "rec:4: expected 'frames' followed by a frame count"},
      {"negative frames", Header(-1), "rec:4: expected 'frames' followed by a frame count"},
      {"missing frame", Header(2) + FrameLine(0.0), "rec:6: expected frame 2 of 2"},
      {"short line", Header(1) + "0 1 2 3\n", "rec:5: expected 49 values"},
      {"bad time", Header(1) + FrameLine(0).replace(0, 8, "nan"),
       "rec:5: expected a time in seconds, got 'nan'"},
      {"bad number", Header(1) + FrameLine(0.0, "0 abc 0 1 0 0 0 3"),
       "rec:5: expected a finite number for site 'head', got 'abc'"},
      {"flags", Header(1) + FrameLine(0.0, "0 1 0 1 0 0 0 4"),
       "rec:5: expected validity flags 0-3 for site 'head', got '4'"},
      {"quaternion", Header(1) + FrameLine(0.0, "0 1 0 2 0 0 0 3"),
       "rec:5: expected a unit quaternion for site 'head'"},
      {"time order", Header(2) + FrameLine(0.5) + FrameLine(0.25),
       "rec:6: expected frame times to increase"},
      {"trailing", Header(1) + FrameLine(0.0) + FrameLine(1.0),
       "rec:6: expected the end of the file after 1 frames"},
  };
  for (const BadCase& c : cases) {
    absl::StatusOr<CalibrationRecording> r = ParseCalibrationRecording(c.text, "rec");
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_THAT(r.status().message(), HasSubstr(c.message)) << c.name;
  }
}

TEST(CalibrationRecordingTest, AcceptsCommentsAndCrlf) {
  std::string text = "# a comment\r\n" + Header(1) + FrameLine(0.0);
  absl::StatusOr<CalibrationRecording> r = ParseCalibrationRecording(text, "rec");
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->frames.size(), 1u);
  EXPECT_DOUBLE_EQ(r->frames[0].sites[0].position_m.y(), 1.7);
}

TEST(CalibrationRecordingTest, WriteParseRoundTrip) {
  CalibrationRecording rec;
  rec.fps = 40;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int f = 0; f < 20; ++f) {
    SensorFrame frame;
    frame.time_s = f / 40.0;
    for (int s = 0; s < kNumSensorSites; ++s) {
      frame.sites[s].position_m = Eigen::Vector3d(u(rng), u(rng), u(rng));
      frame.sites[s].orientation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
      frame.sites[s].position_valid = (f + s) % 3 != 0;
      frame.sites[s].orientation_valid = (f + s) % 4 != 0;
    }
    rec.frames.push_back(frame);
  }
  absl::StatusOr<CalibrationRecording> back =
      ParseCalibrationRecording(WriteCalibrationRecording(rec), "rt");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->frames.size(), rec.frames.size());
  for (size_t f = 0; f < rec.frames.size(); ++f) {
    EXPECT_NEAR(back->frames[f].time_s, rec.frames[f].time_s, kRoundTripTol);
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& a = rec.frames[f].sites[s];
      const SiteReading& b = back->frames[f].sites[s];
      EXPECT_THAT(b.position_m, testing::VectorNear(a.position_m, kRoundTripTol));
      EXPECT_THAT(b.orientation, testing::QuaternionNear(a.orientation, kRoundTripTol));
      EXPECT_EQ(b.position_valid, a.position_valid);
      EXPECT_EQ(b.orientation_valid, a.orientation_valid);
    }
  }
}

TEST(RobustAverageTest, PositionIgnoresUltrasonicOutliers) {
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.003);
  const Eigen::Vector3d truth(0.3, 1.2, -0.4);
  std::vector<Eigen::Vector3d> samples;
  for (int i = 0; i < 90; ++i) {
    samples.push_back(truth + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  for (int i = 0; i < 10; ++i) samples.push_back(truth + Eigen::Vector3d(0.1 * i - 0.5, 0.3, 0.2));
  int rejected = 0;
  const Eigen::Vector3d mean = RobustMeanPosition(samples, &rejected);
  EXPECT_THAT(mean, testing::VectorNear(truth, 0.001));
  EXPECT_EQ(rejected, 10);
}

TEST(RobustAverageTest, OrientationMeanHandlesSignFlips) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  std::vector<Eigen::Quaterniond> samples;
  for (int i = 0; i < 10; ++i) {
    Eigen::Quaterniond s =
        q * Eigen::Quaterniond(Eigen::AngleAxisd(0.01 * (i - 4.5), Eigen::Vector3d::UnitX()));
    if (i % 2) s.coeffs() *= -1.0;
    samples.push_back(s);
  }
  EXPECT_THAT(MeanOrientation(samples), testing::QuaternionNear(q, 1e-6));
}

// Sites at fixed spots; site 2 moves between holds. Holds at [0,2), [3,5), [6,8) s.
CalibrationRecording SyntheticStream(double outlier_fraction, bool site3_dead) {
  CalibrationRecording rec;
  rec.fps = 40;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.003);
  std::uniform_real_distribution<double> u(0, 1);
  for (int f = 0; f < 8 * 40; ++f) {
    const double t = f / 40.0;
    const double phase = std::fmod(t, 3.0);
    const int hold = static_cast<int>(t / 3.0);
    double x = hold * 0.5;
    if (phase >= 2.0) x += 0.5 * (0.5 - 0.5 * std::cos(kPi * (phase - 2.0)));
    SensorFrame frame;
    frame.time_s = t;
    for (int s = 0; s < kNumSensorSites; ++s) {
      SiteReading& r = frame.sites[s];
      r.position_m =
          Eigen::Vector3d(s * 0.1, 1.0, 0.0) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      if (s == 2) r.position_m.x() += x;
      r.orientation =
          Eigen::Quaterniond(Eigen::AngleAxisd(s == 2 ? x : 0.0, Eigen::Vector3d::UnitY()));
      if (u(rng) < outlier_fraction) r.position_m += Eigen::Vector3d(0.0, 0.3, 0.2);
      if (site3_dead && s == 3) r.position_valid = r.orientation_valid = false;
    }
    rec.frames.push_back(frame);
  }
  return rec;
}

TEST(DetectHoldsTest, RejectsBadOptions) {
  HoldDetectionOptions options;
  options.window_s = 0;
  EXPECT_FALSE(DetectHolds(SyntheticStream(0, false), options).ok());
  CalibrationRecording rec;
  rec.fps = 0;
  EXPECT_FALSE(DetectHolds(rec).ok());
}

TEST(DetectHoldsTest, FindsEachHoldDespiteOutliersAndADeadSensor) {
  absl::StatusOr<std::vector<HeldStretch>> holds = DetectHolds(SyntheticStream(0.05, true));
  ASSERT_TRUE(holds.ok()) << holds.status();
  ASSERT_EQ(holds->size(), 3u);
  int outliers = 0;
  for (int h = 0; h < 3; ++h) {
    const HeldStretch& hold = (*holds)[h];
    EXPECT_GE(hold.start_s, 3.0 * h - 0.01);
    EXPECT_LE(hold.end_s, 3.0 * h + 2.0 + 0.3);
    EXPECT_GE(hold.end_s - hold.start_s, 1.0);
    const SiteReading& moving = hold.average.sites[2];
    ASSERT_TRUE(moving.position_valid);
    EXPECT_THAT(moving.position_m,
                testing::VectorNear(Eigen::Vector3d(0.2 + 0.5 * h, 1.0, 0.0), 0.003));
    EXPECT_NEAR(GeodesicAngle(moving.orientation, Eigen::Quaterniond(Eigen::AngleAxisd(
                                                      0.5 * h, Eigen::Vector3d::UnitY()))),
                0.0, 1e-3);
    EXPECT_FALSE(hold.average.sites[3].position_valid);
    EXPECT_FALSE(hold.average.sites[3].orientation_valid);
    for (int s = 0; s < kNumSensorSites; ++s) outliers += hold.position_outliers[s];
  }
  EXPECT_GT(outliers, 0);
}

TEST(DetectHoldsTest, ContinuousMotionHasNoHold) {
  CalibrationRecording rec = SyntheticStream(0, false);
  for (size_t f = 0; f < rec.frames.size(); ++f) {
    for (SiteReading& r : rec.frames[f].sites) r.position_m.z() += 0.3 * f / 40.0;
  }
  absl::StatusOr<std::vector<HeldStretch>> holds = DetectHolds(rec);
  ASSERT_TRUE(holds.ok());
  EXPECT_TRUE(holds->empty());
}

}  // namespace
}  // namespace posecast::synth
