// Left/right mirroring of poses: the pose a performer would have made with every motion
// reflected across the body's sagittal plane (a right-handed golf swing becomes a left-handed
// one, a left jab a right one). Used to augment a motion database (docs/synthesis.md,
// "Mirrored windows").
//
// Joints pair up by name (`lfemur`/`rfemur`, `LeftArm`/`RightArm`, `Hand_L`/`Hand_R`, …; a joint
// without a partner is its own mirror image, like the spine). The mirror plane is found from the
// rest pose: its normal is the axis from the right joints to their left partners. For each joint
// j with partner j', let C_j be its global rest rotation and M the reflection; then
// K_j = C_j'⁻¹·M·C_j maps j's local frame onto the reflected j' frame, and the mirrored local
// rotation is K_j·E_j·K_j⁻¹. When every K_j is a signed permutation that maps each DOF axis of j
// onto the DOF axis of j' in the same Euler slot — true of CMU and most hand-built rigs, whose
// left and right axes are mirror images — mirroring is exact and linear: every DOF value moves to
// its partner's DOF, negated for rotations about axes in the mirror plane and for translations
// across it. PoseMirror checks that condition once and refuses skeletons that do not meet it,
// naming the joint.
#ifndef POSECAST_CORE_MIRROR_H_
#define POSECAST_CORE_MIRROR_H_

#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/rotation.h"
#include "posecast/core/skeleton.h"

namespace posecast {

// The partner joint name of `name` under the naming conventions above (prefix l/r, L/R,
// Left/Right, left/right anywhere, suffix _L/_R, .L/.R, …), in the order they are tried; the
// caller keeps the first that names a joint. Empty for a name with no left/right marker.
std::vector<std::string> MirrorNameCandidates(std::string_view name);

class PoseMirror {
 public:
  // Fails, naming the joint, when a partner has another parent structure, other DOFs, or axes
  // that are not mirror images of its own (within `tolerance` per rotation-matrix entry), or when
  // the skeleton has no left/right pairs at all.
  static absl::StatusOr<PoseMirror> Create(const Skeleton& skeleton, double tolerance = 1e-4);

  int num_dofs() const { return static_cast<int>(target_.size()); }
  // The partner of joint j (j itself when unpaired).
  int partner(int joint) const { return partner_[joint]; }
  int num_pairs() const { return num_pairs_; }
  // The world axis normal to the mirror plane.
  Axis lateral_axis() const { return lateral_axis_; }

  // `mirrored` = the mirror image of `pose` (both num_dofs long; may not alias). Mirroring twice
  // gives the pose back exactly. No allocation.
  void Apply(std::span<const double> pose, std::span<double> mirrored) const;
  void Apply(std::span<const float> pose, std::span<float> mirrored) const;

 private:
  std::vector<int> partner_;  // per joint
  std::vector<int> target_;   // per DOF: the DOF its value moves to
  std::vector<double> sign_;  // per DOF: ±1
  int num_pairs_ = 0;
  Axis lateral_axis_ = Axis::kX;
};

// Every frame of `motion` mirrored (same skeleton, name `<name>_mirror`).
absl::StatusOr<Motion> MirrorMotion(const Motion& motion);

}  // namespace posecast

#endif  // POSECAST_CORE_MIRROR_H_
