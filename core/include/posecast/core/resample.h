// Resampling a motion to another frame rate. An integer ratio (120 → 40 fps) keeps every n-th
// frame; any other ratio interpolates: translations linearly, each joint's rotation by slerp of
// its quaternion, converted back to its Euler order continuously with the neighbouring frames.
#ifndef POSECAST_CORE_RESAMPLE_H_
#define POSECAST_CORE_RESAMPLE_H_

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"

namespace posecast {

// Fails when a rate is not positive and finite or the motion has no frames. The output spans
// the same duration: frames at t = k / target_fps for t ≤ (num_frames − 1) / fps.
absl::StatusOr<Motion> Resample(const Motion& motion, double target_fps);

}  // namespace posecast

#endif  // POSECAST_CORE_RESAMPLE_H_
