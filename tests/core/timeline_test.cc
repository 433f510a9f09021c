#include "posecast/core/timeline.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/resample.h"

namespace posecast {
namespace {

constexpr int64_t kPeriodNs = 25'000'000;  // 40 Hz

class UniformTimelineTest : public ::testing::Test {
 protected:
  UniformTimelineTest() : skeleton_(testing::RandomSkeleton(7, 6)) {}

  // Pose number `i` of a made-up motion.
  std::vector<double> PoseAt(int i) const {
    return testing::RandomPose(skeleton_, 100 + static_cast<uint32_t>(i), 0.8);
  }

  // Feeds pose i at each capture time; returns the index each pose got.
  std::vector<int64_t> Feed(UniformTimeline& timeline, const std::vector<int64_t>& times) {
    std::vector<int64_t> indices;
    for (size_t i = 0; i < times.size(); ++i) {
      const std::vector<double> pose = PoseAt(static_cast<int>(i));
      indices.push_back(timeline.Add(times[i], pose, [&](std::span<const double> frame) {
        out_.emplace_back(frame.begin(), frame.end());
      }));
    }
    return indices;
  }

  Skeleton skeleton_;
  std::vector<std::vector<double>> out_;
};

TEST_F(UniformTimelineTest, AStreamWithoutGapsComesOutAsItWent) {
  UniformTimeline timeline(skeleton_);
  std::vector<int64_t> times;
  for (int i = 0; i < 20; ++i) times.push_back(1'000'000'000 + i * kPeriodNs + (i % 3) * 900'000);
  const std::vector<int64_t> indices = Feed(timeline, times);
  ASSERT_EQ(out_.size(), 20u);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(indices[i], i);
    EXPECT_EQ(out_[i], PoseAt(i)) << "pose " << i;
  }
  EXPECT_EQ(timeline.poses(), 20);
  EXPECT_EQ(timeline.filled(), 0);
  EXPECT_EQ(timeline.breaks(), 0);
  EXPECT_EQ(timeline.skeleton().num_dofs(), skeleton_.num_dofs());
  // The mean capture interval after the first kLearnIntervals.
  EXPECT_DOUBLE_EQ(timeline.frame_time_s(0.5),
                   (times.back() - times[UniformTimeline::kLearnIntervals]) * 1e-9 / 15);
}

TEST_F(UniformTimelineTest, MissingFramesAreFilledByInterpolationBetweenTheirNeighbours) {
  UniformTimeline timeline(skeleton_);
  // Poses 0–5 on time, then one frame missing before pose 6 and three (with 2 ms of jitter)
  // before pose 8.
  const std::vector<int64_t> times = {0,
                                      kPeriodNs,
                                      2 * kPeriodNs,
                                      3 * kPeriodNs,
                                      4 * kPeriodNs,
                                      5 * kPeriodNs,
                                      7 * kPeriodNs,
                                      8 * kPeriodNs,
                                      12 * kPeriodNs + 2'000'000,
                                      13 * kPeriodNs};
  const std::vector<int64_t> indices = Feed(timeline, times);
  EXPECT_THAT(indices, ::testing::ElementsAre(0, 1, 2, 3, 4, 5, 7, 8, 12, 13));
  ASSERT_EQ(out_.size(), 14u);
  EXPECT_EQ(timeline.poses(), 10);
  EXPECT_EQ(timeline.filled(), 4);
  EXPECT_EQ(timeline.frames(), 14);
  for (size_t i = 0; i < indices.size(); ++i) EXPECT_EQ(out_[indices[i]], PoseAt(i));
  std::vector<double> expected(static_cast<size_t>(skeleton_.num_dofs()));
  InterpolatePose(skeleton_, PoseAt(5), PoseAt(6), 0.5, expected);
  EXPECT_EQ(out_[6], expected);
  for (int k = 1; k <= 3; ++k) {
    InterpolatePose(skeleton_, PoseAt(7), PoseAt(8), k / 4.0, expected);
    EXPECT_EQ(out_[8 + k], expected) << "filled frame " << k;
  }
  // Output frames stand one frame time apart: 13 intervals over 13 periods (+2 ms − 2 ms).
  EXPECT_DOUBLE_EQ(timeline.frame_time_s(0.5), 13 * kPeriodNs * 1e-9 / 13);
}

TEST_F(UniformTimelineTest, TheFirstIntervalsSetThePeriodAndAreNotChecked) {
  UniformTimeline timeline(skeleton_);
  // A double interval among the first kLearnIntervals cannot be told from the rate.
  const std::vector<int64_t> times = {
      0, 2 * kPeriodNs, 3 * kPeriodNs, 4 * kPeriodNs, 5 * kPeriodNs, 7 * kPeriodNs};
  static_assert(UniformTimeline::kLearnIntervals == 4);
  Feed(timeline, times);
  EXPECT_EQ(timeline.filled(), 1);  // only the gap after the period is known
  EXPECT_EQ(out_.size(), 7u);
  // The unfilled early gap does not stretch the frame time (7 periods over 6 frame intervals):
  // it is the stream's period, from the checked intervals.
  EXPECT_DOUBLE_EQ(timeline.frame_time_s(0.5), kPeriodNs * 1e-9);
}

TEST_F(UniformTimelineTest, AnObservedCaptureClockFindsTheFirstGapsAndSparsePoses) {
  // The poses of every third frame only (a cold synthesiser superseding the rest), then of
  // every frame.
  std::vector<int64_t> times;
  for (int f = 0; f < 12; f += 3) times.push_back(f * kPeriodNs);
  for (int f = 12; f < 20; ++f) times.push_back(f * kPeriodNs);
  {
    // From the poses alone the first intervals look like the rate: nothing is filled there.
    UniformTimeline timeline(skeleton_);
    Feed(timeline, times);
    EXPECT_EQ(timeline.filled(), 0);
    out_.clear();
  }
  // With the frames' clock observed as the frames arrive (each frame before its pose, as a
  // take sees them): the gap before the pose of frame 3 is known from three clock intervals.
  UniformTimeline timeline(skeleton_);
  std::vector<int64_t> indices;
  size_t next = 0;
  for (int f = 0; f < 20; ++f) {
    timeline.ObserveCapture(f * kPeriodNs);
    timeline.ObserveCapture(f * kPeriodNs);  // not advancing: ignored
    if (next < times.size() && times[next] == f * kPeriodNs) {
      const std::vector<double> pose = PoseAt(static_cast<int>(next));
      indices.push_back(timeline.Add(times[next], pose, [&](std::span<const double> frame) {
        out_.emplace_back(frame.begin(), frame.end());
      }));
      ++next;
    }
  }
  EXPECT_EQ(timeline.filled(), 8);  // two before each of the poses of frames 3, 6, 9 and 12
  EXPECT_EQ(out_.size(), 20u);
  ASSERT_EQ(indices.size(), times.size());
  for (size_t i = 0; i < times.size(); ++i) EXPECT_EQ(indices[i], times[i] / kPeriodNs) << i;
  EXPECT_DOUBLE_EQ(timeline.frame_time_s(0.5), kPeriodNs * 1e-9);
}

TEST_F(UniformTimelineTest, AGapLongerThanTheFillLimitBreaksTheTimelineInsteadOfFillingIt) {
  UniformTimeline timeline(skeleton_, TimelineOptions{.max_fill_s = 1.0});
  std::vector<int64_t> times;
  for (int i = 0; i < 6; ++i) times.push_back(i * kPeriodNs);
  times.push_back(times.back() + 2'000'000'000);  // the stream stopped for 2 s
  times.push_back(times.back() + kPeriodNs);
  times.push_back(times.back() + 3 * kPeriodNs);  // then two frames missing: filled
  Feed(timeline, times);
  EXPECT_EQ(timeline.breaks(), 1);
  EXPECT_EQ(timeline.filled(), 2);
  EXPECT_EQ(out_.size(), 11u);
  // The break counts as one period, so the frame time stays the stream's.
  EXPECT_DOUBLE_EQ(timeline.frame_time_s(0.5), kPeriodNs * 1e-9);
}

TEST_F(UniformTimelineTest, CaptureTimesThatDoNotAdvanceOrAFasterRateAreNeverGaps) {
  UniformTimeline timeline(skeleton_);
  std::vector<int64_t> times;
  for (int i = 0; i < 8; ++i) times.push_back(i * kPeriodNs);
  times.push_back(times.back());                  // repeated
  times.push_back(times.back() - 5'000'000);      // backwards
  times.push_back(times.back() + 2 * kPeriodNs);  // one frame missing (from the last time)
  for (int i = 0; i < 30; ++i) times.push_back(times.back() + kPeriodNs / 3);  // now 120 Hz
  Feed(timeline, times);
  EXPECT_EQ(timeline.filled(), 1);
  EXPECT_EQ(timeline.breaks(), 0);
  EXPECT_EQ(static_cast<int64_t>(out_.size()), timeline.frames());
  EXPECT_EQ(timeline.frame_time_s(0.5) > 0, true);
}

TEST_F(UniformTimelineTest, WithoutTwoPosesTheFrameTimeIsTheFallback) {
  UniformTimeline timeline(skeleton_);
  EXPECT_EQ(timeline.frame_time_s(0.04), 0.04);
  Feed(timeline, {123});
  EXPECT_EQ(timeline.frame_time_s(0.04), 0.04);
  EXPECT_EQ(timeline.frames(), 1);
}

TEST_F(UniformTimelineTest, AddAllocatesNothing) {
  UniformTimeline timeline(skeleton_);
  const std::vector<double> a = PoseAt(0), b = PoseAt(1);
  int64_t emitted = 0;
  const auto count = [&](std::span<const double>) { ++emitted; };
  testing::AllocationScope scope;
  for (int i = 0; i < 200; ++i) {
    const int64_t t = i * kPeriodNs + (i % 10 == 9 ? 3 * kPeriodNs : 0);
    timeline.Add(t, i % 2 ? a : b, count);
  }
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_EQ(emitted, timeline.frames());
  EXPECT_GT(timeline.filled(), 0);
}

}  // namespace
}  // namespace posecast
