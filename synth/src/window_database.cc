#include "posecast/synth/window_database.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <utility>

#include "absl/status/status.h"
#include "posecast/core/mirror.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

constexpr int kTorso = static_cast<int>(SensorSite::kTorso);
constexpr int kPositionOffset = 0;
constexpr int kOrientationOffset = kNumSensorSites * 3;
constexpr int kHeightOffset = kOrientationOffset + kNumSensorSites * 6;
static_assert(kHeightOffset + 1 == kSensorFeatureDim);

// Yaw of the YXZ decomposition R = Ry(yaw)·Rx·Rz: the heading of the frame's Z axis on the
// floor. Written out rather than via MatrixToEuler because only this angle is needed.
double YawOf(const Eigen::Quaterniond& orientation) {
  const Eigen::Matrix3d r = orientation.toRotationMatrix();
  return std::atan2(r(0, 2), r(2, 2));
}

// The KNN input row for history (newest first): each frame normalised to the newest one's
// heading frame, root translation scaled by `translation_weight`.
void FillInputRow(std::span<const std::span<const double>> history_newest_first, int history,
                  int num_dofs, double translation_weight, std::span<double> out) {
  const HeadingFrame reference = HeadingOf(history_newest_first[0]);
  for (int j = 0; j < history; ++j) {
    const std::span<double> block = out.subspan(static_cast<size_t>(j) * num_dofs, num_dofs);
    Normalize(history_newest_first[j], reference, block);
    block[kRootTx] *= translation_weight;
    block[kRootTy] *= translation_weight;
    block[kRootTz] *= translation_weight;
  }
}

// One T per database skeleton (T::Create(skeleton): a PoseConverter, a PoseMirror), made when
// it is first asked for.
template <typename T>
class PerSkeleton {
 public:
  explicit PerSkeleton(const MotionDatabase& db) : db_(db) {}
  absl::StatusOr<const T*> For(int skeleton_index) {
    auto it = made_.find(skeleton_index);
    if (it == made_.end()) {
      absl::StatusOr<T> created = T::Create(db_.skeleton(skeleton_index));
      if (!created.ok()) return created.status();
      it = made_.emplace(skeleton_index, *std::move(created)).first;
    }
    return &it->second;
  }

 private:
  const MotionDatabase& db_;
  std::map<int, T> made_;
};

}  // namespace

void SensorFeatures(const SensorFrame& frame, std::span<double> out) {
  assert(out.size() == static_cast<size_t>(kSensorFeatureDim));
  std::fill(out.begin(), out.end(), 0.0);
  const SiteReading& torso = frame.sites[kTorso];
  if (!torso.orientation_valid) {
    // Without the torso heading nothing but the height is defined.
    if (torso.position_valid) out[kHeightOffset] = torso.position_m.y();
    return;
  }
  const Eigen::Matrix3d unturn =
      Eigen::AngleAxisd(-YawOf(torso.orientation), Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& site = frame.sites[s];
    if (site.position_valid && torso.position_valid) {
      const Eigen::Vector3d p = unturn * (site.position_m - torso.position_m);
      for (int i = 0; i < 3; ++i) out[kPositionOffset + 3 * s + i] = p[i];
    }
    if (site.orientation_valid) {
      const Eigen::Matrix3d r = unturn * site.orientation.toRotationMatrix();
      for (int c = 0; c < 2; ++c) {
        for (int i = 0; i < 3; ++i) out[kOrientationOffset + 6 * s + 3 * c + i] = r(i, c);
      }
    }
  }
  if (torso.position_valid) out[kHeightOffset] = torso.position_m.y();
}

void SensorFeaturesAtHeading(const SensorFrame& frame, double heading_yaw_rad,
                             std::span<double> out, std::span<double> mask) {
  assert(out.size() == static_cast<size_t>(kSensorFeatureDim));
  assert(mask.empty() || mask.size() == static_cast<size_t>(kSensorFeatureDim));
  std::fill(out.begin(), out.end(), 0.0);
  if (!mask.empty()) std::fill(mask.begin(), mask.end(), 0.0);
  const SiteReading& torso = frame.sites[kTorso];
  const Eigen::Matrix3d unturn =
      Eigen::AngleAxisd(-heading_yaw_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& site = frame.sites[s];
    if (site.position_valid && torso.position_valid) {
      const Eigen::Vector3d p = unturn * (site.position_m - torso.position_m);
      for (int i = 0; i < 3; ++i) out[kPositionOffset + 3 * s + i] = p[i];
      if (!mask.empty()) std::fill_n(mask.begin() + kPositionOffset + 3 * s, 3, 1.0);
    }
    if (site.orientation_valid) {
      const Eigen::Matrix3d r = unturn * site.orientation.toRotationMatrix();
      for (int c = 0; c < 2; ++c) {
        for (int i = 0; i < 3; ++i) out[kOrientationOffset + 6 * s + 3 * c + i] = r(i, c);
      }
      if (!mask.empty()) std::fill_n(mask.begin() + kOrientationOffset + 6 * s, 6, 1.0);
    }
  }
  if (torso.position_valid) {
    out[kHeightOffset] = torso.position_m.y();
    if (!mask.empty()) mask[kHeightOffset] = 1.0;
  }
}

void ControlFeatureMask(ControlMode mode, std::span<double> mask) {
  assert(mask.size() == static_cast<size_t>(kSensorFeatureDim));
  const double position = mode == ControlMode::kOrientation ? 0.0 : 1.0;
  const double orientation = mode == ControlMode::kPosition ? 0.0 : 1.0;
  std::fill_n(mask.begin() + kPositionOffset, 3 * kNumSensorSites, position);
  std::fill_n(mask.begin() + kOrientationOffset, 6 * kNumSensorSites, orientation);
  mask[kHeightOffset] = position;
}

void SensorFeatureMask(const SensorFrame& frame, std::span<double> mask) {
  assert(mask.size() == static_cast<size_t>(kSensorFeatureDim));
  std::fill(mask.begin(), mask.end(), 0.0);
  const SiteReading& torso = frame.sites[kTorso];
  if (torso.position_valid) mask[kHeightOffset] = 1.0;
  if (!torso.orientation_valid) return;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& site = frame.sites[s];
    if (site.position_valid && torso.position_valid) {
      std::fill_n(mask.begin() + kPositionOffset + 3 * s, 3, 1.0);
    }
    if (site.orientation_valid) std::fill_n(mask.begin() + kOrientationOffset + 6 * s, 6, 1.0);
  }
}

absl::StatusOr<WindowDatabase> WindowDatabase::Build(const MotionDatabase& db,
                                                     const SensorLayout& layout,
                                                     const WindowOptions& options,
                                                     std::span<const int> excluded_sequences) {
  if (options.history < 1) {
    return absl::InvalidArgumentError(
        StrCat("window history must be at least 1 frame, got ", options.history));
  }
  if (!std::isfinite(options.translation_weight) || options.translation_weight < 0.0) {
    return absl::InvalidArgumentError(StrCat(
        "translation_weight must be finite and non-negative, got ", options.translation_weight));
  }
  std::vector<bool> excluded(db.num_sequences(), false);
  for (const int s : excluded_sequences) {
    if (s < 0 || s >= db.num_sequences()) {
      return absl::InvalidArgumentError(StrCat("excluded sequence index ", s,
                                               " is out of range (the database has ",
                                               db.num_sequences(), " sequences)"));
    }
    excluded[s] = true;
  }
  const Skeleton& reference = db.skeleton();
  const int n = reference.num_dofs();
  if (layout.num_joints() != reference.num_joints() || layout.num_dofs() != n) {
    return absl::InvalidArgumentError(
        StrCat("sensor layout was made for a skeleton with ", layout.num_joints(), " joints and ",
               layout.num_dofs(), " DOFs; the database skeleton '", reference.name(), "' has ",
               reference.num_joints(), " joints and ", n, " DOFs"));
  }

  // Sequences keep their own bone lengths (and, in principle, their own root pre-rotation), so
  // each skeleton gets its own converter; the frames share the reference DOF layout.
  PerSkeleton<PoseConverter> converters(db);
  absl::StatusOr<const PoseConverter*> reference_converter = converters.For(0);
  if (!reference_converter.ok()) return reference_converter.status();
  // Likewise one mirror per skeleton, made when a kept sequence of it is first mirrored.
  PerSkeleton<PoseMirror> mirrors(db);
  const int copies = options.mirror ? 2 : 1;

  const int m = options.history;
  int64_t kept_frames = 0;
  int64_t windows = 0;
  int kept_sequences = 0;
  for (int s = 0; s < db.num_sequences(); ++s) {
    if (excluded[s]) continue;
    ++kept_sequences;
    const int64_t frames = db.sequence(s).num_frames;
    kept_frames += copies * frames;
    windows += copies * std::max<int64_t>(0, frames - m);
  }
  if (windows == 0) {
    return absl::InvalidArgumentError(StrCat("no window remains: none of the ", kept_sequences,
                                             " kept sequences has more than ", m,
                                             " frames (the history)"));
  }

  WindowDatabase out;
  out.options_ = options;
  out.converter_ = **reference_converter;
  out.num_dofs_ = n;
  out.canonical_.resize(static_cast<size_t>(kept_frames) * n);
  out.frame_sequence_.reserve(kept_frames);
  out.frame_mirrored_.reserve(kept_frames);
  out.frame_window_.assign(kept_frames, -1);
  out.window_end_frame_.reserve(windows);
  out.inputs_.resize(windows, static_cast<Eigen::Index>(m) * n);
  out.outputs_.resize(windows, n);
  out.sensor_features_.resize(kept_frames, kSensorFeatureDim);

  SensorModelWorkspace sensor_workspace(reference);
  SensorFrame sensors;
  std::vector<double> input_row(static_cast<size_t>(m) * n);
  std::vector<double> output_row(n);
  std::vector<double> feature_row(kSensorFeatureDim);
  std::vector<std::span<const double>> history(m);

  std::vector<float> mirrored;
  int64_t f = 0;
  for (int s = 0; s < db.num_sequences(); ++s) {
    if (excluded[s]) continue;
    const SequenceInfo& info = db.sequence(s);
    absl::StatusOr<const PoseConverter*> converter = converters.For(info.skeleton_index);
    if (!converter.ok()) {
      return absl::InvalidArgumentError(
          StrCat("sequence '", info.name, "': ", converter.status().message()));
    }
    for (int copy = 0; copy < copies; ++copy) {
      std::span<const float> poses = db.sequence_poses(s);
      if (copy == 1) {
        absl::StatusOr<const PoseMirror*> mirror = mirrors.For(info.skeleton_index);
        if (!mirror.ok()) {
          return absl::InvalidArgumentError(
              StrCat("sequence '", info.name,
                     "': cannot learn from its mirror image: ", mirror.status().message()));
        }
        mirrored.resize(poses.size());
        for (int64_t i = 0; i < info.num_frames; ++i) {
          (*mirror)->Apply(poses.subspan(i * n, n), std::span<float>(mirrored).subspan(i * n, n));
        }
        poses = mirrored;
      }
      double yaw_reference = 0.0;
      for (int64_t i = 0; i < info.num_frames; ++i, ++f) {
        const std::span<double> canonical(out.canonical_.data() + f * n, n);
        (*converter)->ToCanonical(poses.subspan(i * n, n), canonical, yaw_reference);
        yaw_reference = canonical[kRootYaw];
        out.frame_sequence_.push_back(s);
        out.frame_mirrored_.push_back(static_cast<uint8_t>(copy));
        if (!PredictSites((*converter)->canonical(), layout, canonical, &sensor_workspace,
                          &sensors)) {
          return absl::InvalidArgumentError(
              StrCat("sequence '", info.name, "': the sensor layout does not fit its skeleton"));
        }
        SensorFeatures(sensors, feature_row);
        for (int c = 0; c < kSensorFeatureDim; ++c) {
          out.sensor_features_(f, c) = static_cast<float>(feature_row[c]);
        }
        if (i < m) continue;
        const int w = static_cast<int>(out.window_end_frame_.size());
        for (int j = 0; j < m; ++j) history[j] = out.canonical_frame(f - 1 - j);
        FillInputRow(history, m, n, options.translation_weight, input_row);
        Normalize(canonical, HeadingOf(history[0]), output_row);
        for (int c = 0; c < m * n; ++c) out.inputs_(w, c) = static_cast<float>(input_row[c]);
        for (int c = 0; c < n; ++c) out.outputs_(w, c) = static_cast<float>(output_row[c]);
        out.window_end_frame_.push_back(f);
        out.frame_window_[f] = w;
      }
    }
  }
  return out;
}

std::span<const double> WindowDatabase::canonical_frame(int64_t f) const {
  return std::span<const double>(canonical_).subspan(static_cast<size_t>(f) * num_dofs_, num_dofs_);
}

void WindowDatabase::BuildInput(std::span<const std::span<const double>> history_newest_first,
                                std::span<double> out) const {
  assert(history_newest_first.size() >= static_cast<size_t>(options_.history));
  assert(out.size() == static_cast<size_t>(input_dim()));
  FillInputRow(history_newest_first, options_.history, num_dofs_, options_.translation_weight, out);
}

}  // namespace posecast::synth
