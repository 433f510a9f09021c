#include "posecast/dbtools/commands.h"

#include <string_view>

#include "calibration_commands.h"

namespace posecast::dbtools {
namespace {

constexpr std::string_view kMainUsage =
    "Usage: posecast-db COMMAND [options]\n"
    "\n"
    "Builds, inspects, exports and compares posecast motion databases.\n"
    "\n"
    "Commands:\n"
    "  import       import ASF/AMC and BVH files or folders into a database\n"
    "  info         print what a database holds\n"
    "  export-bvh   write one sequence as BVH\n"
    "  export-amc   write one sequence as AMC (+ its ASF)\n"
    "  compare      joint position / angle errors between two motions\n"
    "  generate     write the procedural default database\n"
    "  eval         synthesise test motions from simulated sensors and measure the errors\n"
    "  solve        synthesise the poses of a recording of sensor frames (a take's\n"
    "               sensors.pcrec) offline, as posecast-server would\n"
    "  skeleton-model        learn a bone-length model from ASF skeletons\n"
    "  simulate-calibration  write a simulated eight-pose calibration recording\n"
    "  calibrate             fit bone lengths and sensor offsets to a calibration recording\n"
    "  calibration-poses     write the eight calibration poses as BVH (to show the actor)\n"
    "\n"
    "Run 'posecast-db COMMAND --help' for a command's options. See docs/posecast-db.md.\n";

}  // namespace

int RunPosecastDb(const Args& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) {
    err << kMainUsage;
    return kExitUsage;
  }
  const std::string& command = args[0];
  const Args rest(args.begin() + 1, args.end());
  if (command == "--help" || command == "-h" || command == "help") {
    out << kMainUsage;
    return kExitOk;
  }
  if (command == "import") return RunImport(rest, out, err);
  if (command == "info") return RunInfo(rest, out, err);
  if (command == "export-bvh") return RunExportBvh(rest, out, err);
  if (command == "export-amc") return RunExportAmc(rest, out, err);
  if (command == "compare") return RunCompare(rest, out, err);
  if (command == "generate") return RunGenerate(rest, out, err);
  if (command == "eval") return RunEval(rest, out, err);
  if (command == "solve") return RunSolve(rest, out, err);
  if (command == "skeleton-model") return RunSkeletonModel(rest, out, err);
  if (command == "simulate-calibration") return RunSimulateCalibration(rest, out, err);
  if (command == "calibrate") return RunCalibrate(rest, out, err);
  if (command == "calibration-poses") return RunCalibrationPoses(rest, out, err);
  err << "posecast-db: unknown command '" << command << "'\n"
      << "Run 'posecast-db --help' for the list of commands.\n";
  return kExitUsage;
}

}  // namespace posecast::dbtools
