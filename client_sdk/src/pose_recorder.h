// Collects streamed poses into a Motion on the subscription's skeleton, so that posecast-sub can
// write the stream as BVH (core's WriteBvh).
#ifndef POSECAST_CLIENT_SRC_POSE_RECORDER_H_
#define POSECAST_CLIENT_SRC_POSE_RECORDER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"

namespace posecast::client {

class PoseRecorder {
 public:
  explicit PoseRecorder(Skeleton skeleton) : skeleton_(std::move(skeleton)) {}

  // False (pose not recorded) when its DOF count differs from the skeleton's.
  bool Add(const Pose& pose);
  int num_frames() const { return static_cast<int>(capture_ns_.size()); }

  // The frame rate is estimated from the median capture-time step (the stream's own rate, not
  // the reception jitter); `default_fps` when fewer than two frames or no timestamps.
  Motion ToMotion(const std::string& name, double default_fps = 40.0) const;
  double EstimateFps(double default_fps) const;

 private:
  Skeleton skeleton_;
  std::vector<double> poses_;
  std::vector<int64_t> capture_ns_;
};

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_POSE_RECORDER_H_
