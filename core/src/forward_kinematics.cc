#include "posecast/core/forward_kinematics.h"

namespace posecast {
namespace {

template <typename Scalar>
RigidTransform LocalTransform(const Skeleton& skeleton, int j, std::span<const Scalar> pose) {
  const RawJoint& joint = skeleton.joint(j);
  RigidTransform local;
  local.translation_m = joint.offset_m;
  const auto& translation = skeleton.translation_dofs(j);
  for (int axis = 0; axis < 3; ++axis) {
    if (translation[axis] >= 0)
      local.translation_m[axis] = static_cast<double>(pose[translation[axis]]);
  }
  const auto& rotation = skeleton.rotation_dofs(j);
  if (rotation[0] < 0 && rotation[1] < 0 && rotation[2] < 0) {
    local.rotation = joint.pre_rotation;
    return local;
  }
  Eigen::Vector3d angles;
  for (int slot = 0; slot < 3; ++slot) {
    angles[slot] = rotation[slot] >= 0 ? static_cast<double>(pose[rotation[slot]]) : 0.0;
  }
  local.rotation = joint.pre_rotation * EulerToQuaternion(joint.rotation_order, angles);
  return local;
}

template <typename Scalar>
bool Run(const Skeleton& skeleton, std::span<const Scalar> pose, GlobalPose* out) {
  if (out == nullptr || static_cast<int>(pose.size()) != skeleton.num_dofs() ||
      static_cast<int>(out->joints.size()) != skeleton.num_joints() ||
      static_cast<int>(out->end_sites_m.size()) != skeleton.num_end_sites()) {
    return false;
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RigidTransform local = LocalTransform(skeleton, j, pose);
    const int p = skeleton.parent(j);
    out->joints[j] = p < 0 ? local : out->joints[p] * local;
  }
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    const RawEndSite& site = skeleton.end_site(e);
    out->end_sites_m[e] = out->joints[site.parent] * site.offset_m;
  }
  return true;
}

}  // namespace

RigidTransform LocalJointTransform(const Skeleton& skeleton, int j, std::span<const double> pose) {
  return LocalTransform(skeleton, j, pose);
}

bool ForwardKinematics(const Skeleton& skeleton, std::span<const double> pose, GlobalPose* out) {
  return Run(skeleton, pose, out);
}

bool ForwardKinematics(const Skeleton& skeleton, std::span<const float> pose, GlobalPose* out) {
  return Run(skeleton, pose, out);
}

}  // namespace posecast
