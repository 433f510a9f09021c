// The real posecast-server process for the end-to-end tests (e2e_test): started on free
// loopback ports (port 0 and --port-file), stopped with SIGTERM, its log at hand. Built on
// tests/common/process.h, whose SpawnProcess and WaitExit the tool tests use as well.
#ifndef POSECAST_TESTS_SERVER_SERVER_PROCESS_H_
#define POSECAST_TESTS_SERVER_SERVER_PROCESS_H_

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "tests/common/files.h"
#include "tests/common/process.h"

namespace posecast::testing {

// posecast-server listening on free loopback ports, metrics included.
class ServerProcess {
 public:
  // Starts the server with `extra_args` (plus --listen/--metrics-listen on port 0 and a port
  // file) and waits for its ports. Fails the test (ADD_FAILURE) when it does not come up.
  explicit ServerProcess(std::vector<std::string> extra_args, std::string listen = "127.0.0.1:0");
  ~ServerProcess();

  bool started() const { return grpc_port_ > 0; }
  int grpc_port() const { return grpc_port_; }
  int metrics_port() const { return metrics_port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  // SIGTERM, then waits (up to `timeout`); returns the exit code, -1 if killed or timed out.
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(20));
  // Sends `signal` to the server (e.g. SIGHUP: reload the tokens file).
  void Signal(int signal) const;
  std::string log() const;
  // Waits until the log contains `text` (true) or `timeout` passes.
  bool WaitForLog(const std::string& text,
                  std::chrono::milliseconds timeout = std::chrono::seconds(20)) const;

 private:
  TempDir dir_{"posecast_server_"};
  std::unique_ptr<ChildProcess> process_;
  int grpc_port_ = 0;
  int metrics_port_ = 0;
};

// Runs the server binary to completion with `args` (for refusals); returns its exit code and
// its output in *output.
int RunServerToExit(const std::vector<std::string>& args, std::string* output,
                    std::chrono::milliseconds timeout = std::chrono::seconds(20));

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_SERVER_PROCESS_H_
