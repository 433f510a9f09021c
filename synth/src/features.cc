#include "posecast/synth/features.h"

#include <cassert>
#include <cmath>

#include "posecast/core/rotation.h"
#include "posecast/synth/canonical.h"

namespace posecast::synth {

HeadingFrame HeadingOf(std::span<const double> canonical_pose) {
  assert(canonical_pose.size() >= static_cast<size_t>(kNumRootDofs));
  return {canonical_pose[kRootYaw], canonical_pose[kRootTx], canonical_pose[kRootTz]};
}

void Normalize(std::span<const double> canonical_pose, const HeadingFrame& reference,
               std::span<double> normalized) {
  assert(canonical_pose.size() >= static_cast<size_t>(kNumRootDofs));
  assert(normalized.size() == canonical_pose.size());
  const double c = std::cos(reference.yaw_rad);
  const double s = std::sin(reference.yaw_rad);
  const double dx = canonical_pose[kRootTx] - reference.x_m;
  const double dz = canonical_pose[kRootTz] - reference.z_m;
  // Ry(−ψ)·(dx, ·, dz).
  normalized[kRootTx] = c * dx - s * dz;
  normalized[kRootTy] = canonical_pose[kRootTy];
  normalized[kRootTz] = s * dx + c * dz;
  normalized[kRootYaw] = WrapAngle(canonical_pose[kRootYaw] - reference.yaw_rad);
  for (size_t d = kRootPitch; d < canonical_pose.size(); ++d) normalized[d] = canonical_pose[d];
}

void Denormalize(std::span<const double> normalized, const HeadingFrame& reference,
                 std::span<double> canonical_pose) {
  assert(normalized.size() >= static_cast<size_t>(kNumRootDofs));
  assert(canonical_pose.size() == normalized.size());
  const double c = std::cos(reference.yaw_rad);
  const double s = std::sin(reference.yaw_rad);
  const double x = normalized[kRootTx];
  const double z = normalized[kRootTz];
  // Ry(ψ)·(x, ·, z). The yaw is not wrapped so that it stays continuous with the reference.
  canonical_pose[kRootTx] = reference.x_m + c * x + s * z;
  canonical_pose[kRootTy] = normalized[kRootTy];
  canonical_pose[kRootTz] = reference.z_m - s * x + c * z;
  canonical_pose[kRootYaw] = reference.yaw_rad + normalized[kRootYaw];
  for (size_t d = kRootPitch; d < normalized.size(); ++d) canonical_pose[d] = normalized[d];
}

Eigen::Matrix3d TranslationJacobian(const HeadingFrame& reference) {
  const double c = std::cos(reference.yaw_rad);
  const double s = std::sin(reference.yaw_rad);
  Eigen::Matrix3d j;
  j << c, 0.0, s,     //
      0.0, 1.0, 0.0,  //
      -s, 0.0, c;
  return j;
}

}  // namespace posecast::synth
