#include "client_test_util.h"

#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "grpc/health/v1/health.grpc.pb.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_signals.h"

namespace posecast::client::testing {

TempDir::TempDir() {
  std::string pattern =
      (std::filesystem::temp_directory_path() / "posecast_client_XXXXXX").string();
  path_ = mkdtemp(pattern.data()) != nullptr ? pattern : "/tmp";
}

TempDir::~TempDir() {
  std::error_code ec;
  if (path_ != "/tmp") std::filesystem::remove_all(path_, ec);
}

std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteWholeFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

namespace {

pid_t Spawn(const std::vector<std::string>& args, const std::string& log_path) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd >= 0) {
    dup2(fd, 1);
    dup2(fd, 2);
  }
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execv(argv[0], argv.data());
  _exit(127);
}

int WaitExit(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (true) {
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) break;
    if (r < 0) return -1;
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

ServerProcess::ServerProcess(std::vector<std::string> extra_args)
    : extra_args_(std::move(extra_args)) {}

ServerProcess::~ServerProcess() {
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    if (WaitExit(pid_, std::chrono::seconds(10)) < 0) Kill();
  }
}

void ServerProcess::Kill() {
  if (pid_ <= 0) return;
  kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
}

void ServerProcess::Signal(int signal) const {
  if (pid_ > 0) kill(pid_, signal);
}

std::string ServerProcess::log() const { return ReadWholeFile(dir_.File("server.log")); }

bool ServerProcess::Start(std::string* error) {
  const std::string port_file = dir_.File("ports" + std::to_string(starts_++));
  std::vector<std::string> args = {
      POSECAST_SERVER_BIN, "--listen",  "127.0.0.1:" + std::to_string(port_),
      "--metrics-listen",  "off",       "--port-file",
      port_file,           "--workers", "2"};
  args.insert(args.end(), extra_args_.begin(), extra_args_.end());
  pid_ = Spawn(args, dir_.File("server.log"));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (true) {
    if (std::filesystem::exists(port_file)) {
      int port = 0;
      if (std::sscanf(ReadWholeFile(port_file).c_str(), "grpc_port=%d", &port) == 1 && port > 0) {
        port_ = port;
        break;
      }
    }
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      *error = "posecast-server exited early:\n" + log();
      return false;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      *error = "posecast-server wrote no port file:\n" + log();
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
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

int RunProcess(const std::vector<std::string>& argv, std::string* output,
               std::chrono::milliseconds timeout) {
  TempDir dir;
  const std::string log = dir.File("out.log");
  const pid_t pid = Spawn(argv, log);
  const int code = WaitExit(pid, timeout);
  *output = ReadWholeFile(log);
  return code;
}

ChildProcess::ChildProcess(const std::vector<std::string>& argv, const std::string& log_path)
    : pid_(Spawn(argv, log_path)) {}

ChildProcess::~ChildProcess() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
  }
}

int ChildProcess::Wait(std::chrono::milliseconds timeout) {
  const int code = WaitExit(pid_, timeout);
  pid_ = -1;
  return code;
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
