// Residuals of the calibration problem (paper §4, eq. 3), each a Ceres cost function with an
// analytic Jacobian (checked by ceres::GradientChecker in tests/synth/calibration_costs_test.cc).
//
// Parameter blocks: a pose q (num_dofs values, metres/radians), the bone lengths s (metres,
// BoneNames() order), a sensor's local translation t (3, metres, in its joint's frame) and local
// rotation (4, unit quaternion w x y z, ceres::QuaternionManifold). Forward kinematics with s as a
// variable: joint k's offset is u_p·s_p when its parent p is a bone (u_p = C_p⁻¹·d_p, asf.h),
// its fixed offset otherwise (children of the root). With bone-direction corrections w (2 per
// bone, skeleton_model.h) the offset is C_p⁻¹·normalize(d̄_p + E_p·w_p)·s_p instead, d̄_p the
// skeleton's ASF direction and E_p = BoneDirectionBasis(d̄_p).
#ifndef POSECAST_SYNTH_CALIBRATION_COSTS_H_
#define POSECAST_SYNTH_CALIBRATION_COSTS_H_

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/skeleton.h"
#include "posecast/synth/so3.h"

namespace posecast::synth {

// The skeleton's kinematic structure with bone lengths factored out. Immutable, shared by the
// cost functions (which must not outlive it).
class BoneLengthKinematics {
 public:
  // Fails unless every non-root joint has ASF data and only rotation DOFs.
  static absl::StatusOr<BoneLengthKinematics> Create(const Skeleton& skeleton);

  int num_dofs() const { return num_dofs_; }
  int num_bones() const { return static_cast<int>(joints_.size()) - 1; }
  // Joints from the root to `joint`, inclusive.
  const std::vector<int>& chain(int joint) const { return chains_[joint]; }

  // Per chain joint: global frame, and per DOF of the chain its world axis and the origin it
  // turns about (translation DOFs: axis only). Sized by Evaluate.
  struct ChainState {
    std::vector<RigidTransform> frames;       // one per chain joint
    std::vector<int> dof_index;               // pose index of each chain DOF
    std::vector<Eigen::Vector3d> dof_axis;    // world axis
    std::vector<Eigen::Vector3d> dof_origin;  // world joint origin
    std::vector<bool> dof_is_rotation;
    std::vector<int> bone_index;             // bones whose length moves the chain's end
    std::vector<Eigen::Vector3d> bone_axis;  // world direction of that bone (∂end/∂s_b)
    // ∂end/∂w_b (world, 3×2) of the same bones; filled only when corrections are given.
    std::vector<Eigen::Matrix<double, 3, 2>> bone_direction_jacobian;
  };
  // Global frame of `joint` for pose q, lengths s and, unless w is null, direction corrections w
  // (raw arrays of num_dofs / num_bones / 2·num_bones).
  void Evaluate(int joint, const double* q, const double* s, ChainState* state,
                const double* w = nullptr) const;

 private:
  struct JointData {
    int parent = -1;
    Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();  // used when the parent is not a bone
    Eigen::Vector3d parent_bone_unit = Eigen::Vector3d::Zero();             // u_p
    Eigen::Quaterniond parent_bone_c_inv = Eigen::Quaterniond::Identity();  // C_p⁻¹
    Eigen::Vector3d parent_bone_direction = Eigen::Vector3d::Zero();        // d̄_p
    Eigen::Matrix<double, 3, 2> parent_bone_basis = Eigen::Matrix<double, 3, 2>::Zero();  // E_p
    Eigen::Quaterniond pre_rotation = Eigen::Quaterniond::Identity();
    std::array<Axis, 3> axes{};
    std::array<int, 3> rotation_dofs{-1, -1, -1};
    std::array<int, 3> translation_dofs{-1, -1, -1};
  };
  std::vector<JointData> joints_;
  std::vector<std::vector<int>> chains_;
  int num_dofs_ = 0;
};

// Sensor position misfit (p(q, s, t) − measured) / σ: blocks q, s, t and, with_directions, the
// bone-direction corrections w (2·num_bones); 3 residuals.
class SensorPositionCalibrationCost : public ceres::CostFunction {
 public:
  SensorPositionCalibrationCost(const BoneLengthKinematics* kinematics, int joint,
                                const Eigen::Vector3d& measured_m, double sigma_m,
                                bool with_directions = false);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  static ceres::CostFunction* Create(const BoneLengthKinematics* kinematics, int joint,
                                     const Eigen::Vector3d& measured_m, double sigma_m,
                                     bool with_directions = false) {
    return new SensorPositionCalibrationCost(kinematics, joint, measured_m, sigma_m,
                                             with_directions);
  }

 private:
  const BoneLengthKinematics* kinematics_;
  int joint_;
  bool with_directions_;
  Eigen::Vector3d measured_;
  double inv_sigma_;
};

// Sensor orientation misfit Log(measured⁻¹ · R_joint(q) · r) / σ (radians): blocks q and the
// sensor rotation r (w x y z); 3 residuals.
class SensorOrientationCalibrationCost : public ceres::CostFunction {
 public:
  SensorOrientationCalibrationCost(const BoneLengthKinematics* kinematics, int joint,
                                   const Eigen::Quaterniond& measured, double sigma_rad);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  static ceres::CostFunction* Create(const BoneLengthKinematics* kinematics, int joint,
                                     const Eigen::Quaterniond& measured, double sigma_rad) {
    return new SensorOrientationCalibrationCost(kinematics, joint, measured, sigma_rad);
  }

 private:
  const BoneLengthKinematics* kinematics_;
  int joint_;
  Eigen::Quaterniond measured_;
  double inv_sigma_;
};

// weight · (A·x + b): the skeleton prior (SkeletonModel::prior_matrix/offset) on s.
class LinearPriorCost : public ceres::CostFunction {
 public:
  LinearPriorCost(Eigen::MatrixXd a, Eigen::VectorXd b, double weight);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  static ceres::CostFunction* Create(Eigen::MatrixXd a, Eigen::VectorXd b, double weight) {
    return new LinearPriorCost(std::move(a), std::move(b), weight);
  }

 private:
  Eigen::MatrixXd a_;
  Eigen::VectorXd b_;
  double weight_;
};

// (q_d − target_d) / σ for each listed DOF d: how far the actor strays from the target pose.
class PoseDeviationCost : public ceres::CostFunction {
 public:
  PoseDeviationCost(std::vector<double> target, std::vector<int> dofs, double sigma_rad);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  static ceres::CostFunction* Create(std::vector<double> target, std::vector<int> dofs,
                                     double sigma_rad) {
    return new PoseDeviationCost(std::move(target), std::move(dofs), sigma_rad);
  }

 private:
  std::vector<double> target_;
  std::vector<int> dofs_;
  double inv_sigma_;
};

// Log(nominal⁻¹ · r) / σ for a rotation r (w x y z, QuaternionManifold): keeps a sensor's rotation
// near its nominal one.
class RotationPriorCost : public ceres::CostFunction {
 public:
  RotationPriorCost(const Eigen::Quaterniond& nominal, double sigma_rad);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;
  static ceres::CostFunction* Create(const Eigen::Quaterniond& nominal, double sigma_rad) {
    return new RotationPriorCost(nominal, sigma_rad);
  }

 private:
  Eigen::Quaterniond nominal_;
  double inv_sigma_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_COSTS_H_
