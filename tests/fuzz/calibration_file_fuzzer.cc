// ParseCalibrationFile on arbitrary bytes (the server reads these from its state directory at
// start-up). Errors must name the source; whatever parses must be a usable body — the layout fits
// the skeleton and predicts finite readings on the rest pose — and must survive being written
// again (skeleton as ASF, offsets as JSON): the same joints, bone offsets and sensor offsets; and
// stamped with an actor and a time (StampCalibrationFile) it must read back as the same body.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/calibration_file_json.h"

namespace {

// WriteAsf prints lengths in the skeleton's units with 9-10 significant digits.
constexpr double kRelativeTol = 1e-6;

using posecast::fuzz::Fail;

bool Close(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  for (int k = 0; k < 3; ++k) {
    if (!posecast::fuzz::RelativelyClose(a[k], b[k], kRelativeTol)) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::synth::CalibratedBody> body =
      posecast::synth::ParseCalibrationFile(text, "fuzz.json");
  if (!body.ok()) {
    posecast::fuzz::CheckErrorNamesSource(body.status(), "fuzz.json");
    return 0;
  }
  const posecast::Skeleton& skeleton = body->skeleton;
  if (body->layout.num_joints() != skeleton.num_joints() ||
      body->layout.num_dofs() != skeleton.num_dofs()) {
    Fail("the layout does not fit the skeleton", std::string(text));
  }
  if (!(body->rms_position_mm >= 0) || !(body->rms_orientation_deg >= 0)) {
    Fail("negative residuals", std::string(text));
  }
  posecast::SensorModelWorkspace workspace(skeleton);
  posecast::SensorFrame predicted;
  if (!posecast::PredictSites(skeleton, body->layout, skeleton.RestPose(), &workspace,
                              &predicted)) {
    Fail("the layout does not predict on its own skeleton", std::string(text));
  }
  absl::StatusOr<std::string> asf = posecast::WriteAsf(skeleton);
  if (!asf.ok()) return 0;  // a skeleton ASF cannot express; nothing to round-trip
  nlohmann::ordered_json j;
  j["skeleton_asf"] = *asf;
  for (posecast::SensorSite site : posecast::kAllSensorSites) {
    const posecast::SiteAttachment& a = body->layout.site(site);
    j["sensors"][std::string(posecast::SensorSiteName(site))] =
        posecast::synth::SensorOffsetJson(a.joint_name, a.offset);
  }
  const std::string written = j.dump(1);
  absl::StatusOr<posecast::synth::CalibratedBody> again =
      posecast::synth::ParseCalibrationFile(written, "rewritten.json");
  if (!again.ok()) Fail(std::string(again.status().message()).c_str(), written);
  if (again->skeleton.num_joints() != skeleton.num_joints() ||
      again->skeleton.num_dofs() != skeleton.num_dofs()) {
    Fail("joints or DOFs changed", written);
  }
  for (int i = 0; i < skeleton.num_joints(); ++i) {
    if (again->skeleton.joint_name(i) != skeleton.joint_name(i)) Fail("joint renamed", written);
    if (!Close(again->skeleton.joint(i).offset_m, skeleton.joint(i).offset_m)) {
      Fail("bone offset changed", written);
    }
  }
  for (posecast::SensorSite site : posecast::kAllSensorSites) {
    const posecast::SiteAttachment& a = body->layout.site(site);
    const posecast::SiteAttachment& b = again->layout.site(site);
    if (a.joint_name != b.joint_name || !Close(a.offset.translation_m, b.offset.translation_m) ||
        a.offset.rotation.angularDistance(b.offset.rotation) > 1e-6) {
      Fail("sensor offset changed", written);
    }
  }
  // Stamped (as the server keeps an imported file), it is the same body with the new who/when.
  absl::StatusOr<std::string> stamped = posecast::synth::StampCalibrationFile(
      text, "fuzz.json", {.actor = "fuzzed", .calibrated_unix_ns = 1});
  if (!stamped.ok()) Fail("a file that parses could not be stamped", std::string(text));
  absl::StatusOr<posecast::synth::CalibratedBody> restamped =
      posecast::synth::ParseCalibrationFile(*stamped, "stamped.json");
  if (!restamped.ok()) Fail(std::string(restamped.status().message()).c_str(), *stamped);
  if (restamped->info.actor != "fuzzed" || restamped->info.calibrated_unix_ns != 1 ||
      restamped->skeleton.num_joints() != skeleton.num_joints() ||
      restamped->rms_position_mm != body->rms_position_mm) {
    Fail("stamping changed the body or lost the who/when", *stamped);
  }
  return 0;
}
