#include "tests/server/server_process.h"

#include <gtest/gtest.h>

#include "absl/status/statusor.h"
#include "tests/common/wait.h"

namespace posecast::testing {

ServerProcess::ServerProcess(std::vector<std::string> extra_args, std::string listen) {
  std::vector<std::string> args = {POSECAST_SERVER_BIN, "--listen",    listen,
                                   "--metrics-listen",  "127.0.0.1:0", "--port-file",
                                   dir_.File("ports"),  "--workers",   "2"};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  process_ = std::make_unique<ChildProcess>(args, dir_.File("server.log"));
  absl::StatusOr<PortFile> ports =
      WaitForPortFile(dir_.File("ports"), *process_, std::chrono::seconds(30));
  if (!ports.ok()) {
    ADD_FAILURE() << "posecast-server did not start: " << ports.status().message();
    return;
  }
  grpc_port_ = (*ports)["grpc_port"];
  metrics_port_ = (*ports)["metrics_port"];
}

ServerProcess::~ServerProcess() { Stop(); }

int ServerProcess::Stop(std::chrono::milliseconds timeout) { return process_->Stop(timeout); }

void ServerProcess::Signal(int signal) const { process_->Signal(signal); }

std::string ServerProcess::log() const { return process_->log(); }

bool ServerProcess::WaitForLog(const std::string& text, std::chrono::milliseconds timeout) const {
  return process_->WaitForLog(text, timeout);
}

int RunServerToExit(const std::vector<std::string>& args, std::string* output,
                    std::chrono::milliseconds timeout) {
  std::vector<std::string> full = {POSECAST_SERVER_BIN};
  full.insert(full.end(), args.begin(), args.end());
  return RunProcess(full, output, timeout);
}

}  // namespace posecast::testing
