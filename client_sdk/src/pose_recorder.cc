#include "pose_recorder.h"

#include <algorithm>

namespace posecast::client {

bool PoseRecorder::Add(const Pose& pose) {
  if (static_cast<int>(pose.dof_values.size()) != skeleton_.num_dofs()) return false;
  poses_.insert(poses_.end(), pose.dof_values.begin(), pose.dof_values.end());
  capture_ns_.push_back(pose.times.capture_ns);
  return true;
}

double PoseRecorder::EstimateFps(double default_fps) const {
  std::vector<int64_t> steps;
  for (size_t i = 1; i < capture_ns_.size(); ++i) {
    const int64_t step = capture_ns_[i] - capture_ns_[i - 1];
    if (capture_ns_[i - 1] != 0 && step > 0) steps.push_back(step);
  }
  if (steps.empty()) return default_fps;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  return 1e9 / static_cast<double>(steps[steps.size() / 2]);
}

Motion PoseRecorder::ToMotion(const std::string& name, double default_fps) const {
  Motion motion{name, skeleton_, EstimateFps(default_fps), poses_};
  return motion;
}

}  // namespace posecast::client
