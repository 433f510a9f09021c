// Simulated calibration sessions for tests and `posecast-db simulate-calibration`: a subject's
// true skeleton goes through the eight calibration poses (each held, with smooth transitions
// between them), wearing sensors placed off their nominal spots, held imperfectly, and tracked
// with IS-900-like noise and ultrasonic position outliers (SynthesizeSignals). Deterministic for
// a seed (own generator: the same seed gives the same session on every platform).
#ifndef POSECAST_SYNTH_CALIBRATION_SIMULATION_H_
#define POSECAST_SYNTH_CALIBRATION_SIMULATION_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/sensor_signals.h"
#include "posecast/synth/calibration_recording.h"

namespace posecast::synth {

struct CalibrationSimulationOptions {
  uint64_t seed = 1;
  double fps = 40.0;
  double hold_s = 2.0;        // each pose held this long
  double transition_s = 1.0;  // smooth (cosine-eased) move between poses
  int rounds = 1;             // the eight poses in order, this many times (fresh deviations)
  // Sensor placement off the nominal (SensorLayout::DefaultFor) spot: a translation of random
  // direction and magnitude up to this, and a rotation about a random axis by up to ± this.
  double max_offset_translation_m = 0.05;
  double max_offset_rotation_deg = 20.0;
  // Every rotation DOF of each held pose is off its target by a uniform ± this.
  double max_pose_error_deg = 5.0;
  // Slow sway while holding (amplitude per rotation DOF), so that holds are not perfectly still.
  double sway_deg = 0.2;
  SignalOptions signals = {.position_noise_m = 0.003,
                           .orientation_noise_deg = 0.5,
                           .outlier_fraction = 0.02,
                           .outlier_min_m = 0.20,
                           .outlier_max_m = 0.50};
};

struct SimulatedCalibration {
  CalibrationRecording recording;
  SensorLayout layout;                          // the true sensor placement
  std::vector<std::vector<double>> held_poses;  // the poses actually held (8 per round)
  Motion motion;                                // the ground-truth motion behind the recording
};

// Fails when the skeleton lacks the CMU joints/DOFs the poses and layout need, or options are
// out of range.
absl::StatusOr<SimulatedCalibration> SimulateCalibrationSession(
    const Skeleton& truth, const CalibrationSimulationOptions& options = {});

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_SIMULATION_H_
