#include "posecast/core/sensor_model.h"

#include <cmath>
#include <utility>

#include "absl/status/status.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

constexpr std::array<std::string_view, kNumSensorSites> kSiteNames = {
    "head", "torso", "left_hand", "right_hand", "left_ankle", "right_ankle"};

// Same tolerance as BuildSkeleton uses for pre-rotations.
constexpr double kUnitQuaternionTol = 1e-6;

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }
bool Finite(const Eigen::Quaterniond& q) { return q.coeffs().allFinite(); }

// The bone of joint j as a vector in j's own frame, i.e. where the bone's tip sits. An ASF
// reader gives a leaf bone an end site "<bone>_end" at its tip and puts every child of an inner
// bone at the tip, so the end site (when named so) or else the first child's offset is the bone;
// any other end site on j is a last resort for hand-made skeletons (BVH "End Site").
std::optional<Eigen::Vector3d> BoneVector(const Skeleton& skeleton, int j) {
  const std::string end_name = StrCat(skeleton.joint_name(j), "_end");
  if (const std::optional<int> e = skeleton.FindEndSite(end_name); e.has_value()) {
    if (skeleton.end_site(*e).parent == j) return skeleton.end_site(*e).offset_m;
  }
  const std::span<const int> children = skeleton.children(j);
  if (!children.empty()) return skeleton.joint(children.front()).offset_m;
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    if (skeleton.end_site(e).parent == j) return skeleton.end_site(e).offset_m;
  }
  return std::nullopt;
}

bool JacobiansSized(const SiteJacobians& jacobians, int num_dofs) {
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (jacobians.position[s].cols() != num_dofs || jacobians.angular[s].cols() != num_dofs) {
      return false;
    }
  }
  return true;
}

bool Compatible(const Skeleton& skeleton, const SensorLayout& layout, std::span<const double> pose,
                const SensorModelWorkspace* workspace, const SensorFrame* out) {
  return workspace != nullptr && out != nullptr &&
         static_cast<int>(pose.size()) == skeleton.num_dofs() &&
         layout.num_joints() == skeleton.num_joints() && layout.num_dofs() == skeleton.num_dofs() &&
         static_cast<int>(workspace->global.joints.size()) == skeleton.num_joints() &&
         static_cast<int>(workspace->global.end_sites_m.size()) == skeleton.num_end_sites();
}

void FillSites(const SensorLayout& layout, const GlobalPose& global, SensorFrame* out) {
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SensorSite site = kAllSensorSites[s];
    const RigidTransform sensor = global.joints[layout.joint(site)] * layout.site(site).offset;
    SiteReading& reading = out->sites[s];
    reading.position_m = sensor.translation_m;
    reading.orientation = sensor.rotation.normalized();
    reading.position_valid = true;
    reading.orientation_valid = true;
  }
}

}  // namespace

std::string_view SensorSiteName(SensorSite site) { return kSiteNames[static_cast<int>(site)]; }

std::optional<SensorSite> ParseSensorSite(std::string_view name) {
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (kSiteNames[s] == name) return kAllSensorSites[s];
  }
  return std::nullopt;
}

absl::StatusOr<SensorLayout> SensorLayout::Create(
    const Skeleton& skeleton, std::array<SiteAttachment, kNumSensorSites> sites) {
  SensorLayout layout;
  for (int s = 0; s < kNumSensorSites; ++s) {
    SiteAttachment& site = sites[s];
    const std::string prefix = StrCat("sensor site '", kSiteNames[s], "': ");
    const std::optional<int> joint = skeleton.FindJoint(site.joint_name);
    if (!joint.has_value()) {
      return absl::InvalidArgumentError(StrCat(prefix, "joint '", site.joint_name,
                                               "' is not in skeleton '", skeleton.name(), "'"));
    }
    if (!Finite(site.offset.translation_m) || !Finite(site.offset.rotation)) {
      return absl::InvalidArgumentError(StrCat(prefix, "offset is not finite"));
    }
    const double norm2 = site.offset.rotation.squaredNorm();
    if (std::abs(norm2 - 1.0) > kUnitQuaternionTol) {
      return absl::InvalidArgumentError(
          StrCat(prefix, "offset rotation is not a unit quaternion (norm ", std::sqrt(norm2), ")"));
    }
    // Remove the tolerated drift so predicted orientations are unit to rounding.
    site.offset.rotation.normalize();
    layout.joints_[s] = *joint;
  }
  layout.sites_ = std::move(sites);
  layout.num_joints_ = skeleton.num_joints();
  layout.num_dofs_ = skeleton.num_dofs();
  return layout;
}

// Default placements, chosen to sit where an IS-900 station is strapped on a real actor and to
// depend only on the CMU joint names and bone vectors (so they scale with the bone lengths):
//  * head: "head" joint, half-way along the head bone — the station rides on a cap, roughly at
//    the skull's centre rather than at the neck (the head joint's origin) or the crown (its tip).
//  * torso: "thorax" joint, half-way along the thorax bone — the middle of the chest, where a
//    harness carries the station; the thorax origin alone would sit at the lower ribs.
//  * hands: "lhand"/"rhand", at the midpoint of the hand bone — the back of the hand / palm,
//    where a hand-held or strapped station is; the wrist origin would not see hand rotation.
//  * ankles: "ltibia"/"rtibia" at the tibia's tip (the ankle joint, the lfoot/rfoot offset) —
//    an ankle strap moves with the shin, not with the foot's own flexion.
// Every site keeps the joint's orientation (identity rotation offset); calibration estimates the
// real offsets per actor.
absl::StatusOr<SensorLayout> SensorLayout::DefaultFor(const Skeleton& skeleton) {
  struct Placement {
    const char* joint;
    double bone_fraction;  // sensor position = fraction · bone vector, in the joint frame
  };
  static constexpr std::array<Placement, kNumSensorSites> kPlacements = {{
      {"head", 0.5},
      {"thorax", 0.5},
      {"lhand", 0.5},
      {"rhand", 0.5},
      {"ltibia", 1.0},
      {"rtibia", 1.0},
  }};
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const Placement& placement = kPlacements[s];
    const std::optional<int> joint = skeleton.FindJoint(placement.joint);
    if (!joint.has_value()) {
      return absl::InvalidArgumentError(StrCat("sensor site '", kSiteNames[s], "': skeleton '",
                                               skeleton.name(), "' has no joint '", placement.joint,
                                               "' (the default layout needs CMU joint names)"));
    }
    const std::optional<Eigen::Vector3d> bone = BoneVector(skeleton, *joint);
    if (!bone.has_value()) {
      return absl::InvalidArgumentError(StrCat("sensor site '", kSiteNames[s], "': joint '",
                                               placement.joint, "' in skeleton '", skeleton.name(),
                                               "' has no child joint or end site giving its bone"));
    }
    sites[s].joint_name = placement.joint;
    sites[s].offset.translation_m = placement.bone_fraction * *bone;
  }
  return Create(skeleton, std::move(sites));
}

SiteJacobians::SiteJacobians(int num_dofs) {
  for (int s = 0; s < kNumSensorSites; ++s) {
    position[s].setZero(3, num_dofs);
    angular[s].setZero(3, num_dofs);
  }
}

SensorModelWorkspace::SensorModelWorkspace(const Skeleton& skeleton)
    : global(skeleton),
      dof_axis_world(skeleton.num_dofs(), Eigen::Vector3d::Zero()),
      dof_origin_world(skeleton.num_dofs(), Eigen::Vector3d::Zero()) {}

ReadingProblem AcceptSiteReading(bool tracking, bool position_valid,
                                 const Eigen::Vector3d& position_m, bool orientation_valid,
                                 const Eigen::Quaterniond& orientation, SiteReading* out) {
  out->position_valid = tracking && position_valid;
  out->orientation_valid = tracking && orientation_valid;
  out->position_m = Eigen::Vector3d::Zero();
  out->orientation = Eigen::Quaterniond::Identity();
  if (out->position_valid) {
    if (!position_m.allFinite()) return ReadingProblem::kNonFinitePosition;
    out->position_m = position_m;
  }
  if (out->orientation_valid) {
    if (!orientation.coeffs().allFinite()) return ReadingProblem::kNonFiniteOrientation;
    if (std::abs(orientation.norm() - 1.0) > kUnitQuaternionTolerance) {
      return ReadingProblem::kNonUnitQuaternion;
    }
    out->orientation = orientation.normalized();
  }
  return ReadingProblem::kNone;
}

std::string DescribeReadingProblem(int site, ReadingProblem problem,
                                   const Eigen::Quaterniond& orientation) {
  const std::string prefix =
      StrCat("site ", site, " (", SensorSiteName(static_cast<SensorSite>(site)), "): ");
  switch (problem) {
    case ReadingProblem::kNone:
      return prefix + "ok";
    case ReadingProblem::kNonFinitePosition:
      return prefix + "position is not finite";
    case ReadingProblem::kNonFiniteOrientation:
      return prefix + "orientation is not finite";
    case ReadingProblem::kNonUnitQuaternion:
      return StrCat(prefix, "orientation |q| = ", orientation.norm(), ", expected 1 within ",
                    kUnitQuaternionTolerance);
  }
  return prefix;
}

bool PredictSites(const Skeleton& skeleton, const SensorLayout& layout,
                  std::span<const double> pose, SensorModelWorkspace* workspace, SensorFrame* out) {
  if (!Compatible(skeleton, layout, pose, workspace, out)) return false;
  if (!ForwardKinematics(skeleton, pose, &workspace->global)) return false;
  FillSites(layout, workspace->global, out);
  return true;
}

bool PredictSitesWithJacobians(const Skeleton& skeleton, const SensorLayout& layout,
                               std::span<const double> pose, SensorModelWorkspace* workspace,
                               SensorFrame* out, SiteJacobians* jacobians) {
  const int num_dofs = skeleton.num_dofs();
  if (!Compatible(skeleton, layout, pose, workspace, out) || jacobians == nullptr ||
      static_cast<int>(workspace->dof_axis_world.size()) != num_dofs ||
      static_cast<int>(workspace->dof_origin_world.size()) != num_dofs ||
      !JacobiansSized(*jacobians, num_dofs)) {
    return false;
  }
  // FK that also records, for every DOF, the world axis it moves along/about and the point it
  // rotates about. The rotation is built slot by slot (R_parent·pre·R_slot0·R_slot1·R_slot2) so
  // each slot's axis is read off the partial product before that slot's own rotation.
  GlobalPose& global = workspace->global;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RawJoint& joint = skeleton.joint(j);
    const int p = skeleton.parent(j);
    const Eigen::Quaterniond parent_rotation =
        p < 0 ? Eigen::Quaterniond::Identity() : global.joints[p].rotation;
    const Eigen::Vector3d parent_origin =
        p < 0 ? Eigen::Vector3d::Zero() : global.joints[p].translation_m;

    Eigen::Vector3d local_translation = joint.offset_m;
    const std::array<int, 3>& translation = skeleton.translation_dofs(j);
    for (int a = 0; a < 3; ++a) {
      if (translation[a] >= 0) local_translation[a] = pose[translation[a]];
    }
    const Eigen::Vector3d origin = parent_rotation * local_translation + parent_origin;
    for (int a = 0; a < 3; ++a) {
      const int d = translation[a];
      if (d < 0) continue;
      workspace->dof_axis_world[d] = parent_rotation * Eigen::Vector3d::Unit(a);
      workspace->dof_origin_world[d] = origin;
    }

    Eigen::Quaterniond rotation = parent_rotation * joint.pre_rotation;
    const std::array<int, 3>& slots = skeleton.rotation_dofs(j);
    const std::array<Axis, 3> axes = EulerAxes(joint.rotation_order);
    for (int k = 0; k < 3; ++k) {
      const int d = slots[k];
      if (d < 0) continue;  // a slot without a DOF has angle 0: identity
      const int axis = static_cast<int>(axes[k]);
      workspace->dof_axis_world[d] = rotation * Eigen::Vector3d::Unit(axis);
      workspace->dof_origin_world[d] = origin;
      rotation = rotation * AxisRotation(axes[k], pose[d]);
    }
    global.joints[j].rotation = rotation;
    global.joints[j].translation_m = origin;
  }
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    const RawEndSite& site = skeleton.end_site(e);
    global.end_sites_m[e] = global.joints[site.parent] * site.offset_m;
  }
  FillSites(layout, global, out);

  const std::span<const Dof> dofs = skeleton.dofs();
  for (int s = 0; s < kNumSensorSites; ++s) {
    Eigen::Matrix<double, 3, Eigen::Dynamic>& position = jacobians->position[s];
    Eigen::Matrix<double, 3, Eigen::Dynamic>& angular = jacobians->angular[s];
    position.setZero();
    angular.setZero();
    const Eigen::Vector3d& site_m = out->sites[s].position_m;
    // Only the site's ancestors (and its own joint) move it.
    for (int a = layout.joint(kAllSensorSites[s]); a >= 0; a = skeleton.parent(a)) {
      const int begin = skeleton.first_dof(a);
      const int end = begin + skeleton.dof_count(a);
      for (int d = begin; d < end; ++d) {
        const Eigen::Vector3d& axis = workspace->dof_axis_world[d];
        if (IsRotation(dofs[d].type)) {
          angular.col(d) = axis;
          position.col(d) = axis.cross(site_m - workspace->dof_origin_world[d]);
        } else {
          position.col(d) = axis;
        }
      }
    }
  }
  return true;
}

Eigen::Vector3d OrientationResidual(const Eigen::Quaterniond& measured,
                                    const Eigen::Quaterniond& predicted) {
  Eigen::Quaterniond delta = measured.conjugate() * predicted;
  // q ≡ −q: the hemisphere w ≥ 0 gives the angle in [0, π].
  if (delta.w() < 0.0) delta.coeffs() = -delta.coeffs();
  const Eigen::Vector3d v = delta.vec();
  const double s = v.norm();
  const double w = delta.w();
  // angle = 2·atan2(s, w) is accurate everywhere, including near π where w → 0 (acos of w would
  // lose precision near 0 and asin of s near π). For tiny s the ratio angle/s tends to 2/w; the
  // next term is O(s²) and below rounding for s < 1e-8.
  if (s < 1e-8) return v * (2.0 / w);
  return v * (2.0 * std::atan2(s, w) / s);
}

}  // namespace posecast
