// Acclaim AMC motions (the CMU mocap format), read against an ASF skeleton.
//
// An AMC holds `:FULLY-SPECIFIED`, `:DEGREES` or `:RADIANS`, then frames: a frame number line,
// then one line per bone "<bone> v1 v2 …" with one value per DOF of that bone (root: its `order`).
// Frame numbers must be contiguous; each frame must give every bone with DOFs exactly once.
// Translations are converted with the skeleton's units.length_to_m; angles to radians.
#ifndef POSECAST_CORE_AMC_H_
#define POSECAST_CORE_AMC_H_

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"

namespace posecast {

inline constexpr double kCmuAmcFps = 120.0;

// Parses AMC text (LF or CRLF). Errors read "<source>:<line>: <what was expected>".
absl::StatusOr<Motion> ParseAmc(std::string_view text, const Skeleton& skeleton,
                                std::string_view source, double fps = kCmuAmcFps);
// Reads a file (plain or gzip) and parses it; the motion's name is the file stem.
absl::StatusOr<Motion> ReadAmc(const std::string& path, const Skeleton& skeleton,
                               double fps = kCmuAmcFps);

// Writes AMC text for a motion whose skeleton came from an ASF (units taken from it), values in
// degrees, frames numbered from 1. Fails if the skeleton has joints without ASF data.
absl::StatusOr<std::string> WriteAmc(const Motion& motion);

}  // namespace posecast

#endif  // POSECAST_CORE_AMC_H_
