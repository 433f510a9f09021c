// A Unity humanoid (HumanBodyBones) driven by a posecast skeleton, for VMC and VRChat output.
//
// The mapping is a table (HumanoidBoneMapping, one row per humanoid bone; the CMU one is in
// client_sdk/bridge/src/cmu_humanoid_map.cc and nowhere else): the skeleton joint at each bone's
// start, the joint whose frame turns it (the last of the joints folded into the bone), and the
// bone's direction in the humanoid's T-pose.
//
// The humanoid's T-pose: the actor's rest pose (every DOF 0; CMU's is close to a T-pose) with
// each bone turned to its canonical T-pose direction (legs and spine straight, arms and
// shoulders horizontal), so the bone lengths are the actor's. Its bones have identity rest
// rotations (VRM "normalized" bones): a bone's world rotation is the rotation from its T-pose to
// the pose, and its local rotation is the parent's world rotation⁻¹ · its own. A receiver with
// any T-posed humanoid applies the local rotations directly.
//
// Output axes are Unity's: left-handed, Y up, the actor facing +Z with its left hand at −X.
// posecast's world (right-handed, Y up, CMU actors facing +Z with the left hand at +X) maps to
// it by negating X: positions (x, y, z) → (−x, y, z), quaternions (w, x, y, z) → (w, x, −y, −z).
// Metres.
//
// Model/Data split: HumanoidRig is built once per skeleton (allocates); Solve() fills a
// preallocated HumanoidPose and allocates nothing.
#ifndef POSECAST_BRIDGE_HUMANOID_H_
#define POSECAST_BRIDGE_HUMANOID_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/skeleton.h"

namespace posecast::bridge {

// A bone's direction (from its start to its aim bone's start) in the humanoid T-pose, in
// posecast's axes for an actor facing +Z.
enum class TPoseDirection : uint8_t {
  kActorRest,   // as in the actor's rest pose (Hips: the pelvis keeps its shape)
  kKeepParent,  // no canonical direction: keeps its rest angle to its parent bone
  kUp,          // +Y
  kDown,        // −Y
  kActorLeft,   // +X: the actor's left
  kActorRight,  // −X
};

struct HumanoidBoneMapping {
  std::string_view bone;    // Unity HumanBodyBones name, e.g. "LeftUpperLeg"
  std::string_view parent;  // humanoid parent bone; empty for Hips
  std::string_view joint;   // skeleton joint at the bone's start
  // The joint whose frame gives the bone's rotation: `joint`, or the last joint folded into the
  // bone (whose start then only approximately follows the bone: see docs/bridges.md).
  std::string_view rotation_joint;
  std::string_view aim;  // the child bone the T-pose direction points at; empty: none
  TPoseDirection direction;
  bool required;  // false: the bone is left out when the skeleton lacks the joint (fingers)
  std::string_view folds;  // the skeleton joints the bone stands for (documentation)
};

// The CMU ASF skeleton (31 joints; posecast's default and every CMU subject) → Unity humanoid.
std::span<const HumanoidBoneMapping> CmuHumanoidMap();

// The humanoid's state in one pose, Unity axes. Indexed like HumanoidRig's bones.
struct HumanoidPose {
  std::vector<Eigen::Vector3d> world_position_m;   // each bone's start
  std::vector<Eigen::Quaterniond> world_rotation;  // relative to the T-pose
  std::vector<Eigen::Quaterniond> local_rotation;  // parent world⁻¹ · world (Hips: world)
};

class HumanoidRig {
 public:
  // Fails naming the joint when `skeleton` lacks a required joint of `map`, or the table is
  // malformed (a parent or aim bone not listed before use).
  static absl::StatusOr<HumanoidRig> Create(const Skeleton& skeleton,
                                            std::span<const HumanoidBoneMapping> map);

  int num_bones() const { return static_cast<int>(bones_.size()); }
  const std::string& bone_name(int b) const { return bones_[b].name; }
  int parent(int b) const { return bones_[b].parent; }  // -1 for Hips (bone 0)
  // The bone's humanoid index by name, or -1.
  int FindBone(std::string_view name) const;
  // The skeleton joint at the bone's start.
  int joint(int b) const { return bones_[b].joint; }
  // The T-pose: each bone's start relative to its parent's (Hips: the root's rest position),
  // Unity axes. VMC sends these as the bones' local positions.
  const Eigen::Vector3d& tpose_offset_m(int b) const { return bones_[b].tpose_offset_unity; }

  HumanoidPose MakePose() const;
  // `global` is ForwardKinematics of the rig's skeleton. Returns false (leaving `out`) when it
  // was sized for another skeleton or `out` for another rig.
  bool Solve(std::span<const RigidTransform> global, HumanoidPose* out) const;

 private:
  struct Bone {
    std::string name;
    int parent = -1;
    int joint = -1;
    int rotation_joint = -1;
    int aim = -1;  // humanoid bone index
    bool folded = false;
    Eigen::Quaterniond rest_to_tpose_inv;  // (R_fix · G_rest)⁻¹, posecast axes
    Eigen::Vector3d tpose_offset;          // posecast axes
    Eigen::Vector3d tpose_offset_unity;
  };
  std::vector<Bone> bones_;
  int num_joints_ = 0;
};

// posecast → Unity axes (see above).
inline Eigen::Vector3d ToUnity(const Eigen::Vector3d& p) { return {-p.x(), p.y(), p.z()}; }
inline Eigen::Quaterniond ToUnity(const Eigen::Quaterniond& q) {
  return Eigen::Quaterniond(q.w(), q.x(), -q.y(), -q.z());
}

}  // namespace posecast::bridge

#endif  // POSECAST_BRIDGE_HUMANOID_H_
