// Resampling a motion to another frame rate. An integer ratio (120 → 40 fps) keeps every n-th
// frame; any other ratio interpolates: translations linearly, each joint's rotation by slerp of
// its quaternion, converted back to its Euler order continuously with the neighbouring frames.
#ifndef POSECAST_CORE_RESAMPLE_H_
#define POSECAST_CORE_RESAMPLE_H_

#include <span>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"

namespace posecast {

// Fails when a rate is not positive and finite or the motion has no frames. The output spans
// the same duration: frames at t = k / target_fps for t ≤ (num_frames − 1) / fps.
absl::StatusOr<Motion> Resample(const Motion& motion, double target_fps);

// The pose a fraction `alpha` (0 → `f0`, 1 → `f1`) of the way between two poses of `skeleton`:
// translations linearly, rotations as Resample interpolates them. `out` has the skeleton's DOF
// count and may not alias the inputs.
void InterpolatePose(const Skeleton& skeleton, std::span<const double> f0,
                     std::span<const double> f1, double alpha, std::span<double> out);

}  // namespace posecast

#endif  // POSECAST_CORE_RESAMPLE_H_
