// Filling wire messages (posecast.v1) from the engine's Eigen types; private to the service.
#ifndef POSECAST_SERVER_SRC_PROTO_FILL_H_
#define POSECAST_SERVER_SRC_PROTO_FILL_H_

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "posecast/core/forward_kinematics.h"
#include "posecast/server/actor.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

inline void SetVec3(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

inline void SetQuat(const Eigen::Quaterniond& q, v1::Quat* out) {
  out->set_w(q.w());
  out->set_x(q.x());
  out->set_y(q.y());
  out->set_z(q.z());
}

inline void SetTransform(const RigidTransform& t, v1::Transform* out) {
  SetQuat(t.rotation, out->mutable_rotation());
  SetVec3(t.translation_m, out->mutable_translation_m());
}

// An actor's calibration state (body null: uncalibrated).
inline void SetCalibrationState(const ActorBody* body, v1::CalibrationState* out) {
  out->set_calibrated(body != nullptr);
  if (body == nullptr) return;
  out->set_calibrated_ns(body->calibrated_ns);
  out->set_rms_position_error_m(body->rms_position_error_m);
  out->set_rms_orientation_error_rad(body->rms_orientation_error_rad);
}

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_PROTO_FILL_H_
