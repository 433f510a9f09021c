// The simulate source against the motion's sensor model, noise options and motion loading.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "posecast/agent/simulate.h"
#include "posecast/core/procedural.h"
#include "posecast/core/resample.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using ::testing::HasSubstr;

constexpr double kExact = 1e-12;

SimulateOptions Fast(double rate_hz, const std::string& noise = "none") {
  SimulateOptions options;
  options.rate_hz = rate_hz;
  options.realtime = false;
  options.signals = *ParseNoiseSpec(noise);
  return options;
}

TEST(SimulateTest, NoiselessFramesAreTheSensorModelOfTheResampledMotion) {
  auto motion = LoadAgentMotion("");
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->name, "builtin:walk");
  auto source = SimulateSource::Create(*motion, Fast(60.0));
  ASSERT_TRUE(source.ok()) << source.status();
  auto expected_motion = Resample(*motion, 60.0);
  ASSERT_TRUE(expected_motion.ok());
  auto layout = SensorLayout::DefaultFor(expected_motion->skeleton);
  ASSERT_TRUE(layout.ok());
  SensorModelWorkspace workspace(expected_motion->skeleton);
  SensorFrame predicted;
  TrackedFrame frame;
  int64_t first_t = 0;
  for (int f = 0; f < expected_motion->num_frames(); ++f) {
    auto r = (*source)->Next(milliseconds(100), &frame);
    ASSERT_TRUE(r.ok());
    ASSERT_EQ(*r, ReadResult::kFrame) << f;
    ASSERT_TRUE(PredictSites(expected_motion->skeleton, *layout, expected_motion->frame(f),
                             &workspace, &predicted));
    if (f == 0) first_t = frame.t_capture_ns;
    EXPECT_EQ(frame.t_capture_ns - first_t, std::llround(f / 60.0 * 1e9));
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_TRUE(frame.sites[s].position_m.isApprox(predicted.sites[s].position_m, kExact));
      EXPECT_NEAR(frame.sites[s].orientation.angularDistance(predicted.sites[s].orientation), 0.0,
                  1e-7);
      EXPECT_TRUE(frame.sites[s].position_valid);
      EXPECT_EQ(frame.status[s], TrackerStatus::kOk);
    }
  }
  auto end = (*source)->Next(milliseconds(100), &frame);
  ASSERT_TRUE(end.ok());
  EXPECT_EQ(*end, ReadResult::kEnd);
}

TEST(SimulateTest, NoiseIsCoresSignalModelAndDropoutsAreNotTracking) {
  auto motion = LoadAgentMotion("builtin:run");
  ASSERT_TRUE(motion.ok()) << motion.status();
  auto resampled = Resample(*motion, 40.0);
  ASSERT_TRUE(resampled.ok());
  const std::string noise = "pos=0.01,ori=1,outliers=0.05,dropouts=0.1,dropout_frames=3,seed=9";
  auto options = ParseNoiseSpec(noise);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->position_noise_m, 0.01);
  EXPECT_EQ(options->seed, 9u);
  auto layout = SensorLayout::DefaultFor(resampled->skeleton);
  auto expected = SynthesizeSignals(*resampled, *layout, *options);
  ASSERT_TRUE(expected.ok());
  auto source = SimulateSource::Create(*motion, Fast(40.0, noise));
  ASSERT_TRUE(source.ok());
  TrackedFrame frame;
  int not_tracking = 0;
  for (const SensorFrame& want : *expected) {
    ASSERT_EQ(*(*source)->Next(milliseconds(100), &frame), ReadResult::kFrame);
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_EQ(frame.sites[s].position_m, want.sites[s].position_m);
      EXPECT_EQ(frame.sites[s].position_valid, want.sites[s].position_valid);
      if (!want.sites[s].position_valid && !want.sites[s].orientation_valid) {
        EXPECT_EQ(frame.status[s], TrackerStatus::kNotTracking);
        ++not_tracking;
      }
    }
  }
  EXPECT_GT(not_tracking, 0);
}

TEST(SimulateTest, LoopStartsAgainWithTheNextSeedAndContinuousTimestamps) {
  auto motion = LoadAgentMotion("builtin:boxing");
  ASSERT_TRUE(motion.ok());
  SimulateOptions options = Fast(40.0, "pos=0.003,seed=4");
  options.loop = true;
  auto source = SimulateSource::Create(*motion, options);
  ASSERT_TRUE(source.ok());
  const std::vector<SensorFrame> first_pass = (*source)->pass_frames();
  const size_t n = first_pass.size();
  TrackedFrame frame;
  int64_t t0 = 0;
  for (size_t i = 0; i < n + 5; ++i) {
    ASSERT_EQ(*(*source)->Next(milliseconds(100), &frame), ReadResult::kFrame) << i;
    if (i == 0) t0 = frame.t_capture_ns;
    EXPECT_EQ(frame.t_capture_ns - t0, std::llround(i / 40.0 * 1e9));
    if (i == n) {
      // Same pose, different noise sample: close to but not equal to the first pass's frame 0.
      const Eigen::Vector3d d = frame.sites[0].position_m - first_pass[0].sites[0].position_m;
      EXPECT_GT(d.norm(), 0.0);
      EXPECT_LT(d.norm(), 0.05);
    }
  }
  EXPECT_EQ((*source)->counters().at("passes"), 2u);
}

TEST(SimulateTest, RealtimePacingReturnsTimeoutsWhenTheNextFrameIsNotDue) {
  auto motion = LoadAgentMotion("");
  ASSERT_TRUE(motion.ok());
  SimulateOptions options = Fast(2.0);  // one frame every 500 ms
  options.realtime = true;
  auto source = SimulateSource::Create(*motion, options);
  ASSERT_TRUE(source.ok());
  TrackedFrame frame;
  EXPECT_EQ(*(*source)->Next(milliseconds(50), &frame), ReadResult::kFrame);  // due at once
  EXPECT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kTimeout);
}

TEST(SimulateTest, BadOptionsAndMotionsAreClearErrors) {
  auto motion = LoadAgentMotion("");
  ASSERT_TRUE(motion.ok());
  EXPECT_THAT(SimulateSource::Create(*motion, Fast(0.0)).status().message(),
              HasSubstr("rate must be in (0, 1000] Hz, got 0"));
  EXPECT_THAT(ParseNoiseSpec("pos=abc").status().message(),
              HasSubstr("--noise: pos: expected a number, got 'abc'"));
  EXPECT_THAT(ParseNoiseSpec("wobble=1").status().message(), HasSubstr("unknown key 'wobble'"));
  EXPECT_THAT(ParseNoiseSpec("pos").status().message(), HasSubstr("expected key=value"));
  SimulateOptions negative = Fast(40.0);
  negative.signals.position_noise_m = -1;
  EXPECT_FALSE(SimulateSource::Create(*motion, negative).ok());
  EXPECT_THAT(LoadAgentMotion("builtin:dance").status().message(),
              HasSubstr("no such procedural motion (expected walk, run"));
  EXPECT_THAT(LoadAgentMotion("/no/such.bvh").status().message(), HasSubstr("no such file"));
  const std::string tiny_amc = std::string(POSECAST_TEST_DATA) + "/acclaim/tiny.amc";
  auto tiny = LoadAgentMotion(tiny_amc);
  ASSERT_TRUE(tiny.ok()) << tiny.status();  // tiny.asf sits next to it
  // Not a CMU-topology skeleton: no default sensor joints.
  EXPECT_THAT(SimulateSource::Create(*tiny, Fast(40.0)).status().message(),
              HasSubstr("no default sensor layout"));
}

TEST(SimulateTest, DatabaseSequenceAndCmuAmcLoad) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("posecast_agent_sim_" + std::to_string(getpid()) + ".pcdb"))
                               .string();
  ProceduralOptions small;
  small.variations_per_behaviour = 1;
  small.seconds_per_sequence = 2.0;
  auto builder = DefaultDatabaseBuilder(small);
  ASSERT_TRUE(builder.ok()) << builder.status();
  ASSERT_TRUE(builder->WriteFile(path).ok());
  auto db = MotionDatabase::Open(path);
  ASSERT_TRUE(db.ok()) << db.status();
  const std::string name = db->sequence(0).name;
  auto from_db = LoadAgentMotion(path + ":" + name);
  ASSERT_TRUE(from_db.ok()) << from_db.status();
  EXPECT_EQ(from_db->num_frames(), static_cast<int>(db->sequence(0).num_frames));
  EXPECT_THAT(LoadAgentMotion(path + ":nope").status().message(),
              HasSubstr("no sequence named 'nope'"));
  std::filesystem::remove(path);

  const std::string amc = std::string(POSECAST_SHARED_DATA) + "/cmu/subjects/02/02_01.amc.gz";
  if (!std::filesystem::exists(amc)) GTEST_SKIP() << "CMU corpus absent: " << amc;
  auto cmu = LoadAgentMotion(amc);
  ASSERT_TRUE(cmu.ok()) << cmu.status();
  auto source = SimulateSource::Create(*cmu, Fast(40.0));
  ASSERT_TRUE(source.ok()) << source.status();
  EXPECT_NEAR((*source)->motion().num_frames(), cmu->num_frames() / 3.0, 1.0);
}

}  // namespace
}  // namespace posecast::agent
