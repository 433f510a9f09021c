#include "posecast/core/compare.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/resample.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

// A point whose global position both motions define: a joint origin or an end site.
struct PointPair {
  bool is_end_site;
  int a;
  int b;
};

Eigen::Vector3d PointOf(const GlobalPose& pose, bool is_end_site, int index) {
  return is_end_site ? pose.end_sites_m[index] : pose.joints[index].translation_m;
}

}  // namespace

absl::StatusOr<MotionComparison> CompareMotions(const Motion& a, const Motion& b) {
  const std::string what = absl::StrCat("compare '", a.name, "' with '", b.name, "': ");
  if (a.num_frames() == 0 || b.num_frames() == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, "'", a.num_frames() == 0 ? a.name : b.name, "' has no frames"));
  }
  const Skeleton& sa = a.skeleton;
  const Skeleton& sb = b.skeleton;

  MotionComparison result;
  std::vector<PointPair> points;
  for (int j = 0; j < sa.num_joints(); ++j) {
    if (const std::optional<int> k = sb.FindJoint(sa.joint_name(j))) {
      points.push_back({false, j, *k});
      result.matched_points.push_back(sa.joint_name(j));
    }
  }
  if (points.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, "the skeletons share no joint name"));
  }
  for (int e = 0; e < sa.num_end_sites(); ++e) {
    if (const std::optional<int> k = sb.FindEndSite(sa.end_site(e).name)) {
      points.push_back({true, e, *k});
      result.matched_points.push_back(sa.end_site(e).name);
    }
  }
  std::vector<std::pair<int, int>> dofs;  // (index in a, index in b)
  for (int d = 0; d < sa.num_dofs(); ++d) {
    if (!IsRotation(sa.dofs()[d].type)) continue;
    const std::optional<int> k = sb.FindDof(sa.dof_names()[d]);
    if (k && IsRotation(sb.dofs()[*k].type)) {
      dofs.push_back({d, *k});
      result.dof_errors.push_back({sa.dof_names()[d], 0.0, 0.0});
    }
  }

  // Same rates compare frame by frame; only a real difference is worth an interpolation.
  std::optional<Motion> resampled;
  if (std::abs(a.fps - b.fps) > 1e-9 * std::max(std::abs(a.fps), std::abs(b.fps))) {
    absl::StatusOr<Motion> r = Resample(b, a.fps);
    if (!r.ok()) return absl::InvalidArgumentError(absl::StrCat(what, r.status().message()));
    resampled = *std::move(r);
  }
  const Motion& bb = resampled ? *resampled : b;

  const int frames = std::min(a.num_frames(), bb.num_frames());
  result.frames_compared = frames;
  result.per_frame_position_mm.reserve(frames);
  GlobalPose pose_a(sa);
  GlobalPose pose_b(sb);
  double position_sum_mm = 0.0;
  for (int f = 0; f < frames; ++f) {
    const std::span<const double> fa = a.frame(f);
    const std::span<const double> fb = bb.frame(f);
    ForwardKinematics(sa, fa, &pose_a);
    ForwardKinematics(sb, fb, &pose_b);
    double sum_mm = 0.0;
    for (const PointPair& p : points) {
      const Eigen::Vector3d pa = PointOf(pose_a, p.is_end_site, p.a);
      const Eigen::Vector3d pb = PointOf(pose_b, p.is_end_site, p.b);
      sum_mm += 1000.0 * (pa - pb).norm();
    }
    const double frame_mm = sum_mm / static_cast<double>(points.size());
    result.per_frame_position_mm.push_back(frame_mm);
    position_sum_mm += frame_mm;
    result.max_position_mm = std::max(result.max_position_mm, frame_mm);
    for (size_t i = 0; i < dofs.size(); ++i) {
      const double error_deg =
          std::abs(RadToDeg(AngleDifference(fa[dofs[i].first], fb[dofs[i].second])));
      result.dof_errors[i].mean_abs_deg += error_deg;
      result.dof_errors[i].max_abs_deg = std::max(result.dof_errors[i].max_abs_deg, error_deg);
    }
  }
  result.mean_position_mm = position_sum_mm / frames;
  double angle_sum = 0.0;
  for (DofError& e : result.dof_errors) {
    e.mean_abs_deg /= frames;
    angle_sum += e.mean_abs_deg;
  }
  result.mean_angle_deg =
      result.dof_errors.empty() ? 0.0 : angle_sum / static_cast<double>(result.dof_errors.size());
  return result;
}

}  // namespace posecast
