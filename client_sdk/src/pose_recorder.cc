#include "pose_recorder.h"

namespace posecast::client {

bool PoseRecorder::Add(const Pose& pose) {
  if (static_cast<int>(pose.dof_values.size()) != timeline_.skeleton().num_dofs()) return false;
  timeline_.Add(pose.times.capture_ns, pose.dof_values, [&](std::span<const double> frame) {
    poses_.insert(poses_.end(), frame.begin(), frame.end());
  });
  return true;
}

Motion PoseRecorder::ToMotion(const std::string& name, double default_fps) const {
  return Motion{name, timeline_.skeleton(), 1.0 / timeline_.frame_time_s(1.0 / default_fps),
                poses_};
}

}  // namespace posecast::client
