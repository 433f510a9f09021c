// Reading calibration and truth files (calibration_file.h), and the JSON of a sensor offset
// (calibration_file_json.h). Part of posecast_synth_formats, so that the fuzz build has them; the
// writer of whole files (calibration_file_writer.cc) needs the calibration poses and lives in
// posecast_synth.
#include "posecast/synth/calibration_file.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/calibration_file_json.h"

namespace posecast::synth {
namespace {

absl::StatusOr<nlohmann::json> ParseObject(std::string_view text, std::string_view name) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(StrCat(name, ": not a JSON object"));
  }
  return j;
}

absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> ParseSites(const nlohmann::json& j,
                                                                       std::string_view name) {
  if (!j.contains("sensors") || !j["sensors"].is_object()) {
    return absl::InvalidArgumentError(StrCat(name, ": expected an object \"sensors\""));
  }
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const std::string site_name(SensorSiteName(kAllSensorSites[s]));
    const std::string where = StrCat(name, ": sensors.", site_name);
    if (!j["sensors"].contains(site_name)) {
      return absl::InvalidArgumentError(StrCat(where, ": missing"));
    }
    const nlohmann::json& site = j["sensors"][site_name];
    if (!site.is_object() || !site.contains("joint") || !site["joint"].is_string() ||
        !site.contains("translation_m") || !site.contains("rotation_wxyz")) {
      return absl::InvalidArgumentError(
          StrCat(where, ": expected \"joint\", \"translation_m\" and \"rotation_wxyz\""));
    }
    const nlohmann::json& t = site["translation_m"];
    if (!t.is_array() || t.size() != 3 || !t[0].is_number() || !t[1].is_number() ||
        !t[2].is_number()) {
      return absl::InvalidArgumentError(StrCat(where, ".translation_m: expected 3 numbers"));
    }
    const nlohmann::json& q = site["rotation_wxyz"];
    if (!q.is_array() || q.size() != 4 || !q[0].is_number() || !q[1].is_number() ||
        !q[2].is_number() || !q[3].is_number()) {
      return absl::InvalidArgumentError(StrCat(where, ".rotation_wxyz: expected 4 numbers"));
    }
    sites[s].joint_name = site["joint"].get<std::string>();
    sites[s].offset.translation_m =
        Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
    sites[s].offset.rotation = Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(),
                                                  q[2].get<double>(), q[3].get<double>());
    if (!sites[s].offset.translation_m.allFinite()) {
      return absl::InvalidArgumentError(StrCat(where, ".translation_m: not finite"));
    }
    if (!(std::abs(sites[s].offset.rotation.norm() - 1.0) <= 1e-6)) {
      return absl::InvalidArgumentError(StrCat(where, ".rotation_wxyz: not a unit quaternion"));
    }
    sites[s].offset.rotation.normalize();
  }
  return sites;
}

// A finite non-negative number at `key`, or `fallback` when absent.
absl::StatusOr<double> OptionalNumber(const nlohmann::json& j, const char* key, double fallback,
                                      std::string_view name) {
  if (!j.contains(key)) return fallback;
  if (!j[key].is_number() || !(j[key].get<double>() >= 0) || !std::isfinite(j[key].get<double>())) {
    return absl::InvalidArgumentError(StrCat(name, ": \"", key, "\": expected a number ≥ 0"));
  }
  return j[key].get<double>();
}

}  // namespace

nlohmann::ordered_json SensorOffsetJson(const std::string& joint, const RigidTransform& t) {
  const Eigen::Quaterniond q = t.rotation.normalized();
  return {{"joint", joint},
          {"translation_m", {t.translation_m.x(), t.translation_m.y(), t.translation_m.z()}},
          {"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}},
          {"rotation_deg", RadToDeg(GeodesicAngle(q, Eigen::Quaterniond::Identity()))}};
}

absl::StatusOr<CalibratedBody> ParseCalibrationFile(std::string_view text, std::string_view name) {
  absl::StatusOr<nlohmann::json> parsed = ParseObject(text, name);
  if (!parsed.ok()) return parsed.status();
  const nlohmann::json& j = *parsed;
  if (j.contains("format") &&
      (!j["format"].is_string() || j["format"].get<std::string>() != "posecast-calibration")) {
    return absl::InvalidArgumentError(StrCat(name, ": \"format\" is ", j["format"].dump(),
                                             ", expected \"posecast-calibration\""));
  }
  if (j.contains("format") && (!j.contains("version") || !j["version"].is_number_integer() ||
                               j["version"].get<int64_t>() != 1)) {
    return absl::InvalidArgumentError(
        StrCat(name, ": expected \"version\" 1 (this build reads calibration files of version 1)"));
  }
  if (!j.contains("skeleton_asf") || !j["skeleton_asf"].is_string()) {
    return absl::InvalidArgumentError(
        StrCat(name,
               ": expected a string \"skeleton_asf\" (the calibrated skeleton; written by "
               "'posecast-db calibrate --json')"));
  }
  absl::StatusOr<Skeleton> skeleton =
      ParseAsf(j["skeleton_asf"].get<std::string>(), StrCat(name, ": skeleton_asf"));
  if (!skeleton.ok()) return skeleton.status();
  absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> sites = ParseSites(j, name);
  if (!sites.ok()) return sites.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::Create(*skeleton, *sites);
  if (!layout.ok())
    return absl::InvalidArgumentError(StrCat(name, ": ", layout.status().message()));
  CalibratedBody body;
  body.skeleton = *std::move(skeleton);
  body.layout = *std::move(layout);
  absl::StatusOr<double> rms_position = OptionalNumber(j, "rms_position_mm", 0.0, name);
  if (!rms_position.ok()) return rms_position.status();
  absl::StatusOr<double> rms_orientation = OptionalNumber(j, "rms_orientation_deg", 0.0, name);
  if (!rms_orientation.ok()) return rms_orientation.status();
  body.rms_position_mm = *rms_position;
  body.rms_orientation_deg = *rms_orientation;
  if (j.contains("actor")) {
    if (!j["actor"].is_string()) {
      return absl::InvalidArgumentError(StrCat(name, ": \"actor\": expected a string"));
    }
    body.info.actor = j["actor"].get<std::string>();
  }
  if (j.contains("calibrated_unix_ns")) {
    if (!j["calibrated_unix_ns"].is_number_integer() ||
        j["calibrated_unix_ns"].get<int64_t>() < 0) {
      return absl::InvalidArgumentError(
          StrCat(name, ": \"calibrated_unix_ns\": expected an integer ≥ 0"));
    }
    body.info.calibrated_unix_ns = j["calibrated_unix_ns"].get<int64_t>();
  }
  return body;
}

absl::StatusOr<CalibratedBody> ReadCalibrationFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  return ParseCalibrationFile(*text, path);
}

absl::StatusOr<StampedCalibration> StampCalibration(std::string_view text, std::string_view name,
                                                    const CalibrationFileInfo& info) {
  absl::StatusOr<CalibratedBody> body = ParseCalibrationFile(text, name);
  if (!body.ok()) return body.status();
  body->info = info;
  // Parsed again keeping the key order (ParseCalibrationFile accepted it, so it is an object).
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(text, nullptr, false);
  nlohmann::ordered_json out;
  out["format"] = "posecast-calibration";
  out["version"] = 1;
  if (!info.actor.empty()) out["actor"] = info.actor;
  if (info.calibrated_unix_ns > 0) out["calibrated_unix_ns"] = info.calibrated_unix_ns;
  for (auto& [key, value] : j.items()) {
    if (key != "format" && key != "version" && key != "actor" && key != "calibrated_unix_ns") {
      out[key] = std::move(value);
    }
  }
  return StampedCalibration{
      *std::move(body),
      out.dump(2, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n"};
}

absl::StatusOr<std::string> StampCalibrationFile(std::string_view text, std::string_view name,
                                                 const CalibrationFileInfo& info) {
  absl::StatusOr<StampedCalibration> stamped = StampCalibration(text, name, info);
  if (!stamped.ok()) return stamped.status();
  return std::move(stamped->text);
}

absl::StatusOr<SensorPlacement> ParseSensorPlacement(std::string_view text, std::string_view name) {
  absl::StatusOr<nlohmann::json> j = ParseObject(text, name);
  if (!j.ok()) return j.status();
  absl::StatusOr<std::array<SiteAttachment, kNumSensorSites>> sites = ParseSites(*j, name);
  if (!sites.ok()) return sites.status();
  SensorPlacement placement;
  placement.sites = *std::move(sites);
  if (j->contains("bone_lengths_m")) {
    const nlohmann::json& bones = (*j)["bone_lengths_m"];
    if (!bones.is_object()) {
      return absl::InvalidArgumentError(StrCat(name, ": \"bone_lengths_m\" is not an object"));
    }
    for (auto it = bones.begin(); it != bones.end(); ++it) {
      if (!it.value().is_number()) {
        return absl::InvalidArgumentError(
            StrCat(name, ": bone_lengths_m.", it.key(), ": expected a number"));
      }
      placement.bone_lengths_m[it.key()] = it.value().get<double>();
    }
  }
  return placement;
}

}  // namespace posecast::synth
