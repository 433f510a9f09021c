#include "posecast/core/resample.h"

#include <array>
#include <cmath>
#include <limits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

// Relative slack for treating a rate ratio or a sample time as an exact integer.
constexpr double kIntegerSlack = 1e-9;

// Interpolated angle along the shorter way round, continuous with `a0`.
double LerpAngle(double a0, double a1, double alpha) {
  return a0 + alpha * AngleDifference(a1, a0);
}

// Rotation DOFs of a joint interpolated between two source frames (see docs/database-format.md
// "Resampling" for why fewer than three DOFs are treated specially).
void InterpolateJointRotation(const Skeleton& skeleton, int j, std::span<const double> f0,
                              std::span<const double> f1, double alpha, std::span<double> out) {
  const std::array<int, 3>& slots = skeleton.rotation_dofs(j);
  int present = 0;
  for (int index : slots) present += index >= 0 ? 1 : 0;
  if (present == 0) return;

  Eigen::Vector3d a0 = Eigen::Vector3d::Zero();
  Eigen::Vector3d a1 = Eigen::Vector3d::Zero();
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();
  for (int s = 0; s < 3; ++s) {
    if (slots[s] < 0) continue;
    a0[s] = f0[slots[s]];
    a1[s] = f1[slots[s]];
    reference[s] = LerpAngle(a0[s], a1[s], alpha);
  }
  if (present == 1) {
    // A slerp would be the same rotation; the direct form keeps the value continuous.
    for (int s = 0; s < 3; ++s) {
      if (slots[s] >= 0) out[slots[s]] = reference[s];
    }
    return;
  }

  const EulerOrder order = skeleton.joint(j).rotation_order;
  const Eigen::Quaterniond q0 = EulerToQuaternion(order, a0);
  const Eigen::Quaterniond q1 = EulerToQuaternion(order, a1);
  const Eigen::Quaterniond q = q0.slerp(alpha, q1);  // Eigen takes the shorter arc

  if (present == 3) {
    const Eigen::Vector3d angles = QuaternionToEulerNear(order, q, reference);
    for (int s = 0; s < 3; ++s) out[slots[s]] = angles[s];
    return;
  }

  // Two DOFs: R = R_outer(u) * R_inner(v). The slerped rotation generally leaves that
  // two-parameter family, so project it: find the reachable rotation nearest to it (geodesic
  // distance), by Gauss-Newton from the per-angle interpolation. The world-frame Jacobian of R
  // with respect to (u, v) has the orthonormal columns a_outer and R_outer(u) * a_inner, so each
  // step is two dot products. Exact whenever the slerped rotation is reachable.
  const std::array<Axis, 3> axes = EulerAxes(order);
  int outer = -1;
  int inner = -1;
  for (int s = 0; s < 3; ++s) {
    if (slots[s] < 0) continue;
    (outer < 0 ? outer : inner) = s;
  }
  const Eigen::Vector3d outer_axis = Eigen::Vector3d::Unit(static_cast<int>(axes[outer]));
  const Eigen::Vector3d inner_axis = Eigen::Vector3d::Unit(static_cast<int>(axes[inner]));
  double u = reference[outer];
  double v = reference[inner];
  double best_u = u;
  double best_v = v;
  double best_error = std::numeric_limits<double>::infinity();
  for (int iteration = 0; iteration < 5; ++iteration) {
    const Eigen::Quaterniond outer_q = AxisRotation(axes[outer], u);
    const Eigen::Quaterniond reached = outer_q * AxisRotation(axes[inner], v);
    const Eigen::AngleAxisd error(reached * q.conjugate());  // angle in [0, pi]
    const Eigen::Vector3d e = error.angle() * error.axis();
    // Keeps the best iterate, so the result is never worse than the per-angle interpolation.
    if (error.angle() >= best_error) break;
    best_error = error.angle();
    best_u = u;
    best_v = v;
    if (best_error < 1e-15) break;
    u -= outer_axis.dot(e);
    v -= (outer_q * inner_axis).dot(e);
  }
  u = best_u;
  v = best_v;
  out[slots[outer]] = u;
  out[slots[inner]] = v;
}

}  // namespace

absl::StatusOr<Motion> Resample(const Motion& motion, double target_fps) {
  if (!std::isfinite(motion.fps) || motion.fps <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("resample '", motion.name, "': frame rate ",
                                                   motion.fps, " is not positive and finite"));
  }
  if (!std::isfinite(target_fps) || target_fps <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("resample '", motion.name,
                                                   "': target frame rate ", target_fps,
                                                   " is not positive and finite"));
  }
  const int n = motion.num_frames();
  const int num_dofs = motion.num_dofs();
  if (n == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("resample '", motion.name, "': the motion has no frames"));
  }

  Motion out;
  out.name = motion.name;
  out.skeleton = motion.skeleton;
  out.fps = target_fps;

  const double ratio = motion.fps / target_fps;
  const double step = std::round(ratio);
  if (step >= 1.0 && std::abs(ratio - step) <= kIntegerSlack * ratio) {
    // Integer ratio: plain decimation keeps the recorded samples untouched.
    const int stride = static_cast<int>(step);
    out.poses.reserve(static_cast<size_t>((n + stride - 1) / stride) * num_dofs);
    for (int f = 0; f < n; f += stride) {
      const std::span<const double> frame = motion.frame(f);
      out.poses.insert(out.poses.end(), frame.begin(), frame.end());
    }
    return out;
  }

  const double duration_s = (n - 1) / motion.fps;
  const int m = static_cast<int>(std::floor(duration_s * target_fps + kIntegerSlack)) + 1;
  out.poses.assign(static_cast<size_t>(m) * num_dofs, 0.0);
  const Skeleton& skeleton = motion.skeleton;
  for (int k = 0; k < m; ++k) {
    const double source = k * motion.fps / target_fps;
    double whole = std::floor(source);
    double alpha = source - whole;
    if (alpha > 1.0 - kIntegerSlack) {
      whole += 1.0;
      alpha = 0.0;
    } else if (alpha < kIntegerSlack) {
      alpha = 0.0;
    }
    int i0 = static_cast<int>(whole);
    if (i0 >= n - 1) {
      i0 = n - 1;
      alpha = 0.0;
    }
    std::span<double> dst = out.mutable_frame(k);
    const std::span<const double> f0 = motion.frame(i0);
    if (alpha == 0.0) {
      std::copy(f0.begin(), f0.end(), dst.begin());
      continue;
    }
    InterpolatePose(skeleton, f0, motion.frame(i0 + 1), alpha, dst);
  }
  return out;
}

void InterpolatePose(const Skeleton& skeleton, std::span<const double> f0,
                     std::span<const double> f1, double alpha, std::span<double> out) {
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    if (!IsRotation(skeleton.dofs()[d].type)) out[d] = f0[d] + alpha * (f1[d] - f0[d]);
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    InterpolateJointRotation(skeleton, j, f0, f1, alpha, out);
  }
}

}  // namespace posecast
