// Child processes for the tests that run real programs (posecast-server, posecast-agent, the SDK
// tools, posecast-db, Prometheus): fork/exec with stdout and stderr captured in a log file,
// signals, bounded waits that SIGKILL what overstays, and runs to completion.
//
// Threading: a ChildProcess belongs to the thread that uses it; SpawnProcess may be called from
// any thread (the child runs only async-signal-safe calls between fork and exec).
#ifndef POSECAST_TESTS_COMMON_PROCESS_H_
#define POSECAST_TESTS_COMMON_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <string>
#include <vector>

namespace posecast::testing {

// How a child's output goes into its log file.
enum class LogMode {
  kTruncate,  // the log holds this run only
  kAppend,    // a restarted program adds to the log of its earlier runs
};

// Forks and execs argv[0] (a path, not searched in PATH) with `argv`, stdin from /dev/null and
// stdout and stderr into `log_path`. The child's pid, or -1 (with a test failure naming the
// log or the cause) when the log cannot be opened or fork fails. A program that cannot be
// executed exits 127 with the reason in its log.
pid_t SpawnProcess(const std::vector<std::string>& argv, const std::string& log_path,
                   LogMode mode = LogMode::kTruncate);

// waitpid with a timeout: the exit code, or -1 when the process died of a signal, is not a child
// of ours, or did not exit within `timeout` (it is then SIGKILLed and reaped).
int WaitExit(pid_t pid, std::chrono::milliseconds timeout);

// A running child (SpawnProcess) with its log. A child still running when the ChildProcess is
// destroyed is SIGKILLed and reaped, so a failing test leaves nothing behind; Stop() is the
// clean end (SIGTERM, then a bounded wait).
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, std::string log_path,
               LogMode mode = LogMode::kTruncate);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // -1 once the process has been reaped (or never started).
  pid_t pid() const { return pid_; }
  // Whether it still runs; an exited child is reaped here and Wait() returns its exit code.
  bool running();
  // kill(pid, signal) while it has not been reaped.
  void Signal(int signal) const;
  // Waits for the exit (bounded, then SIGKILL): the exit code, -1 when signalled or killed.
  int Wait(std::chrono::milliseconds timeout);
  // SIGTERM, then Wait(timeout).
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(15));
  // SIGKILL and reap: the program vanishes without a goodbye.
  void Kill();
  const std::string& log_path() const { return log_path_; }
  // Everything the process wrote so far (stdout and stderr interleaved).
  std::string log() const;
  // Polls the log until it contains `text` (true) or `timeout` passes (false).
  bool WaitForLog(const std::string& text, std::chrono::milliseconds timeout) const;

 private:
  pid_t pid_ = -1;
  int exit_code_ = -1;  // once reaped by running()
  std::string log_path_;
};

// Runs `argv` to completion (bounded by `timeout`, then SIGKILL): the exit code (-1 when killed
// or signalled), and stdout and stderr in *output.
int RunProcess(const std::vector<std::string>& argv, std::string* output,
               std::chrono::milliseconds timeout = std::chrono::seconds(60));

// Whether `path` names a file we may execute (tests of optional tools skip without it).
bool IsExecutable(const std::string& path);

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_COMMON_PROCESS_H_
