#include "tests/common/wait.h"

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "absl/status/status.h"
#include "tests/common/files.h"

namespace posecast::testing {
namespace {

// The "name=port" lines of `text`; an empty map when there are none yet.
absl::StatusOr<PortFile> ParsePortFile(const std::string& path, const std::string& text) {
  PortFile ports;
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (line.empty()) continue;
    const size_t eq = line.find('=');
    char* end = nullptr;
    const long port = eq == std::string::npos ? -1 : std::strtol(line.c_str() + eq + 1, &end, 10);
    if (eq == 0 || port < 0 || port > 65535 || end == nullptr || *end != '\0') {
      return absl::InvalidArgumentError(path + ":" + std::to_string(number) + ": '" + line +
                                        "' is not name=port");
    }
    ports[line.substr(0, eq)] = static_cast<int>(port);
  }
  return ports;
}

}  // namespace

absl::StatusOr<PortFile> WaitForPortFile(const std::string& path, ChildProcess& process,
                                         std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (std::filesystem::exists(path)) {
      absl::StatusOr<PortFile> ports = ParsePortFile(path, ReadFile(path));
      if (!ports.ok() || !ports->empty()) return ports;
    }
    if (!process.running()) {
      return absl::FailedPreconditionError("the process exited before writing its port file " +
                                           path + "; log:\n" + process.log());
    }
    if (std::chrono::steady_clock::now() > deadline) {
      return absl::DeadlineExceededError("no port file " + path + " after " +
                                         std::to_string(timeout.count()) + " ms; log:\n" +
                                         process.log());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace posecast::testing
