// The wall clock as the wire carries it: nanoseconds since the Unix epoch (t_capture_ns,
// start_unix_ns).
#ifndef POSECAST_TESTS_COMMON_CLOCK_H_
#define POSECAST_TESTS_COMMON_CLOCK_H_

#include <chrono>
#include <cstdint>

namespace posecast::testing {

// std::chrono::system_clock now, in nanoseconds since 1970-01-01 UTC.
inline int64_t NowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_CLOCK_H_
