// The `posecast-db` subcommands (import, info, export-bvh, export-amc, compare, generate, eval) as
// library functions, so that the executable is a thin main() and tests can run them in-process.
//
// Every command takes its arguments (without the program and subcommand names), writes its
// normal output to `out` and diagnostics to `err`, and returns the process exit code:
// kExitOk, kExitFailure (a runtime or data error; the message names the file and line) or
// kExitUsage (an unknown flag, a missing argument or a malformed value; the message says which).
#ifndef POSECAST_DBTOOLS_COMMANDS_H_
#define POSECAST_DBTOOLS_COMMANDS_H_

#include <ostream>
#include <string>
#include <vector>

namespace posecast::dbtools {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

using Args = std::vector<std::string>;

int RunImport(const Args& args, std::ostream& out, std::ostream& err);
int RunInfo(const Args& args, std::ostream& out, std::ostream& err);
int RunExportBvh(const Args& args, std::ostream& out, std::ostream& err);
int RunExportAmc(const Args& args, std::ostream& out, std::ostream& err);
int RunCompare(const Args& args, std::ostream& out, std::ostream& err);
int RunGenerate(const Args& args, std::ostream& out, std::ostream& err);
int RunEval(const Args& args, std::ostream& out, std::ostream& err);
int RunSolve(const Args& args, std::ostream& out, std::ostream& err);

// Dispatches on args[0] (the subcommand); `posecast-db --help` lists the subcommands.
int RunPosecastDb(const Args& args, std::ostream& out, std::ostream& err);

}  // namespace posecast::dbtools

#endif  // POSECAST_DBTOOLS_COMMANDS_H_
