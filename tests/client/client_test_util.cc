#include "tests/client/client_test_util.h"

#include <grpcpp/grpcpp.h>
#include <signal.h>

#include <chrono>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_signals.h"

namespace posecast::client::testing {

ServerProcess::ServerProcess(std::vector<std::string> extra_args)
    : extra_args_(std::move(extra_args)) {}

ServerProcess::~ServerProcess() {
  if (process_) process_->Stop(std::chrono::seconds(10));
}

void ServerProcess::Kill() {
  if (process_) process_->Kill();
}

void ServerProcess::Signal(int signal) const {
  if (process_) process_->Signal(signal);
}

std::string ServerProcess::log() const { return ReadFile(dir_.File("server.log")); }

bool ServerProcess::Start(std::string* error) {
  const std::string port_file = dir_.File("ports" + std::to_string(starts_++));
  std::vector<std::string> args = {
      POSECAST_SERVER_BIN, "--listen",  "127.0.0.1:" + std::to_string(port_),
      "--metrics-listen",  "off",       "--port-file",
      port_file,           "--workers", "2"};
  args.insert(args.end(), extra_args_.begin(), extra_args_.end());
  process_ = std::make_unique<ChildProcess>(args, dir_.File("server.log"),
                                            posecast::testing::LogMode::kAppend);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  absl::StatusOr<posecast::testing::PortFile> ports =
      posecast::testing::WaitForPortFile(port_file, *process_, std::chrono::seconds(60));
  if (!ports.ok() || (*ports)["grpc_port"] <= 0) {
    *error = ports.ok() ? "posecast-server's port file names no grpc_port:\n" + log()
                        : "posecast-server: " + std::string(ports.status().message());
    return false;
  }
  port_ = (*ports)["grpc_port"];
  // The port is open before the database is loaded; health turns SERVING after the load.
  auto channel = grpc::CreateChannel(address(), grpc::InsecureChannelCredentials());
  auto health = grpc::health::v1::Health::NewStub(channel);
  while (std::chrono::steady_clock::now() < deadline) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    if (health->Check(&context, request, &response).ok() &&
        response.status() == grpc::health::v1::HealthCheckResponse::SERVING) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  *error = "posecast-server did not turn SERVING:\n" + log();
  return false;
}

const std::vector<SensorFrame>& SimulatedWalk() {
  static const std::vector<SensorFrame>* frames = [] {
    ProceduralOptions options;
    options.seconds_per_sequence = 10.0;
    options.variations_per_behaviour = 1;
    std::vector<LabelledMotion> motions = GenerateDefaultMotions(options);
    const Motion* walk = &motions.front().motion;
    for (const LabelledMotion& m : motions) {
      if (m.label == "walk") {
        walk = &m.motion;
        break;
      }
    }
    auto layout = SensorLayout::DefaultFor(walk->skeleton);
    auto signals = SynthesizeSignals(*walk, *layout, SignalOptions{});
    return new std::vector<SensorFrame>(*std::move(signals));
  }();
  return *frames;
}

}  // namespace posecast::client::testing
