// The posecast-db executable as a process (e2e_test): main() hands its arguments and streams to
// the library (RunPosecastDb, which posecast_db_test.cc tests in-process) and exits with its code,
// and a program built for a newer CPU says how to rebuild it (core/cpu_check, under qemu-user).
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "posecast/dbtools/commands.h"
#include "tests/common/files.h"

extern char** environ;

namespace posecast {
namespace {

using ::testing::HasSubstr;

struct ToolResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class PosecastDbProcessTest : public ::testing::Test {
 protected:
  std::string Path(const std::string& name) const { return dir_.File(name); }

  // Runs the posecast-db command line `args` (without the program name) in-process, capturing
  // what it writes to stdout and stderr.
  ToolResult Run(const std::vector<std::string>& args) {
    std::ostringstream out, err;
    ToolResult result;
    result.exit_code = dbtools::RunPosecastDb(args, out, err);
    result.out = out.str();
    result.err = err.str();
    return result;
  }

  // Runs `command` as a process (its program found on PATH), capturing stdout and stderr.
  ToolResult RunCommand(std::vector<std::string> command) {
    const std::string out_path = dir_.File("stdout.txt");
    const std::string err_path = dir_.File("stderr.txt");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    std::vector<char*> argv;
    for (std::string& a : command) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    ToolResult result;
    const int spawn = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (spawn != 0) {
      ADD_FAILURE() << "cannot start " << command[0];
      return result;
    }
    int status = 0;
    waitpid(pid, &status, 0);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    result.out = testing::ReadFile(out_path);
    result.err = testing::ReadFile(err_path);
    return result;
  }

  testing::TempDir dir_{"posecast_db_process_"};
};

// main() hands argv without the program name to RunPosecastDb, stdout and stderr as its streams,
// and exits with what it returns.
TEST_F(PosecastDbProcessTest, TheExecutableForwardsItsArgumentsStreamsAndExitCode) {
  const ToolResult help = RunCommand({POSECAST_DB_TOOL, "--help"});
  EXPECT_EQ(help.exit_code, 0) << help.err;
  EXPECT_EQ(help.out, Run({"--help"}).out);
  EXPECT_EQ(help.err, "");
  const ToolResult usage = RunCommand({POSECAST_DB_TOOL, "info", Path("a.pcdb"), "extra"});
  EXPECT_EQ(usage.exit_code, 2);
  EXPECT_THAT(usage.err, HasSubstr("posecast-db info: unexpected argument 'extra'"));
  EXPECT_EQ(usage.out, "");
  const ToolResult failed = RunCommand({POSECAST_DB_TOOL, "info", Path("missing.pcdb")});
  EXPECT_EQ(failed.exit_code, 1);
  EXPECT_THAT(failed.err, HasSubstr(Path("missing.pcdb")));
  const ToolResult generated = RunCommand({POSECAST_DB_TOOL, "generate", "--out", Path("g.pcdb"),
                                           "--seconds", "1", "--variations", "1", "--json"});
  ASSERT_EQ(generated.exit_code, 0) << generated.err;
  EXPECT_EQ(nlohmann::json::parse(generated.out)["sequences"], 5);
}

// A program compiled for x86-64-v3 (the default on a build machine that has it) started on an
// older CPU, here one qemu-user emulates, says how to rebuild it instead of dying of an illegal
// instruction (core/cpu_check).
TEST_F(PosecastDbProcessTest, OnACpuOlderThanItsBuildAProgramSaysHowToRebuildIt) {
  if (std::string(POSECAST_CPU_LEVEL) != "x86-64-v3") {
    GTEST_SKIP() << "compiled for " << POSECAST_CPU_LEVEL << ": there is no CPU check";
  }
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "qemu-user cannot run AddressSanitizer programs (their shadow memory mapping)";
#endif
  if (std::system("command -v qemu-x86_64 >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "qemu-x86_64 is not installed (Debian qemu-user; scripts/setup.sh installs it)";
  }
  const ToolResult old =
      RunCommand({"qemu-x86_64", "-cpu", "Westmere", POSECAST_DB_TOOL, "--help"});
  EXPECT_EQ(old.exit_code, 1);
  EXPECT_THAT(old.err, HasSubstr("posecast: this program was compiled for x86-64-v3 CPUs (AVX2, "
                                 "FMA, BMI2: Intel Haswell, AMD Excavator or newer) and this CPU "
                                 "is older; rebuild with cmake -DPOSECAST_CPU=baseline"));
  EXPECT_EQ(old.out, "");  // nothing else ran
  const ToolResult v3 = RunCommand({"qemu-x86_64", "-cpu", "max", POSECAST_DB_TOOL, "--help"});
  EXPECT_EQ(v3.exit_code, 0) << v3.err;
  EXPECT_THAT(v3.out, HasSubstr("Usage: posecast-db"));
}

}  // namespace
}  // namespace posecast
