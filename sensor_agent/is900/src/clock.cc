#include "posecast/is900/clock.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "posecast/core/str_cat.h"

namespace posecast::is900 {

absl::Status TrackerClockOptions::Validate() const {
  if (window < 2)
    return absl::InvalidArgumentError(StrCat("tracker clock: window ", window, " < 2"));
  if (min_samples < 2 || min_samples > window) {
    return absl::InvalidArgumentError(
        StrCat("tracker clock: min_samples ", min_samples, " not in 2..window"));
  }
  if (!(min_outlier_s > 0) || !(outlier_sigmas > 0) || reset_after_outliers < 1 ||
      !(reset_backwards_s > 0) || !(timestamp_resolution_s > 0)) {
    return absl::InvalidArgumentError(
        "tracker clock: thresholds must be positive (min_outlier_s, outlier_sigmas, "
        "reset_after_outliers, reset_backwards_s, timestamp_resolution_s)");
  }
  return absl::OkStatus();
}

TrackerClock::TrackerClock(const TrackerClockOptions& options)
    : options_(options),
      t_(size_t(std::max(2, options.window))),
      h_(size_t(std::max(2, options.window))) {}

void TrackerClock::Reset() {
  count_ = 0;
  next_ = 0;
  fitted_ = false;
  have_origin_ = false;
  a_ = 0;
  rate_ = 1.0;
  rms_ = 0;
  consecutive_outliers_ = 0;
}

void TrackerClock::Restart(double t, double h) {
  Reset();
  ++resets_;
  t0_ = t;
  h0_ = h;
  have_origin_ = true;
}

void TrackerClock::Refit() {
  const int n = count_;
  double st = 0, sh = 0;
  for (int i = 0; i < n; ++i) {
    st += t_[size_t(i)];
    sh += h_[size_t(i)];
  }
  const double mt = st / n, mh = sh / n;
  double stt = 0, sth = 0;
  for (int i = 0; i < n; ++i) {
    const double dt = t_[size_t(i)] - mt;
    stt += dt * dt;
    sth += dt * (h_[size_t(i)] - mh);
  }
  if (stt <= 1e-12) {
    fitted_ = false;
    return;
  }
  rate_ = sth / stt;
  a_ = mh - rate_ * mt;
  double ss = 0;
  for (int i = 0; i < n; ++i) {
    const double r = h_[size_t(i)] - (a_ + rate_ * t_[size_t(i)]);
    ss += r * r;
  }
  rms_ = std::sqrt(ss / n);
  fitted_ = true;
}

double TrackerClock::ToHost(double tracker_time_s) const {
  return h0_ + a_ + rate_ * (tracker_time_s - t0_);
}

double TrackerClock::Update(double t, double h) {
  ++samples_;
  if (!std::isfinite(t) || !std::isfinite(h)) return h;
  if (!have_origin_) {
    Restart(t, h);
    --resets_;  // the first origin is not a reset
  } else if (t < last_t_ - options_.reset_backwards_s) {
    Restart(t, h);
  }
  last_t_ = t;

  // Quantised wire timestamps: trust only the interval, place the sample by its arrival.
  double t_eff = t;
  const float tf = float(t);
  const double ulp = double(std::nextafter(tf, std::numeric_limits<float>::infinity())) - tf;
  if (fitted_ && ulp > options_.timestamp_resolution_s && rate_ > 0) {
    const double from_host = t0_ + (h - h0_ - a_) / rate_;
    t_eff = std::clamp(from_host, t - 0.5 * ulp, t + 0.5 * ulp);
  }

  const double rt = t - t0_, rh = h - h0_;
  if (fitted_ && count_ >= options_.min_samples) {
    const double residual = rh - (a_ + rate_ * rt);
    const double limit = std::max(options_.min_outlier_s, options_.outlier_sigmas * rms_);
    if (std::abs(residual) > limit) {
      ++outliers_;
      if (++consecutive_outliers_ >= options_.reset_after_outliers) {
        Restart(t, h);
      }
      return fitted_ ? ToHost(t_eff) : h;
    }
  }
  consecutive_outliers_ = 0;
  t_[size_t(next_)] = rt;
  h_[size_t(next_)] = rh;
  next_ = (next_ + 1) % int(t_.size());
  count_ = std::min(count_ + 1, int(t_.size()));
  Refit();
  return fitted_ ? ToHost(t_eff) : h;
}

}  // namespace posecast::is900
