// The calibration solve (calibration.h) as the steps of one Levenberg–Marquardt problem, in the
// shape of Ceres's examples/slam/pose_graph_3d: Validate the options and the observations,
// Initialize the unknowns, Build the ceres::Problem over them, Solve it, and Summarize the
// solution (uncertainty, calibrated body, misfits) as a CalibrationResult. Calibrate() runs the
// five in that order, once; a step may only follow the ones before it.
//
// The object owns the unknowns — bone lengths s (m), direction corrections w, each sensor's
// offset translation t (m) and rotation r (w x y z), each held pose q (the skeleton's DOF layout,
// radians) — and the problem points into them, so it is neither copied nor moved. Not
// thread-safe; one problem per calibration. Private to synth/.
#ifndef POSECAST_SYNTH_SRC_CALIBRATION_PROBLEM_H_
#define POSECAST_SYNTH_SRC_CALIBRATION_PROBLEM_H_

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <array>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_costs.h"

namespace posecast::synth {

// "calibration rejected: <why>" (FailedPrecondition): the observations cannot determine the
// unknowns.
absl::Status CalibrationRejected(std::string_view why);

class CalibrationProblem {
 public:
  // Keeps references to `model`, `observations` and `options`: they must outlive the problem.
  CalibrationProblem(const SkeletonModel& model, std::span<const PoseObservation> observations,
                     const CalibrationOptions& options);
  CalibrationProblem(const CalibrationProblem&) = delete;
  CalibrationProblem& operator=(const CalibrationProblem&) = delete;

  // Checks the options, the model's template (the calibration poses, the nominal sensor layout,
  // the bone-length kinematics) and that the observations determine every unknown: each pose held
  // at least once, each sensor valid often enough. Fails naming the first problem; warns (in the
  // result) about sensors that were invalid in some holds.
  absl::Status Validate();
  // The starting point: the model's mean lengths, no direction correction, the nominal sensor
  // offsets, each hold's target pose turned and moved onto its torso reading, and each sensor's
  // rotation as the mean of R_joint⁻¹ · R_measured over the holds.
  void Initialize();
  // The cost of calibration.h: per hold and valid reading a Cauchy-robust position and
  // orientation residual, per hold the deviation from its target pose, the skeleton and direction
  // priors, the placement priors; lengths bounded below, rotations on the quaternion manifold.
  void Build();
  // Levenberg–Marquardt with a dense Schur complement (the holds eliminated first). Fails when
  // Ceres fails or the cost is not finite.
  absl::Status Solve();
  // The result: the solution, its uncertainty, the calibrated skeleton and layout, and the
  // misfit of every reading. total_seconds is left to the caller.
  absl::StatusOr<CalibrationResult> Summarize();

 private:
  // The column of each parameter block in the Jacobian over the poses and the shared unknowns.
  struct JacobianColumns {
    std::vector<double*> blocks;  // poses first, then lengths, corrections, t and r per site
    int lengths = 0;              // first shared column
    int directions = 0;           // of corrections (when calibrated)
    std::array<int, kNumSensorSites> translation{};  // -1: not in the problem
    std::array<int, kNumSensorSites> rotation{};
    int total = 0;
  };
  JacobianColumns Columns();
  // Marginal covariance of the shared unknowns (columns from `lengths` on) from the Jacobian at
  // the solution; nullopt when the information matrix is singular.
  std::optional<Eigen::MatrixXd> SharedCovariance(const JacobianColumns& columns,
                                                  const ceres::CRSMatrix& jacobian);
  // Fills the result's length, direction and sensor offset σs (zero without compute_uncertainty).
  void EstimateUncertainty();
  // The template with the calibrated lengths (and directions) and the calibrated sensor layout.
  absl::Status CalibratedBody(Skeleton* skeleton, SensorLayout* layout);
  // Per hold and site the position (mm) and orientation (degrees) misfit on the calibrated body,
  // their RMS, and the largest deviation from a target pose.
  void Misfits(const Skeleton& skeleton, const SensorLayout& layout);

  const SkeletonModel& model_;
  const Skeleton& skeleton_;
  std::span<const PoseObservation> observations_;
  const CalibrationOptions& options_;

  // Validate.
  std::vector<CalibrationPose> targets_;
  std::optional<SensorLayout> nominal_;
  std::optional<BoneLengthKinematics> kinematics_;
  int num_dofs_ = 0;
  int num_bones_ = 0;
  CalibrationResult result_;

  // Initialize: the unknowns, and what the residuals need of the skeleton.
  bool with_directions_ = false;
  std::vector<double> lengths_;
  std::vector<double> corrections_;  // w, 2 per bone
  std::array<Eigen::Vector3d, kNumSensorSites> translation_;
  std::array<Eigen::Vector4d, kNumSensorSites> rotation_;  // w x y z
  std::array<int, kNumSensorSites> site_joint_{};
  std::vector<std::vector<double>> q_;  // per hold
  std::optional<int> heading_dof_;
  std::vector<int> deviation_dofs_;  // Build: the rotation DOFs but the heading

  // Build.
  std::unique_ptr<ceres::Problem> problem_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_SRC_CALIBRATION_PROBLEM_H_
