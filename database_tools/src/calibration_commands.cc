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
#include "flags.h"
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
namespace {

const CommandSpec& SkeletonModelSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "skeleton-model",
      "Usage: posecast-db skeleton-model --out MODEL ASF...\n"
      "\n"
      "Learns the calibration prior: the mean bone lengths and their principal components\n"
      "(left/right bones tied) over the given ASF skeletons. Each ASF argument is a file or a\n"
      "folder searched recursively for *.asf. All skeletons must share one topology.\n"
      "\n"
      "Options:\n"
      "  --out MODEL   the model file to write (JSON)\n"
      "  --help        show this help\n"
      "\n"
      "Example:\n"
      "  posecast-db skeleton-model --out cmu.skm ../shared/data/cmu/subjects\n",
      {{"out"}},
      1,
      -1,
      "ASF (files or folders)"};
  return *kSpec;
}

const CommandSpec& SimulateSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "simulate-calibration",
      "Usage: posecast-db simulate-calibration --asf SUBJECT.asf --seed N --out REC "
      "--truth TRUTH.json\n"
      "\n"
      "Simulates a calibration session: the subject goes through the eight calibration poses\n"
      "(2 s holds, 1 s transitions, 40 Hz) with sensors placed up to 5 cm and 20 degrees off\n"
      "their nominal spots, each pose held up to 5 degrees off per DOF, IS-900-like noise and 2 %\n"
      "ultrasonic outliers. Writes the recording and the truth (bone lengths by ASF bone name,\n"
      "sensor offsets).\n"
      "\n"
      "Options:\n"
      "  --asf FILE      the subject's skeleton\n"
      "  --seed N        random seed (default 1)\n"
      "  --out REC       recording to write\n"
      "  --truth FILE    truth JSON to write\n"
      "  --rounds N      go through the eight poses N times (default 1)\n"
      "  --pose-error-deg X  each held pose off its target by up to +-X degrees per DOF\n"
      "                  (default 5)\n"
      "  --help          show this help\n",
      {{"asf"}, {"seed"}, {"out"}, {"truth"}, {"rounds"}, {"pose-error-deg"}},
      0,
      0,
      ""};
  return *kSpec;
}

const CommandSpec& PosesSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "calibration-poses",
      "Usage: posecast-db calibration-poses [--asf SUBJECT.asf | --model MODEL] --out POSES.bvh\n"
      "                                     [--json FILE]\n"
      "\n"
      "Writes the eight calibration poses as a BVH motion, one frame per pose (1 fps), so that a\n"
      "client can show them to the actor; prints each pose's name and why it is there. The\n"
      "skeleton is the ASF's, the model's template (mean lengths), or without either the\n"
      "embedded default skeleton. --json also writes the pose vectors (radians, metres) with the\n"
      "skeleton's DOF names.\n"
      "\n"
      "Options:\n"
      "  --asf FILE      the skeleton to pose\n"
      "  --model MODEL   a skeleton model (posecast-db skeleton-model): its template skeleton\n"
      "  --out FILE      the BVH to write\n"
      "  --json FILE     the poses as JSON (names, purposes, dof_names, pose vectors)\n"
      "  --help          show this help\n",
      {{"asf"}, {"model"}, {"out"}, {"json"}},
      0,
      0,
      ""};
  return *kSpec;
}

const CommandSpec& CalibrateSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "calibrate",
      "Usage: posecast-db calibrate --model MODEL --recording REC --json OUT [--asf-out FILE]\n"
      "\n"
      "Finds the eight held calibration poses in the recording and solves for the actor's bone\n"
      "lengths and every sensor's local offset. Prints and writes per-bone lengths (m, by ASF\n"
      "bone name) with uncertainties, sensor offsets (translation m, rotation as quaternion\n"
      "w x y z and degrees), residuals and convergence. A recording that cannot determine the\n"
      "unknowns (missing pose, dead sensor, poses not held) is rejected: exit 1 and a message\n"
      "saying which.\n"
      "\n"
      "Options:\n"
      "  --model MODEL     skeleton model from 'skeleton-model'\n"
      "  --recording REC   calibration recording\n"
      "  --json OUT        result JSON to write\n"
      "  --asf-out FILE    also write the calibrated skeleton as ASF\n"
      "  --rounds N        the recording goes through the eight poses N times (default 1)\n"
      "  --pose-sigma-deg X  how far (sd, degrees per DOF) the actor is expected to be off\n"
      "                    each target pose (default 3; smaller trusts the poses more)\n"
      "  --prior-weight A  weight alpha on the skeleton model prior (default 1: the learnt\n"
      "                    Gaussian; larger trusts the model more than the data)\n"
      "  --position-sigma-mm X     sd of a held pose's averaged sensor position (default 3)\n"
      "  --orientation-sigma-deg X sd of its averaged orientation (default 0.5)\n"
      "  --lengths-only    keep the model's mean bone directions (calibrate lengths only;\n"
      "                    version-1 models, which lack direction statistics, always do)\n"
      "  --help            show this help\n",
      {{"model"},
       {"recording"},
       {"json"},
       {"asf-out"},
       {"rounds"},
       {"pose-sigma-deg"},
       {"prior-weight"},
       {"position-sigma-mm"},
       {"orientation-sigma-deg"},
       {"lengths-only", false}},
      0,
      0,
      ""};
  return *kSpec;
}

}  // namespace

int RunSkeletonModel(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = SkeletonModelSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags = ParseCommandLine(spec, args, {"out"}, out, err, &exit_code);
  if (!flags) return exit_code;
  std::vector<std::string> files;
  for (const std::string& arg : flags->positional) {
    std::error_code ec;
    if (std::filesystem::is_directory(arg, ec)) {
      std::vector<std::string> found;
      for (const auto& entry : std::filesystem::recursive_directory_iterator(arg, ec)) {
        if (entry.is_regular_file() && entry.path().extension() == ".asf") {
          found.push_back(entry.path().string());
        }
      }
      std::sort(found.begin(), found.end());
      if (found.empty()) return Failure(spec, StrCat(arg, ": no .asf files in this folder"), err);
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(arg);
    }
  }
  std::vector<Skeleton> subjects;
  for (const std::string& f : files) {
    absl::StatusOr<Skeleton> s = ReadAsf(f);
    if (!s.ok()) return Failure(spec, s.status(), err);
    subjects.push_back(*std::move(s));
  }
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Learn(subjects);
  if (!model.ok()) return Failure(spec, model.status(), err);
  if (absl::Status s = model->Save(*flags->Value("out")); !s.ok()) return Failure(spec, s, err);
  out << absl::StrFormat(
      "skeleton model: %d subjects, %d bones in %d tied groups, %d components, "
      "residual sd %.2f %%\n",
      model->num_subjects(), model->num_bones(), model->num_groups(),
      static_cast<int>(model->components().rows()), 100 * model->residual_sd());
  for (int k = 0; k < model->components().rows(); ++k) {
    out << absl::StrFormat("  component %d: sd %.2f %%\n", k + 1, 100 * model->component_sd()[k]);
  }
  out << "wrote " << *flags->Value("out") << "\n";
  return kExitOk;
}

int RunSimulateCalibration(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = SimulateSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags =
      ParseCommandLine(spec, args, {"asf", "out", "truth"}, out, err, &exit_code);
  if (!flags) return exit_code;
  synth::CalibrationSimulationOptions options;
  if (auto v = flags->Value("seed")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 0)
      return UsageError(spec, "--seed expects a non-negative integer, got '" + *v + "'", err);
    options.seed = static_cast<uint64_t>(*n);
  }
  if (auto v = flags->Value("rounds")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 1 || *n > 100)
      return UsageError(spec, "--rounds expects an integer from 1 to 100, got '" + *v + "'", err);
    options.rounds = static_cast<int>(*n);
  }
  if (auto v = flags->Value("pose-error-deg")) {
    std::optional<double> x = ParseNumber(*v);
    if (!x || !(*x >= 0) || *x > 45)
      return UsageError(spec, "--pose-error-deg expects degrees from 0 to 45, got '" + *v + "'",
                        err);
    options.max_pose_error_deg = *x;
  }
  absl::StatusOr<Skeleton> truth = ReadAsf(*flags->Value("asf"));
  if (!truth.ok()) return Failure(spec, truth.status(), err);
  absl::StatusOr<synth::SimulatedCalibration> sim =
      synth::SimulateCalibrationSession(*truth, options);
  if (!sim.ok()) return Failure(spec, sim.status(), err);
  if (absl::Status s = synth::SaveCalibrationRecording(*flags->Value("out"), sim->recording);
      !s.ok()) {
    return Failure(spec, s, err);
  }
  nlohmann::ordered_json j;
  j["asf"] = *flags->Value("asf");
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
  if (!asf.ok()) return Failure(spec, asf.status(), err);
  j["skeleton_asf"] = *asf;
  if (absl::Status s = WriteFileBytes(*flags->Value("truth"), j.dump(2) + "\n"); !s.ok()) {
    return Failure(spec, s, err);
  }
  out << absl::StrFormat("wrote %s (%d frames at %g Hz) and %s\n", *flags->Value("out"),
                         sim->recording.frames.size(), sim->recording.fps, *flags->Value("truth"));
  return kExitOk;
}

int RunCalibrationPoses(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = PosesSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags = ParseCommandLine(spec, args, {"out"}, out, err, &exit_code);
  if (!flags) return exit_code;
  if (flags->Has("asf") && flags->Has("model")) {
    return UsageError(spec, "give --asf or --model, not both", err);
  }
  absl::StatusOr<Skeleton> skeleton = MakeDefaultSkeleton();
  if (auto asf = flags->Value("asf")) {
    skeleton = ReadAsf(*asf);
  } else if (auto path = flags->Value("model")) {
    absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(*path);
    if (!model.ok()) return Failure(spec, model.status(), err);
    skeleton = model->template_skeleton();
  }
  if (!skeleton.ok()) return Failure(spec, skeleton.status(), err);
  absl::StatusOr<std::vector<synth::CalibrationPose>> poses = synth::CalibrationPoses(*skeleton);
  if (!poses.ok()) return Failure(spec, poses.status(), err);
  absl::StatusOr<Motion> motion = synth::CalibrationPoseMotion(*skeleton);
  if (!motion.ok()) return Failure(spec, motion.status(), err);
  if (absl::Status s = WriteFileBytes(*flags->Value("out"), WriteBvh(*motion)); !s.ok()) {
    return Failure(spec, s, err);
  }
  if (auto json_path = flags->Value("json")) {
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
      return Failure(spec, s, err);
    }
  }
  for (size_t p = 0; p < poses->size(); ++p) {
    out << absl::StrFormat("%d %-13s %s\n", p + 1, (*poses)[p].name, (*poses)[p].purpose);
  }
  out << absl::StrFormat("wrote %s (%d poses on skeleton '%s')\n", *flags->Value("out"),
                         poses->size(), skeleton->name());
  return kExitOk;
}

int RunCalibrate(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = CalibrateSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags =
      ParseCommandLine(spec, args, {"model", "recording", "json"}, out, err, &exit_code);
  if (!flags) return exit_code;
  synth::CalibrationOptions options;
  if (auto v = flags->Value("rounds")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 1 || *n > 100)
      return UsageError(spec, "--rounds expects an integer from 1 to 100, got '" + *v + "'", err);
    options.rounds = static_cast<int>(*n);
  }
  if (auto v = flags->Value("pose-sigma-deg")) {
    std::optional<double> x = ParseNumber(*v);
    if (!x || !(*x > 0) || *x > 45)
      return UsageError(
          spec, "--pose-sigma-deg expects degrees above 0 and at most 45, got '" + *v + "'", err);
    options.pose_sigma_deg = *x;
  }
  if (auto v = flags->Value("prior-weight")) {
    std::optional<double> x = ParseNumber(*v);
    if (!x || !(*x >= 0) || *x > 1e3)
      return UsageError(spec, "--prior-weight expects a number from 0 to 1000, got '" + *v + "'",
                        err);
    options.prior_weight = *x;
  }
  if (auto v = flags->Value("position-sigma-mm")) {
    std::optional<double> x = ParseNumber(*v);
    if (!x || !(*x > 0) || *x > 100)
      return UsageError(
          spec, "--position-sigma-mm expects millimetres above 0 and at most 100, got '" + *v + "'",
          err);
    options.position_sigma_m = 1e-3 * *x;
  }
  if (auto v = flags->Value("orientation-sigma-deg")) {
    std::optional<double> x = ParseNumber(*v);
    if (!x || !(*x > 0) || *x > 45)
      return UsageError(
          spec, "--orientation-sigma-deg expects degrees above 0 and at most 45, got '" + *v + "'",
          err);
    options.orientation_sigma_deg = *x;
  }
  options.calibrate_directions = !flags->Has("lengths-only");
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(*flags->Value("model"));
  if (!model.ok()) return Failure(spec, model.status(), err);
  absl::StatusOr<synth::CalibrationRecording> recording =
      synth::ReadCalibrationRecording(*flags->Value("recording"));
  if (!recording.ok()) return Failure(spec, recording.status(), err);
  absl::StatusOr<synth::CalibrationResult> r =
      synth::CalibrateRecording(*model, *recording, options);
  if (!r.ok()) return Failure(spec, r.status(), err);

  absl::StatusOr<std::string> text = synth::CalibrationFileText(*r, *model);
  if (!text.ok()) return Failure(spec, text.status(), err);
  if (absl::Status s = WriteFileBytes(*flags->Value("json"), *text); !s.ok()) {
    return Failure(spec, s, err);
  }
  if (auto path = flags->Value("asf-out")) {
    absl::StatusOr<std::string> skeleton_asf = WriteAsf(r->skeleton);
    if (!skeleton_asf.ok()) return Failure(spec, skeleton_asf.status(), err);
    if (absl::Status s = WriteFileBytes(*path, *skeleton_asf); !s.ok()) {
      return Failure(spec, s, err);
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
  out << "wrote " << *flags->Value("json") << "\n";
  return kExitOk;
}

}  // namespace posecast::dbtools
