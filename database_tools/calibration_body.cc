#include "database_tools/calibration_body.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::dbtools {
namespace {

absl::StatusOr<nlohmann::json> ReadJson(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(StrCat(path, ": not a JSON object"));
  }
  return j;
}

absl::StatusOr<std::array<double, 3>> Vector3(const nlohmann::json& v, const std::string& where) {
  if (!v.is_array() || v.size() != 3) {
    return absl::InvalidArgumentError(StrCat(where, ": expected an array of 3 numbers"));
  }
  std::array<double, 3> out;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) {
      return absl::InvalidArgumentError(StrCat(where, ": expected an array of 3 numbers"));
    }
    out[i] = v[i].get<double>();
  }
  return out;
}

absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> ParseSites(const nlohmann::json& j,
                                                                       const std::string& path) {
  if (!j.contains("sensors") || !j["sensors"].is_object()) {
    return absl::InvalidArgumentError(StrCat(path, ": expected an object \"sensors\""));
  }
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const std::string name(SensorSiteName(kAllSensorSites[s]));
    const std::string where = StrCat(path, ": sensors.", name);
    if (!j["sensors"].contains(name)) {
      return absl::InvalidArgumentError(StrCat(where, ": missing"));
    }
    const nlohmann::json& site = j["sensors"][name];
    if (!site.is_object() || !site.contains("joint") || !site["joint"].is_string() ||
        !site.contains("translation_m") || !site.contains("rotation_wxyz")) {
      return absl::InvalidArgumentError(
          StrCat(where, ": expected \"joint\", \"translation_m\" and \"rotation_wxyz\""));
    }
    absl::StatusOr<std::array<double, 3>> t =
        Vector3(site["translation_m"], where + ".translation_m");
    if (!t.ok()) return t.status();
    const nlohmann::json& q = site["rotation_wxyz"];
    if (!q.is_array() || q.size() != 4 || !q[0].is_number() || !q[1].is_number() ||
        !q[2].is_number() || !q[3].is_number()) {
      return absl::InvalidArgumentError(StrCat(where, ".rotation_wxyz: expected 4 numbers"));
    }
    sites[s].joint_name = site["joint"].get<std::string>();
    sites[s].offset.translation_m = Eigen::Vector3d((*t)[0], (*t)[1], (*t)[2]);
    sites[s].offset.rotation = Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(),
                                                  q[2].get<double>(), q[3].get<double>());
    if (std::abs(sites[s].offset.rotation.norm() - 1.0) > 1e-6) {
      return absl::InvalidArgumentError(StrCat(where, ".rotation_wxyz: not a unit quaternion"));
    }
    sites[s].offset.rotation.normalize();
  }
  return sites;
}

}  // namespace

absl::StatusOr<synth::EvalBody> ReadCalibratedBody(const std::string& path) {
  absl::StatusOr<nlohmann::json> j = ReadJson(path);
  if (!j.ok()) return j.status();
  if (!j->contains("skeleton_asf") || !(*j)["skeleton_asf"].is_string()) {
    return absl::InvalidArgumentError(
        StrCat(path,
               ": expected a string \"skeleton_asf\" (the calibrated skeleton; written by "
               "'posecast-db calibrate --json')"));
  }
  absl::StatusOr<Skeleton> skeleton =
      ParseAsf((*j)["skeleton_asf"].get<std::string>(), StrCat(path, ": skeleton_asf"));
  if (!skeleton.ok()) return skeleton.status();
  absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> sites = ParseSites(*j, path);
  if (!sites.ok()) return sites.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::Create(*skeleton, *sites);
  if (!layout.ok()) {
    return absl::InvalidArgumentError(StrCat(path, ": ", layout.status().message()));
  }
  return synth::EvalBody{*std::move(skeleton), *std::move(layout)};
}

absl::StatusOr<synth::EvalBody> MeanBody(const std::string& model_path) {
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Load(model_path);
  if (!model.ok()) return model.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(model->template_skeleton());
  if (!layout.ok()) return layout.status();
  return synth::EvalBody{model->template_skeleton(), *std::move(layout)};
}

absl::StatusOr<SensorPlacement> ReadSensorPlacement(const std::string& path) {
  absl::StatusOr<nlohmann::json> j = ReadJson(path);
  if (!j.ok()) return j.status();
  absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> sites = ParseSites(*j, path);
  if (!sites.ok()) return sites.status();
  SensorPlacement placement;
  placement.sites = *std::move(sites);
  if (j->contains("bone_lengths_m")) {
    const nlohmann::json& bones = (*j)["bone_lengths_m"];
    if (!bones.is_object()) {
      return absl::InvalidArgumentError(StrCat(path, ": \"bone_lengths_m\" is not an object"));
    }
    for (auto it = bones.begin(); it != bones.end(); ++it) {
      if (!it.value().is_number()) {
        return absl::InvalidArgumentError(
            StrCat(path, ": bone_lengths_m.", it.key(), ": expected a number"));
      }
      placement.bone_lengths_m[it.key()] = it.value().get<double>();
    }
  }
  return placement;
}

absl::Status CheckSameSubject(const SensorPlacement& placement, const std::string& path,
                              const Skeleton& skeleton, const std::string& what) {
  if (placement.bone_lengths_m.empty()) return absl::OkStatus();
  absl::StatusOr<std::vector<std::string>> names = BoneNames(skeleton);
  absl::StatusOr<std::vector<double>> lengths = BoneLengths(skeleton);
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
