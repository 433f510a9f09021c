// posecast-db skeleton-model, simulate-calibration and calibrate.
#include "calibration_commands.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "command_line.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/calibration_file_json.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::dbtools {
int RunSkeletonModel(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line("skeleton-model",
                   "Learns the calibration prior: the mean bone lengths and their principal "
                   "components\n(left/right bones tied) over the given ASF skeletons. Each ASF "
                   "argument is a file or a\nfolder searched recursively for *.asf. All "
                   "skeletons must share one topology.\n",
                   "Example:\n  posecast-db skeleton-model --out cmu.skm "
                   "../shared/data/cmu/subjects\n");
  std::vector<std::string> asf_args;
  std::string model_path;
  line.app().add_option("ASF", asf_args, "ASF files or folders")->type_name("")->required();
  line.app()
      .add_option("--out", model_path, "the model file to write (JSON)")
      ->type_name("MODEL")
      ->required();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  std::vector<std::string> files;
  for (const std::string& arg : asf_args) {
    std::error_code ec;
    if (std::filesystem::is_directory(arg, ec)) {
      std::vector<std::string> found;
      for (const auto& entry : std::filesystem::recursive_directory_iterator(arg, ec)) {
        if (entry.is_regular_file() && entry.path().extension() == ".asf") {
          found.push_back(entry.path().string());
        }
      }
      std::sort(found.begin(), found.end());
      if (found.empty()) return line.Failure(StrCat(arg, ": no .asf files in this folder"), err);
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(arg);
    }
  }
  std::vector<Skeleton> subjects;
  for (const std::string& f : files) {
    absl::StatusOr<Skeleton> s = ReadAsf(f);
    if (!s.ok()) return line.Failure(s.status(), err);
    subjects.push_back(*std::move(s));
  }
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Learn(subjects);
  if (!model.ok()) return line.Failure(model.status(), err);
  if (absl::Status s = model->Save(model_path); !s.ok()) return line.Failure(s, err);
  out << absl::StrFormat(
      "skeleton model: %d subjects, %d bones in %d tied groups, %d components, "
      "residual sd %.2f %%\n",
      model->num_subjects(), model->num_bones(), model->num_groups(),
      static_cast<int>(model->components().rows()), 100 * model->residual_sd());
  for (int k = 0; k < model->components().rows(); ++k) {
    out << absl::StrFormat("  component %d: sd %.2f %%\n", k + 1, 100 * model->component_sd()[k]);
  }
  out << "wrote " << model_path << "\n";
  return kExitOk;
}

int RunSimulateCalibration(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "simulate-calibration",
      "Simulates a calibration session: the subject goes through the eight calibration poses\n"
      "(2 s holds, 1 s transitions, 40 Hz) with sensors placed up to 5 cm and 20 degrees off\n"
      "their nominal spots, each pose held up to --pose-error-deg off per DOF, IS-900-like noise\n"
      "and 2 % ultrasonic outliers. Writes the recording and the truth (bone lengths by ASF\n"
      "bone name, sensor offsets).\n",
      "Example:\n  posecast-db simulate-calibration --asf 02.asf --seed 3 --out s.rec "
      "--truth truth.json\n");
  CLI::App& app = line.app();
  synth::CalibrationSimulationOptions options;
  std::string asf_path, out_path, truth_path;
  app.add_option("--asf", asf_path, "the subject's skeleton")->type_name("FILE")->required();
  app.add_option("--seed", options.seed, "random seed")
      ->type_name("N")
      ->transform(NonNegativeInteger())
      ->capture_default_str();
  app.add_option("--out", out_path, "recording to write")->type_name("REC")->required();
  app.add_option("--truth", truth_path, "truth JSON to write")->type_name("FILE")->required();
  app.add_option("--rounds", options.rounds, "go through the eight poses N times")
      ->type_name("N")
      ->transform(IntegerFrom(1, 100))
      ->capture_default_str();
  app.add_option("--pose-error-deg", options.max_pose_error_deg,
                 "each held pose off its target by up to +-X degrees per DOF")
      ->type_name("X")
      ->transform(Number("degrees from 0 to 45", [](double x) { return x >= 0 && x <= 45; }))
      ->capture_default_str();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  absl::StatusOr<Skeleton> truth = ReadAsf(asf_path);
  if (!truth.ok()) return line.Failure(truth.status(), err);
  absl::StatusOr<synth::SimulatedCalibration> sim =
      synth::SimulateCalibrationSession(*truth, options);
  if (!sim.ok()) return line.Failure(sim.status(), err);
  if (absl::Status s = synth::SaveCalibrationRecording(out_path, sim->recording); !s.ok()) {
    return line.Failure(s, err);
  }
  nlohmann::ordered_json j;
  j["asf"] = asf_path;
  j["seed"] = options.seed;
  j["rounds"] = options.rounds;
  j["max_pose_error_deg"] = options.max_pose_error_deg;
  nlohmann::ordered_json bones = nlohmann::ordered_json::object();
  const std::vector<std::string> names = *synth::BoneNames(*truth);
  const std::vector<double> lengths = *synth::BoneLengths(*truth);
  for (size_t b = 0; b < names.size(); ++b) bones[names[b]] = lengths[b];
  j["bone_lengths_m"] = bones;
  nlohmann::ordered_json directions = nlohmann::ordered_json::object();
  const std::vector<Eigen::Vector3d> dirs = *synth::BoneDirections(*truth);
  for (size_t b = 0; b < names.size(); ++b) {
    directions[names[b]] = {dirs[b].x(), dirs[b].y(), dirs[b].z()};
  }
  j["bone_directions"] = directions;
  nlohmann::ordered_json sensors = nlohmann::ordered_json::object();
  for (SensorSite site : kAllSensorSites) {
    const SiteAttachment& a = sim->layout.site(site);
    sensors[std::string(SensorSiteName(site))] = synth::SensorOffsetJson(a.joint_name, a.offset);
  }
  j["sensors"] = sensors;
  // The true skeleton, so that the truth is also a body for `eval --calibration` (the oracle).
  absl::StatusOr<std::string> asf = WriteAsf(*truth);
  if (!asf.ok()) return line.Failure(asf.status(), err);
  j["skeleton_asf"] = *asf;
  if (absl::Status s = WriteFileBytes(truth_path, j.dump(2) + "\n"); !s.ok()) {
    return line.Failure(s, err);
  }
  out << absl::StrFormat("wrote %s (%d frames at %g Hz) and %s\n", out_path,
                         sim->recording.frames.size(), sim->recording.fps, truth_path);
  return kExitOk;
}

int RunCalibrationPoses(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "calibration-poses",
      "Writes the eight calibration poses as a BVH motion, one frame per pose (1 fps), so that a\n"
      "client can show them to the actor; prints each pose's name and why it is there. The\n"
      "skeleton is the ASF's, the model's template (mean lengths), or without either the\n"
      "embedded default skeleton. --json also writes the pose vectors (radians, metres) with the\n"
      "skeleton's DOF names.\n",
      "Example:\n  posecast-db calibration-poses --model cmu.skm --out poses.bvh --json "
      "poses.json\n");
  CLI::App& app = line.app();
  std::optional<std::string> asf_path, model_path, json_path;
  std::string out_path;
  app.add_option("--asf", asf_path, "the skeleton to pose")->type_name("FILE");
  app.add_option("--model", model_path,
                 "a skeleton model (posecast-db skeleton-model): its template skeleton")
      ->type_name("MODEL");
  app.add_option("--out", out_path, "the BVH to write")->type_name("FILE")->required();
  app.add_option("--json", json_path,
                 "the poses as JSON (names, purposes, dof_names, pose vectors)")
      ->type_name("FILE");
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  if (asf_path && model_path) return line.UsageError("give --asf or --model, not both", err);
  absl::StatusOr<Skeleton> skeleton = MakeDefaultSkeleton();
  if (asf_path) {
    skeleton = ReadAsf(*asf_path);
  } else if (model_path) {
    absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(*model_path);
    if (!model.ok()) return line.Failure(model.status(), err);
    skeleton = model->template_skeleton();
  }
  if (!skeleton.ok()) return line.Failure(skeleton.status(), err);
  absl::StatusOr<std::vector<synth::CalibrationPose>> poses = synth::CalibrationPoses(*skeleton);
  if (!poses.ok()) return line.Failure(poses.status(), err);
  absl::StatusOr<Motion> motion = synth::CalibrationPoseMotion(*skeleton);
  if (!motion.ok()) return line.Failure(motion.status(), err);
  if (absl::Status s = WriteFileBytes(out_path, WriteBvh(*motion)); !s.ok()) {
    return line.Failure(s, err);
  }
  if (json_path) {
    nlohmann::ordered_json j;
    j["format"] = "posecast-calibration-poses";
    j["skeleton"] = skeleton->name();
    j["dof_names"] = skeleton->dof_names();
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (size_t p = 0; p < poses->size(); ++p) {
      list.push_back({{"index", p},
                      {"name", (*poses)[p].name},
                      {"purpose", (*poses)[p].purpose},
                      {"pose", (*poses)[p].pose}});
    }
    j["poses"] = list;
    if (absl::Status s = WriteFileBytes(*json_path, j.dump(2) + "\n"); !s.ok()) {
      return line.Failure(s, err);
    }
  }
  for (size_t p = 0; p < poses->size(); ++p) {
    out << absl::StrFormat("%d %-13s %s\n", p + 1, (*poses)[p].name, (*poses)[p].purpose);
  }
  out << absl::StrFormat("wrote %s (%d poses on skeleton '%s')\n", out_path, poses->size(),
                         skeleton->name());
  return kExitOk;
}

int RunCalibrate(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "calibrate",
      "Finds the eight held calibration poses in the recording and solves for the actor's bone\n"
      "lengths and every sensor's local offset. Prints and writes per-bone lengths (m, by ASF\n"
      "bone name) with uncertainties, sensor offsets (translation m, rotation as quaternion\n"
      "w x y z and degrees), residuals and convergence. A recording that cannot determine the\n"
      "unknowns (missing pose, dead sensor, poses not held) is rejected: exit 1 and a message\n"
      "saying which.\n",
      "Example:\n  posecast-db calibrate --model cmu.skm --recording s.rec --json cal.json\n");
  CLI::App& app = line.app();
  synth::CalibrationOptions options;
  std::string model_path, recording_path, json_path;
  std::optional<std::string> asf_out;
  double position_sigma_mm = 1e3 * options.position_sigma_m;
  bool lengths_only = false;
  app.add_option("--model", model_path, "skeleton model from 'skeleton-model'")
      ->type_name("MODEL")
      ->required();
  app.add_option("--recording", recording_path, "calibration recording")
      ->type_name("REC")
      ->required();
  app.add_option("--json", json_path, "result JSON to write")->type_name("OUT")->required();
  app.add_option("--asf-out", asf_out, "also write the calibrated skeleton as ASF")
      ->type_name("FILE");
  app.add_option("--rounds", options.rounds, "the recording goes through the eight poses N times")
      ->type_name("N")
      ->transform(IntegerFrom(1, 100))
      ->capture_default_str();
  app.add_option("--pose-sigma-deg", options.pose_sigma_deg,
                 "how far (sd, degrees per DOF) the actor is expected to be off\n"
                 "each target pose (smaller trusts the poses more)")
      ->type_name("X")
      ->transform(
          Number("degrees above 0 and at most 45", [](double x) { return x > 0 && x <= 45; }))
      ->capture_default_str();
  app.add_option("--prior-weight", options.prior_weight,
                 "weight alpha on the skeleton model prior (1: the learnt\n"
                 "Gaussian; larger trusts the model more than the data)")
      ->type_name("A")
      ->transform(Number("a number from 0 to 1000", [](double x) { return x >= 0 && x <= 1e3; }))
      ->capture_default_str();
  app.add_option("--position-sigma-mm", position_sigma_mm,
                 "sd of a held pose's averaged sensor position")
      ->type_name("X")
      ->transform(
          Number("millimetres above 0 and at most 100", [](double x) { return x > 0 && x <= 100; }))
      ->capture_default_str();
  app.add_option("--orientation-sigma-deg", options.orientation_sigma_deg,
                 "sd of its averaged orientation")
      ->type_name("X")
      ->transform(
          Number("degrees above 0 and at most 45", [](double x) { return x > 0 && x <= 45; }))
      ->capture_default_str();
  app.add_flag("--lengths-only", lengths_only,
               "keep the model's mean bone directions (calibrate lengths only;\n"
               "version-1 models, which lack direction statistics, always do)")
      ->disable_flag_override();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  if (line.Has("--position-sigma-mm")) options.position_sigma_m = 1e-3 * position_sigma_mm;
  options.calibrate_directions = !lengths_only;
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(model_path);
  if (!model.ok()) return line.Failure(model.status(), err);
  absl::StatusOr<synth::CalibrationRecording> recording =
      synth::ReadCalibrationRecording(recording_path);
  if (!recording.ok()) return line.Failure(recording.status(), err);
  absl::StatusOr<synth::CalibrationResult> r =
      synth::CalibrateRecording(*model, *recording, options);
  if (!r.ok()) return line.Failure(r.status(), err);

  absl::StatusOr<std::string> text = synth::CalibrationFileText(*r, *model);
  if (!text.ok()) return line.Failure(text.status(), err);
  if (absl::Status s = WriteFileBytes(json_path, *text); !s.ok()) {
    return line.Failure(s, err);
  }
  if (const std::optional<std::string>& path = asf_out) {
    absl::StatusOr<std::string> skeleton_asf = WriteAsf(r->skeleton);
    if (!skeleton_asf.ok()) return line.Failure(skeleton_asf.status(), err);
    if (absl::Status s = WriteFileBytes(*path, *skeleton_asf); !s.ok()) {
      return line.Failure(s, err);
    }
  }

  out << absl::StrFormat("calibration %s after %d iterations in %.3f s (cost %.4g -> %.4g)\n",
                         r->converged ? "converged" : "did NOT converge", r->iterations,
                         r->total_seconds, r->initial_cost, r->final_cost);
  out << absl::StrFormat("residuals: rms position %.2f mm, rms orientation %.3f deg\n",
                         r->rms_position_mm, r->rms_orientation_deg);
  out << "bone lengths (m):\n";
  for (size_t b = 0; b < r->bone_names.size(); ++b) {
    out << absl::StrFormat("  %-12s %.4f +- %.4f  (model mean %.4f)", r->bone_names[b],
                           r->bone_lengths_m[b], r->bone_length_sd_m[b], r->prior_lengths_m[b]);
    if (r->directions_calibrated) {
      out << absl::StrFormat("  direction %+.1f deg +- %.1f", r->bone_direction_change_deg[b],
                             r->bone_direction_sd_deg[b]);
    }
    out << (r->bone_observed[b] ? "" : "  [prior only]") << "\n";
  }
  out << "sensor offsets:\n";
  for (const synth::SensorCalibration& s : r->sensors) {
    const Eigen::Quaterniond q = s.offset.rotation;
    out << absl::StrFormat(
        "  %-11s on %-7s t = (%+.4f %+.4f %+.4f) m +- %.1f mm, q = (%.4f %.4f %.4f %.4f) "
        "%.2f deg +- %.2f\n",
        SensorSiteName(s.site), s.joint, s.offset.translation_m.x(), s.offset.translation_m.y(),
        s.offset.translation_m.z(), 1e3 * s.translation_sd_m.norm(), q.w(), q.x(), q.y(), q.z(),
        RadToDeg(GeodesicAngle(q, Eigen::Quaterniond::Identity())), s.rotation_sd_deg);
  }
  for (const std::string& w : r->warnings) out << "warning: " << w << "\n";
  out << "wrote " << json_path << "\n";
  return kExitOk;
}

}  // namespace posecast::dbtools
