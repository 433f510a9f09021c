#include "posecast/synth/evaluation.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "posecast/core/forward_kinematics.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

struct Accumulator {
  double frames = 0, deg = 0, mpjpe = 0, mpjre = 0;
  std::vector<double> dof_deg;
  QualitySums quality, truth_quality;
  void Add(const Metrics& m) {
    const double f = static_cast<double>(m.frames);
    if (dof_deg.size() < m.dof_deg.size()) dof_deg.resize(m.dof_deg.size(), 0.0);
    for (size_t d = 0; d < m.dof_deg.size(); ++d) dof_deg[d] += m.dof_deg[d] * f;
    frames += f;
    deg += m.mean_deg * f;
    mpjpe += m.mpjpe_cm * f;
    mpjre += m.mpjre_deg * f;
    quality.Add(m.quality_sums);
    truth_quality.Add(m.truth_quality_sums);
  }
  Metrics Mean() const {
    Metrics m;
    m.frames = static_cast<int64_t>(frames);
    if (frames == 0) return m;
    m.mean_deg = deg / frames;
    m.mpjpe_cm = mpjpe / frames;
    m.mpjre_deg = mpjre / frames;
    m.quality = quality.Summary();
    m.truth_quality = truth_quality.Summary();
    m.dof_deg = dof_deg;
    for (double& v : m.dof_deg) v /= frames;
    return m;
  }
};

// Global positions of every joint and end site, frame-major.
std::vector<Eigen::Vector3d> Positions(const Skeleton& skeleton, std::span<const double> poses,
                                       int frames) {
  GlobalPose global(skeleton);
  const int points = skeleton.num_joints() + skeleton.num_end_sites();
  std::vector<Eigen::Vector3d> out(static_cast<size_t>(frames) * points);
  for (int f = 0; f < frames; ++f) {
    ForwardKinematics(
        skeleton, poses.subspan(static_cast<size_t>(f) * skeleton.num_dofs(), skeleton.num_dofs()),
        &global);
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      out[static_cast<size_t>(f) * points + j] = global.joints[j].translation_m;
    }
    for (int e = 0; e < skeleton.num_end_sites(); ++e) {
      out[static_cast<size_t>(f) * points + skeleton.num_joints() + e] = global.end_sites_m[e];
    }
  }
  return out;
}

}  // namespace

Metrics ComputeMetrics(const Motion& truth, std::span<const double> poses,
                       std::vector<double>* per_frame_deg, const ContactOptions& contact) {
  const Skeleton& skeleton = truth.skeleton;
  const int n = skeleton.num_dofs();
  const int frames = std::min<int>(truth.num_frames(), static_cast<int>(poses.size() / n));
  Metrics metrics;
  metrics.frames = frames;
  metrics.dof_deg.assign(n, 0.0);
  if (per_frame_deg) per_frame_deg->assign(frames, 0.0);
  if (frames == 0) return metrics;

  std::vector<int> rotation_dofs;
  for (int d = 0; d < n; ++d) {
    if (IsRotation(skeleton.dofs()[d].type)) rotation_dofs.push_back(d);
  }
  std::vector<int> rotating_joints;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const auto& slots = skeleton.rotation_dofs(j);
    if (slots[0] >= 0 || slots[1] >= 0 || slots[2] >= 0) rotating_joints.push_back(j);
  }
  // A joint with three rotation DOFs has two Euler representations of every rotation; the
  // reconstruction is compared on the branch nearest the truth's, so the metric measures the
  // pose, not the representation (root headings beyond 90° are written either way in mocap).
  std::vector<int> euler_joints;
  for (int j : rotating_joints) {
    const auto& slots = skeleton.rotation_dofs(j);
    if (slots[0] >= 0 && slots[1] >= 0 && slots[2] >= 0) euler_joints.push_back(j);
  }
  std::vector<double> branch(n);
  double deg_sum = 0.0;
  double rot_sum = 0.0;
  for (int f = 0; f < frames; ++f) {
    const std::span<const double> a = truth.frame(f);
    const std::span<const double> raw = poses.subspan(static_cast<size_t>(f) * n, n);
    std::copy(raw.begin(), raw.end(), branch.begin());
    for (int j : euler_joints) {
      const auto& slots = skeleton.rotation_dofs(j);
      const EulerOrder order = skeleton.joint(j).rotation_order;
      const Eigen::Vector3d near = QuaternionToEulerNear(
          order,
          EulerToQuaternion(order, Eigen::Vector3d(raw[slots[0]], raw[slots[1]], raw[slots[2]])),
          Eigen::Vector3d(a[slots[0]], a[slots[1]], a[slots[2]]));
      for (int s = 0; s < 3; ++s) branch[slots[s]] = near[s];
    }
    const std::span<const double> b = branch;
    double frame_sum = 0.0;
    for (int d : rotation_dofs) {
      const double error = std::abs(RadToDeg(AngleDifference(b[d], a[d])));
      metrics.dof_deg[d] += error;
      frame_sum += error;
    }
    const double frame_mean = rotation_dofs.empty() ? 0.0 : frame_sum / rotation_dofs.size();
    if (per_frame_deg) (*per_frame_deg)[f] = frame_mean;
    deg_sum += frame_mean;
    double joint_sum = 0.0;
    for (int j : rotating_joints) {
      joint_sum += RadToDeg(GeodesicAngle(LocalJointTransform(skeleton, j, a).rotation,
                                          LocalJointTransform(skeleton, j, b).rotation));
    }
    rot_sum += rotating_joints.empty() ? 0.0 : joint_sum / rotating_joints.size();
  }
  metrics.mean_deg = deg_sum / frames;
  for (double& v : metrics.dof_deg) v /= frames;
  metrics.mpjre_deg = rot_sum / frames;

  const int points = skeleton.num_joints() + skeleton.num_end_sites();
  const auto truth_positions = Positions(skeleton, truth.poses, frames);
  const auto positions = Positions(skeleton, poses, frames);
  double distance = 0.0;
  for (size_t i = 0; i < positions.size(); ++i) {
    distance += (positions[i] - truth_positions[i]).norm();
  }
  metrics.mpjpe_cm = 100.0 * distance / static_cast<double>(positions.size());
  FootPoints feet;  // none: no foot figures
  if (absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(skeleton); layout.ok()) {
    if (absl::StatusOr<FootPoints> found = FindFootPoints(skeleton, *layout); found.ok()) {
      feet = *found;
    }
  }
  metrics.quality_sums =
      MeasureQuality(feet, points, frames, truth.fps, truth_positions, positions, contact);
  metrics.truth_quality_sums =
      MeasureQuality(feet, points, frames, truth.fps, truth_positions, truth_positions, contact);
  metrics.quality = metrics.quality_sums.Summary();
  metrics.truth_quality = metrics.truth_quality_sums.Summary();
  return metrics;
}

absl::StatusOr<EvalReport> Evaluate(const MotionDatabase& db, std::vector<EvalSequence> tests,
                                    const EvalOptions& options, const EvalProgress& progress) {
  if (tests.empty()) return absl::InvalidArgumentError("no test sequences");
  if (options.methods.empty() || options.controls.empty()) {
    return absl::InvalidArgumentError("no methods or no control modes to evaluate");
  }
  absl::StatusOr<SensorLayout> reference_layout = SensorLayout::DefaultFor(db.skeleton());
  if (!reference_layout.ok()) return reference_layout.status();

  EvalReport report;
  report.db_poses = db.num_frames();
  report.contact = options.contact;
  for (const Dof& dof : db.skeleton().dofs()) {
    report.dof_names.push_back(
        StrCat(db.skeleton().joint_name(dof.joint), ".", DofTypeName(dof.type)));
    report.dof_is_rotation.push_back(IsRotation(dof.type));
  }
  std::vector<SensorLayout> default_layouts;  // the nominal layout on each test's skeleton
  for (size_t i = 0; i < tests.size(); ++i) {
    const EvalSequence& test = tests[i];
    std::string difference;
    if (!db.skeleton().SameTopology(test.truth.skeleton, &difference)) {
      return absl::InvalidArgumentError(StrCat(
          "test sequence '", test.name, "': skeleton does not match the database: ", difference));
    }
    if (std::abs(test.truth.fps - db.sequence(0).fps) > 1e-6) {
      return absl::InvalidArgumentError(StrCat("test sequence '", test.name, "' is at ",
                                               test.truth.fps, " fps but the database at ",
                                               db.sequence(0).fps, " fps; resample it first"));
    }
    absl::StatusOr<SensorLayout> layout =
        options.signal_sites ? SensorLayout::Create(test.truth.skeleton, *options.signal_sites)
                             : SensorLayout::DefaultFor(test.truth.skeleton);
    if (!layout.ok()) {
      return absl::InvalidArgumentError(StrCat(
          "test sequence '", test.name, "': signal sensor layout: ", layout.status().message()));
    }
    SignalOptions signal_options = options.signals;
    signal_options.seed = options.signals.seed + 7919 * i;
    absl::StatusOr<std::vector<SensorFrame>> signals =
        SynthesizeSignals(test.truth, *layout, signal_options);
    if (!signals.ok()) return signals.status();
    report.signals.push_back(*std::move(signals));
    absl::StatusOr<SensorLayout> nominal = SensorLayout::DefaultFor(test.truth.skeleton);
    if (!nominal.ok()) return nominal.status();
    default_layouts.push_back(*std::move(nominal));
    report.test_frames += test.truth.num_frames();
  }

  if (options.solve_body) {
    std::string difference;
    if (!db.skeleton().SameTopology(options.solve_body->skeleton, &difference)) {
      return absl::InvalidArgumentError(
          StrCat("solve body: skeleton does not match the database: ", difference));
    }
  }
  for (LocalModelKind method : options.methods) {
    for (ControlMode controls : options.controls) {
      MethodResult result;
      result.method = method;
      result.controls = controls;
      result.sequences.resize(tests.size());
      report.results.push_back(std::move(result));
    }
  }
  std::vector<double> synthesis_seconds(report.results.size(), 0.0);

  // One model per control mode: its indices hold only the sensor channels that mode provides.
  const size_t modes = options.controls.size();
  std::vector<std::shared_ptr<const SynthesisModel>> shared_models(modes);
  std::vector<std::shared_ptr<const SynthesisModel>> models(modes);
  for (size_t i = 0; i < tests.size(); ++i) {
    const EvalSequence& test = tests[i];
    const bool exclude = options.leave_one_out && test.db_sequence >= 0;
    for (size_t c = 0; c < modes; ++c) {
      if (!exclude && shared_models[c]) {
        models[c] = shared_models[c];
        continue;
      }
      SynthesisOptions synthesis = options.synthesis;
      synthesis.controls = options.controls[c];
      const int excluded[] = {test.db_sequence};
      absl::StatusOr<std::shared_ptr<const SynthesisModel>> built =
          SynthesisModel::Build(db, *reference_layout, synthesis,
                                exclude ? std::span<const int>(excluded) : std::span<const int>());
      if (!built.ok()) return built.status();
      models[c] = *std::move(built);
      if (!exclude) shared_models[c] = models[c];
    }
    const int n = test.truth.num_dofs();
    const int frames = test.truth.num_frames();
    std::vector<double> poses(static_cast<size_t>(frames) * n);
    for (size_t r = 0; r < report.results.size(); ++r) {
      MethodResult& result = report.results[r];
      const size_t mode = static_cast<size_t>(
          std::find(options.controls.begin(), options.controls.end(), result.controls) -
          options.controls.begin());
      const std::shared_ptr<const SynthesisModel>& model = models[mode];
      // The truth body made the signals; the solve body (calibrated or not) interprets them.
      absl::StatusOr<std::unique_ptr<Synthesizer>> synthesizer =
          options.solve_body
              ? Synthesizer::Create(model, options.solve_body->skeleton, options.solve_body->layout,
                                    result.method, result.controls)
              : Synthesizer::Create(model, test.truth.skeleton, default_layouts[i], result.method,
                                    result.controls);
      if (!synthesizer.ok()) return synthesizer.status();
      SequenceResult& sequence = result.sequences[i];
      sequence.name = test.name;
      sequence.label = test.label;
      double seconds = 0.0;
      for (int f = 0; f < frames; ++f) {
        const StepStats stats =
            (*synthesizer)
                ->Step(report.signals[i][f],
                       std::span<double>(poses).subspan(static_cast<size_t>(f) * n, n));
        seconds += stats.total_s;
        sequence.cold_starts += stats.cold_start ? 1 : 0;
        sequence.restarts += stats.restarted ? 1 : 0;
      }
      synthesis_seconds[r] += seconds;
      sequence.metrics =
          ComputeMetrics(test.truth, poses, &sequence.per_frame_deg, options.contact);
      if (options.keep_poses) sequence.poses = poses;
      if (progress) {
        progress(StrCat(test.name, " [", test.label, "] ", LocalModelName(result.method), " ",
                        ControlModeName(result.controls), ": ", sequence.metrics.mean_deg, " deg, ",
                        sequence.metrics.mpjpe_cm, " cm, ", seconds > 0 ? frames / seconds : 0.0,
                        " fps"));
      }
    }
  }

  for (size_t r = 0; r < report.results.size(); ++r) {
    MethodResult& result = report.results[r];
    Accumulator overall;
    std::map<std::string, Accumulator> by_label;
    for (const SequenceResult& sequence : result.sequences) {
      overall.Add(sequence.metrics);
      by_label[sequence.label].Add(sequence.metrics);
    }
    result.overall = overall.Mean();
    double label_sum = 0.0;
    for (const auto& [label, accumulator] : by_label) {
      result.by_label[label] = accumulator.Mean();
      label_sum += result.by_label[label].mean_deg;
    }
    result.mean_over_labels = by_label.empty() ? 0.0 : label_sum / by_label.size();
    result.fps = synthesis_seconds[r] > 0 ? result.overall.frames / synthesis_seconds[r] : 0.0;
  }
  return report;
}

}  // namespace posecast::synth
