#include "posecast/dbtools/commands.h"

#include <string>

#include "absl/strings/str_format.h"
#include "calibration_commands.h"

namespace posecast::dbtools {
namespace {

struct Command {
  const char* name;
  const char* summary;  // one line of the overview ("\n" continues it, indented)
  int (*run)(const Args&, std::ostream&, std::ostream&);
};

// Every subcommand, once: the dispatch and the overview come from here.
constexpr Command kCommands[] = {
    {"import", "import ASF/AMC and BVH files or folders into a database", RunImport},
    {"info", "print what a database holds", RunInfo},
    {"export-bvh", "write one sequence as BVH", RunExportBvh},
    {"export-amc", "write one sequence as AMC (+ its ASF)", RunExportAmc},
    {"compare", "joint position / angle errors between two motions", RunCompare},
    {"generate", "write the procedural default database", RunGenerate},
    {"eval", "synthesise test motions from simulated sensors and measure the errors", RunEval},
    {"solve",
     "synthesise the poses of a recording of sensor frames (a take's\n"
     "sensors.pcrec) offline, as posecast-server would",
     RunSolve},
    {"skeleton-model", "learn a bone-length model from ASF skeletons", RunSkeletonModel},
    {"simulate-calibration", "write a simulated eight-pose calibration recording",
     RunSimulateCalibration},
    {"calibrate", "fit bone lengths and sensor offsets to a calibration recording", RunCalibrate},
    {"calibration-poses", "write the eight calibration poses as BVH (to show the actor)",
     RunCalibrationPoses},
};

std::string MainUsage() {
  std::string usage =
      "Usage: posecast-db COMMAND [options]\n"
      "\n"
      "Builds, inspects, exports and compares posecast motion databases.\n"
      "\n"
      "Commands:\n";
  for (const Command& c : kCommands) {
    std::string line = absl::StrFormat("  %-21s ", c.name);
    for (const char* p = c.summary; *p != '\0'; ++p) {
      line += *p;
      if (*p == '\n') line += std::string(24, ' ');
    }
    usage += line + "\n";
  }
  usage += "\nRun 'posecast-db COMMAND --help' for a command's options. See docs/posecast-db.md.\n";
  return usage;
}

}  // namespace

int RunPosecastDb(const Args& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) {
    err << MainUsage();
    return kExitUsage;
  }
  const std::string& command = args[0];
  if (command == "--help" || command == "-h" || command == "help") {
    out << MainUsage();
    return kExitOk;
  }
  const Args rest(args.begin() + 1, args.end());
  for (const Command& c : kCommands) {
    if (command == c.name) return c.run(rest, out, err);
  }
  err << "posecast-db: unknown command '" << command << "'\n"
      << "Run 'posecast-db --help' for the list of commands.\n";
  return kExitUsage;
}

}  // namespace posecast::dbtools
