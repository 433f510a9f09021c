// Helpers for the client SDK's end-to-end tests (e2e_test): the real posecast-server process on
// a free loopback port (restartable on the same port), and simulated sensor frames. Processes,
// files and waiting are tests/common's, brought into this namespace for the tests here and in
// tests/agent.
#ifndef POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_
#define POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_

#include <memory>
#include <string>
#include <vector>

#include "posecast/core/sensor_model.h"
#include "tests/common/files.h"
#include "tests/common/process.h"
#include "tests/common/wait.h"

namespace posecast::client::testing {

using posecast::testing::ChildProcess;
using posecast::testing::ReadFile;
using posecast::testing::RunProcess;
using posecast::testing::TempDir;
using posecast::testing::WaitFor;
using posecast::testing::WriteFile;

// posecast-server on 127.0.0.1 (metrics off). Start() with port 0 picks a free port; a later
// Start() after Kill() reuses the same one, and the log goes on from the earlier runs.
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
  TempDir dir_{"posecast_client_"};
  std::vector<std::string> extra_args_;
  std::unique_ptr<ChildProcess> process_;
  int port_ = 0;
  int starts_ = 0;
};

// Sensor frames of a procedural walk through the default sensor layout (cached; ~10 s at 40 Hz).
const std::vector<SensorFrame>& SimulatedWalk();

}  // namespace posecast::client::testing

#endif  // POSECAST_TESTS_CLIENT_CLIENT_TEST_UTIL_H_
