// ParseAsf on arbitrary bytes; whatever parses must write back to an ASF that parses again with
// the same topology and DOF layout; if it mirrors, mirroring a pose twice gives it back.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "mirror_check.h"
#include "posecast/core/asf.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::Skeleton> skeleton = posecast::ParseAsf(text, "fuzz.asf");
  if (!skeleton.ok()) return 0;
  absl::StatusOr<std::string> written = posecast::WriteAsf(*skeleton);
  if (!written.ok()) {
    std::fprintf(stderr, "WriteAsf failed on a parsed skeleton: %s\n",
                 std::string(written.status().message()).c_str());
    std::abort();
  }
  absl::StatusOr<posecast::Skeleton> again = posecast::ParseAsf(*written, "rewritten.asf");
  if (!again.ok()) {
    std::fprintf(stderr, "re-parse failed: %s\n--- written ---\n%s\n",
                 std::string(again.status().message()).c_str(), written->c_str());
    std::abort();
  }
  std::string difference;
  if (!again->SameTopology(*skeleton, &difference) ||
      again->num_end_sites() != skeleton->num_end_sites()) {
    std::fprintf(stderr, "re-parse changed the layout: %s\n--- written ---\n%s\n",
                 difference.c_str(), written->c_str());
    std::abort();
  }
  std::vector<double> pose = skeleton->RestPose();
  for (size_t d = 0; d < pose.size(); ++d) pose[d] += 0.1 * static_cast<double>(d + 1);
  posecast::fuzz::CheckMirrorIsAnInvolution(*skeleton, pose);
  return 0;
}
