#include "posecast/synth/canonical.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cassert>
#include <limits>
#include <utility>

#include "absl/status/status.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Root full global rotation R = pre_rotation · Euler(order, angles) of a source pose.
template <typename T>
Eigen::Quaterniond SourceRootRotation(const Skeleton& source, std::span<const T> pose) {
  const RawJoint& root = source.joint(0);
  const std::array<int, 3>& slots = source.rotation_dofs(0);
  const Eigen::Vector3d angles(static_cast<double>(pose[slots[0]]),
                               static_cast<double>(pose[slots[1]]),
                               static_cast<double>(pose[slots[2]]));
  return root.pre_rotation * EulerToQuaternion(root.rotation_order, angles);
}

template <typename T>
void ToCanonicalImpl(const Skeleton& source, std::span<const T> source_pose,
                     std::span<double> canonical_pose, double yaw_reference_rad) {
  assert(static_cast<int>(source_pose.size()) == source.num_dofs());
  assert(canonical_pose.size() == source_pose.size());
  const std::array<int, 3>& translation = source.translation_dofs(0);
  for (int axis = 0; axis < 3; ++axis) {
    canonical_pose[kRootTx + axis] = static_cast<double>(source_pose[translation[axis]]);
  }
  // The principal YXZ branch keeps |pitch| ≤ pi/2 (a person's root rarely tips past
  // horizontal); only yaw is unwrapped, because heading is the one angle that keeps turning.
  const Eigen::Vector3d yxz =
      QuaternionToEuler(EulerOrder::kYXZ, SourceRootRotation(source, source_pose));
  canonical_pose[kRootYaw] = UnwrapNear(yxz[0], yaw_reference_rad);
  canonical_pose[kRootPitch] = yxz[1];
  canonical_pose[kRootRoll] = yxz[2];
  for (size_t d = kNumRootDofs; d < source_pose.size(); ++d) {
    canonical_pose[d] = static_cast<double>(source_pose[d]);
  }
}

}  // namespace

absl::StatusOr<PoseConverter> PoseConverter::Create(const Skeleton& source) {
  if (source.num_joints() == 0 || source.parent(0) != -1) {
    return absl::InvalidArgumentError(
        StrCat("skeleton '", source.name(), "': joint 0 is not the root"));
  }
  const RawJoint& root = source.joint(0);
  if (source.dof_count(0) != kNumRootDofs || source.first_dof(0) != 0) {
    return absl::InvalidArgumentError(StrCat("skeleton '", source.name(), "': root '", root.name,
                                             "' must have exactly the six DOFs tx ty tz rx ry rz "
                                             "as the first pose values, has ",
                                             source.dof_count(0), " DOFs"));
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (source.translation_dofs(0)[axis] < 0 || source.rotation_dofs(0)[axis] < 0) {
      return absl::InvalidArgumentError(
          StrCat("skeleton '", source.name(), "': root '", root.name,
                 "' must have the six DOFs tx ty tz rx ry rz (any order)"));
    }
  }

  RawSkeleton raw = source.raw();
  RawJoint& canonical_root = raw.joints[0];
  const std::vector<RawDof> source_dofs = canonical_root.dofs;
  auto limits_of = [&](DofType type) {
    for (const RawDof& dof : source_dofs) {
      if (dof.type == type) return dof;
    }
    return RawDof{type};
  };
  // Rotation limits do not survive re-expressing the rotation, so the canonical root is free.
  canonical_root.dofs = {limits_of(DofType::kTx),           limits_of(DofType::kTy),
                         limits_of(DofType::kTz),           RawDof{DofType::kRy, -kInf, kInf},
                         RawDof{DofType::kRx, -kInf, kInf}, RawDof{DofType::kRz, -kInf, kInf}};
  canonical_root.pre_rotation = Eigen::Quaterniond::Identity();
  canonical_root.rotation_order = EulerOrder::kYXZ;
  // The ASF root axis is the pre-rotation that was just folded away.
  canonical_root.asf.reset();
  absl::StatusOr<Skeleton> canonical = BuildSkeleton(std::move(raw));
  if (!canonical.ok()) {
    return absl::InvalidArgumentError(
        StrCat("skeleton '", source.name(),
               "': cannot build its canonical form: ", canonical.status().message()));
  }
  // BuildSkeleton may reorder joints depth-first; the source is already depth-first, so the
  // DOF layout must come out unchanged apart from the root.
  if (canonical->num_dofs() != source.num_dofs() || canonical->rotation_dofs(0)[0] != kRootYaw ||
      canonical->rotation_dofs(0)[1] != kRootPitch || canonical->rotation_dofs(0)[2] != kRootRoll) {
    return absl::InternalError(
        StrCat("skeleton '", source.name(), "': canonical DOF layout differs from the source"));
  }
  for (int d = kNumRootDofs; d < source.num_dofs(); ++d) {
    if (canonical->dof_names()[d] != source.dof_names()[d]) {
      return absl::InternalError(StrCat("skeleton '", source.name(), "': canonical DOF ", d,
                                        " is '", canonical->dof_names()[d], "', source has '",
                                        source.dof_names()[d], "'"));
    }
  }
  PoseConverter converter;
  converter.source_ = source;
  converter.canonical_ = *std::move(canonical);
  return converter;
}

void PoseConverter::ToCanonical(std::span<const double> source_pose,
                                std::span<double> canonical_pose, double yaw_reference_rad) const {
  ToCanonicalImpl(source_, source_pose, canonical_pose, yaw_reference_rad);
}

void PoseConverter::ToCanonical(std::span<const float> source_pose,
                                std::span<double> canonical_pose, double yaw_reference_rad) const {
  ToCanonicalImpl(source_, source_pose, canonical_pose, yaw_reference_rad);
}

void PoseConverter::FromCanonical(std::span<const double> canonical_pose,
                                  std::span<double> source_pose,
                                  std::span<const double> source_reference) const {
  assert(static_cast<int>(canonical_pose.size()) == source_.num_dofs());
  assert(source_pose.size() == canonical_pose.size());
  const RawJoint& root = source_.joint(0);
  const std::array<int, 3>& translation = source_.translation_dofs(0);
  const std::array<int, 3>& slots = source_.rotation_dofs(0);
  for (int axis = 0; axis < 3; ++axis) {
    source_pose[translation[axis]] = canonical_pose[kRootTx + axis];
  }
  const Eigen::Quaterniond global = EulerToQuaternion(
      EulerOrder::kYXZ, Eigen::Vector3d(canonical_pose[kRootYaw], canonical_pose[kRootPitch],
                                        canonical_pose[kRootRoll]));
  const Eigen::Quaterniond local = root.pre_rotation.conjugate() * global;
  Eigen::Vector3d angles;
  if (source_reference.size() == canonical_pose.size()) {
    const Eigen::Vector3d reference(source_reference[slots[0]], source_reference[slots[1]],
                                    source_reference[slots[2]]);
    angles = QuaternionToEulerNear(root.rotation_order, local, reference);
  } else {
    // Without a reference, the branch nearest to zero: an upright body turned beyond 90° keeps
    // small tilt angles (as mocap files write it) instead of two angles near ±180°.
    angles = QuaternionToEulerNear(root.rotation_order, local, Eigen::Vector3d::Zero());
  }
  for (int slot = 0; slot < 3; ++slot) source_pose[slots[slot]] = angles[slot];
  for (size_t d = kNumRootDofs; d < canonical_pose.size(); ++d) {
    source_pose[d] = canonical_pose[d];
  }
}

}  // namespace posecast::synth
