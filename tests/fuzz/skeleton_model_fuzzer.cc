// SkeletonModel::Parse on arbitrary bytes: errors name the source; whatever parses must have a
// finite prior of the documented shape and serialise to text that parses to the same model
// (structure exact, values and prior to rounding).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "posecast/synth/skeleton_model.h"

namespace {

// Serialize writes doubles with full round-trip precision.
constexpr double kRelativeTol = 1e-12;
constexpr double kPriorTol = 1e-9;

bool Close(double a, double b) { return posecast::fuzz::RelativelyClose(a, b, kRelativeTol); }

using posecast::fuzz::Fail;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::synth::SkeletonModel> model =
      posecast::synth::SkeletonModel::Parse(text, "fuzz.skm");
  if (!model.ok()) {
    posecast::fuzz::CheckErrorNamesSource(model.status(), "fuzz.skm");
    return 0;
  }
  const std::string written = model->Serialize();
  const int bones = model->num_bones();
  if (static_cast<int>(model->bone_names().size()) != bones ||
      static_cast<int>(model->group_of().size()) != bones) {
    Fail("bone tables disagree", written);
  }
  if (model->prior_matrix().cols() != bones || !model->prior_matrix().allFinite() ||
      !model->prior_offset().allFinite() ||
      model->prior_offset().size() != model->prior_matrix().rows()) {
    Fail("length prior malformed", written);
  }
  if (model->has_direction_prior() && (model->direction_prior_matrix().cols() != 2 * bones ||
                                       !model->direction_prior_matrix().allFinite())) {
    Fail("direction prior malformed", written);
  }
  absl::StatusOr<posecast::synth::SkeletonModel> again =
      posecast::synth::SkeletonModel::Parse(written, "rewritten.skm");
  if (!again.ok()) Fail(std::string(again.status().message()).c_str(), written);
  if (again->bone_names() != model->bone_names() || again->group_of() != model->group_of() ||
      again->num_subjects() != model->num_subjects() ||
      again->has_direction_prior() != model->has_direction_prior() ||
      again->components().rows() != model->components().rows()) {
    Fail("structure changed in the round trip", written);
  }
  for (int b = 0; b < bones; ++b) {
    if (!Close(again->mean_lengths()[b], model->mean_lengths()[b])) {
      Fail("mean length changed in the round trip", written);
    }
  }
  if (!Close(again->residual_sd(), model->residual_sd())) Fail("residual σ changed", written);
  // Lengths pass through the template's ASF units, so the text may change in the last digit;
  // the prior built from it must not change beyond rounding.
  if (!again->prior_matrix().isApprox(model->prior_matrix(), kPriorTol) ||
      !again->components().isApprox(model->components(), kPriorTol)) {
    Fail("prior changed in the round trip", written);
  }
  return 0;
}
