// Forward kinematics: the global frame of every joint and the position of every end site.
//
// Model/Data split: the `Skeleton` is the immutable model, `GlobalPose` the data. Construct a
// GlobalPose once per skeleton (it allocates); ForwardKinematics() then allocates nothing.
// Global frame of joint j: F_j = F_parent * T(t_j) * pre_rotation_j * Euler(order_j, angles_j),
// with t_j the offset whose components are replaced by translation DOFs. Metres, radians.
#ifndef POSECAST_CORE_FORWARD_KINEMATICS_H_
#define POSECAST_CORE_FORWARD_KINEMATICS_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>
#include <vector>

#include "posecast/core/skeleton.h"

namespace posecast {

struct RigidTransform {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation_m; }
  RigidTransform operator*(const RigidTransform& o) const {
    return {rotation * o.rotation, rotation * o.translation_m + translation_m};
  }
};

struct GlobalPose {
  GlobalPose() = default;
  explicit GlobalPose(const Skeleton& skeleton)
      : joints(skeleton.num_joints()), end_sites_m(skeleton.num_end_sites()) {}
  std::vector<RigidTransform> joints;
  std::vector<Eigen::Vector3d> end_sites_m;
};

// Local transform of joint j for `pose` (pose.size() == num_dofs, not checked here).
RigidTransform LocalJointTransform(const Skeleton& skeleton, int j, std::span<const double> pose);

// Fills `out` (sized by GlobalPose(skeleton)). Returns false, leaving `out` untouched, when
// pose.size() != skeleton.num_dofs() or `out` was sized for another skeleton.
bool ForwardKinematics(const Skeleton& skeleton, std::span<const double> pose, GlobalPose* out);
bool ForwardKinematics(const Skeleton& skeleton, std::span<const float> pose, GlobalPose* out);

}  // namespace posecast

#endif  // POSECAST_CORE_FORWARD_KINEMATICS_H_
