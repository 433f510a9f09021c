// Acclaim ASF skeletons (the CMU mocap format).
//
// Reading converts lengths to metres with units.length_to_m = 0.0254 / `:units length` (CMU:
// length 0.45 → × 0.45⁻¹ × 0.0254) and angles to radians. Each bone becomes one joint; the
// joint sits at its parent bone's tip. With C the bone's `axis` rotation (application order as
// in the file) and M its DOF rotation, the global rotation is G = G_parent · C · M · C⁻¹; in the
// Skeleton this is pre_rotation = C_parent⁻¹ · C and offset = C_parent⁻¹ · dir_parent · len_parent.
// Leaf bones get an end site "<bone>_end" at their tip. The ASF values are kept in RawJoint::asf.
// The root's `order` gives its DOFs; its `axis` and `orientation` give its pre-rotation.
#ifndef POSECAST_CORE_ASF_H_
#define POSECAST_CORE_ASF_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/core/skeleton.h"

namespace posecast {

// Parses ASF text (LF or CRLF). `source` names the file in errors, which read
// "<source>:<line>: <what was expected>".
absl::StatusOr<Skeleton> ParseAsf(std::string_view text, std::string_view source);
// Reads a file (plain or gzip) and parses it.
absl::StatusOr<Skeleton> ReadAsf(const std::string& path);

// Writes an ASF for a skeleton whose every non-root joint carries RawJoint::asf (for example one
// read by ParseAsf); fails naming the first joint that does not. ParseAsf(WriteAsf(s)) reproduces
// s's topology, DOFs, limits and global joint positions.
absl::StatusOr<std::string> WriteAsf(const Skeleton& skeleton);

}  // namespace posecast

#endif  // POSECAST_CORE_ASF_H_
