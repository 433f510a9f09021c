#include "posecast/synth/synthesizer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "posecast/core/str_cat.h"
#include "posecast/synth/features.h"

namespace posecast::synth {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Yaw (about world Y) of an orientation: the Y angle of its YXZ decomposition.
double YawOf(const Eigen::Quaterniond& q) { return QuaternionToEuler(EulerOrder::kYXZ, q)[0]; }

constexpr int kTorsoSite = static_cast<int>(SensorSite::kTorso);
// Headings tried by a position-only cold start (30° apart; the solve refines the best).
constexpr int kHeadingCandidates = 12;

}  // namespace

SynthesisModel::SynthesisModel(SynthesisOptions options, SensorLayout layout,
                               WindowDatabase windows, KnnIndex window_index, KnnIndex sensor_index)
    : options_(std::move(options)),
      layout_(std::move(layout)),
      windows_(std::move(windows)),
      window_index_(std::move(window_index)),
      sensor_index_(std::move(sensor_index)) {
  ControlFeatureMask(options_.controls, feature_mask_);
}

absl::StatusOr<std::shared_ptr<const SynthesisModel>> SynthesisModel::Build(
    const MotionDatabase& db, const SensorLayout& layout, const SynthesisOptions& options,
    std::span<const int> excluded_sequences) {
  if (options.k != 0 && options.k < 2) {
    return absl::InvalidArgumentError(
        StrCat("k must be ≥ 2 (or 0 for the method's default), got ", options.k));
  }
  if (!(options.regression_sensor_weight >= 0.0) ||
      !std::isfinite(options.regression_sensor_weight)) {
    return absl::InvalidArgumentError(StrCat(
        "regression_sensor_weight must be finite and ≥ 0, got ", options.regression_sensor_weight));
  }
  if (options.cold_start_k < 1) {
    return absl::InvalidArgumentError(
        StrCat("cold_start_k must be ≥ 1, got ", options.cold_start_k));
  }
  absl::StatusOr<WindowDatabase> windows =
      WindowDatabase::Build(db, layout, options.windows, excluded_sequences);
  if (!windows.ok()) return windows.status();
  // Only the feature entries the control mode provides are indexed (orientation-only control
  // never matches on positions, position-only never on orientations).
  std::array<double, kSensorFeatureDim> control_mask;
  ControlFeatureMask(options.controls, control_mask);
  KnnIndex::RowMatrix features = windows->sensor_features();
  for (int c = 0; c < kSensorFeatureDim; ++c)
    features.col(c) *= static_cast<float>(control_mask[c]);
  absl::StatusOr<KnnIndex> window_index = [&]() -> absl::StatusOr<KnnIndex> {
    if (options.sensor_query_weight <= 0.0) return KnnIndex::Build(windows->inputs(), options.knn);
    // Rows: [window input, weight × sensor features of the window's output frame].
    const int d_in = windows->input_dim();
    KnnIndex::RowMatrix rows(windows->num_windows(), d_in + kSensorFeatureDim);
    const float weight = static_cast<float>(options.sensor_query_weight);
    for (int w = 0; w < windows->num_windows(); ++w) {
      rows.row(w).head(d_in) = windows->inputs().row(w);
      rows.row(w).tail(kSensorFeatureDim) = weight * features.row(windows->window_end_frame(w));
    }
    return KnnIndex::Build(rows, options.knn);
  }();
  if (!window_index.ok()) return window_index.status();
  absl::StatusOr<KnnIndex> sensor_index = KnnIndex::Build(features, options.sensor_knn);
  if (!sensor_index.ok()) return sensor_index.status();
  return std::shared_ptr<const SynthesisModel>(new SynthesisModel(
      options, layout, *std::move(windows), *std::move(window_index), *std::move(sensor_index)));
}

namespace {

bool UsesSensorRegression(const SynthesisOptions& options) {
  return options.model == LocalModelKind::kOurs && options.regression_sensor_weight > 0.0;
}

// Width of the local model's input rows: the window input, plus the sensor features for kOurs.
int RegressionInputDim(const SynthesisOptions& options, int window_input_dim) {
  return window_input_dim + (UsesSensorRegression(options) ? kSensorFeatureDim : 0);
}

}  // namespace

struct Synthesizer::Impl {
  Impl(std::shared_ptr<const SynthesisModel> shared_model, SynthesisOptions actor_options,
       PoseConverter converter, const SensorLayout& actor_layout, std::unique_ptr<LocalModel> local)
      : model(std::move(shared_model)),
        options(std::move(actor_options)),
        windows(model->windows()),
        converter(std::move(converter)),
        layout(actor_layout),
        local_model(std::move(local)),
        solver(this->converter.canonical(), layout, options.solver),
        window_ws(model->window_index(), options.k),
        sensor_ws(model->sensor_index(), options.cold_start_k),
        reference_workspace(windows.converter().canonical()),
        actor_workspace(this->converter.canonical()) {
    n = this->converter.num_dofs();
    m = windows.history();
    const int k = options.k;
    const int d_in = windows.input_dim();
    rows.resize(std::max(k, options.cold_start_k));
    distances.resize(rows.size());
    regression_sensor_weight =
        UsesSensorRegression(options) ? options.regression_sensor_weight : 0.0;
    X.resize(k, RegressionInputDim(options, d_in));
    Y.resize(k, n);
    query.resize(d_in);
    regression_query.resize(X.cols());
    feature_defined.resize(kSensorFeatureDim);
    query_features.resize(kSensorFeatureDim);
    last_features.resize(kSensorFeatureDim);
    knn_query.resize(options.sensor_query_weight > 0.0 ? d_in + kSensorFeatureDim : d_in);
    previous_normalized.resize(n);
    prior = Prior(n);
    history.assign(static_cast<size_t>(m) * n, 0.0);
    history_spans.resize(m);
    normalized.resize(n);
    canonical.resize(n);
    scratch.resize(n);
    source_previous.resize(n);
    sensor_features.resize(kSensorFeatureDim);
    mean.resize(n);
    second_moment.resize(n);
  }

  std::shared_ptr<const SynthesisModel> model;
  const SynthesisOptions options;
  const WindowDatabase& windows;
  PoseConverter converter;
  SensorLayout layout;
  std::unique_ptr<LocalModel> local_model;
  PoseSolver solver;
  KnnWorkspace window_ws;
  KnnWorkspace sensor_ws;
  SensorModelWorkspace reference_workspace;  // database reference skeleton
  SensorModelWorkspace actor_workspace;      // this actor's canonical skeleton
  SensorFrame predicted;

  int n = 0;
  int m = 0;
  double regression_sensor_weight = 0.0;  // 0: the local model sees the history only
  Eigen::VectorXd regression_query;       // [query, weight × masked sensor features]
  std::vector<double> feature_defined;    // CurrentFeatures(): 1 where sensor_features is defined
  // CurrentFeatures(): sensor_features with the undefined entries the control mode provides
  // imputed from last_features (when options.impute_missing_features and there is a last pose):
  // what the KNN indices are queried with, so that a dropped site is compared like with like.
  std::vector<double> query_features;
  // Sensor features predicted on the newest synthesised pose (HistorySlot(0)) with this actor's
  // body; valid while history_count > 0.
  std::vector<double> last_features;
  SensorFrame controlled;  // the input frame limited to the control mode
  std::vector<int> rows;
  std::vector<float> distances;
  Eigen::MatrixXd X, Y;
  Eigen::VectorXd query, knn_query, previous_normalized, mean, second_moment;
  Prior prior;
  // History ring of canonical poses: slot (head - i) mod m holds the i-th newest.
  std::vector<double> history;
  std::vector<std::span<const double>> history_spans;
  int history_count = 0;
  int history_head = 0;
  std::vector<double> normalized, canonical, scratch, source_previous;
  bool have_source_previous = false;
  std::vector<double> sensor_features;
  int lost_count = 0;
  int blind_count = 0;

  std::span<double> HistorySlot(int i) {
    const int slot = ((history_head - i) % m + m) % m;
    return std::span<double>(history).subspan(static_cast<size_t>(slot) * n, n);
  }

  void Push(std::span<const double> pose) {
    history_head = (history_head + 1) % m;
    std::copy(pose.begin(), pose.end(), HistorySlot(0).begin());
    history_count = std::min(history_count + 1, m);
  }

  void Reset() {
    history_count = 0;
    lost_count = 0;
    blind_count = 0;
  }

  static int CountValid(const SensorFrame& frame, ControlMode mode) {
    int valid = 0;
    for (const SiteReading& site : frame.sites) {
      const bool pos = mode != ControlMode::kOrientation && site.position_valid;
      const bool ori = mode != ControlMode::kPosition && site.orientation_valid;
      valid += (pos || ori) ? 1 : 0;
    }
    return valid;
  }

  // Mean distance of the valid measured site positions from the predicted ones (`predicted`, as
  // filled by PredictSites on the synthesised pose).
  double PositionError(const SensorFrame& frame) const {
    double sum = 0.0;
    int count = 0;
    for (int s = 0; s < kNumSensorSites; ++s) {
      if (!frame.sites[s].position_valid) continue;
      sum += (frame.sites[s].position_m - predicted.sites[s].position_m).norm();
      ++count;
    }
    return count > 0 ? sum / count : 0.0;
  }

  // Places `pose` (canonical, on `skeleton` with `layout`) so that its torso sensor matches the
  // measured one in heading and position: returns the heading frame and the root height.
  void Align(const SiteReading& torso, std::span<const double> pose, const Skeleton& skeleton,
             const SensorLayout& sensor_layout, SensorModelWorkspace* workspace,
             HeadingFrame* reference, double* root_height) {
    PredictSites(skeleton, sensor_layout, pose, workspace, &predicted);
    const SiteReading& model_torso = predicted.sites[static_cast<int>(SensorSite::kTorso)];
    const double yaw_offset = AngleDifference(YawOf(model_torso.orientation), pose[kRootYaw]);
    const Eigen::Vector3d root_model(pose[kRootTx], pose[kRootTy], pose[kRootTz]);
    const Eigen::Vector3d torso_from_root =
        AxisRotation(Axis::kY, -pose[kRootYaw]) * (model_torso.position_m - root_model);
    const double yaw = YawOf(torso.orientation) - yaw_offset;
    if (!torso.position_valid) {
      // Orientation-only control: nothing places the body on the floor; keep it at the origin at
      // the example's height.
      reference->yaw_rad = yaw;
      reference->x_m = reference->z_m = 0.0;
      *root_height = pose[kRootTy];
      return;
    }
    const Eigen::Vector3d root = torso.position_m - AxisRotation(Axis::kY, yaw) * torso_from_root;
    reference->yaw_rad = yaw;
    reference->x_m = root.x();
    reference->z_m = root.z();
    *root_height = root.y();
  }

  // Yaw (YXZ) of the torso sensor predicted on the last synthesised pose.
  double LastTorsoYaw() {
    PredictSites(converter.canonical(), layout, HistorySlot(0), &actor_workspace, &predicted);
    return YawOf(predicted.sites[kTorsoSite].orientation);
  }

  static void SetYaw(double yaw_rad, SiteReading* site) {
    site->orientation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitY()));
    site->orientation_valid = true;
  }

  // The current frame's sensor features as the model indexed them (its control mode), in
  // sensor_features, and which entries are defined, in feature_defined. Without a torso
  // orientation (position-only control) the positions are turned by the last pose's heading.
  void CurrentFeatures(const SensorFrame& frame) {
    if (frame.sites[kTorsoSite].orientation_valid || history_count == 0) {
      SensorFeatures(frame, sensor_features);
      SensorFeatureMask(frame, feature_defined);
    } else {
      SensorFeaturesAtHeading(frame, LastTorsoYaw(), sensor_features, feature_defined);
    }
    const std::span<const double> control = model->feature_mask();
    const bool impute = options.impute_missing_features && history_count > 0;
    for (int i = 0; i < kSensorFeatureDim; ++i) {
      feature_defined[i] *= control[i];
      sensor_features[i] *= feature_defined[i];
      query_features[i] =
          impute && feature_defined[i] == 0.0 ? control[i] * last_features[i] : sensor_features[i];
    }
  }

  // Position-only cold start: the torso heading is unknown, so the sensor index is searched at
  // kHeadingCandidates headings and the best match wins; `anchor` gets that heading. Returns the
  // neighbours found at it (rows, distances).
  int SearchHeadings(const SensorFrame& frame, SiteReading* anchor) {
    const std::span<const double> control = model->feature_mask();
    double best_distance = std::numeric_limits<double>::infinity();
    double best_yaw = 0.0;
    for (int c = 0; c < kHeadingCandidates; ++c) {
      const double yaw = 2.0 * std::numbers::pi * c / kHeadingCandidates;
      SensorFeaturesAtHeading(frame, yaw, sensor_features);
      for (int i = 0; i < kSensorFeatureDim; ++i) sensor_features[i] *= control[i];
      if (model->sensor_index().Search(sensor_features, 1, &sensor_ws, rows, distances) == 1 &&
          distances[0] < best_distance) {
        best_distance = distances[0];
        best_yaw = yaw;
      }
    }
    if (!std::isfinite(best_distance)) return 0;
    SensorFeaturesAtHeading(frame, best_yaw, sensor_features);
    for (int i = 0; i < kSensorFeatureDim; ++i) sensor_features[i] *= control[i];
    SetYaw(best_yaw, anchor);
    return model->sensor_index().Search(sensor_features, options.cold_start_k, &sensor_ws, rows,
                                        distances);
  }

  // Cold start: prior and heading frame from the sensors alone — the database frames whose
  // predicted sensor features are nearest to the measured ones (or, for the IK baseline, which
  // has no database, the actor's rest pose), aligned to the measured torso sensor. Returns false
  // when the torso sensor is not usable.
  bool ColdPrior(const SensorFrame& frame, HeadingFrame* reference, StepStats* stats) {
    const SiteReading& torso = frame.sites[kTorsoSite];
    // The torso sensor anchors the body: its orientation gives the heading (or, under
    // position-only control, a search over headings does), its position the floor placement
    // (which orientation-only control cannot have).
    if (!torso.orientation_valid && !torso.position_valid) return false;
    if (!torso.position_valid && options.controls != ControlMode::kOrientation) return false;
    SiteReading anchor = torso;
    const double floor = options.local.sigma_floor_rad;
    double root_height = 0.0;
    if (options.model == LocalModelKind::kIk) {
      if (!anchor.orientation_valid) {
        // No database to search headings with: the last pose's heading, else facing +Z.
        SetYaw(history_count > 0 ? LastTorsoYaw() : 0.0, &anchor);
      }
      converter.ToCanonical(converter.source().RestPose(), scratch);
      Align(anchor, scratch, converter.canonical(), layout, &actor_workspace, reference,
            &root_height);
      Normalize(scratch, HeadingOf(scratch), normalized);
      mean = Eigen::Map<const Eigen::VectorXd>(normalized.data(), n);
      prior.inv_sigma.setConstant(1.0 / options.local.ik_smoothness_sigma_rad);
    } else {
      int found = 0;
      if (anchor.orientation_valid || history_count > 0) {
        CurrentFeatures(frame);
        found = model->sensor_index().Search(query_features, options.cold_start_k, &sensor_ws, rows,
                                             distances);
        if (!anchor.orientation_valid) SetYaw(LastTorsoYaw(), &anchor);
      } else {
        found = SearchHeadings(frame, &anchor);
      }
      if (found == 0) return false;
      stats->neighbours = found;
      // Mean and spread of the neighbours, each normalised to its own heading (so they agree on
      // heading and floor position), as a diagonal prior.
      mean.setZero();
      second_moment.setZero();
      for (int i = 0; i < found; ++i) {
        const std::span<const double> pose = windows.canonical_frame(rows[i]);
        Normalize(pose, HeadingOf(pose), scratch);
        for (int d = 0; d < n; ++d) {
          mean[d] += scratch[d];
          second_moment[d] += scratch[d] * scratch[d];
        }
      }
      mean /= found;
      second_moment /= found;
      for (int d = 0; d < n; ++d) {
        const double variance = std::max(0.0, second_moment[d] - mean[d] * mean[d]);
        prior.inv_sigma[d] = 1.0 / std::sqrt(variance + floor * floor);
      }
      Align(anchor, windows.canonical_frame(rows[0]), windows.converter().canonical(),
            model->layout(), &reference_workspace, reference, &root_height);
    }
    mean[kRootTx] = 0.0;
    mean[kRootTz] = 0.0;
    mean[kRootYaw] = 0.0;
    mean[kRootTy] = root_height;
    prior.inv_sigma[kRootTx] = prior.inv_sigma[kRootTz] = 1.0 / options.cold_root_sigma_m;
    prior.inv_sigma[kRootTy] = 1.0 / options.cold_root_sigma_m;
    prior.inv_sigma[kRootYaw] = 1.0 / options.cold_yaw_sigma_rad;
    prior.mean = mean;
    prior.sqrt_info_rows = 0;
    return true;
  }

  StepStats Step(const SensorFrame& input, std::span<double> pose_out) {
    const Clock::time_point start = Clock::now();
    // Every stage sees only the channels of the control mode.
    controlled = input;
    for (SiteReading& site : controlled.sites) {
      if (options.controls == ControlMode::kOrientation) site.position_valid = false;
      if (options.controls == ControlMode::kPosition) site.orientation_valid = false;
    }
    const SensorFrame& frame = controlled;
    StepStats stats;
    stats.sites_valid = CountValid(frame, options.controls);
    if (stats.sites_valid == 0) {
      ++blind_count;
    } else if (blind_count > options.max_blind_frames) {
      Reset();
    } else {
      blind_count = 0;
    }

    HeadingFrame reference;
    bool have_prior = false;
    bool cold = history_count < m;
    Clock::time_point t_knn = start;
    Clock::time_point t_model = start;
    if (cold) {
      have_prior = stats.sites_valid > 0 && ColdPrior(frame, &reference, &stats);
      t_knn = t_model = Clock::now();
      if (have_prior) {
        std::copy(prior.mean.data(), prior.mean.data() + n, normalized.begin());
        if (history_count > 0) {
          // Continue from the previous solution where there is one.
          Normalize(HistorySlot(0), reference, normalized);
        }
      }
      stats.cold_start = true;
    } else {
      reference = HeadingOf(HistorySlot(0));
      Normalize(HistorySlot(0), reference,
                std::span<double>(previous_normalized.data(), previous_normalized.size()));
      for (int i = 0; i < m; ++i) history_spans[i] = HistorySlot(i);
      windows.BuildInput(history_spans, std::span<double>(query.data(), query.size()));
      const bool ik = options.model == LocalModelKind::kIk;
      knn_query.head(query.size()) = query;
      const bool needs_features = knn_query.size() > query.size() || regression_sensor_weight > 0.0;
      if (needs_features) CurrentFeatures(frame);
      if (knn_query.size() > query.size()) {
        for (int i = 0; i < kSensorFeatureDim; ++i) {
          knn_query[query.size() + i] = options.sensor_query_weight * query_features[i];
        }
      }
      const int found = ik ? 0
                           : model->window_index().Search(
                                 std::span<const double>(knn_query.data(), knn_query.size()),
                                 options.k, &window_ws, rows, distances);
      t_knn = Clock::now();
      stats.neighbours = found;
      if (found > 0) {
        stats.nearest_window = rows[0];
        stats.nearest_distance = std::sqrt(distances[0]);
      }
      if (ik) {
        // No database: a weak smoothness prior around the previous pose, started from it.
        local_model->Fit(X.topRows(0), Y.topRows(0), query, previous_normalized, &prior);
        have_prior = true;
        std::copy(previous_normalized.data(), previous_normalized.data() + n, normalized.begin());
      } else if (found >= 2) {
        const int d_in = static_cast<int>(query.size());
        regression_query.head(d_in) = query;
        if (regression_sensor_weight > 0.0) {
          for (int i = 0; i < kSensorFeatureDim; ++i) {
            regression_query[d_in + i] = regression_sensor_weight * sensor_features[i];
          }
        }
        for (int i = 0; i < found; ++i) {
          X.row(i).head(d_in) = windows.inputs().row(rows[i]).cast<double>();
          if (regression_sensor_weight > 0.0) {
            const auto features = windows.sensor_features().row(windows.window_end_frame(rows[i]));
            for (int j = 0; j < kSensorFeatureDim; ++j) {
              X(i, d_in + j) = regression_sensor_weight * feature_defined[j] * features[j];
            }
          }
          Y.row(i) = windows.outputs().row(rows[i]).cast<double>();
        }
        local_model->Fit(X.topRows(found), Y.topRows(found), regression_query, previous_normalized,
                         &prior);
        have_prior = true;
        // Initialise from the nearest database example.
        for (int d = 0; d < n; ++d) normalized[d] = Y(0, d);
      }
      t_model = Clock::now();
    }

    if (!have_prior) {
      // Nothing to go on (no usable torso sensor before any history): hold the last pose.
      stats.prior_only = true;
      if (history_count > 0) {
        std::copy(HistorySlot(0).begin(), HistorySlot(0).end(), canonical.begin());
      } else {
        std::fill(canonical.begin(), canonical.end(), 0.0);
        converter.ToCanonical(converter.source().RestPose(), canonical);
      }
    } else if (stats.sites_valid == 0) {
      stats.prior_only = true;
      std::copy(prior.mean.data(), prior.mean.data() + n, normalized.begin());
      Denormalize(normalized, reference, canonical);
    } else {
      SolverInput input;
      input.targets = &frame;
      input.mode = options.controls;
      input.prior = &prior;
      input.reference = reference;
      stats.solver = solver.Solve(input, normalized);
      Denormalize(normalized, reference, canonical);
    }
    const Clock::time_point t_solve = Clock::now();

    const bool track_loss = stats.sites_valid > 0 && options.controls != ControlMode::kOrientation;
    if (track_loss || options.impute_missing_features) {
      PredictSites(converter.canonical(), layout, canonical, &actor_workspace, &predicted);
    }
    if (track_loss) {
      stats.position_error_m = PositionError(frame);
      lost_count = stats.position_error_m > options.lost_position_error_m ? lost_count + 1 : 0;
    }
    // What the sensors would read on this pose: next frame's stand-in for a dropped site.
    if (options.impute_missing_features) SensorFeatures(predicted, last_features);
    Push(canonical);
    if (lost_count >= options.lost_frames) {
      Reset();
      stats.restarted = true;
    }
    converter.FromCanonical(canonical, pose_out,
                            have_source_previous ? std::span<const double>(source_previous)
                                                 : std::span<const double>());
    std::copy(pose_out.begin(), pose_out.end(), source_previous.begin());
    have_source_previous = true;

    stats.knn_s = Seconds(start, t_knn);
    stats.model_s = Seconds(t_knn, t_model);
    stats.solve_s = Seconds(t_model, t_solve);
    stats.total_s = Seconds(start, Clock::now());
    return stats;
  }
};

absl::StatusOr<std::unique_ptr<Synthesizer>> Synthesizer::Create(
    std::shared_ptr<const SynthesisModel> model, const Skeleton& actor_skeleton,
    const SensorLayout& actor_layout, std::optional<LocalModelKind> method,
    std::optional<ControlMode> controls) {
  if (!model) return absl::InvalidArgumentError("Synthesizer::Create: no model");
  std::string difference;
  if (!model->reference_skeleton().SameTopology(actor_skeleton, &difference)) {
    return absl::InvalidArgumentError(
        StrCat("actor skeleton '", actor_skeleton.name(),
               "' does not match the database topology: ", difference));
  }
  absl::StatusOr<PoseConverter> converter = PoseConverter::Create(actor_skeleton);
  if (!converter.ok()) return converter.status();
  SynthesisOptions options = model->options();
  if (method) options.model = *method;
  if (controls) options.controls = *controls;
  if (options.k == 0) options.k = DefaultNeighbours(options.model);
  std::array<double, kSensorFeatureDim> control_mask;
  ControlFeatureMask(options.controls, control_mask);
  if (!std::equal(control_mask.begin(), control_mask.end(), model->feature_mask().begin())) {
    return absl::InvalidArgumentError(
        StrCat("the model was built for ", ControlModeName(model->options().controls),
               " control; build one for ", ControlModeName(options.controls)));
  }
  absl::StatusOr<std::unique_ptr<LocalModel>> local = CreateLocalModel(
      options.model, options.k, RegressionInputDim(options, model->windows().input_dim()),
      actor_skeleton.num_dofs(), options.local);
  if (!local.ok()) return local.status();
  auto impl = std::make_unique<Impl>(std::move(model), options, *std::move(converter), actor_layout,
                                     *std::move(local));
  return std::unique_ptr<Synthesizer>(new Synthesizer(std::move(impl)));
}

Synthesizer::Synthesizer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Synthesizer::~Synthesizer() = default;

StepStats Synthesizer::Step(const SensorFrame& frame, std::span<double> pose) {
  return impl_->Step(frame, pose);
}

void Synthesizer::Reset() { impl_->Reset(); }

int Synthesizer::num_dofs() const { return impl_->n; }

}  // namespace posecast::synth
