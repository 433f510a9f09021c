#include "posecast/agent/boresight.h"

#include <cmath>

namespace posecast::agent {
namespace {
// Below this |(w, y)| the twist is undefined (a half turn about a horizontal axis).
constexpr double kDegenerateTwist = 1e-9;
}  // namespace

Eigen::Quaterniond TwistAboutY(const Eigen::Quaterniond& q) {
  const double norm = std::hypot(q.w(), q.y());
  if (norm < kDegenerateTwist) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(q.w() / norm, 0.0, q.y() / norm, 0.0);
}

bool Boresight::Capture(const TrackedFrame& frame) {
  const SiteReading& ref = frame.site(options_.reference);
  if (options_.heading && !ref.orientation_valid) return false;
  if (options_.position && !ref.position_valid) return false;
  heading_ =
      options_.heading ? TwistAboutY(ref.orientation.normalized()) : Eigen::Quaterniond::Identity();
  inverse_heading_ = heading_.conjugate();
  origin_m_ = options_.position ? Eigen::Vector3d(ref.position_m.x(), 0.0, ref.position_m.z())
                                : Eigen::Vector3d::Zero();
  active_ = true;
  return true;
}

void Boresight::Apply(TrackedFrame* frame) const {
  if (!active_) return;
  for (SiteReading& s : frame->sites) {
    s.position_m = inverse_heading_ * (s.position_m - origin_m_);
    s.orientation = inverse_heading_ * s.orientation;
  }
}

}  // namespace posecast::agent
