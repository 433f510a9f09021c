// TrackerClock: maps IS-900 tracker time (seconds, float32 on the wire) to host time (seconds on
// the host's steady clock).
//
// The tracker clock is zeroed with `MZ` at setup, then runs at its own rate: host ≈ a + b·t.
// The clock fits a and b by least squares over a sliding window of (tracker time, arrival time)
// pairs, rejecting outliers (late deliveries) whose residual exceeds
// max(min_outlier_s, outlier_sigmas·rms); a run of consecutive outliers means the relation
// changed (e.g. the tracker clock was reset) and restarts the fit. A tracker time that jumps
// back by more than `reset_backwards_s` also restarts it.
//
// float32 precision: after hours the wire timestamp is quantised (its ulp exceeds 1 ms at
// t ≈ 2.3 h). When the ulp of a timestamp exceeds `timestamp_resolution_s`, Update() places
// the sample inside its quantisation interval [t − ulp/2, t + ulp/2] where the host-side mapping
// of its arrival time says it is, instead of trusting the quantised value.
//
// The mapped time includes the mean transport latency (the fit is against arrival times).
// Allocation-free after construction.
#ifndef POSECAST_IS900_CLOCK_H_
#define POSECAST_IS900_CLOCK_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"

namespace posecast::is900 {

struct TrackerClockOptions {
  int window = 1800;                      // samples in the fit (30 s of cycles at 60 Hz)
  int min_samples = 10;                   // before this many, no outlier rejection
  double min_outlier_s = 0.004;           // residuals below this are never outliers
  double outlier_sigmas = 4.0;            // … nor below this many rms residuals
  int reset_after_outliers = 30;          // consecutive outliers that restart the fit
  double reset_backwards_s = 1.0;         // tracker time going back this much restarts the fit
  double timestamp_resolution_s = 0.001;  // wire precision trusted as-is
  absl::Status Validate() const;
};

class TrackerClock {
 public:
  explicit TrackerClock(const TrackerClockOptions& options = {});

  // Adds one observation and returns the host time of this tracker time (the arrival time
  // itself until two samples with distinct tracker times exist).
  double Update(double tracker_time_s, double host_arrival_s);
  // Host time of a tracker time under the current fit (requires fitted()).
  double ToHost(double tracker_time_s) const;
  bool fitted() const { return fitted_; }
  // host = offset + rate·tracker.
  double offset_s() const { return h0_ + a_ - rate_ * t0_; }
  double rate() const { return rate_; }
  double rms_residual_s() const { return rms_; }
  uint64_t samples() const { return samples_; }
  uint64_t outliers() const { return outliers_; }
  uint64_t resets() const { return resets_; }
  // Forget the fit (e.g. after `MZ`).
  void Reset();

 private:
  void Refit();
  void Restart(double t, double h);

  TrackerClockOptions options_;
  std::vector<double> t_;  // ring buffer, relative to (t0_, h0_)
  std::vector<double> h_;
  int count_ = 0;
  int next_ = 0;
  double t0_ = 0, h0_ = 0;
  double a_ = 0, rate_ = 1.0, rms_ = 0;
  bool fitted_ = false;
  bool have_origin_ = false;
  double last_t_ = 0;
  int consecutive_outliers_ = 0;
  uint64_t samples_ = 0, outliers_ = 0, resets_ = 0;
};

}  // namespace posecast::is900

#endif  // POSECAST_IS900_CLOCK_H_
