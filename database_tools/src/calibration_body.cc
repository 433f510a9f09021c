#include "calibration_body.h"

#include <cmath>
#include <string>
#include <vector>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::dbtools {
absl::StatusOr<synth::EvalBody> ReadCalibratedBody(const std::string& path) {
  absl::StatusOr<synth::CalibratedBody> body = synth::ReadCalibrationFile(path);
  if (!body.ok()) return body.status();
  return synth::EvalBody{std::move(body->skeleton), std::move(body->layout)};
}

absl::StatusOr<synth::EvalBody> MeanBody(const std::string& model_path) {
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(model_path);
  if (!model.ok()) return model.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(model->template_skeleton());
  if (!layout.ok()) return layout.status();
  return synth::EvalBody{model->template_skeleton(), *std::move(layout)};
}

absl::StatusOr<synth::SensorPlacement> ReadSensorPlacement(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  return synth::ParseSensorPlacement(*text, path);
}

absl::Status CheckSameSubject(const synth::SensorPlacement& placement, const std::string& path,
                              const Skeleton& skeleton, const std::string& what) {
  if (placement.bone_lengths_m.empty()) return absl::OkStatus();
  absl::StatusOr<std::vector<std::string>> names = synth::BoneNames(skeleton);
  absl::StatusOr<std::vector<double>> lengths = synth::BoneLengths(skeleton);
  if (!names.ok()) return names.status();
  if (!lengths.ok()) return lengths.status();
  for (size_t b = 0; b < names->size(); ++b) {
    const auto it = placement.bone_lengths_m.find((*names)[b]);
    if (it == placement.bone_lengths_m.end()) {
      return absl::InvalidArgumentError(
          StrCat(path, ": no length for bone '", (*names)[b], "' of ", what));
    }
    if (std::abs(it->second - (*lengths)[b]) > std::max(1e-4, 1e-4 * (*lengths)[b])) {
      return absl::InvalidArgumentError(
          StrCat(path, ": describes another subject than ", what, " (bone '", (*names)[b], "' is ",
                 it->second, " m there, ", (*lengths)[b], " m in the test skeleton)"));
    }
  }
  return absl::OkStatus();
}

}  // namespace posecast::dbtools
