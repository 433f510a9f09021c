// Latency samples and their percentiles, for the SDK's per-subscription figures, posecast-sub
// and posecast-bench. Values are whatever unit the caller records (the tools use milliseconds).
//
// Percentiles use the nearest-rank definition: the p-th percentile of n sorted samples is the
// sample at rank ceil(p / 100 * n) (1-based), so it is always a recorded value; p = 0 gives the
// minimum and p = 100 the maximum.
#ifndef POSECAST_CLIENT_LATENCY_STATS_H_
#define POSECAST_CLIENT_LATENCY_STATS_H_

#include <cstddef>
#include <span>
#include <vector>

namespace posecast::client {

struct LatencySummary {
  size_t count = 0;
  double min = 0.0;
  double mean = 0.0;
  double p50 = 0.0;
  double p90 = 0.0;
  double p99 = 0.0;
  double max = 0.0;
};

// Nearest-rank percentile of `sorted` (ascending). Returns 0 for an empty span; p is clamped to
// [0, 100].
double PercentileOfSorted(std::span<const double> sorted, double p);

class LatencyStats {
 public:
  void Add(double value) { samples_.push_back(value); }
  void Merge(const LatencyStats& other);
  void Clear() { samples_.clear(); }

  size_t count() const { return samples_.size(); }
  // In the order they were added.
  const std::vector<double>& samples() const { return samples_; }

  double Percentile(double p) const;
  // All zero when empty.
  LatencySummary Summarize() const;

 private:
  std::vector<double> samples_;
};

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_LATENCY_STATS_H_
