#include "posecast/client/backoff.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <limits>

namespace posecast::client {
namespace {

using std::chrono::milliseconds;
using ::testing::HasSubstr;

TEST(BackoffOptionsTest, RejectsNonPositiveInitialDelay) {
  BackoffOptions o;
  o.initial_delay = milliseconds(0);
  EXPECT_THAT(o.Validate().message(), HasSubstr("initial_delay must be > 0 ms, got 0"));
}

TEST(BackoffOptionsTest, RejectsMaxBelowInitial) {
  BackoffOptions o;
  o.initial_delay = milliseconds(200);
  o.max_delay = milliseconds(100);
  EXPECT_THAT(o.Validate().message(),
              HasSubstr("max_delay (100 ms) must be >= initial_delay (200 ms)"));
}

TEST(BackoffOptionsTest, RejectsMultiplierBelowOneOrNotFinite) {
  BackoffOptions o;
  o.multiplier = 0.5;
  EXPECT_THAT(o.Validate().message(), HasSubstr("multiplier must be finite and >= 1, got 0.5"));
  o.multiplier = std::numeric_limits<double>::infinity();
  EXPECT_THAT(o.Validate().message(), HasSubstr("multiplier must be finite"));
  o.multiplier = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(o.Validate().message(), HasSubstr("multiplier must be finite"));
}

TEST(BackoffOptionsTest, RejectsJitterOutsideUnitInterval) {
  BackoffOptions o;
  o.jitter = -0.1;
  EXPECT_THAT(o.Validate().message(), HasSubstr("jitter must be in [0, 1], got -0.1"));
  o.jitter = 1.5;
  EXPECT_THAT(o.Validate().message(), HasSubstr("jitter must be in [0, 1], got 1.5"));
  o.jitter = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.Validate().ok());
}

TEST(BackoffOptionsTest, DefaultsAreValid) { EXPECT_TRUE(BackoffOptions().Validate().ok()); }

TEST(BackoffTest, NominalScheduleDoublesUpToTheCap) {
  BackoffOptions o;
  o.initial_delay = milliseconds(100);
  o.max_delay = milliseconds(1000);
  o.multiplier = 2.0;
  Backoff b(o);
  EXPECT_EQ(b.NominalDelay(0), milliseconds(100));
  EXPECT_EQ(b.NominalDelay(1), milliseconds(200));
  EXPECT_EQ(b.NominalDelay(2), milliseconds(400));
  EXPECT_EQ(b.NominalDelay(3), milliseconds(800));
  EXPECT_EQ(b.NominalDelay(4), milliseconds(1000));
  EXPECT_EQ(b.NominalDelay(1000000), milliseconds(1000));  // no overflow
}

TEST(BackoffTest, WithoutJitterDelaysAreTheNominalSchedule) {
  BackoffOptions o;
  o.initial_delay = milliseconds(50);
  o.max_delay = milliseconds(300);
  o.multiplier = 3.0;
  o.jitter = 0.0;
  o.seed = 7;
  Backoff b(o);
  EXPECT_EQ(b.NextDelay(), milliseconds(50));
  EXPECT_EQ(b.NextDelay(), milliseconds(150));
  EXPECT_EQ(b.NextDelay(), milliseconds(300));
  EXPECT_EQ(b.NextDelay(), milliseconds(300));
  EXPECT_EQ(b.attempt(), 4);
}

TEST(BackoffTest, JitteredDelaysStayWithinTheBandAndVary) {
  BackoffOptions o;
  o.initial_delay = milliseconds(1000);
  o.max_delay = milliseconds(1000);
  o.jitter = 0.25;
  o.seed = 42;
  Backoff b(o);
  int64_t lo = 1 << 30, hi = 0;
  for (int i = 0; i < 500; ++i) {
    const int64_t d = b.NextDelay().count();
    // Upper side is clamped by max_delay, so the band is [750, 1000].
    ASSERT_GE(d, 750);
    ASSERT_LE(d, 1000);
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  EXPECT_LT(lo, 800);  // the draws spread over the band rather than sticking to one value
  EXPECT_GT(hi, 950);
}

TEST(BackoffTest, JitterBandAroundNominalBelowTheCap) {
  BackoffOptions o;
  o.initial_delay = milliseconds(100);
  o.max_delay = milliseconds(100000);
  o.jitter = 0.5;
  o.seed = 3;
  Backoff b(o);
  for (int attempt = 0; attempt < 10; ++attempt) {
    const double nominal = static_cast<double>(b.NominalDelay(attempt).count());
    const double d = static_cast<double>(b.NextDelay().count());
    EXPECT_GE(d, nominal * 0.5 - 1) << "attempt " << attempt;
    EXPECT_LE(d, nominal * 1.5 + 1) << "attempt " << attempt;
  }
}

TEST(BackoffTest, SameSeedSameSchedule) {
  BackoffOptions o;
  o.seed = 99;
  Backoff a(o), b(o);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(a.NextDelay(), b.NextDelay());
  BackoffOptions other = o;
  other.seed = 100;
  Backoff c(other), d(o);
  int differences = 0;
  for (int i = 0; i < 20; ++i) differences += c.NextDelay() != d.NextDelay();
  EXPECT_GT(differences, 0);
}

TEST(BackoffTest, ResetStartsOverAtTheInitialDelay) {
  BackoffOptions o;
  o.jitter = 0.0;
  Backoff b(o);
  b.NextDelay();
  b.NextDelay();
  b.NextDelay();
  b.Reset();
  EXPECT_EQ(b.attempt(), 0);
  EXPECT_EQ(b.NextDelay(), o.initial_delay);
}

}  // namespace
}  // namespace posecast::client
