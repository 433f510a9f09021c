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
#include "eval_outputs.h"
#include "flags.h"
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

const CommandSpec& EvalSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "eval",
      "Usage: posecast-db eval --db DB --test PATH [PATH...] [options]\n"
      "\n"
      "Synthesises test motions from sensor signals simulated from their ground truth and\n"
      "reports the errors of each method and control mode (DESIGN.md section 4). Every method\n"
      "sees the same signals. Test PATHs are AMC files (skeleton: the NN.asf in their folder),\n"
      "BVH files, folders of them (recursive), DB:SEQUENCE, or DB:* for every sequence of a\n"
      "database. Tests are resampled to the database's frame rate.\n"
      "\n"
      "Options:\n"
      "  --db DB               the motion database (required)\n"
      "  --test PATH           a test motion (more may follow as positional arguments)\n"
      "  --leave-one-out       remove each test sequence from the database it is evaluated on\n"
      "                        (a test matches a database sequence of the same name)\n"
      "  --methods LIST        of ours,paper,lpcr,lpca,ik (default: all five)\n"
      "  --controls LIST       of pos+ori,ori,pos (default: pos+ori)\n"
      "  --noise-pos-m S       position noise sigma in metres (default 0.003)\n"
      "  --noise-ori-deg S     orientation noise sigma in degrees (default 0.5)\n"
      "  --outliers F          fraction of position samples displaced 20-50 cm (default 0)\n"
      "  --dropout F           fraction of site samples missing, in bursts (default 0)\n"
      "  --test-label L        behaviour label for test files not found in the database\n"
      "  --only-labels LIST    evaluate only tests with these labels\n"
      "  --max-frames N        use at most N frames of each test sequence\n"
      "  --seed N              signal noise seed (default 1)\n"
      "  --k N                 neighbours of the local model (default: each method's\n"
      "                        validated setting, ours 60, the others 40)\n"
      "  --history N           window length m (default 3)\n"
      "  --pca-dims N          KNN feature dimensions after PCA (default 32; 0 = none)\n"
      "  --knn brute|flann     KNN back end (default brute)\n"
      "  --solver dense|ceres  LM back end (default dense)\n"
      "  --pos-sigma-m S       solver: position measurement sigma (default 0.01)\n"
      "  --ori-sigma-deg S     solver: orientation measurement sigma (default 2)\n"
      "  --loss-scale S        solver: Cauchy scale in sigmas (default 10)\n"
      "  --sigma-floor-deg S   local model: lower bound of the prior sigmas (default 6)\n"
      "  --energy E            local model: PCA energy kept (default 0.98)\n"
      "  --max-components N    local model: at most N principal components (default: each\n"
      "                        method's validated setting, ours 12, lpca 8, paper/lpcr 4)\n"
      "  --ours-ridge R        ours: ridge of the subspace regression (default 1)\n"
      "  --ours-carry C        ours: share of the previous pose's own deviation kept (default "
      "0.4)\n"
      "  --regression-sensors W  ours: weight of the sensor features in the regression input\n"
      "                        (0: history only; default 3)\n"

      "  --sensor-query W      weight of the current sensor features in the KNN query (0: the\n"
      "                        paper's history-only query; default 3)\n"
      "  --no-feature-imputation  query the KNN with zeros for a dropped site's features\n"
      "                        (default: predicted on the last synthesised pose)\n"
      "  --mirror-db           also learn from every database sequence's left/right mirror\n"
      "                        image (leave-one-out drops a test's mirror image with it)\n"
      "  --mirror-tests        evaluate the mirror image of every test motion (a performer of\n"
      "                        the other handedness; named NAME_mirror)\n"
      "  --signal-body FILE    synthesise the signals with the sensors placed as in FILE (the\n"
      "                        truth JSON of 'simulate-calibration', or a calibration JSON) on\n"
      "                        each test's own skeleton; its bone lengths must match the test's\n"
      "  --calibration FILE    solve with the calibrated skeleton and sensor offsets of FILE\n"
      "                        ('calibrate --json'); default: the test's own skeleton and the\n"
      "                        nominal offsets\n"
      "  --mean-skeleton MODEL solve with the uncalibrated mean skeleton of a skeleton model\n"
      "                        and the nominal offsets\n"
      "  --worst-dofs N        list the N DOFs with the largest error of each method\n"
      "  --json FILE           write the results as JSON (with every DOF's error)\n"
      "  --plots DIR           write PNG charts (error per method and behaviour; per-frame error)\n"
      "  --save DIR            write every reconstruction as AMC on the test skeleton, plus the\n"
      "                        sensor signals (CSV) and the ground truth\n"
      "  --quiet               no per-sequence progress\n"
      "  --help                show this help\n"
      "\n"
      "Example (our Table 2):\n"
      "  posecast-db eval --db cmu.pcdb --test cmu.pcdb:* --leave-one-out \\\n"
      "      --only-labels golf,basketball,boxing,walk,run --json table2.json\n",
      {{"db"},
       {"test"},
       {"leave-one-out", false},
       {"methods"},
       {"controls"},
       {"noise-pos-m"},
       {"noise-ori-deg"},
       {"outliers"},
       {"dropout"},
       {"test-label"},
       {"only-labels"},
       {"max-frames"},
       {"seed"},
       {"k"},
       {"history"},
       {"pca-dims"},
       {"knn"},
       {"solver"},
       {"pos-sigma-m"},
       {"ori-sigma-deg"},
       {"loss-scale"},
       {"sigma-floor-deg"},
       {"energy"},
       {"max-components"},
       {"ours-ridge"},
       {"ours-carry"},
       {"regression-sensors"},
       {"sensor-query"},
       {"no-feature-imputation", false},
       {"mirror-db", false},
       {"mirror-tests", false},
       {"signal-body"},
       {"calibration"},
       {"mean-skeleton"},

       {"worst-dofs"},
       {"json"},
       {"plots"},
       {"save"},
       {"quiet", false}},
      0,
      -1,
      "test motions"};
  return *kSpec;
}

// Parses a number flag into *value; false (after printing) on a malformed or out-of-range one.
bool NumberFlag(const CommandSpec& spec, const ParsedFlags& flags, std::string_view name,
                double min, double max, double* value, std::ostream& err, int* exit_code) {
  const std::optional<std::string> text = flags.Value(name);
  if (!text) return true;
  const std::optional<double> number = ParseNumber(*text);
  if (!number || *number < min || *number > max) {
    *exit_code = UsageError(
        spec, absl::StrFormat("--%s expects a number in [%g, %g], got '%s'", name, min, max, *text),
        err);
    return false;
  }
  *value = *number;
  return true;
}

std::vector<std::string> SplitList(const std::string& text) {
  return absl::StrSplit(text, ',', absl::SkipEmpty());
}

}  // namespace

int RunEval(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = EvalSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags = ParseCommandLine(spec, args, {"db"}, out, err, &exit_code);
  if (!flags) return exit_code;

  synth::EvalOptions options;
  if (auto v = flags->Value("methods")) {
    options.methods.clear();
    for (const std::string& name : SplitList(*v)) {
      std::optional<LocalModelKind> kind = synth::ParseLocalModel(name);
      if (!kind) {
        return UsageError(
            spec, "--methods: unknown method '" + name + "' (expected ours, paper, lpcr, lpca, ik)",
            err);
      }
      options.methods.push_back(*kind);
    }
  }
  if (auto v = flags->Value("controls")) {
    options.controls.clear();
    for (const std::string& name : SplitList(*v)) {
      std::optional<ControlMode> mode = synth::ParseControlMode(name);
      if (!mode) {
        return UsageError(
            spec, "--controls: unknown control mode '" + name + "' (expected pos+ori, ori, pos)",
            err);
      }
      options.controls.push_back(*mode);
    }
  }
  if (options.methods.empty() || options.controls.empty()) {
    return UsageError(spec, "--methods and --controls need at least one entry", err);
  }
  double noise_ori_deg = 0.5;
  double seed = 1, k = options.synthesis.k, history = options.synthesis.windows.history;
  double pca_dims = options.synthesis.knn.pca_dims, max_frames = 0, worst_dofs = 0;
  if (!NumberFlag(spec, *flags, "noise-pos-m", 0, 1, &options.signals.position_noise_m, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "noise-ori-deg", 0, 90, &noise_ori_deg, err, &exit_code) ||
      !NumberFlag(spec, *flags, "outliers", 0, 1, &options.signals.outlier_fraction, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "dropout", 0, 1, &options.signals.dropout_fraction, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "seed", 0, 1e15, &seed, err, &exit_code) ||
      !NumberFlag(spec, *flags, "k", 0, 1000, &k, err, &exit_code) ||
      !NumberFlag(spec, *flags, "history", 1, 20, &history, err, &exit_code) ||
      !NumberFlag(spec, *flags, "pca-dims", 0, 10000, &pca_dims, err, &exit_code) ||
      !NumberFlag(spec, *flags, "max-frames", 0, 1e9, &max_frames, err, &exit_code) ||
      !NumberFlag(spec, *flags, "worst-dofs", 0, 1000, &worst_dofs, err, &exit_code)) {
    return exit_code;
  }
  double ori_sigma_deg = RadToDeg(options.synthesis.solver.orientation_sigma_rad);
  double loss_scale = options.synthesis.solver.position_loss_scale;
  double floor_deg = RadToDeg(options.synthesis.local.sigma_floor_rad);
  double max_components = options.synthesis.local.max_components;
  if (!NumberFlag(spec, *flags, "pos-sigma-m", 1e-5, 10, &options.synthesis.solver.position_sigma_m,
                  err, &exit_code) ||
      !NumberFlag(spec, *flags, "ori-sigma-deg", 1e-3, 90, &ori_sigma_deg, err, &exit_code) ||
      !NumberFlag(spec, *flags, "loss-scale", 0.1, 1e6, &loss_scale, err, &exit_code) ||
      !NumberFlag(spec, *flags, "sigma-floor-deg", 1e-4, 90, &floor_deg, err, &exit_code) ||
      !NumberFlag(spec, *flags, "energy", 0.01, 1, &options.synthesis.local.energy, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "max-components", 0, 1000, &max_components, err, &exit_code) ||
      !NumberFlag(spec, *flags, "ours-ridge", 0, 1e6, &options.synthesis.local.ours_ridge, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "ours-carry", 0, 1, &options.synthesis.local.ours_carry, err,
                  &exit_code) ||
      !NumberFlag(spec, *flags, "regression-sensors", 0, 1000,
                  &options.synthesis.regression_sensor_weight, err, &exit_code) ||
      !NumberFlag(spec, *flags, "sensor-query", 0, 1000, &options.synthesis.sensor_query_weight,
                  err, &exit_code)) {
    return exit_code;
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
  if (auto v = flags->Value("knn")) {
    std::optional<synth::KnnBackend> backend = synth::ParseKnnBackend(*v);
    if (!backend) return UsageError(spec, "--knn expects brute or flann, got '" + *v + "'", err);
    options.synthesis.knn.backend = *backend;
  }
  if (auto v = flags->Value("solver")) {
    if (*v == "dense") {
      options.synthesis.solver.backend = synth::SolverBackend::kDense;
    } else if (*v == "ceres") {
      options.synthesis.solver.backend = synth::SolverBackend::kCeres;
    } else {
      return UsageError(spec, "--solver expects dense or ceres, got '" + *v + "'", err);
    }
  }
  options.leave_one_out = flags->Has("leave-one-out");
  options.synthesis.impute_missing_features = !flags->Has("no-feature-imputation");
  if (flags->Has("mirror-db")) options.synthesis.windows.mirror = true;
  options.keep_poses = flags->Has("save") || flags->Has("plots");
  if (flags->Has("calibration") && flags->Has("mean-skeleton")) {
    return UsageError(spec, "--calibration and --mean-skeleton are alternatives; give one", err);
  }
  if (auto v = flags->Value("calibration")) {
    absl::StatusOr<synth::EvalBody> body = ReadCalibratedBody(*v);
    if (!body.ok()) return Failure(spec, body.status(), err);
    options.solve_body = *std::move(body);
  }
  if (auto v = flags->Value("mean-skeleton")) {
    absl::StatusOr<synth::EvalBody> body = MeanBody(*v);
    if (!body.ok()) return Failure(spec, body.status(), err);
    options.solve_body = *std::move(body);
  }
  std::optional<synth::SensorPlacement> signal_placement;
  if (auto v = flags->Value("signal-body")) {
    absl::StatusOr<synth::SensorPlacement> placement = ReadSensorPlacement(*v);
    if (!placement.ok()) return Failure(spec, placement.status(), err);
    signal_placement = *std::move(placement);
    options.signal_sites = signal_placement->sites;
  }
  std::set<std::string> only_labels;
  if (auto v = flags->Value("only-labels")) {
    for (const std::string& l : SplitList(*v)) only_labels.insert(l);
  }

  const std::string db_path = *flags->Value("db");
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(db_path);
  if (!db.ok()) return Failure(spec, db.status(), err);
  const double db_fps = db->sequence(0).fps;

  std::vector<std::string> test_specs;
  if (auto v = flags->Value("test")) test_specs.push_back(*v);
  for (const std::string& p : flags->positional) test_specs.push_back(p);
  if (test_specs.empty()) return UsageError(spec, "missing --test PATH", err);

  // Expand the specs into test motions.
  std::vector<synth::EvalSequence> tests;
  SkeletonCache skeletons;
  ManifestLookup manifests;
  MotionLoadOptions load;
  const std::string test_label = flags->Value("test-label").value_or("");
  const bool mirror_tests = flags->Has("mirror-tests");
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
      if (!source.ok()) return Failure(spec, source.status(), err);
      const bool same_db = NormalPath(source_path) == NormalPath(db_path);
      for (int s = 0; s < source->num_sequences(); ++s) {
        const SequenceInfo& info = source->sequence(s);
        if (name != "*" && info.name != name) continue;
        const int db_sequence = same_db ? s : db->FindSequence(info.name).value_or(-1);
        absl::Status added = add_test(info.name, info.label.empty() ? test_label : info.label,
                                      source->ExtractMotion(s), db_sequence);
        if (!added.ok()) return Failure(spec, added, err);
      }
      if (name != "*" && !source->FindSequence(name)) {
        return Failure(spec, source_path + ": no sequence named '" + name + "'", err);
      }
      continue;
    }
    absl::StatusOr<ExpandedInputs> files = ExpandInputPaths({test_spec});
    if (!files.ok()) return Failure(spec, files.status(), err);
    for (const InputFile& input : files->files) {
      if (input.kind == InputKind::kAsf) continue;
      const std::string& file = input.path;
      absl::StatusOr<Motion> motion = LoadMotionFile(file, &skeletons, load);
      if (!motion.ok()) return Failure(spec, motion.status(), err);
      const std::optional<int> db_sequence = db->FindSequence(motion->name);
      std::string label = test_label;
      if (db_sequence && !db->sequence(*db_sequence).label.empty()) {
        label = db->sequence(*db_sequence).label;
      } else if (label.empty()) {
        absl::StatusOr<const LabelEntry*> entry = manifests.Find(file);
        if (!entry.ok()) return Failure(spec, entry.status(), err);
        if (*entry) label = (*entry)->behaviour;
      }
      const std::string name = motion->name;
      absl::Status added = add_test(name, label, *std::move(motion), db_sequence.value_or(-1));
      if (!added.ok()) return Failure(spec, added, err);
    }
  }
  if (tests.empty())
    return Failure(spec, "no test sequences (check --test and --only-labels)", err);
  if (signal_placement) {
    for (const synth::EvalSequence& test : tests) {
      absl::Status same = CheckSameSubject(*signal_placement, *flags->Value("signal-body"),
                                           test.truth.skeleton, "test '" + test.name + "'");
      if (!same.ok()) return Failure(spec, same, err);
    }
  }

  const bool quiet = flags->Has("quiet");
  synth::EvalProgress progress = nullptr;
  if (!quiet) progress = [&err](const std::string& line) { err << line << "\n"; };
  absl::StatusOr<synth::EvalReport> report = synth::Evaluate(*db, tests, options, progress);
  if (!report.ok()) return Failure(spec, report.status(), err);

  PrintEvalTable(*report, out);
  if (worst_dofs > 0) PrintWorstDofs(*report, static_cast<int>(worst_dofs), out);
  if (auto v = flags->Value("json")) {
    absl::Status written = WriteFileBytes(*v, EvalReportJson(*report).dump(2) + "\n");
    if (!written.ok()) return Failure(spec, written, err);
  }
  if (auto v = flags->Value("plots")) {
    absl::Status plotted = WriteEvalPlots(*report, *v);
    if (!plotted.ok()) return Failure(spec, plotted, err);
  }
  if (auto v = flags->Value("save")) {
    absl::Status saved = SaveEvalOutputs(*report, tests, *v);
    if (!saved.ok()) return Failure(spec, saved, err);
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
