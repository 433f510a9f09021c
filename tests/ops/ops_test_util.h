// Helpers for the operations tests: child processes (Prometheus, promtool, posecast-bench), free
// loopback ports, the Prometheus HTTP API, and metric names in PromQL and exposition text.
#ifndef POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_
#define POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_

#include <sys/types.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

namespace posecast::ops_testing {

// A child process with stdout and stderr in a log file. The destructor stops it (SIGTERM, then
// SIGKILL after a grace period) so that a failing test leaves nothing running.
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, std::string log_path);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool running();
  // Waits for exit (bounded, then SIGKILL); the exit code, or -1 when killed or signalled.
  int Wait(std::chrono::milliseconds timeout);
  // SIGTERM, then Wait(timeout).
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(15));
  std::string log() const;

 private:
  pid_t pid_ = -1;
  std::string log_path_;
};

// Runs `argv` to completion (bounded, then SIGKILL); the exit code (-1 when killed) and
// stdout+stderr in *output.
int RunToExit(const std::vector<std::string>& argv, std::string* output,
              std::chrono::milliseconds timeout);

bool IsExecutable(const std::string& path);

// A loopback TCP port that was free a moment ago (bind to port 0, read it, close).
int FreeLoopbackPort();

// HTTP on 127.0.0.1. `status` receives the HTTP status (-1 when no answer).
std::string HttpGet(int port, const std::string& path, int* status = nullptr);

// POST /api/v1/query (form-encoded); the decoded JSON answer (null JSON when unreachable or
// not JSON, with the reason in *error).
nlohmann::json PromQuery(int port, const std::string& expr, std::string* error);

// Every metric name in a PromQL expression that starts with `prefix` (e.g. "posecast_").
std::set<std::string> MetricNamesIn(const std::string& text, const std::string& prefix);

// The sample names of a Prometheus text exposition (name before `{` or the value).
std::set<std::string> ExposedSampleNames(const std::string& exposition);

// Replaces the only occurrence of `from` in *text; false when it occurs zero or several times.
bool ReplaceOnce(std::string* text, const std::string& from, const std::string& to);

}  // namespace posecast::ops_testing

#endif  // POSECAST_TESTS_OPS_OPS_TEST_UTIL_H_
