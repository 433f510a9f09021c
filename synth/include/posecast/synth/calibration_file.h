// The calibration file (docs/calibration.md, "Calibration files"): JSON with "format"
// "posecast-calibration", version 1, as `posecast-db calibrate --json` writes it and as
// posecast-server keeps each actor's applied calibration in its state directory. It holds the
// whole result (lengths, σs, offsets, residuals) and, in "skeleton_asf" and "sensors", the body:
// the calibrated skeleton and the sensor layout, which is all a reader needs. The truth file of
// `posecast-db simulate-calibration` has the same body fields (and no "format").
#ifndef POSECAST_SYNTH_CALIBRATION_FILE_H_
#define POSECAST_SYNTH_CALIBRATION_FILE_H_

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"

namespace posecast::synth {

struct CalibrationResult;
class SkeletonModel;

// Who and when, recorded by the server (optional in the file; empty / 0 when absent).
struct CalibrationFileInfo {
  std::string actor;
  int64_t calibrated_unix_ns = 0;
};

// The body of a calibration (or truth) file.
struct CalibratedBody {
  Skeleton skeleton;
  SensorLayout layout;
  double rms_position_mm = 0.0;  // 0 when the file has none (a truth file)
  double rms_orientation_deg = 0.0;
  CalibrationFileInfo info;
};

// Parses the text of a calibration or truth file. `name` (usually the path) prefixes every
// error, which names the field: "bob.json: sensors.left_hand.rotation_wxyz: not a unit
// quaternion". A "format" other than "posecast-calibration" or a "version" other than 1 is
// refused; so is a layout that does not fit the skeleton.
absl::StatusOr<CalibratedBody> ParseCalibrationFile(std::string_view text, std::string_view name);
absl::StatusOr<CalibratedBody> ReadCalibrationFile(const std::string& path);

// The same file made the calibration of `info.actor` at `info.calibrated_unix_ns` (how the server
// keeps an imported file): "format" and "version" are set (a truth file becomes a calibration
// file), "actor" and "calibrated_unix_ns" are replaced (removed when empty / 0), every other
// field is kept as it was, in its order. Fails like ParseCalibrationFile on a file it refuses.
absl::StatusOr<std::string> StampCalibrationFile(std::string_view text, std::string_view name,
                                                 const CalibrationFileInfo& info);
// The same, with the body the file was read as (its `info` the new one): one parse for a caller
// that needs both (the server importing a file).
struct StampedCalibration {
  CalibratedBody body;
  std::string text;
};
absl::StatusOr<StampedCalibration> StampCalibration(std::string_view text, std::string_view name,
                                                    const CalibrationFileInfo& info);

// The sensor placement ("sensors": joint, translation_m, rotation_wxyz per site) of a truth or
// calibration file, and its "bone_lengths_m" when present (empty otherwise). No skeleton needed.
struct SensorPlacement {
  std::array<SiteAttachment, kNumSensorSites> sites;
  std::map<std::string, double> bone_lengths_m;
};
absl::StatusOr<SensorPlacement> ParseSensorPlacement(std::string_view text, std::string_view name);

// The file for a calibration result (its pose names from the model's calibration poses).
// Fails only when the calibrated skeleton cannot be written as ASF.
absl::StatusOr<std::string> CalibrationFileText(const CalibrationResult& result,
                                                const SkeletonModel& model,
                                                const CalibrationFileInfo& info = {});

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_FILE_H_
