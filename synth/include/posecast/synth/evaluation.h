// The evaluation protocol of DESIGN.md §4 (our Table 2): ground-truth test motions → synthesised
// sensor signals (the same signals for every method) → each method × control mode synthesises the
// motion from the signals alone → errors against the ground truth.
//
// Metrics, per sequence, per behaviour label and overall (frame-weighted):
//   mean_deg  — the paper's metric: mean absolute joint-angle error in degrees per rotation DOF
//               per frame (root translation excluded; angles wrapped);
//   mpjpe_cm  — mean per-joint global position error (joints and end sites), centimetres;
//   mpjre_deg — mean per-joint geodesic error of the local joint rotations, degrees;
//   quality   — foot skating, ground penetration, jerk, acceleration spikes and lag of the
//               reconstruction (motion_quality.h), with truth_quality: the ground truth's own
//               figures under the same rules, every figure's reference.
#ifndef POSECAST_SYNTH_EVALUATION_H_
#define POSECAST_SYNTH_EVALUATION_H_

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/sensor_signals.h"
#include "posecast/synth/motion_quality.h"
#include "posecast/synth/synthesizer.h"

namespace posecast::synth {

struct EvalSequence {
  std::string name;
  std::string label;
  Motion truth;          // on the test subject's own skeleton (database topology), database fps
  int db_sequence = -1;  // its index in the database (removed with leave_one_out), or -1
};

// A body the synthesiser solves with instead of each test's own skeleton and nominal sensor
// layout: e.g. a calibrated skeleton and sensor offsets (docs/calibration.md) or the
// uncalibrated mean skeleton. The skeleton must have the database topology.
struct EvalBody {
  Skeleton skeleton;
  SensorLayout layout;
};

struct EvalOptions {
  std::vector<LocalModelKind> methods = {LocalModelKind::kOurs, LocalModelKind::kPaper,
                                         LocalModelKind::kLpcr, LocalModelKind::kLpca,
                                         LocalModelKind::kIk};
  std::vector<ControlMode> controls = {ControlMode::kPositionOrientation};
  SignalOptions signals;
  bool leave_one_out = false;
  SynthesisOptions synthesis;
  bool keep_poses = false;  // keep every reconstructed pose (for --save and plots)
  ContactOptions contact;   // the truth's contact rule of the quality metrics
  // Where the sensors sit on each test's own skeleton when its signals are synthesised (e.g.
  // the true, randomised placement of a simulated calibration session); default: the nominal
  // SensorLayout::DefaultFor.
  std::optional<std::array<SiteAttachment, kNumSensorSites>> signal_sites;
  // When set, every method solves with this body; default: the test's own skeleton (the truth)
  // and the nominal layout.
  std::optional<EvalBody> solve_body;
};

struct Metrics {
  int64_t frames = 0;
  double mean_deg = 0.0;
  double mpjpe_cm = 0.0;
  double mpjre_deg = 0.0;
  MotionQuality quality;
  MotionQuality truth_quality;
  // What quality and truth_quality summarise; pooled exactly across sequences.
  QualitySums quality_sums;
  QualitySums truth_quality_sums;
  // Mean absolute error of each DOF in degrees (skeleton DOF order; 0 for translations). Their
  // mean over the rotation DOFs is mean_deg.
  std::vector<double> dof_deg;
};

struct SequenceResult {
  std::string name;
  std::string label;
  Metrics metrics;
  std::vector<double> per_frame_deg;  // mean_deg of each frame
  std::vector<double> poses;          // reconstructed, frame-major (when keep_poses)
  int cold_starts = 0;
  int restarts = 0;
};

struct MethodResult {
  LocalModelKind method = LocalModelKind::kOurs;
  ControlMode controls = ControlMode::kPositionOrientation;
  Metrics overall;
  std::map<std::string, Metrics> by_label;
  double mean_over_labels = 0.0;  // plain average of the per-label mean_deg
  double fps = 0.0;               // synthesis frames per second on one core
  std::vector<SequenceResult> sequences;
};

struct EvalReport {
  int64_t db_poses = 0;
  int64_t test_frames = 0;
  // "joint.rx"-style names of the database skeleton's DOFs (the order of Metrics::dof_deg) and
  // which of them are rotations (counted by mean_deg).
  std::vector<std::string> dof_names;
  std::vector<bool> dof_is_rotation;
  ContactOptions contact;  // the truth's contact rule the quality figures used
  std::vector<MethodResult> results;
  std::vector<std::vector<SensorFrame>> signals;  // per test sequence
};

// Per-frame and aggregate metrics of a reconstruction (frame-major poses on truth's skeleton).
// The feet of the quality metrics are those below the default sensor layout's ankle sites
// (FindFootPoints); a skeleton without them gets no foot figures.
Metrics ComputeMetrics(const Motion& truth, std::span<const double> poses,
                       std::vector<double>* per_frame_deg = nullptr,
                       const ContactOptions& contact = {});

using EvalProgress = std::function<void(const std::string& message)>;

absl::StatusOr<EvalReport> Evaluate(const MotionDatabase& db, std::vector<EvalSequence> tests,
                                    const EvalOptions& options,
                                    const EvalProgress& progress = nullptr);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_EVALUATION_H_
