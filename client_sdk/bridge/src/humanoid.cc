#include "posecast/bridge/humanoid.h"

#include <optional>
#include <unordered_map>

#include "posecast/core/str_cat.h"

namespace posecast::bridge {
namespace {

// Rest vectors shorter than this have no direction (a bone whose child starts where it does).
constexpr double kMinBoneM = 1e-6;

std::optional<Eigen::Vector3d> Canonical(TPoseDirection d) {
  switch (d) {
    case TPoseDirection::kUp:
      return Eigen::Vector3d::UnitY();
    case TPoseDirection::kDown:
      return -Eigen::Vector3d::UnitY();
    case TPoseDirection::kActorLeft:
      return Eigen::Vector3d::UnitX();
    case TPoseDirection::kActorRight:
      return -Eigen::Vector3d::UnitX();
    case TPoseDirection::kActorRest:
    case TPoseDirection::kKeepParent:
      break;
  }
  return std::nullopt;
}

}  // namespace

absl::StatusOr<HumanoidRig> HumanoidRig::Create(const Skeleton& skeleton,
                                                std::span<const HumanoidBoneMapping> map) {
  HumanoidRig rig;
  rig.num_joints_ = skeleton.num_joints();
  std::unordered_map<std::string_view, int> index;  // bone name → rig index
  std::unordered_map<std::string_view, const HumanoidBoneMapping*> rows;
  std::unordered_map<std::string_view, bool> skipped;
  for (const HumanoidBoneMapping& m : map) {
    rows[m.bone] = &m;
    if (m.parent.empty() != rig.bones_.empty()) {
      return absl::InvalidArgumentError(
          StrCat("humanoid map: bone '", m.bone, "': only the first bone (Hips) has no parent"));
    }
    int parent = -1;
    if (!m.parent.empty()) {
      if (skipped.count(m.parent) > 0) {
        skipped[m.bone] = true;
        continue;
      }
      const auto p = index.find(m.parent);
      if (p == index.end()) {
        return absl::InvalidArgumentError(StrCat("humanoid map: bone '", m.bone, "': parent '",
                                                 m.parent, "' is not listed before it"));
      }
      parent = p->second;
    }
    const std::optional<int> joint = skeleton.FindJoint(m.joint);
    const std::optional<int> rotation_joint = skeleton.FindJoint(m.rotation_joint);
    if (!joint || !rotation_joint) {
      if (!m.required) {
        skipped[m.bone] = true;
        continue;
      }
      return absl::InvalidArgumentError(StrCat(
          "skeleton '", skeleton.name(), "' has no joint '", joint ? m.rotation_joint : m.joint,
          "' (humanoid bone ", m.bone, "): the bridge maps CMU-topology skeletons"));
    }
    Bone bone;
    bone.name = std::string(m.bone);
    bone.parent = parent;
    bone.joint = *joint;
    bone.rotation_joint = *rotation_joint;
    bone.folded = *joint != *rotation_joint;
    index[m.bone] = static_cast<int>(rig.bones_.size());
    rig.bones_.push_back(std::move(bone));
  }
  if (rig.bones_.empty()) return absl::InvalidArgumentError("humanoid map: no bones");
  for (Bone& bone : rig.bones_) {
    const HumanoidBoneMapping& m = *rows.at(bone.name);
    if (m.aim.empty()) continue;
    const auto a = index.find(m.aim);
    if (a != index.end()) {
      if (rig.bones_[a->second].parent != &bone - rig.bones_.data()) {
        return absl::InvalidArgumentError(StrCat("humanoid map: bone '", m.bone, "' aims at '",
                                                 m.aim, "', which is not its child"));
      }
      bone.aim = a->second;
    } else if (skipped.count(m.aim) == 0) {
      return absl::InvalidArgumentError(
          StrCat("humanoid map: bone '", m.bone, "' aims at unknown bone '", m.aim, "'"));
    }
  }

  // The actor's rest pose, and each bone's turn to its T-pose direction (R_fix).
  GlobalPose rest(skeleton);
  if (!ForwardKinematics(skeleton, std::span<const double>(skeleton.RestPose()), &rest)) {
    return absl::InternalError("humanoid rig: rest-pose forward kinematics failed");
  }
  const int n = rig.num_bones();
  std::vector<Eigen::Quaterniond> fix(n, Eigen::Quaterniond::Identity());
  for (int b = 0; b < n; ++b) {
    Bone& bone = rig.bones_[b];
    const HumanoidBoneMapping& m = *rows.at(bone.name);
    const Eigen::Quaterniond parent_fix =
        bone.parent < 0 ? Eigen::Quaterniond::Identity() : fix[bone.parent];
    const std::optional<Eigen::Vector3d> canonical = Canonical(m.direction);
    fix[b] =
        m.direction == TPoseDirection::kActorRest ? Eigen::Quaterniond::Identity() : parent_fix;
    if (canonical && bone.aim >= 0) {
      const Eigen::Vector3d v = rest.joints[rig.bones_[bone.aim].joint].translation_m -
                                rest.joints[bone.joint].translation_m;
      if (v.norm() > kMinBoneM) fix[b] = Eigen::Quaterniond::FromTwoVectors(v, *canonical);
    }
    const Eigen::Vector3d from_parent =
        bone.parent < 0 ? rest.joints[bone.joint].translation_m
                        : Eigen::Vector3d(rest.joints[bone.joint].translation_m -
                                          rest.joints[rig.bones_[bone.parent].joint].translation_m);
    bone.tpose_offset = bone.parent < 0 ? from_parent : Eigen::Vector3d(parent_fix * from_parent);
    bone.tpose_offset_unity = ToUnity(bone.tpose_offset);
    bone.rest_to_tpose_inv = (fix[b] * rest.joints[bone.rotation_joint].rotation).conjugate();
  }
  return rig;
}

int HumanoidRig::FindBone(std::string_view name) const {
  for (int b = 0; b < num_bones(); ++b) {
    if (bones_[b].name == name) return b;
  }
  return -1;
}

HumanoidPose HumanoidRig::MakePose() const {
  HumanoidPose pose;
  pose.world_position_m.assign(num_bones(), Eigen::Vector3d::Zero());
  pose.world_rotation.assign(num_bones(), Eigen::Quaterniond::Identity());
  pose.local_rotation.assign(num_bones(), Eigen::Quaterniond::Identity());
  return pose;
}

bool HumanoidRig::Solve(std::span<const RigidTransform> global, HumanoidPose* out) const {
  const int n = num_bones();
  if (static_cast<int>(global.size()) != num_joints_ ||
      static_cast<int>(out->world_position_m.size()) != n ||
      static_cast<int>(out->world_rotation.size()) != n ||
      static_cast<int>(out->local_rotation.size()) != n) {
    return false;
  }
  // World rotations in posecast axes first (local rotations need the parent's); the output
  // vectors hold them until the conversion at the end.
  for (int b = 0; b < n; ++b) {
    const Bone& bone = bones_[b];
    Eigen::Quaterniond w = global[bone.rotation_joint].rotation * bone.rest_to_tpose_inv;
    if (bone.folded && bone.aim >= 0) {
      // The folded joints bend the bone: turn it (minimally) so that it points at its aim
      // bone's start, which therefore lands where the skeleton has it, up to the bend's
      // shortening of the bone.
      const Bone& aim = bones_[bone.aim];
      const Eigen::Vector3d now =
          global[aim.joint].translation_m - global[bone.joint].translation_m;
      const Eigen::Vector3d model = w * aim.tpose_offset;
      if (now.norm() > kMinBoneM && model.norm() > kMinBoneM) {
        w = Eigen::Quaterniond::FromTwoVectors(model, now) * w;
      }
    }
    w.normalize();
    out->world_rotation[b] = w;
    out->world_position_m[b] = global[bone.joint].translation_m;
  }
  for (int b = n - 1; b >= 0; --b) {
    const int p = bones_[b].parent;
    const Eigen::Quaterniond local =
        p < 0 ? out->world_rotation[b]
              : out->world_rotation[p].conjugate() * out->world_rotation[b];
    out->local_rotation[b] = ToUnity(local.normalized());
  }
  for (int b = 0; b < n; ++b) {
    out->world_rotation[b] = ToUnity(out->world_rotation[b]);
    out->world_position_m[b] = ToUnity(out->world_position_m[b]);
  }
  return true;
}

}  // namespace posecast::bridge
