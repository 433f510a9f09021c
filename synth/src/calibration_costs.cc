#include "posecast/synth/calibration_costs.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {
namespace {

Eigen::Vector3d UnitAxis(Axis axis) { return Eigen::Vector3d::Unit(static_cast<int>(axis)); }

}  // namespace

absl::StatusOr<BoneLengthKinematics> BoneLengthKinematics::Create(const Skeleton& skeleton) {
  BoneLengthKinematics k;
  k.num_dofs_ = skeleton.num_dofs();
  const int n = skeleton.num_joints();
  k.joints_.resize(n);
  k.chains_.resize(n);
  for (int j = 0; j < n; ++j) {
    const RawJoint& raw = skeleton.joint(j);
    if (j > 0) {
      if (!raw.asf.has_value()) {
        return absl::InvalidArgumentError(StrCat(
            "joint '", raw.name, "' has no ASF bone data (calibration needs an ASF skeleton)"));
      }
      for (const RawDof& dof : raw.dofs) {
        if (!IsRotation(dof.type)) {
          return absl::InvalidArgumentError(StrCat(
              "bone '", raw.name, "' has a translation DOF; calibration needs rotations only"));
        }
      }
    }
    JointData& d = k.joints_[j];
    d.parent = skeleton.parent(j);
    d.offset_m = raw.offset_m;
    if (d.parent > 0) {
      const AsfBone& bone = *skeleton.joint(d.parent).asf;
      const Eigen::Quaterniond c = EulerToQuaternion(bone.axis_order, bone.axis_rad).normalized();
      d.parent_bone_unit = c.conjugate() * bone.direction;
      d.parent_bone_c_inv = c.conjugate();
      d.parent_bone_direction = bone.direction;
      d.parent_bone_basis = BoneDirectionBasis(bone.direction);
    }
    d.pre_rotation = raw.pre_rotation;
    d.axes = EulerAxes(raw.rotation_order);
    d.rotation_dofs = skeleton.rotation_dofs(j);
    d.translation_dofs = skeleton.translation_dofs(j);
    if (d.parent >= 0) k.chains_[j] = k.chains_[d.parent];
    k.chains_[j].push_back(j);
  }
  return k;
}

void BoneLengthKinematics::Evaluate(int joint, const double* q, const double* s, ChainState* state,
                                    const double* w) const {
  const std::vector<int>& chain = chains_[joint];
  state->frames.resize(chain.size());
  state->dof_index.clear();
  state->dof_axis.clear();
  state->dof_origin.clear();
  state->dof_is_rotation.clear();
  state->bone_index.clear();
  state->bone_axis.clear();
  state->bone_direction_jacobian.clear();
  RigidTransform parent;
  for (size_t c = 0; c < chain.size(); ++c) {
    const int j = chain[c];
    const JointData& d = joints_[j];
    Eigen::Vector3d offset = d.offset_m;
    if (d.parent > 0 && w == nullptr) {
      offset = d.parent_bone_unit * s[d.parent - 1];
      state->bone_index.push_back(d.parent - 1);
      state->bone_axis.push_back(parent.rotation * d.parent_bone_unit);
    } else if (d.parent > 0) {
      const int b = d.parent - 1;
      const Eigen::Vector3d n =
          d.parent_bone_direction + d.parent_bone_basis * Eigen::Vector2d(w[2 * b], w[2 * b + 1]);
      const double norm = n.norm();
      const Eigen::Vector3d dir = n / norm;
      const Eigen::Vector3d unit = d.parent_bone_c_inv * dir;
      offset = unit * s[b];
      state->bone_index.push_back(b);
      state->bone_axis.push_back(parent.rotation * unit);
      const Eigen::Matrix3d to_world =
          (parent.rotation * d.parent_bone_c_inv).toRotationMatrix() * s[b];
      state->bone_direction_jacobian.push_back(
          to_world * (Eigen::Matrix3d::Identity() - dir * dir.transpose()) * d.parent_bone_basis /
          norm);
    }
    for (int a = 0; a < 3; ++a) {
      const int dof = d.translation_dofs[a];
      if (dof < 0) continue;
      offset[a] = q[dof];
      state->dof_index.push_back(dof);
      state->dof_axis.push_back(parent.rotation * Eigen::Vector3d::Unit(a));
      state->dof_origin.push_back(Eigen::Vector3d::Zero());
      state->dof_is_rotation.push_back(false);
    }
    RigidTransform frame;
    frame.translation_m = parent * offset;
    Eigen::Quaterniond r = parent.rotation * d.pre_rotation;
    for (int slot = 0; slot < 3; ++slot) {
      const int dof = d.rotation_dofs[slot];
      if (dof < 0) continue;
      state->dof_index.push_back(dof);
      state->dof_axis.push_back(r * UnitAxis(d.axes[slot]));
      state->dof_origin.push_back(frame.translation_m);
      state->dof_is_rotation.push_back(true);
      r = r * AxisRotation(d.axes[slot], q[dof]);
    }
    frame.rotation = r;
    state->frames[c] = frame;
    parent = frame;
  }
}

SensorPositionCalibrationCost::SensorPositionCalibrationCost(const BoneLengthKinematics* kinematics,
                                                             int joint,
                                                             const Eigen::Vector3d& measured_m,
                                                             double sigma_m, bool with_directions)
    : kinematics_(kinematics),
      joint_(joint),
      with_directions_(with_directions),
      measured_(measured_m),
      inv_sigma_(1.0 / sigma_m) {
  set_num_residuals(3);
  mutable_parameter_block_sizes()->push_back(kinematics->num_dofs());
  mutable_parameter_block_sizes()->push_back(kinematics->num_bones());
  mutable_parameter_block_sizes()->push_back(3);
  if (with_directions) mutable_parameter_block_sizes()->push_back(2 * kinematics->num_bones());
}

bool SensorPositionCalibrationCost::Evaluate(double const* const* parameters, double* residuals,
                                             double** jacobians) const {
  BoneLengthKinematics::ChainState state;
  kinematics_->Evaluate(joint_, parameters[0], parameters[1], &state,
                        with_directions_ ? parameters[3] : nullptr);
  const RigidTransform& frame = state.frames.back();
  const Eigen::Vector3d t(parameters[2][0], parameters[2][1], parameters[2][2]);
  const Eigen::Vector3d p = frame * t;
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = (p - measured_) * inv_sigma_;
  if (jacobians == nullptr) return true;
  if (jacobians[0] != nullptr) {
    const int n = kinematics_->num_dofs();
    Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>> jq(jacobians[0], 3, n);
    jq.setZero();
    for (size_t i = 0; i < state.dof_index.size(); ++i) {
      const Eigen::Vector3d& a = state.dof_axis[i];
      jq.col(state.dof_index[i]) +=
          (state.dof_is_rotation[i] ? Eigen::Vector3d(a.cross(p - state.dof_origin[i])) : a) *
          inv_sigma_;
    }
  }
  if (jacobians[1] != nullptr) {
    const int nb = kinematics_->num_bones();
    Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>> js(jacobians[1], 3, nb);
    js.setZero();
    for (size_t i = 0; i < state.bone_index.size(); ++i) {
      js.col(state.bone_index[i]) += state.bone_axis[i] * inv_sigma_;
    }
  }
  if (jacobians[2] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> jt(jacobians[2]);
    jt = frame.rotation.toRotationMatrix() * inv_sigma_;
  }
  if (with_directions_ && jacobians[3] != nullptr) {
    const int nw = 2 * kinematics_->num_bones();
    Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>> jw(jacobians[3], 3, nw);
    jw.setZero();
    for (size_t i = 0; i < state.bone_index.size(); ++i) {
      jw.middleCols<2>(2 * state.bone_index[i]) += state.bone_direction_jacobian[i] * inv_sigma_;
    }
  }
  return true;
}

SensorOrientationCalibrationCost::SensorOrientationCalibrationCost(
    const BoneLengthKinematics* kinematics, int joint, const Eigen::Quaterniond& measured,
    double sigma_rad)
    : kinematics_(kinematics),
      joint_(joint),
      measured_(measured.normalized()),
      inv_sigma_(1.0 / sigma_rad) {
  set_num_residuals(3);
  mutable_parameter_block_sizes()->push_back(kinematics->num_dofs());
  mutable_parameter_block_sizes()->push_back(4);
}

bool SensorOrientationCalibrationCost::Evaluate(double const* const* parameters, double* residuals,
                                                double** jacobians) const {
  // Bone lengths do not move orientations; the kinematics still wants an array of them.
  static thread_local std::vector<double> unit_lengths;
  unit_lengths.assign(kinematics_->num_bones(), 1.0);
  BoneLengthKinematics::ChainState state;
  kinematics_->Evaluate(joint_, parameters[0], unit_lengths.data(), &state);
  const double* r = parameters[1];
  const Eigen::Quaterniond offset = Eigen::Quaterniond(r[0], r[1], r[2], r[3]).normalized();
  const Eigen::Quaterniond& joint_rotation = state.frames.back().rotation;
  const Eigen::Quaterniond predicted = joint_rotation * offset;
  const Eigen::Vector3d phi = OrientationResidual(measured_, predicted);
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = phi * inv_sigma_;
  if (jacobians == nullptr) return true;
  // A world-frame rotation ω of the prediction changes the residual by J_l⁻¹(φ)·R_mᵀ·ω.
  const Eigen::Matrix3d left =
      InverseLeftJacobianSO3(phi) * measured_.conjugate().toRotationMatrix() * inv_sigma_;
  if (jacobians[0] != nullptr) {
    const int n = kinematics_->num_dofs();
    Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>> jq(jacobians[0], 3, n);
    jq.setZero();
    for (size_t i = 0; i < state.dof_index.size(); ++i) {
      if (state.dof_is_rotation[i]) jq.col(state.dof_index[i]) += left * state.dof_axis[i];
    }
  }
  if (jacobians[1] != nullptr) {
    // QuaternionManifold: r ← [cos|δ|, sin|δ|·δ/|δ|] ⊗ r, a rotation by 2δ in the joint frame,
    // i.e. ω = 2·R_joint·δ. The ambient Jacobian is the tangent one times the Plus Jacobian's
    // transpose (its columns are orthonormal), which Ceres multiplies back by the Plus Jacobian.
    const Eigen::Matrix3d tangent = left * 2.0 * joint_rotation.toRotationMatrix();
    const double w = offset.w(), x = offset.x(), y = offset.y(), z = offset.z();
    Eigen::Matrix<double, 4, 3> plus;
    plus << -x, -y, -z, w, z, -y, -z, w, x, y, -x, w;
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> jr(jacobians[1]);
    jr = tangent * plus.transpose();
  }
  return true;
}

namespace {
// The ambient Jacobian of a residual with tangent Jacobian `tangent` (w.r.t. QuaternionManifold's
// δ, a rotation by 2δ applied on the left) at the unit quaternion q (w x y z).
Eigen::Matrix<double, 3, 4> QuaternionAmbientJacobian(const Eigen::Matrix3d& tangent,
                                                      const Eigen::Quaterniond& q) {
  const double w = q.w(), x = q.x(), y = q.y(), z = q.z();
  Eigen::Matrix<double, 4, 3> plus;
  plus << -x, -y, -z, w, z, -y, -z, w, x, y, -x, w;
  return tangent * plus.transpose();
}
}  // namespace

RotationPriorCost::RotationPriorCost(const Eigen::Quaterniond& nominal, double sigma_rad)
    : nominal_(nominal.normalized()), inv_sigma_(1.0 / sigma_rad) {
  set_num_residuals(3);
  mutable_parameter_block_sizes()->push_back(4);
}

bool RotationPriorCost::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  const double* r = parameters[0];
  const Eigen::Quaterniond q = Eigen::Quaterniond(r[0], r[1], r[2], r[3]).normalized();
  const Eigen::Vector3d phi = OrientationResidual(nominal_, q);
  Eigen::Map<Eigen::Vector3d> out(residuals);
  out = phi * inv_sigma_;
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    // δ rotates q by 2δ on the left: ω = 2δ in q's parent frame.
    const Eigen::Matrix3d tangent =
        InverseLeftJacobianSO3(phi) * nominal_.conjugate().toRotationMatrix() * 2.0 * inv_sigma_;
    Eigen::Map<Eigen::Matrix<double, 3, 4, Eigen::RowMajor>> j(jacobians[0]);
    j = QuaternionAmbientJacobian(tangent, q);
  }
  return true;
}

LinearPriorCost::LinearPriorCost(Eigen::MatrixXd a, Eigen::VectorXd b, double weight)
    : a_(std::move(a)), b_(std::move(b)), weight_(weight) {
  set_num_residuals(static_cast<int>(a_.rows()));
  mutable_parameter_block_sizes()->push_back(static_cast<int>(a_.cols()));
}

bool LinearPriorCost::Evaluate(double const* const* parameters, double* residuals,
                               double** jacobians) const {
  const Eigen::Map<const Eigen::VectorXd> x(parameters[0], a_.cols());
  Eigen::Map<Eigen::VectorXd> out(residuals, a_.rows());
  out = weight_ * (a_ * x + b_);
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jacobians[0], a_.rows(), a_.cols()) = weight_ * a_;
  }
  return true;
}

PoseDeviationCost::PoseDeviationCost(std::vector<double> target, std::vector<int> dofs,
                                     double sigma_rad)
    : target_(std::move(target)), dofs_(std::move(dofs)), inv_sigma_(1.0 / sigma_rad) {
  set_num_residuals(static_cast<int>(dofs_.size()));
  mutable_parameter_block_sizes()->push_back(static_cast<int>(target_.size()));
}

bool PoseDeviationCost::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  const int n = static_cast<int>(target_.size());
  for (size_t i = 0; i < dofs_.size(); ++i) {
    residuals[i] = (parameters[0][dofs_[i]] - target_[dofs_[i]]) * inv_sigma_;
  }
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    std::fill(jacobians[0], jacobians[0] + dofs_.size() * n, 0.0);
    for (size_t i = 0; i < dofs_.size(); ++i) jacobians[0][i * n + dofs_[i]] = inv_sigma_;
  }
  return true;
}

}  // namespace posecast::synth
