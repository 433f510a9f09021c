#include "agent_test_util.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <thread>

namespace posecast::agent::testing {
namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

Process::Process(const std::vector<std::string>& argv, std::string log_path)
    : log_path_(std::move(log_path)) {
  pid_ = fork();
  if (pid_ != 0) return;
  const int fd = open(log_path_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd >= 0) {
    dup2(fd, 1);
    dup2(fd, 2);
  }
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  execv(args[0], args.data());
  _exit(127);
}

Process::~Process() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    int status = 0;
    waitpid(pid_, &status, 0);
  }
}

void Process::Signal(int signal) {
  if (pid_ > 0) kill(pid_, signal);
}

bool Process::running() {
  if (pid_ <= 0) return false;
  int status = 0;
  return waitpid(pid_, &status, WNOHANG) == 0 || (pid_ = -1, false);
}

int Process::Wait(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (true) {
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) break;
    if (r < 0 || std::chrono::steady_clock::now() > deadline) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &status, 0);
      pid_ = -1;
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string Process::log() const { return Slurp(log_path_); }

int Run(const std::vector<std::string>& argv, std::string* output,
        std::chrono::milliseconds timeout) {
  char pattern[] = "/tmp/posecast_agent_run_XXXXXX";
  const int fd = mkstemp(pattern);
  if (fd >= 0) close(fd);
  int code = -1;
  {
    Process p(argv, pattern);
    code = p.Wait(timeout);
    *output = p.log();
  }
  unlink(pattern);
  return code;
}

nlohmann::json ReadJson(const std::string& path) {
  const std::string text = Slurp(path);
  if (text.empty()) return nlohmann::json();
  return nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
}

PoseCounter::PoseCounter(const std::string& server, const std::string& actor) {
  client::ClientOptions options;
  options.server = server;
  options.connect_timeout = std::chrono::seconds(20);
  options.reconnect.initial_delay = std::chrono::milliseconds(50);
  options.reconnect.max_delay = std::chrono::milliseconds(300);
  auto c = client::Client::Connect(options);
  if (!c.ok()) return;
  client_ = *std::move(c);
  client::SubscribeOptions sub;
  sub.actor = actor;
  sub.wait_for_actor = true;
  auto s = client_->Subscribe(sub, [this](const client::Pose&) { ++count_; });
  if (s.ok()) subscription_ = *std::move(s);
}

PoseCounter::~PoseCounter() {
  if (subscription_) subscription_->Stop();
}

bool PoseCounter::WaitFor(uint64_t n, std::chrono::milliseconds timeout) const {
  return Eventually([&] { return count_.load() >= n; }, timeout);
}

}  // namespace posecast::agent::testing
