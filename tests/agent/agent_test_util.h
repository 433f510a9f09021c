// Helpers for the agent's process-level tests: run posecast-agent as a child process, read its
// --stats-json, count poses of an actor through the client SDK.
#ifndef POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_
#define POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_

#include <sys/types.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/client.h"

namespace posecast::agent::testing {

// A child process with stdout+stderr in a log file; SIGKILLed on destruction if still running.
class Process {
 public:
  Process(const std::vector<std::string>& argv, std::string log_path);
  ~Process();
  void Signal(int signal);
  // Waits (bounded, then SIGKILL) and returns the exit code, -1 when killed or signalled.
  int Wait(std::chrono::milliseconds timeout);
  bool running();
  std::string log() const;
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  std::string log_path_;
};

// Runs to completion; returns the exit code and the output.
int Run(const std::vector<std::string>& argv, std::string* output,
        std::chrono::milliseconds timeout = std::chrono::seconds(60));

nlohmann::json ReadJson(const std::string& path);

// Counts the poses an actor's subscribers get (SDK subscription, reconnects by itself).
class PoseCounter {
 public:
  PoseCounter(const std::string& server, const std::string& actor);
  ~PoseCounter();
  uint64_t count() const { return count_; }
  // Waits until count() ≥ n.
  bool WaitFor(uint64_t n, std::chrono::milliseconds timeout) const;
  bool ok() const { return subscription_ != nullptr; }

 private:
  std::unique_ptr<client::Client> client_;
  std::unique_ptr<client::Subscription> subscription_;
  std::atomic<uint64_t> count_{0};
};

// Polls `done` every 10 ms up to `timeout`.
template <typename F>
bool Eventually(F done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

}  // namespace posecast::agent::testing

#endif  // POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_
