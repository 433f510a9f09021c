// posecast-db eval: the evaluation protocol of DESIGN.md §4 (our Table 2). Every method sees the
// same synthesised sensor signals; errors are measured against the ground truth.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "calibration_body.h"
#include "command_line.h"
#include "eval_outputs.h"
#include "inputs.h"
#include "posecast/core/file_io.h"
#include "posecast/core/mirror.h"
#include "posecast/core/resample.h"
#include "posecast/dbtools/commands.h"
#include "posecast/synth/evaluation.h"

namespace posecast::dbtools {
namespace {

namespace fs = std::filesystem;
using synth::ControlMode;
using synth::LocalModelKind;

std::vector<std::string> SplitList(const std::string& text) {
  return absl::StrSplit(text, ',', absl::SkipEmpty());
}

}  // namespace

int RunEval(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "eval",
      "Synthesises test motions from sensor signals simulated from their ground truth and\n"
      "reports the errors of each method and control mode (DESIGN.md section 4). Every method\n"
      "sees the same signals. Test PATHs are AMC files (skeleton: the NN.asf in their folder),\n"
      "BVH files, folders of them (recursive), DB:SEQUENCE, or DB:* for every sequence of a\n"
      "database. Tests are resampled to the database's frame rate.\n",
      "Example (our Table 2):\n"
      "  posecast-db eval --db cmu.pcdb --test cmu.pcdb:* --leave-one-out \\\n"
      "      --only-labels golf,basketball,boxing,walk,run --json table2.json\n");
  CLI::App& app = line.app();
  synth::EvalOptions options;
  std::string db_path;
  std::vector<std::string> test_specs;
  std::optional<std::string> test_flag, methods, controls, knn, solver, only_labels_list;
  std::optional<std::string> signal_body, calibration, mean_skeleton, json_path, plots, save;
  std::string test_label;
  bool leave_one_out = false, no_imputation = false, mirror_db = false, mirror_tests = false;
  bool quiet = false;
  double noise_ori_deg = options.signals.orientation_noise_deg;
  double seed = 1, k = options.synthesis.k, history = options.synthesis.windows.history;
  double pca_dims = options.synthesis.knn.pca_dims, max_frames = 0, worst_dofs = 0;
  double ori_sigma_deg = RadToDeg(options.synthesis.solver.orientation_sigma_rad);
  double loss_scale = options.synthesis.solver.position_loss_scale;
  double floor_deg = RadToDeg(options.synthesis.local.sigma_floor_rad);
  double max_components = options.synthesis.local.max_components;
  // A number flag in [min, max]; `shown_default`: print the bound value as the default.
  auto number = [&](const std::string& name, double* value, double min, double max,
                    const std::string& type, const std::string& help, bool shown_default) {
    CLI::Option* option =
        app.add_option(name, *value, help)->type_name(type)->transform(NumberIn(min, max));
    if (shown_default) option->capture_default_str();
  };
  auto text = [&](const std::string& name, std::optional<std::string>* value,
                  const std::string& type,
                  const std::string& help) { app.add_option(name, *value, help)->type_name(type); };
  auto flag = [&](const std::string& name, bool* value, const std::string& help) {
    app.add_flag(name, *value, help)->disable_flag_override();
  };
  app.add_option("PATH", test_specs, "more test motions")->type_name("");
  app.add_option("--db", db_path, "the motion database")->type_name("DB")->required();
  text("--test", &test_flag, "PATH", "a test motion (more may follow as positional arguments)");
  flag("--leave-one-out", &leave_one_out,
       "remove each test sequence from the database it is evaluated on\n"
       "(a test matches a database sequence of the same name)");
  text("--methods", &methods, "LIST", "of ours,paper,lpcr,lpca,ik (default: all five)");
  text("--controls", &controls, "LIST", "of pos+ori,ori,pos (default: pos+ori)");
  number("--noise-pos-m", &options.signals.position_noise_m, 0, 1, "S",
         "position noise sigma in metres", true);
  number("--noise-ori-deg", &noise_ori_deg, 0, 90, "S", "orientation noise sigma in degrees", true);
  number("--outliers", &options.signals.outlier_fraction, 0, 1, "F",
         "fraction of position samples displaced 20-50 cm", true);
  number("--dropout", &options.signals.dropout_fraction, 0, 1, "F",
         "fraction of site samples missing, in bursts", true);
  app.add_option("--test-label", test_label,
                 "behaviour label for test files not found in the "
                 "database")
      ->type_name("L");
  text("--only-labels", &only_labels_list, "LIST", "evaluate only tests with these labels");
  number("--max-frames", &max_frames, 0, 1e9, "N", "use at most N frames of each test sequence",
         false);
  number("--seed", &seed, 0, 1e15, "N", "signal noise seed", true);
  number("--k", &k, 0, 1000, "N",
         "neighbours of the local model (default: each method's\n"
         "validated setting, ours 60, the others 40)",
         false);
  number("--history", &history, 1, 20, "N", "window length m", true);
  number("--pca-dims", &pca_dims, 0, 10000, "N", "KNN feature dimensions after PCA (0 = none)",
         true);
  text("--knn", &knn, "brute|flann", "KNN back end (default brute)");
  text("--solver", &solver, "dense|ceres", "LM back end (default dense)");
  number("--pos-sigma-m", &options.synthesis.solver.position_sigma_m, 1e-5, 10, "S",
         "solver: position measurement sigma", true);
  number("--ori-sigma-deg", &ori_sigma_deg, 1e-3, 90, "S",
         "solver: orientation measurement sigma (default 2)", false);
  number("--loss-scale", &loss_scale, 0.1, 1e6, "S", "solver: Cauchy scale in sigmas", true);
  number("--sigma-floor-deg", &floor_deg, 1e-4, 90, "S",
         "local model: lower bound of the prior sigmas (default 6)", false);
  number("--energy", &options.synthesis.local.energy, 0.01, 1, "E", "local model: PCA energy kept",
         true);
  number("--max-components", &max_components, 0, 1000, "N",
         "local model: at most N principal components (default: each\n"
         "method's validated setting, ours 12, lpca 8, paper/lpcr 4)",
         false);
  number("--ours-ridge", &options.synthesis.local.ours_ridge, 0, 1e6, "R",
         "ours: ridge of the subspace regression", true);
  number("--ours-carry", &options.synthesis.local.ours_carry, 0, 1, "C",
         "ours: share of the previous pose's own deviation kept", true);
  number("--regression-sensors", &options.synthesis.regression_sensor_weight, 0, 1000, "W",
         "ours: weight of the sensor features in the regression input\n(0: history only)", true);
  number("--sensor-query", &options.synthesis.sensor_query_weight, 0, 1000, "W",
         "weight of the current sensor features in the KNN query (0: the\n"
         "paper's history-only query)",
         true);
  flag("--no-feature-imputation", &no_imputation,
       "query the KNN with zeros for a dropped site's features\n"
       "(default: predicted on the last synthesised pose)");
  flag("--mirror-db", &mirror_db,
       "also learn from every database sequence's left/right mirror\n"
       "image (leave-one-out drops a test's mirror image with it)");
  flag("--mirror-tests", &mirror_tests,
       "evaluate the mirror image of every test motion (a performer of\n"
       "the other handedness; named NAME_mirror)");
  text("--signal-body", &signal_body, "FILE",
       "synthesise the signals with the sensors placed as in FILE (the\n"
       "truth JSON of 'simulate-calibration', or a calibration JSON) on\n"
       "each test's own skeleton; its bone lengths must match the test's");
  text("--calibration", &calibration, "FILE",
       "solve with the calibrated skeleton and sensor offsets of FILE\n"
       "('calibrate --json'); default: the test's own skeleton and the\n"
       "nominal offsets");
  text("--mean-skeleton", &mean_skeleton, "MODEL",
       "solve with the uncalibrated mean skeleton of a skeleton model\n"
       "and the nominal offsets");
  number("--worst-dofs", &worst_dofs, 0, 1000, "N",
         "list the N DOFs with the largest error of each method", false);
  text("--json", &json_path, "FILE", "write the results as JSON (with every DOF's error)");
  text("--plots", &plots, "DIR",
       "write PNG charts (error per method and behaviour; per-frame error)");
  text("--save", &save, "DIR",
       "write every reconstruction as AMC on the test skeleton, plus the\n"
       "sensor signals (CSV) and the ground truth");
  flag("--quiet", &quiet, "no per-sequence progress");
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;

  if (methods) {
    options.methods.clear();
    for (const std::string& name : SplitList(*methods)) {
      std::optional<LocalModelKind> kind = synth::ParseLocalModel(name);
      if (!kind) {
        return line.UsageError(
            "--methods: unknown method '" + name + "' (expected ours, paper, lpcr, lpca, ik)", err);
      }
      options.methods.push_back(*kind);
    }
  }
  if (controls) {
    options.controls.clear();
    for (const std::string& name : SplitList(*controls)) {
      std::optional<ControlMode> mode = synth::ParseControlMode(name);
      if (!mode) {
        return line.UsageError(
            "--controls: unknown control mode '" + name + "' (expected pos+ori, ori, pos)", err);
      }
      options.controls.push_back(*mode);
    }
  }
  if (options.methods.empty() || options.controls.empty()) {
    return line.UsageError("--methods and --controls need at least one entry", err);
  }
  options.synthesis.solver.orientation_sigma_rad = DegToRad(ori_sigma_deg);
  options.synthesis.solver.position_loss_scale = loss_scale;
  options.synthesis.solver.orientation_loss_scale = loss_scale;
  options.synthesis.local.sigma_floor_rad = DegToRad(floor_deg);
  options.synthesis.local.max_components = static_cast<int>(max_components);
  options.signals.orientation_noise_deg = noise_ori_deg;
  options.signals.seed = static_cast<uint64_t>(seed);
  options.synthesis.k = static_cast<int>(k);
  options.synthesis.windows.history = static_cast<int>(history);
  options.synthesis.knn.pca_dims = static_cast<int>(pca_dims);
  if (knn) {
    std::optional<synth::KnnBackend> backend = synth::ParseKnnBackend(*knn);
    if (!backend) return line.UsageError("--knn expects brute or flann, got '" + *knn + "'", err);
    options.synthesis.knn.backend = *backend;
  }
  if (solver) {
    if (*solver == "dense") {
      options.synthesis.solver.backend = synth::SolverBackend::kDense;
    } else if (*solver == "ceres") {
      options.synthesis.solver.backend = synth::SolverBackend::kCeres;
    } else {
      return line.UsageError("--solver expects dense or ceres, got '" + *solver + "'", err);
    }
  }
  options.leave_one_out = leave_one_out;
  options.synthesis.impute_missing_features = !no_imputation;
  if (mirror_db) options.synthesis.windows.mirror = true;
  options.keep_poses = save || plots;
  if (calibration && mean_skeleton) {
    return line.UsageError("--calibration and --mean-skeleton are alternatives; give one", err);
  }
  if (calibration) {
    absl::StatusOr<synth::EvalBody> body = ReadCalibratedBody(*calibration);
    if (!body.ok()) return line.Failure(body.status(), err);
    options.solve_body = *std::move(body);
  }
  if (mean_skeleton) {
    absl::StatusOr<synth::EvalBody> body = MeanBody(*mean_skeleton);
    if (!body.ok()) return line.Failure(body.status(), err);
    options.solve_body = *std::move(body);
  }
  std::optional<synth::SensorPlacement> signal_placement;
  if (signal_body) {
    absl::StatusOr<synth::SensorPlacement> placement = ReadSensorPlacement(*signal_body);
    if (!placement.ok()) return line.Failure(placement.status(), err);
    signal_placement = *std::move(placement);
    options.signal_sites = signal_placement->sites;
  }
  std::set<std::string> only_labels;
  if (only_labels_list) {
    for (const std::string& l : SplitList(*only_labels_list)) only_labels.insert(l);
  }

  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(db_path);
  if (!db.ok()) return line.Failure(db.status(), err);
  const double db_fps = db->sequence(0).fps;

  if (test_flag) test_specs.insert(test_specs.begin(), *test_flag);
  if (test_specs.empty()) return line.UsageError("missing --test PATH", err);

  // Expand the specs into test motions.
  std::vector<synth::EvalSequence> tests;
  SkeletonCache skeletons;
  ManifestLookup manifests;
  MotionLoadOptions load;
  auto add_test = [&](std::string name, std::string label, Motion motion,
                      int db_sequence) -> absl::Status {
    if (!only_labels.empty() && only_labels.count(label) == 0) return absl::OkStatus();
    if (std::abs(motion.fps - db_fps) > 1e-6) {
      absl::StatusOr<Motion> resampled = Resample(motion, db_fps);
      if (!resampled.ok()) return resampled.status();
      motion = *std::move(resampled);
    }
    if (max_frames > 0 && motion.num_frames() > max_frames) {
      motion.poses.resize(static_cast<size_t>(max_frames) * motion.num_dofs());
    }
    if (mirror_tests) {
      absl::StatusOr<Motion> mirrored = MirrorMotion(motion);
      if (!mirrored.ok()) return mirrored.status();
      motion = *std::move(mirrored);
      name += "_mirror";
    }
    synth::EvalSequence test;
    test.name = std::move(name);
    test.label = std::move(label);
    test.truth = std::move(motion);
    test.db_sequence = db_sequence;
    tests.push_back(std::move(test));
    return absl::OkStatus();
  };
  for (const std::string& test_spec : test_specs) {
    const size_t colon = test_spec.rfind(':');
    std::error_code ec;
    if (colon != std::string::npos && colon > 0 && !fs::exists(test_spec, ec) &&
        fs::is_regular_file(test_spec.substr(0, colon), ec)) {
      const std::string source_path = test_spec.substr(0, colon);
      const std::string name = test_spec.substr(colon + 1);
      absl::StatusOr<MotionDatabase> source = MotionDatabase::Open(source_path);
      if (!source.ok()) return line.Failure(source.status(), err);
      const bool same_db = NormalPath(source_path) == NormalPath(db_path);
      for (int s = 0; s < source->num_sequences(); ++s) {
        const SequenceInfo& info = source->sequence(s);
        if (name != "*" && info.name != name) continue;
        const int db_sequence = same_db ? s : db->FindSequence(info.name).value_or(-1);
        absl::Status added = add_test(info.name, info.label.empty() ? test_label : info.label,
                                      source->ExtractMotion(s), db_sequence);
        if (!added.ok()) return line.Failure(added, err);
      }
      if (name != "*" && !source->FindSequence(name)) {
        return line.Failure(source_path + ": no sequence named '" + name + "'", err);
      }
      continue;
    }
    absl::StatusOr<ExpandedInputs> files = ExpandInputPaths({test_spec});
    if (!files.ok()) return line.Failure(files.status(), err);
    for (const InputFile& input : files->files) {
      if (input.kind == InputKind::kAsf) continue;
      const std::string& file = input.path;
      absl::StatusOr<Motion> motion = LoadMotionFile(file, &skeletons, load);
      if (!motion.ok()) return line.Failure(motion.status(), err);
      const std::optional<int> db_sequence = db->FindSequence(motion->name);
      std::string label = test_label;
      if (db_sequence && !db->sequence(*db_sequence).label.empty()) {
        label = db->sequence(*db_sequence).label;
      } else if (label.empty()) {
        absl::StatusOr<const LabelEntry*> entry = manifests.Find(file);
        if (!entry.ok()) return line.Failure(entry.status(), err);
        if (*entry) label = (*entry)->behaviour;
      }
      const std::string name = motion->name;
      absl::Status added = add_test(name, label, *std::move(motion), db_sequence.value_or(-1));
      if (!added.ok()) return line.Failure(added, err);
    }
  }
  if (tests.empty()) return line.Failure("no test sequences (check --test and --only-labels)", err);
  if (signal_placement) {
    for (const synth::EvalSequence& test : tests) {
      absl::Status same = CheckSameSubject(*signal_placement, *signal_body, test.truth.skeleton,
                                           "test '" + test.name + "'");
      if (!same.ok()) return line.Failure(same, err);
    }
  }

  synth::EvalProgress progress = nullptr;
  if (!quiet) progress = [&err](const std::string& line) { err << line << "\n"; };
  absl::StatusOr<synth::EvalReport> report = synth::Evaluate(*db, tests, options, progress);
  if (!report.ok()) return line.Failure(report.status(), err);

  PrintEvalTable(*report, out);
  if (worst_dofs > 0) PrintWorstDofs(*report, static_cast<int>(worst_dofs), out);
  if (const std::optional<std::string>& v = json_path) {
    absl::Status written = WriteFileBytes(*v, EvalReportJson(*report).dump(2) + "\n");
    if (!written.ok()) return line.Failure(written, err);
  }
  if (const std::optional<std::string>& v = plots) {
    absl::Status plotted = WriteEvalPlots(*report, *v);
    if (!plotted.ok()) return line.Failure(plotted, err);
  }
  if (const std::optional<std::string>& v = save) {
    absl::Status saved = SaveEvalOutputs(*report, tests, *v);
    if (!saved.ok()) return line.Failure(saved, err);
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
