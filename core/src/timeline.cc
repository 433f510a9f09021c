#include "posecast/core/timeline.h"

#include <algorithm>
#include <cmath>

#include "posecast/core/resample.h"

namespace posecast {

UniformTimeline::UniformTimeline(Skeleton skeleton, TimelineOptions options)
    : skeleton_(std::move(skeleton)),
      max_fill_ns_(static_cast<int64_t>(std::max(0.0, options.max_fill_s) * 1e9)),
      previous_(static_cast<size_t>(skeleton_.num_dofs()), 0.0),
      scratch_(static_cast<size_t>(skeleton_.num_dofs()), 0.0) {}

int64_t UniformTimeline::Period() const {
  const int n = intervals_seen_;
  if (n < (clock_observed_ ? kLearnClockIntervals : kLearnIntervals)) return 0;
  std::array<int64_t, kWindow> sorted = intervals_;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.begin() + n);
  return sorted[static_cast<size_t>(n / 2)];
}

int64_t UniformTimeline::Add(int64_t capture_ns, std::span<const double> pose, Emit emit) {
  if (poses_ > 0) {
    const int64_t interval = capture_ns - last_ns_;
    int64_t missing = 0;
    bool broken = false;
    const int64_t period = Period();
    if (interval > 0 && period > 0) {
      const int64_t intervals = std::llround(static_cast<double>(interval) / period);
      if (intervals >= 2) {
        broken = interval > max_fill_ns_;
        if (!broken) missing = intervals - 1;
      }
    }
    for (int64_t i = 1; i <= missing; ++i) {
      InterpolatePose(skeleton_, previous_, pose, static_cast<double>(i) / (missing + 1), scratch_);
      emit(scratch_);
    }
    filled_ += missing;
    const int64_t elapsed = broken ? period : std::max<int64_t>(interval, 0);
    const int64_t slots = broken ? 1 : missing + 1;
    breaks_ += broken ? 1 : 0;
    elapsed_ns_ += elapsed;
    slots_ += slots;
    if (period > 0) {
      checked_elapsed_ns_ += elapsed;
      checked_slots_ += slots;
    }
    if (interval > 0 && !clock_observed_) PushInterval(interval);
  }
  emit(pose);
  std::copy(pose.begin(), pose.end(), previous_.begin());
  last_ns_ = capture_ns;
  ++poses_;
  return frames() - 1;
}

void UniformTimeline::PushInterval(int64_t interval_ns) {
  intervals_[static_cast<size_t>(next_interval_)] = interval_ns;
  next_interval_ = (next_interval_ + 1) % kWindow;
  intervals_seen_ = std::min(intervals_seen_ + 1, kWindow);
}

void UniformTimeline::ObserveCapture(int64_t capture_ns) {
  if (!clock_observed_) {
    clock_observed_ = true;  // the poses' intervals learnt so far give way to the clock's
    intervals_seen_ = 0;
    next_interval_ = 0;
    last_observed_ns_ = capture_ns;
    return;
  }
  if (capture_ns <= last_observed_ns_) return;
  PushInterval(capture_ns - last_observed_ns_);
  last_observed_ns_ = capture_ns;
}

double UniformTimeline::frame_time_s(double fallback_s) const {
  if (checked_slots_ > 0 && checked_elapsed_ns_ > 0) {
    return static_cast<double>(checked_elapsed_ns_) * 1e-9 / static_cast<double>(checked_slots_);
  }
  if (slots_ == 0 || elapsed_ns_ <= 0) return fallback_s;
  return static_cast<double>(elapsed_ns_) * 1e-9 / static_cast<double>(slots_);
}

}  // namespace posecast
