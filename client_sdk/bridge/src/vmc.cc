#include "posecast/bridge/vmc.h"

#include <set>
#include <utility>

#include "absl/strings/str_split.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::bridge {
namespace {

// Unity's Quaternion.Euler(x, y, z) rotates about z, then x, then y: R = Ry·Rx·Rz, which is
// posecast's EulerOrder::kYXZ (matrix product order) with angles (y, x, z).
constexpr EulerOrder kUnityOrder = EulerOrder::kYXZ;

void PutTransform(const Eigen::Vector3d& p, const Eigen::Quaterniond& q, OscWriter* out) {
  out->Float32(static_cast<float>(p.x()));
  out->Float32(static_cast<float>(p.y()));
  out->Float32(static_cast<float>(p.z()));
  out->Float32(static_cast<float>(q.x()));
  out->Float32(static_cast<float>(q.y()));
  out->Float32(static_cast<float>(q.z()));
  out->Float32(static_cast<float>(q.w()));
}

struct TrackerName {
  std::string_view item;
  std::string_view bone;
};
constexpr TrackerName kTrackerItems[] = {
    {"hip", "Hips"},
    {"chest", "UpperChest"},
    {"left_foot", "LeftFoot"},
    {"right_foot", "RightFoot"},
    {"left_knee", "LeftLowerLeg"},
    {"right_knee", "RightLowerLeg"},
    {"left_elbow", "LeftLowerArm"},
    {"right_elbow", "RightLowerArm"},
    {"head", "Head"},
};

}  // namespace

void WriteVmcBundle(const HumanoidRig& rig, const HumanoidPose& pose, float time_s,
                    OscWriter* out) {
  out->Clear();
  out->BeginBundle(kOscImmediately);
  out->BeginMessage("/VMC/Ext/OK", "iiii");
  out->Int32(1);
  out->Int32(3);
  out->Int32(0);
  out->Int32(1);
  out->EndMessage();
  out->BeginMessage("/VMC/Ext/T", "f");
  out->Float32(time_s);
  out->EndMessage();
  const Eigen::Vector3d& hips = pose.world_position_m[0];
  const Eigen::Vector3d root(hips.x(), 0.0, hips.z());
  out->BeginMessage("/VMC/Ext/Root/Pos", "sfffffff");
  out->String("root");
  PutTransform(root, Eigen::Quaterniond::Identity(), out);
  out->EndMessage();
  for (int b = 0; b < rig.num_bones(); ++b) {
    out->BeginMessage("/VMC/Ext/Bone/Pos", "sfffffff");
    out->String(rig.bone_name(b));
    PutTransform(b == 0 ? Eigen::Vector3d(hips - root) : rig.tpose_offset_m(b),
                 pose.local_rotation[b], out);
    out->EndMessage();
  }
  out->EndBundle();
}

Eigen::Vector3d UnityEulerDegrees(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d yxz = QuaternionToEuler(kUnityOrder, q.normalized());
  return Eigen::Vector3d(RadToDeg(yxz[1]), RadToDeg(yxz[0]), RadToDeg(yxz[2]));
}

Eigen::Quaterniond FromUnityEulerDegrees(const Eigen::Vector3d& degrees) {
  return EulerToQuaternion(
      kUnityOrder,
      Eigen::Vector3d(DegToRad(degrees.y()), DegToRad(degrees.x()), DegToRad(degrees.z())));
}

std::vector<VrchatTracker> DefaultVrchatTrackers() {
  return *ParseVrchatTrackers(
      "hip,chest,left_foot,right_foot,left_knee,right_knee,left_elbow,right_elbow,head");
}

absl::StatusOr<std::vector<VrchatTracker>> ParseVrchatTrackers(std::string_view list) {
  std::vector<VrchatTracker> trackers;
  std::set<std::string_view> seen;
  int numbered = 0;
  for (absl::string_view piece :
       absl::StrSplit(absl::string_view(list.data(), list.size()), ',', absl::SkipWhitespace())) {
    const std::string_view item(piece.data(), piece.size());
    const TrackerName* found = nullptr;
    for (const TrackerName& t : kTrackerItems) {
      if (t.item == item) found = &t;
    }
    if (found == nullptr) {
      return absl::InvalidArgumentError(StrCat(
          "unknown VRChat tracker '", item,
          "': expected hip, chest, left_foot, right_foot, left_knee, right_knee, left_elbow, "
          "right_elbow or head"));
    }
    if (!seen.insert(item).second) {
      return absl::InvalidArgumentError(StrCat("VRChat tracker '", item, "' given twice"));
    }
    if (item == "head") {
      trackers.push_back({"head", std::string(found->bone)});
      continue;
    }
    if (++numbered > 8) {
      return absl::InvalidArgumentError("VRChat takes at most 8 trackers (and the head)");
    }
    trackers.push_back({StrCat(numbered), std::string(found->bone)});
  }
  if (trackers.empty()) return absl::InvalidArgumentError("no VRChat tracker chosen");
  return trackers;
}

absl::StatusOr<VrchatWriter> VrchatWriter::Create(const HumanoidRig& rig,
                                                  std::vector<VrchatTracker> trackers) {
  VrchatWriter writer;
  for (VrchatTracker& t : trackers) {
    const int bone = rig.FindBone(t.bone);
    if (bone < 0) {
      return absl::InvalidArgumentError(
          StrCat("VRChat tracker ", t.name, ": the humanoid has no bone ", t.bone));
    }
    writer.entries_.push_back({bone, StrCat("/tracking/trackers/", t.name, "/position"),
                               StrCat("/tracking/trackers/", t.name, "/rotation")});
  }
  writer.messages_.resize(2 * writer.entries_.size());
  return writer;
}

void VrchatWriter::Write(const HumanoidPose& pose) {
  for (size_t i = 0; i < entries_.size(); ++i) {
    const Entry& e = entries_[i];
    OscWriter& position = messages_[2 * i];
    position.Clear();
    position.BeginMessage(e.position_address, "fff");
    const Eigen::Vector3d& p = pose.world_position_m[e.bone];
    position.Float32(static_cast<float>(p.x()));
    position.Float32(static_cast<float>(p.y()));
    position.Float32(static_cast<float>(p.z()));
    position.EndMessage();
    OscWriter& rotation = messages_[2 * i + 1];
    rotation.Clear();
    rotation.BeginMessage(e.rotation_address, "fff");
    const Eigen::Vector3d euler = UnityEulerDegrees(pose.world_rotation[e.bone]);
    rotation.Float32(static_cast<float>(euler.x()));
    rotation.Float32(static_cast<float>(euler.y()));
    rotation.Float32(static_cast<float>(euler.z()));
    rotation.EndMessage();
  }
}

}  // namespace posecast::bridge
