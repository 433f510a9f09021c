// Checks shared by the round-trip fuzzers: relative closeness, errors that name their source, and
// a failure that prints what was written before aborting (libFuzzer then saves the input).
#ifndef POSECAST_TESTS_FUZZ_FUZZ_CHECK_H_
#define POSECAST_TESTS_FUZZ_FUZZ_CHECK_H_

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "absl/status/status.h"

namespace posecast::fuzz {

inline bool RelativelyClose(double a, double b, double relative_tol) {
  return std::abs(a - b) <= relative_tol * std::max({1.0, std::abs(a), std::abs(b)});
}

[[noreturn]] inline void Fail(const char* what, const std::string& written) {
  std::fprintf(stderr, "%s\n--- written ---\n%s\n", what, written.c_str());
  std::abort();
}

// A parser's error must name the source it was given.
inline void CheckErrorNamesSource(const absl::Status& error, std::string_view source) {
  const std::string message(error.message());
  if (message.find(source) == std::string::npos) Fail("error does not name the source", message);
}

}  // namespace posecast::fuzz

#endif  // POSECAST_TESTS_FUZZ_FUZZ_CHECK_H_
