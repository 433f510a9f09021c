// Calibration recordings (a stream of sensor frames captured while the actor goes through the
// calibration poses) and hold detection: finding the stretches where the actor holds still and
// averaging them robustly against the position outliers of ultrasonic tracking.
//
// Recording text format ("posecast-calibration-recording 1", documented in docs/calibration.md):
//   posecast-calibration-recording 1
//   fps 40
//   sites head torso left_hand right_hand left_ankle right_ankle
//   frames N
//   then N lines: time_s, and per site: px py pz (m) qw qx qy qz flags
// where flags is 0–3 (bit 0: position valid, bit 1: orientation valid). '#' starts a comment
// line. Errors read "<source>:<line>: <what was expected>".
#ifndef POSECAST_SYNTH_CALIBRATION_RECORDING_H_
#define POSECAST_SYNTH_CALIBRATION_RECORDING_H_

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"

namespace posecast::synth {

struct CalibrationRecording {
  double fps = 40.0;
  std::vector<SensorFrame> frames;
};

std::string WriteCalibrationRecording(const CalibrationRecording& recording);
absl::StatusOr<CalibrationRecording> ParseCalibrationRecording(std::string_view text,
                                                               std::string_view source);
absl::StatusOr<CalibrationRecording> ReadCalibrationRecording(const std::string& path);
absl::Status SaveCalibrationRecording(const std::string& path,
                                      const CalibrationRecording& recording);

struct HoldDetectionOptions {
  double window_s = 0.5;  // centred window over which stillness is judged
  // A site is still over a window when the median distance of its valid positions from their
  // median is below this (the median ignores a minority of outliers) …
  double max_position_spread_m = 0.015;
  // … and the median angle of its valid orientations from their mean is below this.
  double max_orientation_spread_deg = 2.5;
  double min_hold_s = 1.0;  // shorter still stretches are not holds
  double trim_s = 0.25;     // dropped at each end of a hold before averaging
  // A site needs valid samples in at least this fraction of a hold's frames to be averaged.
  double min_valid_fraction = 0.25;
};

struct HeldStretch {
  int first_frame = 0;  // inclusive, after trimming
  int last_frame = 0;   // inclusive
  double start_s = 0.0;
  double end_s = 0.0;
  // Robust average per site (validity false when too few valid samples). time_s = midpoint.
  SensorFrame average;
  std::array<int, kNumSensorSites> position_samples{};
  std::array<int, kNumSensorSites> position_outliers{};  // samples rejected by the trimmed mean
};

// The still stretches of `recording`, in time order. Fails on invalid options or fps.
absl::StatusOr<std::vector<HeldStretch>> DetectHolds(const CalibrationRecording& recording,
                                                     const HoldDetectionOptions& options = {});

// Robust averages used by DetectHolds, exposed for tests: coordinate-wise median, then the mean
// of the samples within max(3·MAD-distance, floor) of it; *rejected counts the others.
Eigen::Vector3d RobustMeanPosition(const std::vector<Eigen::Vector3d>& samples, int* rejected);
// Sign-aligned chordal mean of unit quaternions.
Eigen::Quaterniond MeanOrientation(const std::vector<Eigen::Quaterniond>& samples);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_RECORDING_H_
