// The synthesiser: sensor frames in, full-body poses out (docs/synthesis.md).
//
// Model/Data split. `SynthesisModel` is immutable and shared by every actor: the window database
// and its KNN index, the cold-start sensor-feature index, options. A `Synthesizer` is one actor's
// workspace: its body (skeleton with the actor's bone lengths, sensor layout), history ring, the
// local model, the solver, every buffer preallocated; Step() allocates nothing.
//
// Per frame: once m poses have been synthesised, the K database windows nearest to the last m
// poses give the local model's prior for the next pose; the MAP solve (sensor term + prior) is
// initialised from the nearest database example. Before that (cold start, after Reset(), or
// after tracking was lost), the prior comes from the database frames whose predicted sensor
// features are nearest to the current readings, aligned to the measured heading and position:
// no ground-truth pose ever enters.
#ifndef POSECAST_SYNTH_SYNTHESIZER_H_
#define POSECAST_SYNTH_SYNTHESIZER_H_

#include <array>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/knn.h"
#include "posecast/synth/local_model.h"
#include "posecast/synth/solver.h"
#include "posecast/synth/window_database.h"

namespace posecast::synth {

struct SynthesisOptions {
  LocalModelKind model = LocalModelKind::kOurs;
  ControlMode controls = ControlMode::kPositionOrientation;
  // Neighbours for the local model; 0 = the method's validated default, DefaultNeighbours().
  int k = 0;
  // Weight of the current frame's heading-invariant sensor features in the window KNN query,
  // next to the last m poses (Chai & Hodgins also query with the control signals). 0 gives
  // the paper's history-only query.
  double sensor_query_weight = 3.0;
  // kOurs: weight of the current frame's sensor features appended to the local regression's
  // input (so the prediction conditions on the controls, not only on the history); features of
  // sites invalid in the frame are masked out of the query and the neighbours alike. 0 = history
  // only.
  double regression_sensor_weight = 3.0;
  // A site (or channel) dropped in a frame leaves its sensor-feature entries undefined. The KNN
  // indices hold every entry, so a zero there would compare a made-up reading with real ones;
  // instead the entry is taken from the features predicted on the last synthesised pose (the
  // local regression masks those entries out of its input either way). false: zeros, as before.
  bool impute_missing_features = true;
  int cold_start_k = 16;  // sensor-feature neighbours for the cold start
  WindowOptions windows;  // history m
  KnnOptions knn;
  KnnOptions sensor_knn{KnnBackend::kBruteForce, 0, 4, 128};
  LocalModelOptions local;
  SolverOptions solver;
  // Tracking is considered lost (and the synthesiser restarts cold) when the mean distance between
  // measured and predicted valid site positions stays above this for `lost_frames` frames.
  double lost_position_error_m = 0.15;
  int lost_frames = 10;
  // Cold-start prior σ for the root floor position and heading (the sensors pin them down).
  double cold_root_sigma_m = 0.2;
  double cold_yaw_sigma_rad = 0.5;
  // After this many consecutive frames without any valid site, the next valid frame starts cold.
  int max_blind_frames = 40;
};

class SynthesisModel {
 public:
  // `layout` is the sensor layout on the database's reference skeleton (for the cold-start
  // features). `excluded_sequences` are left out (leave-one-out evaluation).
  static absl::StatusOr<std::shared_ptr<const SynthesisModel>> Build(
      const MotionDatabase& db, const SensorLayout& layout, const SynthesisOptions& options,
      std::span<const int> excluded_sequences = {});

  const SynthesisOptions& options() const { return options_; }
  const WindowDatabase& windows() const { return windows_; }
  const KnnIndex& window_index() const { return window_index_; }
  const KnnIndex& sensor_index() const { return sensor_index_; }
  const Skeleton& reference_skeleton() const { return windows_.converter().source(); }
  // The sensor layout on the reference skeleton, used for the cold-start features.
  const SensorLayout& layout() const { return layout_; }
  // The sensor-feature entries the indices were built with (ControlFeatureMask of
  // options().controls): a synthesiser must not read channels its model never indexed.
  std::span<const double> feature_mask() const { return feature_mask_; }

 private:
  SynthesisModel(SynthesisOptions options, SensorLayout layout, WindowDatabase windows,
                 KnnIndex window_index, KnnIndex sensor_index);
  SynthesisOptions options_;
  std::array<double, kSensorFeatureDim> feature_mask_{};
  SensorLayout layout_;
  WindowDatabase windows_;
  KnnIndex window_index_;
  KnnIndex sensor_index_;
};

struct StepStats {
  bool cold_start = false;  // prior came from the sensor-feature index
  bool prior_only = false;  // no valid site: the pose is the model's prediction
  bool restarted = false;   // tracking was lost and the synthesiser restarted cold this frame
  int sites_valid = 0;
  int neighbours = 0;
  int nearest_window = -1;        // window row of the nearest neighbour (warm frames), or -1
  double nearest_distance = 0.0;  // its KNN distance (in the index's reduced space)
  double position_error_m = 0.0;  // mean |measured − predicted| over valid site positions
  SolverStats solver;
  double knn_s = 0.0;
  double model_s = 0.0;
  double solve_s = 0.0;
  double total_s = 0.0;
};

class Synthesizer {
 public:
  // The actor's body: a skeleton with the database topology (its own bone lengths) and its
  // sensor layout. Fails when the topology differs from the model's.
  // `method` and `controls` default to the model's options (the same model data serves every
  // method, as in evaluation).
  static absl::StatusOr<std::unique_ptr<Synthesizer>> Create(
      std::shared_ptr<const SynthesisModel> model, const Skeleton& actor_skeleton,
      const SensorLayout& actor_layout, std::optional<LocalModelKind> method = std::nullopt,
      std::optional<ControlMode> controls = std::nullopt);
  ~Synthesizer();

  // Synthesises this frame's pose into `pose` (source DOF layout, num_dofs values).
  StepStats Step(const SensorFrame& frame, std::span<double> pose);
  // Forgets the history: the next Step() starts cold.
  void Reset();
  int num_dofs() const;

  struct Impl;

 private:
  explicit Synthesizer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_SYNTHESIZER_H_
