// A check shared by the skeleton fuzzers: whenever a parsed skeleton mirrors (PoseMirror), the
// pairing is an involution and mirroring any pose twice gives it back bit for bit.
#ifndef POSECAST_TESTS_FUZZ_MIRROR_CHECK_H_
#define POSECAST_TESTS_FUZZ_MIRROR_CHECK_H_

#include <span>
#include <string>
#include <vector>

#include "fuzz_check.h"
#include "posecast/core/mirror.h"
#include "posecast/core/skeleton.h"

namespace posecast::fuzz {

inline void CheckMirrorIsAnInvolution(const Skeleton& skeleton, std::span<const double> pose) {
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(skeleton);
  if (!mirror.ok()) {
    if (std::string(mirror.status().message()).rfind("mirror: ", 0) != 0) {
      Fail("a PoseMirror refusal does not start with 'mirror: '",
           std::string(mirror.status().message()));
    }
    return;
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (mirror->partner(mirror->partner(j)) != j)
      Fail("partner of partner is not the joint", skeleton.joint_name(j));
  }
  std::vector<double> once(pose.size()), twice(pose.size());
  mirror->Apply(pose, once);
  mirror->Apply(once, twice);
  for (size_t d = 0; d < pose.size(); ++d) {
    if (!(twice[d] == pose[d])) Fail("mirroring twice changed a value", skeleton.dof_names()[d]);
  }
}

}  // namespace posecast::fuzz

#endif  // POSECAST_TESTS_FUZZ_MIRROR_CHECK_H_
