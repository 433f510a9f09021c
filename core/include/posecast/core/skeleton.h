// The kinematic model of a body: an immutable `Skeleton` built from an editable `RawSkeleton`.
//
// Joints are stored in depth-first order (every parent before its children, the root at index
// 0). Each joint has a frame: at rest it sits at `offset_m` in its parent's frame, rotated by
// `pre_rotation`. Its degrees of freedom (DOFs) move it: a translation DOF *replaces* that
// component of the offset (BVH position channels, ASF root TX/TY/TZ) and the rotation DOFs
// compose as R = pre_rotation * Euler(rotation_order, angles) (see rotation.h). Units: metres
// and radians. End sites are points fixed in a joint's frame (BVH `End Site`, ASF bone tips).
//
// The pose vector holds one value per DOF: joints in depth-first order, each joint's DOFs in
// file order. DOF names are "<joint>.<tx|ty|tz|rx|ry|rz>", e.g. "root.tx", "lfemur.rx".
#ifndef POSECAST_CORE_SKELETON_H_
#define POSECAST_CORE_SKELETON_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/rotation.h"

namespace posecast {

enum class DofType : uint8_t { kTx = 0, kTy = 1, kTz = 2, kRx = 3, kRy = 4, kRz = 5 };

// "tx", "ty", "tz", "rx", "ry", "rz".
std::string_view DofTypeName(DofType type);
// Case-insensitive inverse of DofTypeName; nullopt for anything else.
std::optional<DofType> ParseDofType(std::string_view name);
inline bool IsRotation(DofType type) { return static_cast<int>(type) >= 3; }
// The axis a DOF moves along or about.
inline Axis DofAxis(DofType type) { return static_cast<Axis>(static_cast<int>(type) % 3); }

struct RawDof {
  DofType type = DofType::kRx;
  // Radians for rotations, metres for translations; infinite when unlimited.
  double limit_min = -std::numeric_limits<double>::infinity();
  double limit_max = std::numeric_limits<double>::infinity();
};

// What an ASF bone said, kept so the ASF can be written back and bone lengths edited.
struct AsfBone {
  int id = 0;
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();  // unit vector, global frame at rest
  double length_m = 0.0;
  Eigen::Vector3d axis_rad = Eigen::Vector3d::Zero();  // the `axis` angles
  EulerOrder axis_order = EulerOrder::kZYX;            // matrix product order of `axis`
};

struct RawJoint {
  std::string name;
  int parent = -1;  // index into RawSkeleton::joints; -1 for the root only
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond pre_rotation = Eigen::Quaterniond::Identity();
  EulerOrder rotation_order = EulerOrder::kZYX;
  std::vector<RawDof> dofs;  // pose-vector order for this joint
  std::optional<AsfBone> asf;
};

struct RawEndSite {
  std::string name;
  int parent = -1;  // joint index
  Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
};

// How the source file expressed quantities, so that writers reproduce it.
struct SourceUnits {
  double length_to_m = 1.0;  // file length unit → metres
  bool angles_in_degrees = true;
};

struct RawSkeleton {
  std::string name;
  std::vector<RawJoint> joints;  // any order in which each parent precedes its children
  std::vector<RawEndSite> end_sites;
  SourceUnits units;
};

// A DOF of a built skeleton.
struct Dof {
  DofType type;
  int joint;
  double limit_min;
  double limit_max;
};

class Skeleton {
 public:
  int num_joints() const { return static_cast<int>(raw_.joints.size()); }
  int num_dofs() const { return static_cast<int>(dofs_.size()); }
  int num_end_sites() const { return static_cast<int>(raw_.end_sites.size()); }
  const std::string& name() const { return raw_.name; }

  const RawJoint& joint(int j) const { return raw_.joints[j]; }
  const std::string& joint_name(int j) const { return raw_.joints[j].name; }
  int parent(int j) const { return raw_.joints[j].parent; }
  std::span<const int> children(int j) const;
  const RawEndSite& end_site(int e) const { return raw_.end_sites[e]; }
  const SourceUnits& units() const { return raw_.units; }

  std::span<const Dof> dofs() const { return dofs_; }
  const std::vector<std::string>& dof_names() const { return dof_names_; }
  // First pose index of joint j's DOFs and how many it has.
  int first_dof(int j) const { return first_dof_[j]; }
  int dof_count(int j) const { return static_cast<int>(raw_.joints[j].dofs.size()); }
  // Pose index of joint j's translation DOF along x/y/z, or -1.
  const std::array<int, 3>& translation_dofs(int j) const { return translation_dofs_[j]; }
  // Pose index of the angle for each slot of joint j's rotation_order, or -1.
  const std::array<int, 3>& rotation_dofs(int j) const { return rotation_dofs_[j]; }

  std::optional<int> FindJoint(std::string_view name) const;
  std::optional<int> FindDof(std::string_view dof_name) const;
  std::optional<int> FindEndSite(std::string_view name) const;

  // Translation DOFs at their offset values, rotations at 0.
  std::vector<double> RestPose() const;

  // The validated, depth-first description this skeleton was built from; copy it to edit.
  const RawSkeleton& raw() const { return raw_; }

  // Same joint names, parents and DOF layout. On mismatch, *difference (if given) says which
  // joint differs and how.
  bool SameTopology(const Skeleton& other, std::string* difference = nullptr) const;

 private:
  friend absl::StatusOr<Skeleton> BuildSkeleton(RawSkeleton raw);
  RawSkeleton raw_;
  std::vector<Dof> dofs_;
  std::vector<std::string> dof_names_;
  std::vector<int> first_dof_;
  std::vector<std::array<int, 3>> translation_dofs_;
  std::vector<std::array<int, 3>> rotation_dofs_;
  std::vector<int> children_flat_;
  std::vector<int> children_begin_;  // num_joints + 1 entries into children_flat_
};

// Validates `raw` and builds the skeleton, reordering joints depth-first (children in the order
// they appear in `raw`; parents may appear in any order in `raw`). Fails, naming the joint, when:
// there are no joints; a name is empty or repeated (joints and end sites); the root count is not
// exactly one; a parent index is out of range or the parents form a cycle; a DOF type repeats
// within a joint; a value is not finite; a quaternion is not unit length; a limit has min > max
// or is NaN; an end site's parent is out of range.
absl::StatusOr<Skeleton> BuildSkeleton(RawSkeleton raw);

}  // namespace posecast

#endif  // POSECAST_CORE_SKELETON_H_
