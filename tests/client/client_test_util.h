// Helpers for the client SDK integration tests: the real posecast-server process on a free
// loopback port (restartable on the same port), child processes for the tools, and simulated
// sensor frames.
#ifndef POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_
#define POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_

#include <sys/types.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "posecast/core/sensor_model.h"

namespace posecast::client::testing {

class TempDir {
 public:
  TempDir();
  ~TempDir();
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string ReadWholeFile(const std::string& path);
void WriteWholeFile(const std::string& path, const std::string& text);

// posecast-server on 127.0.0.1 (metrics off). Start() with port 0 picks a free port; a later
// Start() after Kill() reuses the same one.
class ServerProcess {
 public:
  explicit ServerProcess(std::vector<std::string> extra_args = {});
  ~ServerProcess();
  // Starts and waits (bounded) until health is SERVING. False, with the log, on failure.
  bool Start(std::string* error);
  void Kill();                    // SIGKILL: the server vanishes without a goodbye
  void Signal(int signal) const;  // e.g. SIGHUP: reload the tokens file
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  std::string log() const;

 private:
  TempDir dir_;
  std::vector<std::string> extra_args_;
  pid_t pid_ = -1;
  int port_ = 0;
  int starts_ = 0;
};

// Runs `argv` to completion (bounded by `timeout`, then SIGKILL); returns the exit code (-1 when
// killed) and stdout+stderr in *output.
int RunProcess(const std::vector<std::string>& argv, std::string* output,
               std::chrono::milliseconds timeout);

// A started child process (for tools that run while the test publishes).
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, const std::string& log_path);
  ~ChildProcess();
  // Waits for exit (bounded, then SIGKILL); returns the exit code or -1.
  int Wait(std::chrono::milliseconds timeout);

 private:
  pid_t pid_ = -1;
};

// Sensor frames of a procedural walk through the default sensor layout (cached; ~10 s at 40 Hz).
const std::vector<SensorFrame>& SimulatedWalk();

// Polls `done` every 10 ms for up to `timeout`; its last answer.
template <typename F>
bool WaitFor(F done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

}  // namespace posecast::client::testing

#endif  // POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_
