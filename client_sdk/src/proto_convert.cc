#include "proto_convert.h"

#include <utility>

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

void FromProto(const pb::Transform& t, RigidTransform* out) {
  out->rotation = FromQuat(t.rotation());
  out->translation_m = FromVec3(t.translation_m());
}

void FromProto(const pb::SiteAttachment& site, SiteAttachment* out) {
  out->joint_name = site.joint();
  FromProto(site.offset(), &out->offset);
}

void FromProto(const pb::SensorLayout& layout, std::vector<SiteAttachment>* out) {
  out->resize(layout.sites_size());
  for (int s = 0; s < layout.sites_size(); ++s) FromProto(layout.sites(s), &(*out)[s]);
}

void FromProto(const pb::ActorInfo& info, ActorInfo* out) {
  out->name = info.name();
  out->publishers = info.publishers();
  out->subscribers = info.subscribers();
  out->frames_received = info.frames_received();
  out->frames_rejected = info.frames_rejected();
  out->frames_dropped = info.frames_dropped();
  out->frames_synthesized = info.frames_synthesized();
  out->last_sequence = info.last_sequence();
  out->last_frame_ns = info.last_frame_ns();
  out->created_ns = info.created_ns();
  out->calibrated = info.calibrated();
  out->skeleton_name = info.skeleton_name();
  out->num_dofs = info.num_dofs();
  out->recording_take = info.recording_take();
}

void FromProto(const pb::ListActorsResponse& response, std::vector<ActorInfo>* out) {
  out->resize(response.actors_size());
  for (int a = 0; a < response.actors_size(); ++a) FromProto(response.actors(a), &(*out)[a]);
}

void FromProto(const pb::DeleteActorResponse& response, DeletedActor* out) {
  out->was_calibrated = response.was_calibrated();
  out->calibration_json = response.calibration_json();
  out->subscribers_ended = response.subscribers_ended();
  out->calibration_sessions_cancelled = response.calibration_sessions_cancelled();
}

absl::Status FromProto(const pb::SkeletonInfo& info, ActorSkeleton* out) {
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
  out->actor = info.actor();
  out->skeleton = *std::move(skeleton);
  if (info.rest_pose_size() == out->skeleton.num_dofs()) {
    out->rest_pose.assign(info.rest_pose().begin(), info.rest_pose().end());
  } else {
    out->rest_pose = out->skeleton.RestPose();
  }
  FromProto(info.sensor_layout(), &out->sensor_sites);
  const pb::CalibrationState& calibration = info.calibration();
  out->calibrated = calibration.calibrated();
  out->calibrated_ns = calibration.calibrated_ns();
  out->rms_position_error_m = calibration.rms_position_error_m();
  out->rms_orientation_error_rad = calibration.rms_orientation_error_rad();
  return absl::OkStatus();
}

void FromProto(const pb::CalibrationPose& pose, CalibrationPoseInfo* out) {
  out->index = pose.index();
  out->name = pose.name();
  out->instructions = pose.instructions();
  out->dof_values.assign(pose.dof_values().begin(), pose.dof_values().end());
}

void FromProto(const pb::StartCalibrationResponse& response, CalibrationSessionInfo* out) {
  out->session_id = response.session_id();
  out->poses.resize(response.poses_size());
  for (int p = 0; p < response.poses_size(); ++p) FromProto(response.poses(p), &out->poses[p]);
}

void FromProto(const pb::CapturePoseResponse& response, CapturedPose* out) {
  out->pose_index = response.pose_index();
  out->frames_used = static_cast<int>(response.frames_used());
  out->poses_captured = response.poses_captured();
  out->poses_remaining = response.poses_remaining();
  out->hold_s = response.hold_s();
  out->round = static_cast<int>(response.round());
  out->holds_captured = response.holds_captured();
}

void FromProto(const pb::BoneLength& b, BoneLengthEstimate* out) {
  out->bone = b.joint();
  out->length_m = b.length_m();
  out->sd_m = b.sd_m();
  out->observed = b.observed();
  out->model_mean_m = b.model_mean_m();
  out->direction = FromVec3(b.direction());
  out->model_direction = FromVec3(b.model_direction());
  out->direction_change_deg = b.direction_change_deg();
  out->direction_sd_deg = b.direction_sd_deg();
}

void FromProto(const pb::PoseResidual& r, CalibrationPoseResidual* out) {
  out->pose_index = r.pose_index();
  out->name = r.name();
  out->round = static_cast<int>(r.round());
  out->position_residual_m.assign(r.position_residual_m().begin(), r.position_residual_m().end());
  out->orientation_residual_rad.assign(r.orientation_residual_rad().begin(),
                                       r.orientation_residual_rad().end());
}

void FromProto(const pb::CalibrationResult& r, CalibrationOutcome* out) {
  out->applied = r.applied();
  out->converged = r.converged();
  out->iterations = r.iterations();
  out->message = r.message();
  out->bone_lengths.resize(r.bone_lengths_size());
  for (int b = 0; b < r.bone_lengths_size(); ++b) {
    FromProto(r.bone_lengths(b), &out->bone_lengths[b]);
  }
  out->directions_calibrated = r.directions_calibrated();
  FromProto(r.sensor_layout(), &out->sensor_sites);
  out->translation_sd_m.clear();
  out->rotation_sd_rad.clear();
  for (const pb::SensorOffsetUncertainty& u : r.sensor_uncertainties()) {
    out->translation_sd_m.push_back(FromVec3(u.translation_sd_m()));
    out->rotation_sd_rad.push_back(u.rotation_sd_rad());
  }
  out->rms_position_error_m = r.rms_position_error_m();
  out->rms_orientation_error_rad = r.rms_orientation_error_rad();
  out->warnings.assign(r.warnings().begin(), r.warnings().end());
  out->pose_residuals.resize(r.pose_residuals_size());
  for (int p = 0; p < r.pose_residuals_size(); ++p) {
    FromProto(r.pose_residuals(p), &out->pose_residuals[p]);
  }
  out->solve_s = r.solve_s();
}

void FromProto(const pb::ResetCalibrationResponse& response, bool* was_calibrated) {
  *was_calibrated = response.was_calibrated();
}

void FromProto(const pb::ImportCalibrationResponse& response, ImportedCalibration* out) {
  out->was_calibrated = response.was_calibrated();
  out->calibrated_ns = response.calibration().calibrated_ns();
  out->warnings.assign(response.warnings().begin(), response.warnings().end());
  out->rms_position_error_m = response.calibration().rms_position_error_m();
  out->rms_orientation_error_rad = response.calibration().rms_orientation_error_rad();
}

void FromProto(const pb::ExportCalibrationResponse& response, ExportedCalibration* out) {
  out->calibration_json = response.calibration_json();
  out->calibrated_ns = response.calibration().calibrated_ns();
  out->rms_position_error_m = response.calibration().rms_position_error_m();
  out->rms_orientation_error_rad = response.calibration().rms_orientation_error_rad();
}

void FromProto(pb::TakeState state, TakeState* out) {
  switch (state) {
    case pb::TAKE_RECORDING:
      *out = TakeState::kRecording;
      return;
    case pb::TAKE_COMPLETE:
      *out = TakeState::kComplete;
      return;
    case pb::TAKE_INTERRUPTED:
      *out = TakeState::kInterrupted;
      return;
    default:
      *out = TakeState::kUnspecified;
      return;
  }
}

void FromProto(const pb::TakeFile& file, TakeFile* out) {
  out->name = file.name();
  out->bytes = file.bytes();
}

void FromProto(const pb::TakeInfo& t, TakeInfo* out) {
  out->take = t.take();
  out->actor = t.actor();
  FromProto(t.state(), &out->state);
  out->started_unix_ns = t.started_unix_ns();
  out->stopped_unix_ns = t.stopped_unix_ns();
  out->frames = t.frames();
  out->dropped = t.dropped();
  out->frame_time_s = t.frame_time_s();
  out->end_reason = t.end_reason();
  out->calibrated = t.calibrated();
  out->sensor_frames = t.sensor_frames();
  out->sensor_frames_dropped = t.sensor_frames_dropped();
  out->filled_frames = t.filled_frames();
  out->timeline_breaks = t.timeline_breaks();
  out->files.resize(t.files_size());
  for (int f = 0; f < t.files_size(); ++f) FromProto(t.files(f), &out->files[f]);
}

void FromProto(const pb::ListTakesResponse& response, std::vector<TakeInfo>* out) {
  out->resize(response.takes_size());
  for (int t = 0; t < response.takes_size(); ++t) FromProto(response.takes(t), &(*out)[t]);
}

void FromProto(const pb::DeleteTakeResponse& response, TakeInfo* out) {
  FromProto(response.take(), out);
}

void FromProto(const pb::PoseStatus& s, PoseStatus* out) {
  out->sites_valid = s.sites_valid();
  out->sites_missing = s.sites_missing();
  out->site_missing.fill(false);
  for (int site : s.missing_sites()) {
    if (site >= 1 && site <= kNumSensorSites) out->site_missing[site - 1] = true;
  }
  out->prior_only = s.prior_only();
  out->cold_start = s.cold_start();
  out->restarted = s.restarted();
  out->solver_iterations = s.solver().iterations();
  out->solver_final_cost = s.solver().final_cost();
  out->solver_converged = s.solver().converged();
  out->position_error_m = s.position_error_m();
  out->synth_total_s = s.synth_total_s();
}

void FromProto(const pb::StageTimestamps& t, StageTimes* out) {
  out->capture_ns = t.capture_ns();
  out->received_ns = t.received_ns();
  out->dequeued_ns = t.dequeued_ns();
  out->solved_ns = t.solved_ns();
  out->sent_ns = t.sent_ns();
}

void FromProto(const pb::SiteReading& in, SiteReading* out) {
  out->position_valid = in.position_valid();
  out->orientation_valid = in.orientation_valid();
  out->position_m = {in.position_m().x(), in.position_m().y(), in.position_m().z()};
  out->orientation = FromQuat(in.orientation());
}

void FromProto(const pb::PoseFrame& frame, int64_t client_received_ns, Pose* out) {
  out->actor = frame.actor();
  out->sequence = frame.sequence();
  out->dof_values.assign(frame.dof_values().begin(), frame.dof_values().end());
  FromProto(frame.root(), &out->root);
  out->global_joints_from_server = frame.global_transforms_size() > 0;
  out->global_joints.resize(frame.global_transforms_size());
  for (int j = 0; j < frame.global_transforms_size(); ++j) {
    FromProto(frame.global_transforms(j), &out->global_joints[j]);
  }
  FromProto(frame.status(), &out->status);
  FromProto(frame.timestamps(), &out->times);
  out->sensors.resize(frame.sensors_size());
  for (int i = 0; i < frame.sensors_size(); ++i) FromProto(frame.sensors(i), &out->sensors[i]);
  out->times.client_received_ns = client_received_ns;
  out->missed = frame.missed();
  out->delivered_total = frame.delivered_total();
  out->missed_total = frame.missed_total();
  const pb::StageTimestamps& t = frame.timestamps();
  const int64_t capture = t.capture_ns() != 0 ? t.capture_ns() : t.received_ns();
  out->latency_s = capture != 0 ? static_cast<double>(client_received_ns - capture) * 1e-9 : 0.0;
}

void CountAck(const pb::PublishAck& ack, PublisherStats* stats) {
  ++stats->acked;
  if (ack.accepted()) {
    ++stats->accepted;
  } else {
    ++stats->rejected;
    stats->last_reject = ack.message();
  }
}

void ToProto(const SiteReading& in, pb::SiteReading* out) {
  ToVec3(in.position_m, out->mutable_position_m());
  ToQuat(in.orientation, out->mutable_orientation());
  out->set_position_valid(in.position_valid);
  out->set_orientation_valid(in.orientation_valid);
  out->set_status(in.position_valid || in.orientation_valid ? pb::TRACKER_STATUS_OK
                                                            : pb::TRACKER_STATUS_NOT_TRACKING);
}

void ToProto(const SensorFrame& frame, const std::string& actor, uint64_t sequence,
             int64_t t_capture_ns, pb::SensorFrame* out) {
  out->set_actor(actor);
  out->set_sequence(sequence);
  out->set_t_capture_ns(t_capture_ns);
  if (out->sites_size() != kNumSensorSites) {
    out->clear_sites();
    for (int s = 0; s < kNumSensorSites; ++s) out->add_sites();
  }
  for (int s = 0; s < kNumSensorSites; ++s) ToProto(frame.sites[s], out->mutable_sites(s));
}

void ToProto(const SubscribeOptions& options, pb::SubscribeRequest* out) {
  out->set_actor(options.actor);
  out->set_include_global_transforms(options.global_transforms && options.server_global_transforms);
  out->set_queue_size(options.server_queue_size);
  out->set_wait_for_actor(options.wait_for_actor);
}

}  // namespace posecast::client::internal
