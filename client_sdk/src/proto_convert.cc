#include "proto_convert.h"

#include <utility>
#include <vector>

#include "posecast/core/str_cat.h"

namespace posecast::client::internal {
namespace pb = posecast::v1;

absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& what) {
  if (status.ok()) return absl::OkStatus();
  // grpc::StatusCode and absl::StatusCode share the canonical numbering.
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      StrCat(what, ": ", status.error_message()));
}

namespace {

Eigen::Vector3d FromVec3(const pb::Vec3& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Quaterniond FromQuat(const pb::Quat& q) {
  // An unset message reads as all zeros: treat it as identity rather than a degenerate rotation.
  if (q.w() == 0 && q.x() == 0 && q.y() == 0 && q.z() == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
}
void ToVec3(const Eigen::Vector3d& v, pb::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}
void ToQuat(const Eigen::Quaterniond& q, pb::Quat* out) {
  out->set_w(q.w());
  out->set_x(q.x());
  out->set_y(q.y());
  out->set_z(q.z());
}

}  // namespace

RigidTransform TransformFromProto(const pb::Transform& t) {
  return RigidTransform{FromQuat(t.rotation()), FromVec3(t.translation_m())};
}

namespace {

std::vector<SiteAttachment> SensorSitesFromProto(const pb::SensorLayout& layout) {
  std::vector<SiteAttachment> sites;
  sites.reserve(layout.sites_size());
  for (const pb::SiteAttachment& site : layout.sites()) {
    sites.push_back(SiteAttachment{site.joint(), TransformFromProto(site.offset())});
  }
  return sites;
}

}  // namespace

CalibrationOutcome CalibrationOutcomeFromProto(const pb::CalibrationResult& r) {
  CalibrationOutcome out;
  out.applied = r.applied();
  out.converged = r.converged();
  out.iterations = r.iterations();
  out.message = r.message();
  for (const pb::BoneLength& b : r.bone_lengths()) {
    out.bone_lengths.push_back({b.joint(), b.length_m(), b.sd_m(), b.observed(), b.model_mean_m(),
                                FromVec3(b.direction()), FromVec3(b.model_direction()),
                                b.direction_change_deg(), b.direction_sd_deg()});
  }
  out.directions_calibrated = r.directions_calibrated();
  out.sensor_sites = SensorSitesFromProto(r.sensor_layout());
  for (const pb::SensorOffsetUncertainty& u : r.sensor_uncertainties()) {
    out.translation_sd_m.push_back(FromVec3(u.translation_sd_m()));
    out.rotation_sd_rad.push_back(u.rotation_sd_rad());
  }
  out.rms_position_error_m = r.rms_position_error_m();
  out.rms_orientation_error_rad = r.rms_orientation_error_rad();
  out.warnings.assign(r.warnings().begin(), r.warnings().end());
  return out;
}

absl::StatusOr<ActorSkeleton> SkeletonFromProto(const pb::SkeletonInfo& info) {
  const std::string where = StrCat("skeleton '", info.name(), "'");
  RawSkeleton raw;
  raw.name = info.name();
  raw.joints.resize(info.joints_size());
  for (int j = 0; j < info.joints_size(); ++j) {
    const pb::Joint& pj = info.joints(j);
    RawJoint& joint = raw.joints[j];
    joint.name = pj.name();
    joint.parent = pj.parent();
    joint.offset_m = FromVec3(pj.offset_m());
    joint.pre_rotation = FromQuat(pj.pre_rotation());
    const int order = static_cast<int>(pj.rotation_order());
    if (order < 1 || order > 6) {
      return absl::InvalidArgumentError(
          StrCat(where, ": joint ", j, " '", pj.name(), "': expected an Euler order, got ", order));
    }
    // posecast.v1.EulerOrder lists the orders in the same sequence as posecast::EulerOrder.
    joint.rotation_order = static_cast<EulerOrder>(order - 1);
  }
  for (int d = 0; d < info.dofs_size(); ++d) {
    const pb::Dof& pd = info.dofs(d);
    const int type = static_cast<int>(pd.type());
    if (type < 1 || type > 6) {
      return absl::InvalidArgumentError(
          StrCat(where, ": dof ", d, " '", pd.name(), "': expected a DOF type, got ", type));
    }
    if (pd.joint() < 0 || pd.joint() >= info.joints_size()) {
      return absl::InvalidArgumentError(StrCat(where, ": dof ", d, " '", pd.name(),
                                               "': joint index ", pd.joint(), " out of range"));
    }
    RawDof dof;
    dof.type = static_cast<DofType>(type - 1);
    dof.limit_min = pd.limit_min();
    dof.limit_max = pd.limit_max();
    raw.joints[pd.joint()].dofs.push_back(dof);
  }
  for (const pb::EndSite& pe : info.end_sites()) {
    raw.end_sites.push_back(RawEndSite{pe.name(), pe.parent(), FromVec3(pe.offset_m())});
  }
  absl::StatusOr<Skeleton> skeleton = BuildSkeleton(std::move(raw));
  if (!skeleton.ok()) {
    return absl::InvalidArgumentError(StrCat(where, ": ", skeleton.status().message()));
  }
  // BuildSkeleton reorders depth-first; the wire is already depth-first, and the pose layout
  // only lines up with PoseFrame.dof_values when nothing moved.
  for (int j = 0; j < skeleton->num_joints(); ++j) {
    if (skeleton->joint_name(j) != info.joints(j).name()) {
      return absl::InvalidArgumentError(StrCat(where, ": joints are not in depth-first order (",
                                               info.joints(j).name(), " at ", j, ")"));
    }
  }
  if (skeleton->num_dofs() != info.dofs_size()) {
    return absl::InvalidArgumentError(
        StrCat(where, ": ", info.dofs_size(), " DOFs listed, ", skeleton->num_dofs(), " built"));
  }
  for (int d = 0; d < info.dofs_size(); ++d) {
    if (skeleton->dof_names()[d] != info.dofs(d).name() && !info.dofs(d).name().empty()) {
      return absl::InvalidArgumentError(StrCat(where, ": dof ", d, " is '", info.dofs(d).name(),
                                               "', expected '", skeleton->dof_names()[d],
                                               "' (DOFs must be grouped by joint)"));
    }
  }
  ActorSkeleton out{info.actor(), *std::move(skeleton), {}, {}, info.calibration().calibrated()};
  if (info.rest_pose_size() == out.skeleton.num_dofs()) {
    out.rest_pose.assign(info.rest_pose().begin(), info.rest_pose().end());
  } else {
    out.rest_pose = out.skeleton.RestPose();
  }
  out.sensor_sites = SensorSitesFromProto(info.sensor_layout());
  return out;
}

ActorInfo ActorInfoFromProto(const pb::ActorInfo& info) {
  ActorInfo out;
  out.name = info.name();
  out.publishers = info.publishers();
  out.subscribers = info.subscribers();
  out.frames_received = info.frames_received();
  out.frames_rejected = info.frames_rejected();
  out.frames_dropped = info.frames_dropped();
  out.frames_synthesized = info.frames_synthesized();
  out.last_sequence = info.last_sequence();
  out.last_frame_ns = info.last_frame_ns();
  out.created_ns = info.created_ns();
  out.calibrated = info.calibrated();
  out.recording_take = info.recording_take();
  out.skeleton_name = info.skeleton_name();
  out.num_dofs = info.num_dofs();
  return out;
}

void PoseFromProto(const pb::PoseFrame& frame, int64_t client_received_ns, Pose* out) {
  out->actor = frame.actor();
  out->sequence = frame.sequence();
  out->dof_values.assign(frame.dof_values().begin(), frame.dof_values().end());
  out->root = TransformFromProto(frame.root());
  out->global_joints_from_server = frame.global_transforms_size() > 0;
  out->global_joints.resize(frame.global_transforms_size());
  for (int j = 0; j < frame.global_transforms_size(); ++j) {
    out->global_joints[j] = TransformFromProto(frame.global_transforms(j));
  }
  const pb::PoseStatus& s = frame.status();
  out->status.sites_valid = s.sites_valid();
  out->status.sites_missing = s.sites_missing();
  out->status.site_missing.fill(false);
  for (int site : s.missing_sites()) {
    if (site >= 1 && site <= kNumSensorSites) out->status.site_missing[site - 1] = true;
  }
  out->sensors.resize(frame.sensors_size());
  for (int i = 0; i < frame.sensors_size(); ++i) {
    const pb::SiteReading& in = frame.sensors(i);
    SiteReading& r = out->sensors[i];
    r.position_valid = in.position_valid();
    r.orientation_valid = in.orientation_valid();
    r.position_m = {in.position_m().x(), in.position_m().y(), in.position_m().z()};
    r.orientation = FromQuat(in.orientation());
  }
  out->status.prior_only = s.prior_only();
  out->status.cold_start = s.cold_start();
  out->status.restarted = s.restarted();
  out->status.solver_iterations = s.solver().iterations();
  out->status.solver_final_cost = s.solver().final_cost();
  out->status.solver_converged = s.solver().converged();
  out->status.position_error_m = s.position_error_m();
  out->status.synth_total_s = s.synth_total_s();
  const pb::StageTimestamps& t = frame.timestamps();
  out->times.capture_ns = t.capture_ns();
  out->times.received_ns = t.received_ns();
  out->times.dequeued_ns = t.dequeued_ns();
  out->times.solved_ns = t.solved_ns();
  out->times.sent_ns = t.sent_ns();
  out->times.client_received_ns = client_received_ns;
  out->missed = frame.missed();
  out->delivered_total = frame.delivered_total();
  out->missed_total = frame.missed_total();
  const int64_t capture = t.capture_ns() != 0 ? t.capture_ns() : t.received_ns();
  out->latency_s = capture != 0 ? static_cast<double>(client_received_ns - capture) * 1e-9 : 0.0;
}

void SensorFrameToProto(const SensorFrame& frame, const std::string& actor, uint64_t sequence,
                        int64_t t_capture_ns, pb::SensorFrame* out) {
  out->set_actor(actor);
  out->set_sequence(sequence);
  out->set_t_capture_ns(t_capture_ns);
  if (out->sites_size() != kNumSensorSites) {
    out->clear_sites();
    for (int s = 0; s < kNumSensorSites; ++s) out->add_sites();
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& in = frame.sites[s];
    pb::SiteReading* site = out->mutable_sites(s);
    ToVec3(in.position_m, site->mutable_position_m());
    ToQuat(in.orientation, site->mutable_orientation());
    site->set_position_valid(in.position_valid);
    site->set_orientation_valid(in.orientation_valid);
    site->set_status(in.position_valid || in.orientation_valid ? pb::TRACKER_STATUS_OK
                                                               : pb::TRACKER_STATUS_NOT_TRACKING);
  }
}

}  // namespace posecast::client::internal
