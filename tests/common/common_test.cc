// tests/common on real child processes (/bin/sh): output captured in the log, exit codes and
// signals told apart, a bounded wait that kills what overstays, a program that cannot be
// executed, and port files as posecast-server writes them — the cases the end-to-end tests
// lean on without exercising on purpose.
#include <gmock/gmock.h>
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <cerrno>
#include <ctime>
#include <filesystem>
#include <string>

#include "tests/common/clock.h"
#include "tests/common/files.h"
#include "tests/common/net.h"
#include "tests/common/process.h"
#include "tests/common/wait.h"

namespace posecast::testing {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;

const std::string kSh = "/bin/sh";

TEST(RunProcessTest, ReturnsTheExitCodeAndBothOutputStreams) {
  std::string output;
  EXPECT_EQ(RunProcess({kSh, "-c", "echo out; echo err >&2; exit 3"}, &output, seconds(20)), 3);
  EXPECT_THAT(output, HasSubstr("out\n"));
  EXPECT_THAT(output, HasSubstr("err\n"));
  // stdin is /dev/null: a reader sees end of file at once instead of waiting for the terminal.
  EXPECT_EQ(RunProcess({kSh, "-c", "cat; echo done"}, &output, seconds(20)), 0);
  EXPECT_EQ(output, "done\n");
}

TEST(RunProcessTest, AProgramThatCannotBeExecutedExits127AndSaysWhich) {
  std::string output;
  EXPECT_EQ(RunProcess({"/nonexistent/posecast-nothing"}, &output, seconds(20)), 127);
  EXPECT_THAT(output, HasSubstr("cannot execute /nonexistent/posecast-nothing"));
}

TEST(ChildProcessTest, AProcessThatOverstaysItsWaitIsKilledAndCountsAsMinusOne) {
  TempDir dir;
  ChildProcess child({kSh, "-c", "echo started; exec sleep 30"}, dir.File("log"));
  ASSERT_TRUE(child.WaitForLog("started", seconds(20))) << child.log();
  const pid_t pid = child.pid();
  EXPECT_EQ(child.Wait(milliseconds(100)), -1);
  EXPECT_FALSE(child.running());
  // Killed and reaped: the pid is no child of ours any more.
  EXPECT_EQ(waitpid(pid, nullptr, WNOHANG), -1);
  EXPECT_EQ(errno, ECHILD);
}

TEST(ChildProcessTest, StopEndsItWithSigtermAndTheExitCodeIsKept) {
  TempDir dir;
  ChildProcess child(
      {kSh, "-c", "trap 'echo bye; exit 7' TERM; echo ready; while :; do sleep 0.05; done"},
      dir.File("log"));
  ASSERT_TRUE(child.WaitForLog("ready", seconds(20))) << child.log();
  EXPECT_TRUE(child.running());
  EXPECT_EQ(child.Stop(seconds(20)), 7);
  EXPECT_FALSE(child.running());
  EXPECT_EQ(child.pid(), -1);
  EXPECT_EQ(child.Wait(seconds(1)), 7);  // reaped once; the code stays
  EXPECT_THAT(child.log(), HasSubstr("bye"));
}

TEST(ChildProcessTest, AnExitSeenByRunningIsTheExitCodeOfWait) {
  TempDir dir;
  ChildProcess child({kSh, "-c", "exit 5"}, dir.File("log"));
  EXPECT_TRUE(WaitFor([&] { return !child.running(); }, seconds(20)));
  EXPECT_EQ(child.Wait(seconds(1)), 5);
}

TEST(ChildProcessTest, KilledOrSignalledIsMinusOne) {
  TempDir dir;
  ChildProcess killed({kSh, "-c", "exec sleep 30"}, dir.File("killed"));
  killed.Kill();
  EXPECT_FALSE(killed.running());
  EXPECT_EQ(killed.Wait(seconds(1)), -1);
  ChildProcess signalled({kSh, "-c", "kill -USR1 $$; sleep 30"}, dir.File("signalled"));
  EXPECT_EQ(signalled.Wait(seconds(20)), -1);
}

TEST(ChildProcessTest, AppendKeepsTheLogOfAnEarlierRunAndTruncateDoesNot) {
  TempDir dir;
  const std::string log = dir.File("log");
  ChildProcess({kSh, "-c", "echo first"}, log).Wait(seconds(20));
  ChildProcess({kSh, "-c", "echo second"}, log, LogMode::kAppend).Wait(seconds(20));
  EXPECT_EQ(ReadFile(log), "first\nsecond\n");
  ChildProcess({kSh, "-c", "echo third"}, log).Wait(seconds(20));
  EXPECT_EQ(ReadFile(log), "third\n");
}

TEST(ChildProcessTest, ALogThatCannotBeOpenedFailsTheTestAndStartsNothing) {
  pid_t pid = 0;
  EXPECT_NONFATAL_FAILURE(pid = SpawnProcess({kSh, "-c", "true"}, "/nonexistent/dir/log"),
                          "cannot open the log /nonexistent/dir/log");
  EXPECT_EQ(pid, -1);
}

TEST(WaitForPortFileTest, ReadsThePortsOnceTheFileAppears) {
  TempDir dir;
  const std::string ports = dir.File("ports");
  ChildProcess child({kSh, "-c",
                      "sleep 0.2; printf 'grpc_port=4711\\nmetrics_port=4712\\n' > " + ports +
                          ".tmp; mv " + ports + ".tmp " + ports + "; exec sleep 30"},
                     dir.File("log"));
  absl::StatusOr<PortFile> got = WaitForPortFile(ports, child, seconds(20));
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(*got, (PortFile{{"grpc_port", 4711}, {"metrics_port", 4712}}));
}

TEST(WaitForPortFileTest, SaysWhenTheProcessExitsFirstOrTheFileIsNotPorts) {
  TempDir dir;
  ChildProcess quits({kSh, "-c", "echo no such flag; exit 2"}, dir.File("quits.log"));
  absl::StatusOr<PortFile> got = WaitForPortFile(dir.File("ports"), quits, seconds(20));
  EXPECT_EQ(got.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(got.status().message(), HasSubstr("exited before writing its port file"));
  EXPECT_THAT(got.status().message(), HasSubstr("no such flag"));

  WriteFile(dir.File("bad"), "grpc_port=4711\nmetrics_port=x\n");
  ChildProcess waits({kSh, "-c", "exec sleep 30"}, dir.File("waits.log"));
  got = WaitForPortFile(dir.File("bad"), waits, seconds(20));
  EXPECT_EQ(got.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(got.status().message(), HasSubstr(dir.File("bad") + ":2: 'metrics_port=x'"));

  got = WaitForPortFile(dir.File("never"), waits, milliseconds(100));
  EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded);
}

TEST(ProcessTest, IsExecutableTellsProgramsFromOtherFiles) {
  TempDir dir;
  WriteFile(dir.File("data"), "x");
  EXPECT_TRUE(IsExecutable(kSh));
  EXPECT_FALSE(IsExecutable(dir.File("data")));
  EXPECT_FALSE(IsExecutable(dir.File("missing")));
}

TEST(TempDirTest, IsAFreshFolderRemovedWithItsFiles) {
  std::string path;
  {
    TempDir dir("posecast_common_test_");
    path = dir.path();
    EXPECT_THAT(path, HasSubstr("posecast_common_test_"));
    WriteFile(dir.File("a"), std::string("x\0y", 3));
    EXPECT_EQ(ReadFile(dir.File("a")), std::string("x\0y", 3));
    EXPECT_EQ(ReadFile(dir.File("missing")), "");
  }
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(NetTest, AFreeLoopbackPortIsAUserPort) {
  const int port = FreeLoopbackPort();
  EXPECT_GT(port, 1023);
  EXPECT_LE(port, 65535);
}

TEST(ClockTest, NowUnixNsIsTheUnixTimeInNanoseconds) {
  const int64_t before_s = time(nullptr);
  const int64_t now_ns = NowUnixNs();
  const int64_t after_s = time(nullptr);
  EXPECT_GE(now_ns, (before_s - 1) * 1'000'000'000);
  EXPECT_LE(now_ns, (after_s + 1) * 1'000'000'000);
}

}  // namespace
}  // namespace posecast::testing
