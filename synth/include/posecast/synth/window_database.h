// Training data for the local models, built once from the motion database (docs/synthesis.md
// "Windows and features"): every window of m+1 consecutive frames within one sequence, as an
// input row (the m previous frames, each normalised to the newest one's heading frame) and an
// output row (the next frame, normalised the same way); and, for the cold start, one
// heading-invariant sensor feature row per database frame, predicted through the sensor model.
#ifndef POSECAST_SYNTH_WINDOW_DATABASE_H_
#define POSECAST_SYNTH_WINDOW_DATABASE_H_

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/features.h"
#include "posecast/synth/solver.h"

namespace posecast::synth {

struct WindowOptions {
  int history = 3;  // m
  // Scale of root translation features relative to angles (radians per metre) in KNN inputs.
  double translation_weight = 1.0;
  // Also learn from every kept sequence's left/right mirror image (PoseMirror), doubling the
  // windows: a right-handed swing teaches the left-handed one. Needs a skeleton whose left and
  // right sides mirror (CMU's do); leave-one-out drops a sequence's mirror image with it.
  bool mirror = false;
};

// Dimension of SensorFeatures().
inline constexpr int kSensorFeatureDim = 6 * 3 + 6 * 6 + 1;

// Heading-invariant features of one sensor frame: positions relative to the torso sensor,
// rotated by −yaw of the torso sensor (yaw = the Y angle of its YXZ decomposition), the torso
// height, and each orientation relative to that yaw as its first two rotation-matrix columns.
// Invalid sites contribute zeros (the caller masks them). No allocation.
void SensorFeatures(const SensorFrame& frame, std::span<double> out);
// 1 for each SensorFeatures() entry that `frame` defines, 0 for those left zero because a
// reading it needs is invalid (the torso orientation is needed by all but the height).
void SensorFeatureMask(const SensorFrame& frame, std::span<double> mask);
// For frames without a torso orientation (position-only control, or a dropped torso sensor):
// the same features turned by −heading_yaw_rad (the heading from the last synthesised pose, or a
// search) instead of the torso's yaw — positions relative to the torso (when its position is
// valid), the torso height, and the orientations of the sites that have one. `mask` (optional)
// receives which entries are defined. With the torso's own yaw as the heading this equals
// SensorFeatures().
void SensorFeaturesAtHeading(const SensorFrame& frame, double heading_yaw_rad,
                             std::span<double> out, std::span<double> mask = {});
// Entries of SensorFeatures a control mode may read: orientation only drops the positions and
// the height, position only drops the orientations.
void ControlFeatureMask(ControlMode mode, std::span<double> mask);

class WindowDatabase {
 public:
  // Sequences listed in `excluded_sequences` (database sequence indices) are left out entirely
  // (leave-one-out evaluation), with their mirror images. Fails when no window remains, the
  // skeleton cannot be converted, or `mirror` is asked of a skeleton that does not mirror.
  static absl::StatusOr<WindowDatabase> Build(const MotionDatabase& db, const SensorLayout& layout,
                                              const WindowOptions& options,
                                              std::span<const int> excluded_sequences = {});

  const PoseConverter& converter() const { return converter_; }
  int history() const { return options_.history; }
  int num_dofs() const { return num_dofs_; }
  int input_dim() const { return options_.history * num_dofs_; }
  int num_windows() const { return static_cast<int>(window_end_frame_.size()); }
  int64_t num_frames() const { return static_cast<int64_t>(frame_sequence_.size()); }

  // Window rows (float, row-major matrices).
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& inputs() const {
    return inputs_;
  }
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& outputs() const {
    return outputs_;
  }
  // Whether kept frame f belongs to a sequence's mirror image (options().mirror).
  bool frame_mirrored(int64_t f) const { return frame_mirrored_[f] != 0; }
  // Kept-frame index of the window's output frame and of its sequence.
  int64_t window_end_frame(int w) const { return window_end_frame_[w]; }
  // For kept frames (0..num_frames-1): canonical pose, database sequence, sensor features.
  std::span<const double> canonical_frame(int64_t f) const;
  int frame_sequence(int64_t f) const { return frame_sequence_[f]; }
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>& sensor_features()
      const {
    return sensor_features_;
  }
  // Window whose output is kept frame f, or -1 (first m frames of a sequence).
  int window_ending_at(int64_t f) const { return frame_window_[f]; }

  // Builds a KNN input row from the last m canonical poses, newest first (history[0] is the
  // newest). Applies the same weighting as inputs(). No allocation.
  void BuildInput(std::span<const std::span<const double>> history_newest_first,
                  std::span<double> out) const;

 private:
  WindowOptions options_;
  PoseConverter converter_;
  int num_dofs_ = 0;
  std::vector<double> canonical_;          // num_frames × n
  std::vector<int> frame_sequence_;        // per kept frame
  std::vector<uint8_t> frame_mirrored_;    // per kept frame
  std::vector<int> frame_window_;          // per kept frame
  std::vector<int64_t> window_end_frame_;  // per window
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> inputs_;
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> outputs_;
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> sensor_features_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_WINDOW_DATABASE_H_
