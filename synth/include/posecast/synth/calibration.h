// Actor calibration (paper §4, eq. 3): from the actor holding eight known calibration poses,
// estimate the bone lengths s and every sensor's local rotation and translation, jointly with a
// small per-pose deviation of the actor from each target pose and each pose's root position and
// heading, by one Levenberg–Marquardt problem (Ceres):
//
//   min Σ_poses Σ_sites ρ(‖p_j(q_p, s, t_j) − p̂‖²/σ_p²) + ρ(‖Log(R̂⁻¹ R_j(q_p) r_j)‖²/σ_o²)
//       + α² ‖A s + b‖² + α² ‖A_w w‖² + Σ_poses Σ_d (q_{p,d} − q*_{p,d})² / σ_q²
//
// with ρ the Cauchy loss, A s + b the whitened skeleton prior and A_w w the bone-direction prior
// on the per-bone direction corrections w (skeleton_model.h; the bone vectors are lengths s and
// directions normalize(d̄ + E w)), plus the placement priors, and q* the target pose (all rotation
// DOFs except the root's heading; root translation and heading are free).
// Units: metres, radians (degrees where a name says so). See docs/calibration.md.
#ifndef POSECAST_SYNTH_CALIBRATION_H_
#define POSECAST_SYNTH_CALIBRATION_H_

#include <Eigen/Core>
#include <array>
#include <span>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"
#include "posecast/synth/calibration_recording.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {

inline constexpr int kNumCalibrationPoses = 8;

struct CalibrationPose {
  std::string name;     // e.g. "t_pose"
  std::string purpose;  // which unknowns it makes observable
  // Pose vector on the skeleton's DOF layout: heading 0 (facing +Z), root above the origin with
  // the lowest end site on the floor (y = 0).
  std::vector<double> pose;
};

// The eight calibration poses for a CMU-topology skeleton (they name CMU DOFs such as
// "lhumerus.rz"); fails naming the first DOF the skeleton lacks.
absl::StatusOr<std::vector<CalibrationPose>> CalibrationPoses(const Skeleton& skeleton);
// The poses as a motion, one frame per pose (fps 1), e.g. for WriteBvh so a client can show them.
absl::StatusOr<Motion> CalibrationPoseMotion(const Skeleton& skeleton);

struct CalibrationOptions {
  double position_sigma_m = 0.003;     // σ_p: IS-900 position noise (the hold average is better)
  double orientation_sigma_deg = 0.5;  // σ_o: IS-900 orientation noise
  double pose_sigma_deg = 3.0;         // σ_q of the per-pose deviation from the target
  double prior_weight = 1.0;           // α on the skeleton prior (1: the learnt Gaussian)
  // Placement prior: each sensor's offset is near its nominal spot (SensorLayout::DefaultFor),
  // per axis σ_t and σ_r (0 disables). It only matters along directions the poses barely
  // observe, e.g. an ankle sensor's offset along the tibia against the femur length.
  double placement_sigma_m = 0.03;
  double placement_sigma_deg = 15.0;
  double robust_scale = 3.0;  // Cauchy scale, in units of σ
  int max_iterations = 100;
  // Each site needs valid position and orientation in at least this many held poses.
  int min_poses_per_sensor = 5;
  // A held stretch matches a target pose when the RMS difference of their heading-invariant
  // signatures (inter-sensor distances, heights, relative orientation angles) is below this.
  double max_signature_rms_m = 0.15;
  // The recording goes through the eight poses in order this many times. Each round adds eight
  // holds with their own deviation from the targets; the offset error falls about as 1/√rounds
  // (docs/calibration.md, "Offsets and the actor's imperfection").
  int rounds = 1;
  // Calibrate bone vectors: also a 2-DOF direction correction per bone, regularised by the
  // model's direction prior (α on it too). Without a direction prior in the model (a version-1
  // file) the template's directions are kept, as with false.
  bool calibrate_directions = true;
  bool compute_uncertainty = true;
  HoldDetectionOptions holds;
};

// One held pose: which calibration pose (in which round through the eight), and the averaged
// readings.
struct PoseObservation {
  int pose = 0;
  SensorFrame reading;
  double start_s = 0.0;  // of the held stretch (0 when not from a recording)
  double end_s = 0.0;
  double signature_rms_m = 0.0;
  int round = 0;  // from 0; informational (every hold gets its own deviation unknowns either way)
};

struct SensorCalibration {
  SensorSite site = SensorSite::kHead;
  std::string joint;
  RigidTransform offset;  // sensor frame in the joint frame
  Eigen::Vector3d translation_sd_m = Eigen::Vector3d::Zero();
  double rotation_sd_deg = 0.0;  // per-axis σ of the rotation (largest of the three)
  int poses_used = 0;
};

struct CalibrationResult {
  Skeleton skeleton;    // template with the calibrated lengths (and directions)
  SensorLayout layout;  // calibrated offsets on `skeleton`
  std::vector<std::string> bone_names;
  std::vector<double> bone_lengths_m;
  std::vector<double> bone_length_sd_m;
  std::vector<double> prior_lengths_m;  // the model's mean
  // Unit ASF bone directions (global rest frame) of `skeleton`, the model's mean ones, the angle
  // between them and its σ (0 when directions were not calibrated).
  std::vector<Eigen::Vector3d> bone_directions;
  std::vector<Eigen::Vector3d> prior_directions;
  std::vector<double> bone_direction_change_deg;
  std::vector<double> bone_direction_sd_deg;
  bool directions_calibrated = false;
  // Whether some sensor hangs below the bone (so its length is measured, not only inferred
  // from the prior).
  std::vector<bool> bone_observed;
  Eigen::VectorXd model_coefficients;
  std::array<SensorCalibration, kNumSensorSites> sensors;
  std::vector<PoseObservation> observations;
  std::vector<std::vector<double>> solved_poses;  // per observation
  // Per observation and site: misfit after the solve (NaN when that reading was invalid).
  std::vector<std::array<double, kNumSensorSites>> position_residual_mm;
  std::vector<std::array<double, kNumSensorSites>> orientation_residual_deg;
  double rms_position_mm = 0.0;
  double rms_orientation_deg = 0.0;
  double max_pose_deviation_deg = 0.0;
  bool converged = false;
  int iterations = 0;
  std::string termination;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  double solve_seconds = 0.0;
  double total_seconds = 0.0;  // including hold detection when from a recording
  std::vector<std::string> warnings;
};

// Matches held stretches to the calibration poses in order, `options.rounds` times (an ordered
// alignment that may skip extra stretches). Fails naming every pose that no stretch matches.
absl::StatusOr<std::vector<PoseObservation>> MatchHolds(const SkeletonModel& model,
                                                        std::span<const HeldStretch> holds,
                                                        const CalibrationOptions& options = {});

// The heading-invariant signature RMS (m) between a held reading and calibration pose `pose` on
// the model's template with the nominal layout — what MatchHolds compares with
// max_signature_rms_m. Fails on a bad pose index.
absl::StatusOr<double> PoseSignatureRms(const SkeletonModel& model, int pose,
                                        const SensorFrame& reading);

// Solves from held-pose observations (every pose at least once; a pose held again, e.g. in a
// second round, adds its own deviation unknowns). Fails naming the problem when
// the unknowns cannot be determined: a missing pose, a site never (or too rarely) valid.
absl::StatusOr<CalibrationResult> Calibrate(const SkeletonModel& model,
                                            std::span<const PoseObservation> observations,
                                            const CalibrationOptions& options = {});

// DetectHolds + MatchHolds + Calibrate; also fails when a site is never valid in the recording.
absl::StatusOr<CalibrationResult> CalibrateRecording(const SkeletonModel& model,
                                                     const CalibrationRecording& recording,
                                                     const CalibrationOptions& options = {});

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_H_
