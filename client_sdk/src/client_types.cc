// The SDK's value types: names of its enums, and == for the structs that hold core types (core
// defines no == for them, so these are written out; the others are defaulted in client.h). A
// member left out here makes tests/client/wire_fields_test.cc report its proto field as
// unconverted.
#include <algorithm>

#include "posecast/client/client.h"

namespace posecast::client {

std::string_view TakeStateName(TakeState state) {
  switch (state) {
    case TakeState::kRecording:
      return "recording";
    case TakeState::kComplete:
      return "complete";
    case TakeState::kInterrupted:
      return "interrupted";
    case TakeState::kUnspecified:
      break;
  }
  return "unspecified";
}

namespace {

// Declared first: SameAll finds the overloads declared before it.
bool Same(const RawDof& a, const RawDof& b);
bool Same(const RawJoint& a, const RawJoint& b);
bool Same(const RawEndSite& a, const RawEndSite& b);

bool Same(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return a.coeffs() == b.coeffs();
}

bool Same(const RigidTransform& a, const RigidTransform& b) {
  return Same(a.rotation, b.rotation) && a.translation_m == b.translation_m;
}

bool Same(const SiteReading& a, const SiteReading& b) {
  return a.position_m == b.position_m && Same(a.orientation, b.orientation) &&
         a.position_valid == b.position_valid && a.orientation_valid == b.orientation_valid;
}

bool Same(const SiteAttachment& a, const SiteAttachment& b) {
  return a.joint_name == b.joint_name && Same(a.offset, b.offset);
}

template <typename T>
bool SameAll(const std::vector<T>& a, const std::vector<T>& b) {
  return std::equal(a.begin(), a.end(), b.begin(), b.end(),
                    [](const T& x, const T& y) { return Same(x, y); });
}

bool Same(const AsfBone& a, const AsfBone& b) {
  return a.id == b.id && a.direction == b.direction && a.length_m == b.length_m &&
         a.axis_rad == b.axis_rad && a.axis_order == b.axis_order;
}

bool Same(const RawDof& a, const RawDof& b) {
  return a.type == b.type && a.limit_min == b.limit_min && a.limit_max == b.limit_max;
}

bool Same(const RawJoint& a, const RawJoint& b) {
  return a.name == b.name && a.parent == b.parent && a.offset_m == b.offset_m &&
         Same(a.pre_rotation, b.pre_rotation) && a.rotation_order == b.rotation_order &&
         SameAll(a.dofs, b.dofs) && a.asf.has_value() == b.asf.has_value() &&
         (!a.asf.has_value() || Same(*a.asf, *b.asf));
}

bool Same(const RawEndSite& a, const RawEndSite& b) {
  return a.name == b.name && a.parent == b.parent && a.offset_m == b.offset_m;
}

// The raw description determines everything else a Skeleton holds (BuildSkeleton derives it).
bool Same(const Skeleton& a, const Skeleton& b) {
  const RawSkeleton& x = a.raw();
  const RawSkeleton& y = b.raw();
  return x.name == y.name && SameAll(x.joints, y.joints) && SameAll(x.end_sites, y.end_sites) &&
         x.units.length_to_m == y.units.length_to_m &&
         x.units.angles_in_degrees == y.units.angles_in_degrees;
}

}  // namespace

bool ActorSkeleton::operator==(const ActorSkeleton& o) const {
  return actor == o.actor && Same(skeleton, o.skeleton) && rest_pose == o.rest_pose &&
         SameAll(sensor_sites, o.sensor_sites) && calibrated == o.calibrated &&
         calibrated_ns == o.calibrated_ns && rms_position_error_m == o.rms_position_error_m &&
         rms_orientation_error_rad == o.rms_orientation_error_rad;
}

bool CalibrationOutcome::operator==(const CalibrationOutcome& o) const {
  return applied == o.applied && converged == o.converged && iterations == o.iterations &&
         message == o.message && bone_lengths == o.bone_lengths &&
         directions_calibrated == o.directions_calibrated &&
         SameAll(sensor_sites, o.sensor_sites) && translation_sd_m == o.translation_sd_m &&
         rotation_sd_rad == o.rotation_sd_rad && rms_position_error_m == o.rms_position_error_m &&
         rms_orientation_error_rad == o.rms_orientation_error_rad && warnings == o.warnings &&
         pose_residuals == o.pose_residuals && solve_s == o.solve_s;
}

bool Pose::operator==(const Pose& o) const {
  return actor == o.actor && sequence == o.sequence && dof_values == o.dof_values &&
         Same(root, o.root) && SameAll(global_joints, o.global_joints) &&
         global_joints_from_server == o.global_joints_from_server && status == o.status &&
         times == o.times && missed == o.missed && delivered_total == o.delivered_total &&
         missed_total == o.missed_total && latency_s == o.latency_s && SameAll(sensors, o.sensors);
}

}  // namespace posecast::client
