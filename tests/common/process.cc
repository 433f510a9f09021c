#include "tests/common/process.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

#include "tests/common/files.h"
#include "tests/common/wait.h"

namespace posecast::testing {

pid_t SpawnProcess(const std::vector<std::string>& argv, const std::string& log_path,
                   LogMode mode) {
  if (argv.empty()) {
    ADD_FAILURE() << "SpawnProcess: no program to run";
    return -1;
  }
  // Everything the child needs is made before fork: after it, a multi-threaded parent's child
  // may only make async-signal-safe calls (no allocation).
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const std::string exec_failed = "SpawnProcess: cannot execute " + argv[0] + "\n";
  const int flags =
      O_WRONLY | O_CREAT | O_CLOEXEC | (mode == LogMode::kAppend ? O_APPEND : O_TRUNC);
  const int log_fd = open(log_path.c_str(), flags, 0644);
  if (log_fd < 0) {
    ADD_FAILURE() << "SpawnProcess: cannot open the log " << log_path << ": "
                  << std::strerror(errno);
    return -1;
  }
  const int null_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
  const pid_t pid = fork();
  if (pid == 0) {
    // dup2 clears close-on-exec on the copies; the originals close at exec.
    if (null_fd >= 0) dup2(null_fd, STDIN_FILENO);
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    execv(args[0], args.data());
    const ssize_t ignored = write(STDERR_FILENO, exec_failed.data(), exec_failed.size());
    (void)ignored;
    _exit(127);
  }
  const int fork_errno = errno;
  close(log_fd);
  if (null_fd >= 0) close(null_fd);
  if (pid < 0) {
    ADD_FAILURE() << "SpawnProcess: fork for " << argv[0] << ": " << std::strerror(fork_errno);
  }
  return pid;
}

int WaitExit(pid_t pid, std::chrono::milliseconds timeout) {
  if (pid <= 0) return -1;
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

ChildProcess::ChildProcess(const std::vector<std::string>& argv, std::string log_path, LogMode mode)
    : log_path_(std::move(log_path)) {
  pid_ = SpawnProcess(argv, log_path_, mode);
}

ChildProcess::~ChildProcess() { Kill(); }

bool ChildProcess::running() {
  if (pid_ <= 0) return false;
  int status = 0;
  const pid_t r = waitpid(pid_, &status, WNOHANG);
  if (r == 0) return true;
  exit_code_ = r == pid_ && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  pid_ = -1;
  return false;
}

void ChildProcess::Signal(int signal) const {
  if (pid_ > 0) kill(pid_, signal);
}

int ChildProcess::Wait(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return exit_code_;
  exit_code_ = WaitExit(pid_, timeout);
  pid_ = -1;
  return exit_code_;
}

int ChildProcess::Stop(std::chrono::milliseconds timeout) {
  Signal(SIGTERM);
  return Wait(timeout);
}

void ChildProcess::Kill() {
  if (pid_ <= 0) return;
  kill(pid_, SIGKILL);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  exit_code_ = -1;
}

std::string ChildProcess::log() const { return ReadFile(log_path_); }

bool ChildProcess::WaitForLog(const std::string& text, std::chrono::milliseconds timeout) const {
  return WaitFor([&] { return log().find(text) != std::string::npos; }, timeout,
                 std::chrono::milliseconds(20));
}

int RunProcess(const std::vector<std::string>& argv, std::string* output,
               std::chrono::milliseconds timeout) {
  TempDir dir("posecast_run_");
  ChildProcess process(argv, dir.File("output.log"));
  const int code = process.Wait(timeout);
  *output = process.log();
  return code;
}

bool IsExecutable(const std::string& path) { return access(path.c_str(), X_OK) == 0; }

}  // namespace posecast::testing
