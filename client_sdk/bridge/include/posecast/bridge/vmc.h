// The VMC protocol (Virtual Motion Capture, "Performer → Marionette" direction, as VSeeFace,
// Warudo, VNyan and EVMC4U receive it) and VRChat's OSC trackers, written from a HumanoidPose
// (Unity axes, metres; posecast/bridge/humanoid.h) as OSC 1.0 (posecast/bridge/osc.h).
//
// One VMC bundle per pose (timetag "immediately"), holding in this order
//   /VMC/Ext/OK        i i i i   loaded 1, calibration state 3 (calibrated), mode 0, tracking 1
//   /VMC/Ext/T         f         seconds since the bridge started
//   /VMC/Ext/Root/Pos  s f×7     "root", position, rotation (x y z w): the hips' ground
//                                projection (x, 0, z), identity rotation
//   /VMC/Ext/Bone/Pos  s f×7     per humanoid bone, in the rig's order: its local position (the
//                                T-pose offset from its parent; Hips: from the root, (0, height,
//                                0)) and local rotation (x y z w), VRM-normalized.
//
// VRChat OSC trackers, one message per datagram:
//   /tracking/trackers/N/position  f f f   N = 1…8 (or "head"), metres
//   /tracking/trackers/N/rotation  f f f   Euler degrees (x, y, z) in Unity's order: the rotation
//                                          is Ry(y)·Rx(x)·Rz(z) (z applied first), the tracked
//                                          bone's world rotation relative to the T-pose.
#ifndef POSECAST_BRIDGE_VMC_H_
#define POSECAST_BRIDGE_VMC_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/bridge/humanoid.h"
#include "posecast/bridge/osc.h"

namespace posecast::bridge {

// The VMC bundle of `pose` into `out` (cleared first).
void WriteVmcBundle(const HumanoidRig& rig, const HumanoidPose& pose, float time_s, OscWriter* out);

// Unity's Euler angles (degrees; x, y, z) of a rotation: q = Ry(y)·Rx(x)·Rz(z), x in [−90, 90].
Eigen::Vector3d UnityEulerDegrees(const Eigen::Quaterniond& q);
// The rotation of Unity Euler angles (degrees), the inverse of UnityEulerDegrees.
Eigen::Quaterniond FromUnityEulerDegrees(const Eigen::Vector3d& degrees);

// One VRChat tracker: its OSC name ("1"…"8", "head") and the humanoid bone it follows.
struct VrchatTracker {
  std::string name;
  std::string bone;
};
// The default: 1 hip, 2 chest, 3 left foot, 4 right foot, 5 left knee, 6 right knee, 7 left
// elbow, 8 right elbow, and the head (VRChat aligns the trackers' space with it).
std::vector<VrchatTracker> DefaultVrchatTrackers();
// A comma-separated choice of "hip", "chest", "left_foot", "right_foot", "left_knee",
// "right_knee", "left_elbow", "right_elbow", "head" (numbered 1… in the order given, the head
// always "head"). Fails naming an unknown or repeated item, or more than eight trackers.
absl::StatusOr<std::vector<VrchatTracker>> ParseVrchatTrackers(std::string_view list);

// The VRChat messages of `pose`: one OscWriter per message (two per tracker), reused.
class VrchatWriter {
 public:
  // Fails naming a tracker whose bone the rig lacks.
  static absl::StatusOr<VrchatWriter> Create(const HumanoidRig& rig,
                                             std::vector<VrchatTracker> trackers);
  void Write(const HumanoidPose& pose);
  const std::vector<OscWriter>& messages() const { return messages_; }

 private:
  struct Entry {
    int bone = -1;
    std::string position_address;
    std::string rotation_address;
  };
  std::vector<Entry> entries_;
  std::vector<OscWriter> messages_;
};

}  // namespace posecast::bridge

#endif  // POSECAST_BRIDGE_VMC_H_
