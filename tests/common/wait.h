// Waiting in tests without asserting on time: poll a condition until it holds or a generous
// timeout passes, or wait for the port file a program writes once it listens.
#ifndef POSECAST_TESTS_COMMON_WAIT_H_
#define POSECAST_TESTS_COMMON_WAIT_H_

#include <chrono>
#include <map>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "tests/common/process.h"

namespace posecast::testing {

// Polls `done` every `poll` until it returns true or `timeout` passes; its last answer.
template <typename F>
bool WaitFor(F&& done, std::chrono::milliseconds timeout,
             std::chrono::milliseconds poll = std::chrono::milliseconds(10)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(poll);
  }
  return done();
}

// The "name=port" lines a program writes to its port file once it listens (posecast-server's
// --port-file: grpc_port, metrics_port), by name.
using PortFile = std::map<std::string, int>;

// Waits until `path` exists and names at least one port, while `process` runs. The ports, or
// an error naming the file and saying why there are none: the process exited first (with its
// log), or `timeout` passed, or a line is not "name=port".
absl::StatusOr<PortFile> WaitForPortFile(const std::string& path, ChildProcess& process,
                                         std::chrono::milliseconds timeout);

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_WAIT_H_
