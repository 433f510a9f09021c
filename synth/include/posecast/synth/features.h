// Heading- and floor-invariant pose features (see docs/synthesis.md "Pose spaces"). Canonical
// poses (canonical.h) relative to a heading frame H = (yaw, x, z): floor offset rotated by −yaw
// about Y, yaw wrapped to (−pi, pi], everything else unchanged. Normalize and Denormalize are
// exact inverses; neither allocates.
#ifndef POSECAST_SYNTH_FEATURES_H_
#define POSECAST_SYNTH_FEATURES_H_

#include <Eigen/Core>
#include <span>

namespace posecast::synth {

struct HeadingFrame {
  double yaw_rad = 0.0;
  double x_m = 0.0;
  double z_m = 0.0;
};

HeadingFrame HeadingOf(std::span<const double> canonical_pose);

void Normalize(std::span<const double> canonical_pose, const HeadingFrame& reference,
               std::span<double> normalized);
void Denormalize(std::span<const double> normalized, const HeadingFrame& reference,
                 std::span<double> canonical_pose);

// d canonical / d normalized for the root translation (a rotation by reference.yaw about Y);
// all other entries of the full Jacobian are identity.
Eigen::Matrix3d TranslationJacobian(const HeadingFrame& reference);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_FEATURES_H_
