// The canonical pose space of the synthesiser (see docs/synthesis.md): the source skeleton whose
// root rotation DOFs are re-expressed as the root's full global rotation (its pre-rotation folded
// in) R = Ry(yaw)·Rx(pitch)·Rz(roll) (EulerOrder::kYXZ, no pre-rotation), world Y-up. Every joint
// frame is unchanged, so a SensorLayout made for the source skeleton is valid on the canonical
// one. Root DOFs are canonical indices 0..5 = tx ty tz ry rx rz (metres, radians); every other DOF
// keeps its source index.
#ifndef POSECAST_SYNTH_CANONICAL_H_
#define POSECAST_SYNTH_CANONICAL_H_

#include <span>

#include "absl/status/statusor.h"
#include "posecast/core/skeleton.h"

namespace posecast::synth {

inline constexpr int kRootTx = 0, kRootTy = 1, kRootTz = 2;
inline constexpr int kRootYaw = 3, kRootPitch = 4, kRootRoll = 5;
inline constexpr int kNumRootDofs = 6;

class PoseConverter {
 public:
  // Fails unless the root is joint 0 with exactly the six DOFs tx ty tz and rx ry rz (any order)
  // as its first DOFs.
  static absl::StatusOr<PoseConverter> Create(const Skeleton& source);

  const Skeleton& source() const { return source_; }
  const Skeleton& canonical() const { return canonical_; }
  int num_dofs() const { return source_.num_dofs(); }

  // Same global joint positions and orientations (FK of both agree). No allocation. The yaw is
  // chosen within pi of `yaw_reference_rad` (continuity across frames).
  void ToCanonical(std::span<const double> source_pose, std::span<double> canonical_pose,
                   double yaw_reference_rad = 0.0) const;
  void ToCanonical(std::span<const float> source_pose, std::span<double> canonical_pose,
                   double yaw_reference_rad = 0.0) const;
  // Root Euler angles continuous with `source_reference` when given (else the principal branch).
  void FromCanonical(std::span<const double> canonical_pose, std::span<double> source_pose,
                     std::span<const double> source_reference = {}) const;

 private:
  Skeleton source_;
  Skeleton canonical_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CANONICAL_H_
