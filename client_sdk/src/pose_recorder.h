// Collects streamed poses into a Motion on the subscription's skeleton, so that posecast-sub can
// write the stream as BVH (core's WriteBvh). Poses the subscriber missed (a slow subscriber
// loses its oldest frames) are interpolated, as in a server-recorded take, so that the BVH keeps
// the capture timeline (core's UniformTimeline).
#ifndef POSECAST_CLIENT_SRC_POSE_RECORDER_H_
#define POSECAST_CLIENT_SRC_POSE_RECORDER_H_

#include <cstdint>
#include <string>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"
#include "posecast/core/timeline.h"

namespace posecast::client {

class PoseRecorder {
 public:
  explicit PoseRecorder(Skeleton skeleton) : timeline_(std::move(skeleton)) {}

  // False (pose not recorded) when its DOF count differs from the skeleton's.
  bool Add(const Pose& pose);
  int64_t poses() const { return timeline_.poses(); }
  int64_t filled() const { return timeline_.filled(); }
  int64_t breaks() const { return timeline_.breaks(); }

  // The frame time is the mean capture interval (UniformTimeline::frame_time_s); `default_fps`
  // when fewer than two poses or no timestamps.
  Motion ToMotion(const std::string& name, double default_fps = 40.0) const;

 private:
  UniformTimeline timeline_;
  std::vector<double> poses_;
};

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_POSE_RECORDER_H_
