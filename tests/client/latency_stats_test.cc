#include "posecast/client/latency_stats.h"

#include <gtest/gtest.h>

#include <vector>

namespace posecast::client {
namespace {

TEST(LatencyStatsTest, EmptyGivesZeros) {
  LatencyStats s;
  const LatencySummary sum = s.Summarize();
  EXPECT_EQ(sum.count, 0u);
  EXPECT_EQ(sum.p50, 0.0);
  EXPECT_EQ(sum.max, 0.0);
  EXPECT_EQ(s.Percentile(99), 0.0);
  EXPECT_EQ(PercentileOfSorted({}, 50), 0.0);
}

TEST(LatencyStatsTest, SingleSampleIsEveryPercentile) {
  LatencyStats s;
  s.Add(3.5);
  const LatencySummary sum = s.Summarize();
  EXPECT_EQ(sum.count, 1u);
  EXPECT_EQ(sum.min, 3.5);
  EXPECT_EQ(sum.p50, 3.5);
  EXPECT_EQ(sum.p99, 3.5);
  EXPECT_EQ(sum.max, 3.5);
  EXPECT_EQ(sum.mean, 3.5);
}

TEST(LatencyStatsTest, NearestRankOnOneToHundred) {
  LatencyStats s;
  // Added in reverse so that sorting matters.
  for (int v = 100; v >= 1; --v) s.Add(v);
  const LatencySummary sum = s.Summarize();
  EXPECT_EQ(sum.count, 100u);
  EXPECT_EQ(sum.min, 1.0);
  EXPECT_EQ(sum.p50, 50.0);
  EXPECT_EQ(sum.p90, 90.0);
  EXPECT_EQ(sum.p99, 99.0);
  EXPECT_EQ(sum.max, 100.0);
  EXPECT_DOUBLE_EQ(sum.mean, 50.5);
  EXPECT_EQ(s.Percentile(0), 1.0);
  EXPECT_EQ(s.Percentile(100), 100.0);
  EXPECT_EQ(s.Percentile(0.5), 1.0);     // rank ceil(0.5) = 1
  EXPECT_EQ(s.Percentile(99.5), 100.0);  // rank ceil(99.5) = 100
}

TEST(LatencyStatsTest, NearestRankOnSmallCounts) {
  const std::vector<double> sorted = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(PercentileOfSorted(sorted, 50), 5.0);  // rank 5
  EXPECT_EQ(PercentileOfSorted(sorted, 51), 6.0);  // rank ceil(5.1) = 6
  EXPECT_EQ(PercentileOfSorted(sorted, 90), 9.0);
  EXPECT_EQ(PercentileOfSorted(sorted, 99), 10.0);  // rank ceil(9.9) = 10
}

TEST(LatencyStatsTest, PercentileIsClampedToTheRange) {
  const std::vector<double> sorted = {2, 4, 8};
  EXPECT_EQ(PercentileOfSorted(sorted, -10), 2.0);
  EXPECT_EQ(PercentileOfSorted(sorted, 250), 8.0);
}

TEST(LatencyStatsTest, OneOutlierDominatesOnlyTheTail) {
  LatencyStats s;
  for (int i = 0; i < 99; ++i) s.Add(1.0);
  s.Add(50.0);
  const LatencySummary sum = s.Summarize();
  EXPECT_EQ(sum.p50, 1.0);
  EXPECT_EQ(sum.p99, 1.0);  // rank 99 of 100
  EXPECT_EQ(sum.max, 50.0);
}

TEST(LatencyStatsTest, MergeAndClear) {
  LatencyStats a, b;
  a.Add(1);
  a.Add(2);
  b.Add(10);
  a.Merge(b);
  EXPECT_EQ(a.count(), 3u);
  EXPECT_EQ(a.Summarize().max, 10.0);
  EXPECT_EQ(a.samples(), (std::vector<double>{1, 2, 10}));
  a.Clear();
  EXPECT_EQ(a.count(), 0u);
}

}  // namespace
}  // namespace posecast::client
