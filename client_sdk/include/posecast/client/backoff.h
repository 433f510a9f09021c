// Reconnect backoff: exponential growth with random jitter, so that many clients dropped by the
// same server restart do not all reconnect in the same instant.
//
// The nominal delay of attempt n (0-based) is min(max_delay, initial_delay * multiplier^n); the
// returned delay is drawn uniformly from [nominal * (1 - jitter), nominal * (1 + jitter)] and
// then clamped to max_delay. Deterministic for a given seed.
#ifndef POSECAST_CLIENT_BACKOFF_H_
#define POSECAST_CLIENT_BACKOFF_H_

#include <chrono>
#include <cstdint>

#include "absl/status/status.h"

namespace posecast::client {

struct BackoffOptions {
  std::chrono::milliseconds initial_delay{100};
  std::chrono::milliseconds max_delay{5000};
  double multiplier = 2.0;
  double jitter = 0.2;  // fraction of the nominal delay, in [0, 1]
  uint64_t seed = 0;    // 0: seeded from the clock and the object's address

  // Fails when initial_delay <= 0, max_delay < initial_delay, multiplier < 1 or not finite,
  // or jitter outside [0, 1].
  absl::Status Validate() const;
};

class Backoff {
 public:
  // `options` must have passed Validate() (asserted).
  explicit Backoff(const BackoffOptions& options);

  // The delay to wait before the next attempt; advances the attempt counter.
  std::chrono::milliseconds NextDelay();
  // The un-jittered delay of attempt `attempt` (0-based).
  std::chrono::milliseconds NominalDelay(int attempt) const;
  // Call after a successful connection: the next delay is the initial one again.
  void Reset() { attempt_ = 0; }
  int attempt() const { return attempt_; }

 private:
  double NextUniform();  // [0, 1)

  BackoffOptions options_;
  int attempt_ = 0;
  uint64_t state_;
};

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_BACKOFF_H_
