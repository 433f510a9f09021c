// posecast-db skeleton-model, simulate-calibration, calibrate and calibration-poses
// (docs/calibration.md). Same
// contract as commands.h: arguments without program and subcommand names, output to `out`,
// diagnostics to `err`, the exit code returned (1 also for a rejected calibration).
#ifndef POSECAST_DATABASE_TOOLS_CALIBRATION_COMMANDS_H_
#define POSECAST_DATABASE_TOOLS_CALIBRATION_COMMANDS_H_

#include <ostream>

#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {

int RunSkeletonModel(const Args& args, std::ostream& out, std::ostream& err);
int RunSimulateCalibration(const Args& args, std::ostream& out, std::ostream& err);
int RunCalibrate(const Args& args, std::ostream& out, std::ostream& err);
int RunCalibrationPoses(const Args& args, std::ostream& out, std::ostream& err);

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_CALIBRATION_COMMANDS_H_
