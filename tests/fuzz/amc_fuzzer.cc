// ParseAmc on arbitrary bytes against a fixed small skeleton; whatever parses must write back to
// an AMC that parses again with the same number of frames.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "posecast/core/amc.h"
#include "posecast/core/asf.h"

namespace {

constexpr const char kSkeletonAsf[] = R"(:version 1.10
:name fuzz
:units
  mass 1.0
  length 0.45
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name hip
    direction 0 -1 0
    length 7
    axis 0 0 20 XYZ
  end
  begin
    id 2
    name femur
    direction 0 -1 0
    length 7
    axis 0 0 20 XYZ
    dof rx ry rz
    limits (-160 20)
           (-70 70)
           (-60 70)
  end
  begin
    id 3
    name foot
    direction 0 0 1
    length 2
    axis -90 0 0 XYZ
    dof rz rx
    limits (-inf inf) (-45 90)
  end
  begin
    id 4
    name spine
    direction 0 1 0
    length 3
    axis 0 0 0 XYZ
    dof ry
    limits (-30 30)
  end
:hierarchy
  begin
    root hip spine
    hip femur
    femur foot
  end
)";

const posecast::Skeleton& FuzzSkeleton() {
  static const posecast::Skeleton* skeleton = [] {
    absl::StatusOr<posecast::Skeleton> s = posecast::ParseAsf(kSkeletonAsf, "fuzz.asf");
    if (!s.ok()) {
      std::fprintf(stderr, "embedded ASF: %s\n", std::string(s.status().message()).c_str());
      std::abort();
    }
    return new posecast::Skeleton(*std::move(s));
  }();
  return *skeleton;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::Motion> motion = posecast::ParseAmc(text, FuzzSkeleton(), "fuzz.amc");
  if (!motion.ok()) return 0;
  absl::StatusOr<std::string> written = posecast::WriteAmc(*motion);
  if (!written.ok()) {
    std::fprintf(stderr, "WriteAmc failed on a parsed motion: %s\n",
                 std::string(written.status().message()).c_str());
    std::abort();
  }
  absl::StatusOr<posecast::Motion> again =
      posecast::ParseAmc(*written, FuzzSkeleton(), "rewritten.amc");
  if (!again.ok() || again->num_frames() != motion->num_frames()) {
    std::fprintf(stderr, "re-parse failed or changed the frame count: %s\n",
                 again.ok() ? "" : std::string(again.status().message()).c_str());
    std::abort();
  }
  return 0;
}
