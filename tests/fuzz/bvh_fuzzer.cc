// ParseBvh on arbitrary bytes; whatever parses must write back to a BVH that parses again with
// the same joints, end sites and frames, every joint with 0 or 3 rotation channels (the
// importers' rule: a 1- or 2-DOF joint is written with 3, so the DOFs may only grow), and that
// writes back to the same text; if its skeleton mirrors, mirroring each frame twice gives it
// back.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "mirror_check.h"
#include "posecast/core/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::Motion> motion = posecast::ParseBvh(text, "fuzz.bvh");
  if (!motion.ok()) return 0;
  const std::string written = posecast::WriteBvh(*motion);
  absl::StatusOr<posecast::Motion> again = posecast::ParseBvh(written, "rewritten.bvh");
  if (!again.ok()) {
    std::fprintf(stderr, "re-parse failed: %s\n--- written ---\n%s\n",
                 std::string(again.status().message()).c_str(), written.c_str());
    std::abort();
  }
  if (again->num_dofs() < motion->num_dofs() || again->num_frames() != motion->num_frames() ||
      again->skeleton.num_joints() != motion->skeleton.num_joints() ||
      again->skeleton.num_end_sites() != motion->skeleton.num_end_sites()) {
    std::fprintf(stderr, "re-parse changed the layout\n--- written ---\n%s\n", written.c_str());
    std::abort();
  }
  for (int j = 0; j < again->skeleton.num_joints(); ++j) {
    int rotations = 0;
    for (const posecast::RawDof& dof : again->skeleton.joint(j).dofs) {
      rotations += posecast::IsRotation(dof.type) ? 1 : 0;
    }
    if (rotations != 0 && rotations != 3) {
      std::fprintf(stderr, "joint %d written with %d rotation channels\n--- written ---\n%s\n", j,
                   rotations, written.c_str());
      std::abort();
    }
  }
  if (posecast::WriteBvh(*again) != written) {
    std::fprintf(stderr, "writing the re-parsed motion changed the text\n--- written ---\n%s\n",
                 written.c_str());
    std::abort();
  }
  for (int f = 0; f < motion->num_frames(); ++f) {
    posecast::fuzz::CheckMirrorIsAnInvolution(motion->skeleton, motion->frame(f));
  }
  return 0;
}
