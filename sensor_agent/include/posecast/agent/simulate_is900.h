// `posecast-agent simulate-is900`: a simulated IS-900 on a pseudo-terminal (the is900 library's
// RunSimulatedIs900: pty raw on both ends, a symlink at --link, the protocol emulator paced at
// --rate), its six stations driven by a motion through the sensor model, with injected faults.
// The agent's is900 subcommand then opens --link like a serial port.
#ifndef POSECAST_AGENT_SIMULATE_IS900_H_
#define POSECAST_AGENT_SIMULATE_IS900_H_

#include <string>

#include "absl/status/statusor.h"
#include "posecast/is900/emulator.h"

namespace posecast::agent {

// Comma-separated faults: "garbage" (random bytes before 5 % of cycles; "garbage=P" for another
// fraction), "split" (50 % of cycles written in pieces; "split=P"), "lost" (station 5 reports
// tracking status 0 from 2 s for 3 s), "silent" (station 3 sends nothing from 2 s for 3 s), or
// explicit station windows "lost|silent:STATION:START_S:DURATION_S". Errors name the item.
absl::StatusOr<is900::FaultOptions> ParseFaultSpec(const std::string& spec);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_SIMULATE_IS900_H_
