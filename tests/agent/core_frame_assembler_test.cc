// Per-station samples → six-site frames.
#include <gtest/gtest.h>

#include "posecast/core/frame_assembler.h"

namespace posecast::agent {
namespace {

StationSample Sample(int station, int64_t t_ns, double x) {
  StationSample s;
  s.station = station;
  s.t_ns = t_ns;
  s.reading.position_m = Eigen::Vector3d(x, 0, 0);
  s.status = TrackerStatus::kOk;
  return s;
}

TEST(FrameAssemblerTest, EmitsAsSoonAsEveryMappedStationReported) {
  FrameAssembler assembler(StationMap::Default());
  TrackedFrame frame;
  for (int station = 1; station <= 5; ++station) {
    EXPECT_FALSE(assembler.Add(Sample(station, 1000 + station, station), &frame));
  }
  ASSERT_TRUE(assembler.Add(Sample(6, 1006, 6), &frame));
  EXPECT_EQ(frame.t_capture_ns, 1001);  // the earliest sample
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_EQ(frame.sites[s].position_m.x(), s + 1);
    EXPECT_EQ(frame.status[s], TrackerStatus::kOk);
  }
  EXPECT_EQ(assembler.counters().frames, 1u);
  EXPECT_EQ(assembler.counters().incomplete_frames, 0u);
}

TEST(FrameAssemblerTest, ASilentStationYieldsFramesWithThatSiteDisconnected) {
  FrameAssembler assembler(StationMap::Default());
  TrackedFrame frame;
  int frames = 0;
  for (int cycle = 0; cycle < 3; ++cycle) {
    for (int station : {1, 2, 3, 5, 6}) {  // station 4 (right hand) is silent
      if (assembler.Add(Sample(station, cycle * 100 + station, cycle), &frame)) {
        ++frames;
        EXPECT_FALSE(frame.site(SensorSite::kRightHand).position_valid);
        EXPECT_FALSE(frame.site(SensorSite::kRightHand).orientation_valid);
        EXPECT_EQ(frame.status[3], TrackerStatus::kDisconnected);
        EXPECT_EQ(frame.site(SensorSite::kHead).position_m.x(), frames - 1);
        EXPECT_EQ(ValidSites(frame), 5);
      }
    }
  }
  EXPECT_EQ(frames, 2);  // the third cycle is emitted by the next repeat or a Flush
  ASSERT_TRUE(assembler.Flush(&frame));
  EXPECT_EQ(frame.site(SensorSite::kHead).position_m.x(), 2);
  EXPECT_FALSE(assembler.Flush(&frame));
  EXPECT_EQ(assembler.counters().incomplete_frames, 3u);
}

TEST(FrameAssemblerTest, UnmappedStationsAreCountedAndIgnored) {
  auto map = StationMap::Parse("1 head\n2 torso\n", "m");
  ASSERT_TRUE(map.ok());
  FrameAssembler assembler(*map);
  EXPECT_EQ(assembler.mapped_stations(), 2);
  TrackedFrame frame;
  EXPECT_FALSE(assembler.Add(Sample(7, 1, 0), &frame));
  EXPECT_FALSE(assembler.Add(Sample(1, 2, 0), &frame));
  ASSERT_TRUE(assembler.Add(Sample(2, 3, 0), &frame));
  EXPECT_EQ(assembler.counters().unmapped_samples, 1u);
  EXPECT_EQ(frame.status[static_cast<int>(SensorSite::kLeftHand)], TrackerStatus::kDisconnected);
  EXPECT_EQ(assembler.counters().incomplete_frames, 0u);  // every mapped station reported
}

}  // namespace
}  // namespace posecast::agent
