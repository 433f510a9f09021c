// posecast-agent's command line (the executable only forwards argv here):
//
//   posecast-agent is900 --device /dev/ttyUSB0 [--baud 115200] | --tcp HOST:PORT  UPLINK…
//   posecast-agent hid --vid 0x.... --pid 0x....                                  UPLINK…
//   posecast-agent replay --file REC [--realtime]                                 UPLINK…
//   posecast-agent simulate [--motion FILE|DB:seq|builtin:LABEL] [--rate 40] [--loop]
//                           [--noise …]                                           UPLINK…
//   posecast-agent simulate-is900 --link PATH [--motion …] [--faults …]
//
//   UPLINK: --server HOST:PORT --actor NAME [--token-file F] [--tls …] [--map FILE]
//           [--record FILE] [--duration S] [--frames N] [--stats-json FILE] [--zero] …
//
// Every subcommand has --help. Exit codes: 0 ok (including a stop by signal, --duration,
// --frames or the end of a replay), 1 runtime error, 2 usage error. SIGINT/SIGTERM stop
// cleanly (the buffer is flushed, the counters printed); SIGUSR1 re-zeros the boresight.
#ifndef POSECAST_AGENT_CLI_H_
#define POSECAST_AGENT_CLI_H_

#include <ostream>
#include <string>
#include <vector>

#include "posecast/agent/runner.h"

namespace posecast::agent {

inline constexpr int kExitOk = 0;
inline constexpr int kExitRuntimeError = 1;
inline constexpr int kExitUsage = 2;

// `args` without the program name. Periodic lines and errors go to `err`, help and the final
// summary to `out`. `control` is how signals (or a test) stop the run.
int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
           RunControl& control);

// Installs SIGINT/SIGTERM (stop) and SIGUSR1 (re-zero) handlers, then RunCli.
int AgentMain(int argc, char** argv);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_CLI_H_
