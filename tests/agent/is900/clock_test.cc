#include "posecast/is900/clock.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace posecast::is900 {
namespace {

constexpr double kRate = 1.0 + 50e-6;  // tracker clock 50 ppm slow against the host
constexpr double kOffsetS = 1234.5;
constexpr double kMeanLatencyS = 0.002;
constexpr double kMapTolS = 0.0003;

TEST(TrackerClockTest, RecoversOffsetAndDriftDespiteJitterAndLateOutliers) {
  TrackerClock clock;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> latency(0.001, 0.003);
  std::uniform_real_distribution<double> spike(0.02, 0.08);
  std::uniform_real_distribution<double> u01(0, 1);
  int spikes = 0;
  double worst = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = 0.5 + k / 60.0;
    double h = kOffsetS + kRate * t + latency(rng);
    if (u01(rng) < 0.05) {
      h += spike(rng);
      ++spikes;
    }
    const double mapped = clock.Update(t, h);
    if (k > 200) worst = std::max(worst, std::abs(mapped - (kOffsetS + kRate * t + kMeanLatencyS)));
  }
  ASSERT_TRUE(clock.fitted());
  EXPECT_NEAR(clock.rate(), kRate, 5e-6);  // ±5 ppm from 30 s of 1 ms jitter
  EXPECT_NEAR(clock.ToHost(50.0), kOffsetS + kRate * 50.0 + kMeanLatencyS, kMapTolS);
  EXPECT_NEAR(clock.offset_s(), kOffsetS + kMeanLatencyS, 0.01);
  EXPECT_LT(worst, 2 * kMapTolS);
  // Nearly every late delivery is rejected (the few early ones are inside the fit's limit).
  EXPECT_GE(clock.outliers(), uint64_t(spikes * 0.9));
  EXPECT_LE(clock.outliers(), uint64_t(spikes));
  EXPECT_EQ(clock.resets(), 0u);
}

TEST(TrackerClockTest, RestartsWhenTheTrackerClockIsReset) {
  TrackerClock clock;
  for (int k = 0; k < 100; ++k) clock.Update(100.0 + k / 60.0, 10.0 + k / 60.0);
  EXPECT_NEAR(clock.ToHost(101.0), 11.0, 1e-9);
  // MZ on the tracker: its time restarts at 0 while the host goes on.
  for (int k = 0; k < 100; ++k) clock.Update(k / 60.0, 20.0 + k / 60.0);
  EXPECT_EQ(clock.resets(), 1u);
  EXPECT_NEAR(clock.ToHost(1.0), 21.0, 1e-9);
}

TEST(TrackerClockTest, RestartsAfterARunOfOutliers) {
  TrackerClockOptions options;
  options.reset_after_outliers = 10;
  TrackerClock clock(options);
  for (int k = 0; k < 100; ++k) clock.Update(k / 60.0, 5.0 + k / 60.0);
  // The host clock steps by 0.5 s (e.g. the link was re-opened behind a buffering bridge).
  for (int k = 100; k < 200; ++k) clock.Update(k / 60.0, 5.5 + k / 60.0);
  EXPECT_EQ(clock.resets(), 1u);
  EXPECT_NEAR(clock.ToHost(3.0), 8.5, 1e-6);
}

// After ~19 h a float32 timestamp has an ulp of ~7.8 ms; the host-side placement inside the
// quantisation interval keeps the mapping near the arrival jitter.
TEST(TrackerClockTest, QuantisedTimestampsArePlacedByArrivalTime) {
  TrackerClock clock;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> latency(0.0015, 0.0025);
  double err_mapped = 0, err_naive = 0;
  int n = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = 70000.0 + k / 60.0;
    const double wire = double(float(t));
    const double h = kOffsetS + kRate * t + latency(rng);
    const double mapped = clock.Update(wire, h);
    if (k > 600) {
      const double truth = kOffsetS + kRate * t + kMeanLatencyS;
      err_mapped += std::abs(mapped - truth);
      err_naive += std::abs(clock.ToHost(wire) - truth);
      ++n;
    }
  }
  err_mapped /= n;
  err_naive /= n;
  EXPECT_GT(err_naive, 0.0015);  // quantisation really hurts the naive mapping
  EXPECT_LT(err_mapped, 0.0006);
  EXPECT_LT(err_mapped, err_naive / 3);
}

TEST(TrackerClockTest, UnfittedClockReturnsArrivalAndValidates) {
  TrackerClock clock;
  EXPECT_EQ(clock.Update(1.0, 7.0), 7.0);
  EXPECT_FALSE(clock.fitted());
  EXPECT_EQ(clock.Update(NAN, 8.0), 8.0);
  TrackerClockOptions bad;
  bad.window = 1;
  EXPECT_FALSE(bad.Validate().ok());
  bad = {};
  bad.min_outlier_s = 0;
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_TRUE(TrackerClockOptions{}.Validate().ok());
}

}  // namespace
}  // namespace posecast::is900
