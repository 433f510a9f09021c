// Bodies for `posecast-db eval` from calibration files (docs/calibration.md): the calibrated
// skeleton and sensor offsets that `posecast-db calibrate --json` writes, the uncalibrated mean
// skeleton of a skeleton model with the nominal offsets, and the true sensor placement that
// `posecast-db simulate-calibration --truth` writes (for synthesising the signals).
#ifndef POSECAST_DATABASE_TOOLS_CALIBRATION_BODY_H_
#define POSECAST_DATABASE_TOOLS_CALIBRATION_BODY_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/evaluation.h"

namespace posecast::dbtools {

// The calibrated body of a `calibrate --json` file (its "skeleton_asf" and "sensors").
absl::StatusOr<synth::EvalBody> ReadCalibratedBody(const std::string& path);
// The model's mean skeleton (template) with the nominal sensor layout.
absl::StatusOr<synth::EvalBody> MeanBody(const std::string& model_path);

// The sensor placement of a truth or calibration JSON (ParseSensorPlacement).
absl::StatusOr<synth::SensorPlacement> ReadSensorPlacement(const std::string& path);
// Fails naming the first bone whose length differs by more than 0.1 mm (relative 1e-4) from the
// placement's bone_lengths_m, i.e. the file describes another subject than `skeleton`.
absl::Status CheckSameSubject(const synth::SensorPlacement& placement, const std::string& path,
                              const Skeleton& skeleton, const std::string& what);

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_CALIBRATION_BODY_H_
