// Writing calibration files (calibration_file.h).
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "posecast/core/asf.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/calibration_file_json.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {

absl::StatusOr<std::string> CalibrationFileText(const CalibrationResult& r,
                                                const SkeletonModel& model,
                                                const CalibrationFileInfo& info) {
  absl::StatusOr<std::string> skeleton_asf = WriteAsf(r.skeleton);
  if (!skeleton_asf.ok()) return skeleton_asf.status();
  nlohmann::ordered_json j;
  j["format"] = "posecast-calibration";
  j["version"] = 1;
  if (!info.actor.empty()) j["actor"] = info.actor;
  if (info.calibrated_unix_ns > 0) j["calibrated_unix_ns"] = info.calibrated_unix_ns;
  j["converged"] = r.converged;
  j["iterations"] = r.iterations;
  j["termination"] = r.termination;
  j["initial_cost"] = r.initial_cost;
  j["final_cost"] = r.final_cost;
  j["seconds"] = r.total_seconds;
  nlohmann::ordered_json bones = nlohmann::ordered_json::object();
  for (size_t b = 0; b < r.bone_names.size(); ++b) {
    nlohmann::ordered_json& bone = bones[r.bone_names[b]];
    bone = {{"length_m", r.bone_lengths_m[b]},
            {"sd_m", r.bone_length_sd_m[b]},
            {"model_mean_m", r.prior_lengths_m[b]},
            {"observed", static_cast<bool>(r.bone_observed[b])}};
    const Eigen::Vector3d& d = r.bone_directions[b];
    const Eigen::Vector3d& m = r.prior_directions[b];
    bone["direction"] = {d.x(), d.y(), d.z()};
    bone["model_direction"] = {m.x(), m.y(), m.z()};
    bone["direction_change_deg"] = r.bone_direction_change_deg[b];
    bone["direction_sd_deg"] = r.bone_direction_sd_deg[b];
  }
  j["directions_calibrated"] = r.directions_calibrated;
  j["bones"] = bones;
  nlohmann::ordered_json sensors = nlohmann::ordered_json::object();
  for (const SensorCalibration& s : r.sensors) {
    nlohmann::ordered_json o = SensorOffsetJson(s.joint, s.offset);
    o["translation_sd_m"] = {s.translation_sd_m.x(), s.translation_sd_m.y(),
                             s.translation_sd_m.z()};
    o["rotation_sd_deg"] = s.rotation_sd_deg;
    o["poses_used"] = s.poses_used;
    sensors[std::string(SensorSiteName(s.site))] = o;
  }
  j["sensors"] = sensors;
  nlohmann::ordered_json poses = nlohmann::ordered_json::array();
  absl::StatusOr<std::vector<CalibrationPose>> targets =
      CalibrationPoses(model.template_skeleton());
  for (size_t i = 0; i < r.observations.size(); ++i) {
    const PoseObservation& o = r.observations[i];
    nlohmann::ordered_json pos = nlohmann::ordered_json::object(),
                           ori = nlohmann::ordered_json::object();
    for (int s = 0; s < kNumSensorSites; ++s) {
      const std::string name(SensorSiteName(kAllSensorSites[s]));
      const double p = r.position_residual_mm[i][s], a = r.orientation_residual_deg[i][s];
      pos[name] = std::isfinite(p) ? nlohmann::ordered_json(p) : nlohmann::ordered_json();
      ori[name] = std::isfinite(a) ? nlohmann::ordered_json(a) : nlohmann::ordered_json();
    }
    poses.push_back({{"pose", targets.ok() ? (*targets)[o.pose].name : std::to_string(o.pose)},
                     {"start_s", o.start_s},
                     {"end_s", o.end_s},
                     {"position_residual_mm", pos},
                     {"orientation_residual_deg", ori}});
  }
  j["poses"] = poses;
  j["rms_position_mm"] = r.rms_position_mm;
  j["rms_orientation_deg"] = r.rms_orientation_deg;
  j["warnings"] = r.warnings;
  // The calibrated skeleton (model template with the calibrated lengths and directions), so that
  // the file alone is the actor's body.
  j["skeleton_asf"] = *skeleton_asf;
  return j.dump(2) + "\n";
}

}  // namespace posecast::synth
