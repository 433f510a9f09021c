#include "posecast/client/backoff.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "posecast/core/str_cat.h"

namespace posecast::client {

absl::Status BackoffOptions::Validate() const {
  if (initial_delay.count() <= 0) {
    return absl::InvalidArgumentError(
        StrCat("backoff: initial_delay must be > 0 ms, got ", initial_delay.count()));
  }
  if (max_delay < initial_delay) {
    return absl::InvalidArgumentError(StrCat("backoff: max_delay (", max_delay.count(),
                                             " ms) must be >= initial_delay (",
                                             initial_delay.count(), " ms)"));
  }
  if (!std::isfinite(multiplier) || multiplier < 1.0) {
    return absl::InvalidArgumentError(
        StrCat("backoff: multiplier must be finite and >= 1, got ", multiplier));
  }
  if (!(jitter >= 0.0 && jitter <= 1.0)) {
    return absl::InvalidArgumentError(StrCat("backoff: jitter must be in [0, 1], got ", jitter));
  }
  return absl::OkStatus();
}

Backoff::Backoff(const BackoffOptions& options) : options_(options) {
  assert(options.Validate().ok());
  state_ =
      options.seed != 0
          ? options.seed
          : static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count()) ^
                reinterpret_cast<uintptr_t>(this);
  if (state_ == 0) state_ = 0x9E3779B97F4A7C15ull;
}

std::chrono::milliseconds Backoff::NominalDelay(int attempt) const {
  const double max_ms = static_cast<double>(options_.max_delay.count());
  // Growing step by step stops at max_ms and so never overflows, whatever the attempt count.
  double ms = static_cast<double>(options_.initial_delay.count());
  for (int i = 0; i < attempt && ms < max_ms; ++i) ms *= options_.multiplier;
  return std::chrono::milliseconds(static_cast<int64_t>(std::llround(std::min(ms, max_ms))));
}

double Backoff::NextUniform() {
  // splitmix64: tiny, fast and good enough for jitter; independent of <random>'s
  // implementation-defined distributions so schedules are reproducible across toolchains.
  uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * (1.0 / 9007199254740992.0);
}

std::chrono::milliseconds Backoff::NextDelay() {
  const double nominal = static_cast<double>(NominalDelay(attempt_).count());
  if (attempt_ < 1000000) ++attempt_;
  const double u = NextUniform();
  double ms = nominal * (1.0 - options_.jitter + 2.0 * options_.jitter * u);
  ms = std::clamp(ms, 1.0, static_cast<double>(options_.max_delay.count()));
  return std::chrono::milliseconds(static_cast<int64_t>(std::llround(ms)));
}

}  // namespace posecast::client
