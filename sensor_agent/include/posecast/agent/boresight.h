// Boresight ("zero"): re-express every site relative to a reference site's heading and floor
// position captured at one instant, so that the actor stands at the origin facing the server
// frame's forward direction regardless of where the tracker's frame is. Works in the server frame
// (metres, world Y up): the heading is the twist about +Y of the reference site's orientation
// (swing-twist decomposition, so it does not depend on how the sensor is strapped on), the
// position is the reference site's position with its height kept (only X and Z are zeroed).
//
//   p' = R⁻¹ (p − p0),  q' = R⁻¹ q,   R = twist_Y(q_ref),  p0 = (p_ref.x, 0, p_ref.z)
//
// The agent captures at start (--zero) and again whenever it receives SIGUSR1.
#ifndef POSECAST_AGENT_BORESIGHT_H_
#define POSECAST_AGENT_BORESIGHT_H_

#include <Eigen/Geometry>

#include "posecast/core/tracked_frame.h"

namespace posecast::agent {

struct BoresightOptions {
  SensorSite reference = SensorSite::kTorso;
  bool heading = true;   // zero the reference's heading (rotation about +Y)
  bool position = true;  // zero the reference's floor position (X, Z)
};

class Boresight {
 public:
  explicit Boresight(const BoresightOptions& options = {}) : options_(options) {}

  // Takes the reference from `frame`. False (nothing changes) when the reference site lacks a
  // valid orientation (heading) or position (position) that the options need.
  bool Capture(const TrackedFrame& frame);
  void Clear() { active_ = false; }
  bool active() const { return active_; }
  // Identity while not active. Invalid readings are transformed too (harmless, keeps them
  // consistent when they become valid).
  void Apply(TrackedFrame* frame) const;

  const Eigen::Quaterniond& heading() const { return heading_; }
  const Eigen::Vector3d& origin_m() const { return origin_m_; }

 private:
  BoresightOptions options_;
  bool active_ = false;
  Eigen::Quaterniond heading_ = Eigen::Quaterniond::Identity();
  Eigen::Quaterniond inverse_heading_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d origin_m_ = Eigen::Vector3d::Zero();
};

// The rotation about +Y contained in q (its twist), unit length; identity when q has no twist
// component (a rotation by π about a horizontal axis).
Eigen::Quaterniond TwistAboutY(const Eigen::Quaterniond& q);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_BORESIGHT_H_
