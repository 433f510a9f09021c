#include "posecast/server/wire_convert.h"

#include <algorithm>
#include <array>
#include <vector>

#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/frame_validation.h"
#include "posecast/synth/calibration.h"

namespace posecast::server {
namespace {

// ASF bone length when known, else the distance to the first child joint or end site.
double BoneLength(const Skeleton& skeleton, int j) {
  const RawJoint& joint = skeleton.joint(j);
  if (joint.asf.has_value()) return joint.asf->length_m;
  std::span<const int> children = skeleton.children(j);
  if (!children.empty()) return skeleton.joint(children.front()).offset_m.norm();
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    if (skeleton.end_site(e).parent == j) return skeleton.end_site(e).offset_m.norm();
  }
  return 0.0;
}

}  // namespace

// --- Geometry -------------------------------------------------------------------------------

void ToProto(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

void ToProto(const Eigen::Quaterniond& q, v1::Quat* out) {
  out->set_w(q.w());
  out->set_x(q.x());
  out->set_y(q.y());
  out->set_z(q.z());
}

void ToProto(const RigidTransform& t, v1::Transform* out) {
  ToProto(t.rotation, out->mutable_rotation());
  ToProto(t.translation_m, out->mutable_translation_m());
}

// --- Ingest ---------------------------------------------------------------------------------

v1::RejectReason FromProto(const v1::SensorFrame& in, int64_t capture_ns, SensorFrame* out,
                           std::string* message) {
  if (!IsValidActorName(in.actor())) {
    *message = StrCat("actor name must be 1-", kMaxActorNameLength,
                      " characters from [A-Za-z0-9_.-], got ", in.actor().size(), " characters");
    return v1::REJECT_REASON_INVALID_ACTOR_NAME;
  }
  if (in.sites_size() != kNumSensorSites) {
    *message = StrCat("expected ", kNumSensorSites, " sites, got ", in.sites_size());
    return v1::REJECT_REASON_WRONG_SITE_COUNT;
  }
  // Only components flagged valid are checked (invalid ones may hold anything); a site whose
  // tracker status is NOT_TRACKING or DISCONNECTED is treated as invalid. Valid orientations
  // are renormalised.
  for (int s = 0; s < kNumSensorSites; ++s) {
    const v1::SiteReading& r = in.sites(s);
    const bool tracking = r.status() != v1::TRACKER_STATUS_NOT_TRACKING &&
                          r.status() != v1::TRACKER_STATUS_DISCONNECTED;
    const v1::Vec3& p = r.position_m();
    const v1::Quat& q = r.orientation();
    const Eigen::Quaterniond orientation(q.w(), q.x(), q.y(), q.z());
    const ReadingProblem problem =
        AcceptSiteReading(tracking, r.position_valid(), Eigen::Vector3d(p.x(), p.y(), p.z()),
                          r.orientation_valid(), orientation, &out->sites[s]);
    if (problem != ReadingProblem::kNone) {
      *message = DescribeReadingProblem(s, problem, orientation);
      return problem == ReadingProblem::kNonUnitQuaternion ? v1::REJECT_REASON_NON_UNIT_QUATERNION
                                                           : v1::REJECT_REASON_NON_FINITE;
    }
  }
  out->time_s = static_cast<double>(capture_ns) * 1e-9;
  return v1::REJECT_REASON_UNSPECIFIED;
}

void ToProto(const Engine::IngestResult& result, const v1::SensorFrame& frame, int64_t received_ns,
             v1::PublishAck* out) {
  out->set_actor(frame.actor());
  out->set_sequence(frame.sequence());
  out->set_accepted(result.reason == v1::REJECT_REASON_UNSPECIFIED);
  out->set_reason(result.reason);
  out->set_message(result.message);
  out->set_t_received_ns(received_ns);
  if (result.actor) out->set_actor_frames_dropped(result.actor->frames_dropped());
}

RejectKind FromProto(v1::RejectReason reason) {
  switch (reason) {
    case v1::REJECT_REASON_NON_FINITE:
      return RejectKind::kNonFinite;
    case v1::REJECT_REASON_WRONG_SITE_COUNT:
      return RejectKind::kWrongSiteCount;
    case v1::REJECT_REASON_NON_UNIT_QUATERNION:
      return RejectKind::kNonUnitQuaternion;
    case v1::REJECT_REASON_STALE_SEQUENCE:
      return RejectKind::kStaleSequence;
    case v1::REJECT_REASON_DUPLICATE_SEQUENCE:
      return RejectKind::kDuplicateSequence;
    case v1::REJECT_REASON_UNKNOWN_ACTOR:
      return RejectKind::kUnknownActor;
    case v1::REJECT_REASON_INVALID_ACTOR_NAME:
      return RejectKind::kInvalidActorName;
    case v1::REJECT_REASON_TOO_MANY_ACTORS:
      return RejectKind::kTooManyActors;
    default:
      return RejectKind::kNotReady;
  }
}

v1::RejectReason ToProto(RejectKind kind) {
  switch (kind) {
    case RejectKind::kNonFinite:
      return v1::REJECT_REASON_NON_FINITE;
    case RejectKind::kWrongSiteCount:
      return v1::REJECT_REASON_WRONG_SITE_COUNT;
    case RejectKind::kNonUnitQuaternion:
      return v1::REJECT_REASON_NON_UNIT_QUATERNION;
    case RejectKind::kStaleSequence:
      return v1::REJECT_REASON_STALE_SEQUENCE;
    case RejectKind::kDuplicateSequence:
      return v1::REJECT_REASON_DUPLICATE_SEQUENCE;
    case RejectKind::kUnknownActor:
      return v1::REJECT_REASON_UNKNOWN_ACTOR;
    case RejectKind::kInvalidActorName:
      return v1::REJECT_REASON_INVALID_ACTOR_NAME;
    case RejectKind::kTooManyActors:
      return v1::REJECT_REASON_TOO_MANY_ACTORS;
    case RejectKind::kNotReady:
      return v1::REJECT_REASON_NOT_READY;
    default:  // a call's status, not a frame's reason
      return v1::REJECT_REASON_UNSPECIFIED;
  }
}

// --- Actors ---------------------------------------------------------------------------------

void ToProto(const ActorSnapshot& actor, const Skeleton* skeleton, v1::ActorInfo* out) {
  out->set_name(actor.name);
  out->set_publishers(actor.publishers);
  out->set_subscribers(actor.subscribers);
  out->set_frames_received(actor.frames_received);
  out->set_frames_rejected(actor.frames_rejected);
  out->set_frames_dropped(actor.frames_dropped);
  out->set_frames_synthesized(actor.frames_synthesized);
  out->set_last_sequence(actor.last_sequence);
  out->set_last_frame_ns(actor.last_frame_ns);
  out->set_created_ns(actor.created_ns);
  out->set_calibrated(actor.calibrated);
  out->set_recording_take(actor.recording_take);
  if (skeleton != nullptr) {
    out->set_skeleton_name(skeleton->name());
    out->set_num_dofs(skeleton->num_dofs());
  }
}

void ToProto(const Engine::Deleted& deleted, v1::DeleteActorResponse* out) {
  out->set_was_calibrated(deleted.was_calibrated);
  out->set_calibration_json(deleted.calibration_json);
  out->set_subscribers_ended(deleted.subscribers_ended);
  out->set_calibration_sessions_cancelled(deleted.calibration_sessions_cancelled);
}

// --- Skeleton and calibration ---------------------------------------------------------------

void ToProto(const ActorBody* body, v1::CalibrationState* out) {
  out->set_calibrated(body != nullptr);
  if (body == nullptr) return;
  out->set_calibrated_ns(body->calibrated_ns);
  out->set_rms_position_error_m(body->rms_position_error_m);
  out->set_rms_orientation_error_rad(body->rms_orientation_error_rad);
}

void ToProto(const Actor* actor, const Skeleton& reference, const SensorLayout& reference_layout,
             v1::SkeletonInfo* out) {
  const std::shared_ptr<const ActorBody> body = actor != nullptr ? actor->body() : nullptr;
  const Skeleton& skeleton = body ? body->skeleton : reference;
  const SensorLayout& layout = body ? body->layout : reference_layout;
  out->set_name(skeleton.name());
  if (actor != nullptr) out->set_actor(actor->name());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RawJoint& raw = skeleton.joint(j);
    v1::Joint* joint = out->add_joints();
    joint->set_name(raw.name);
    joint->set_parent(raw.parent);
    ToProto(raw.offset_m, joint->mutable_offset_m());
    ToProto(raw.pre_rotation, joint->mutable_pre_rotation());
    joint->set_rotation_order(
        static_cast<v1::EulerOrder>(static_cast<int>(raw.rotation_order) + 1));
    joint->set_first_dof(skeleton.first_dof(j));
    joint->set_dof_count(skeleton.dof_count(j));
    joint->set_bone_length_m(BoneLength(skeleton, j));
  }
  std::span<const Dof> dofs = skeleton.dofs();
  for (size_t d = 0; d < dofs.size(); ++d) {
    v1::Dof* dof = out->add_dofs();
    dof->set_name(skeleton.dof_names()[d]);
    dof->set_type(static_cast<v1::DofType>(static_cast<int>(dofs[d].type) + 1));
    dof->set_joint(dofs[d].joint);
    dof->set_limit_min(dofs[d].limit_min);
    dof->set_limit_max(dofs[d].limit_max);
  }
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    const RawEndSite& site = skeleton.end_site(e);
    v1::EndSite* end_site = out->add_end_sites();
    end_site->set_name(site.name);
    end_site->set_parent(site.parent);
    ToProto(site.offset_m, end_site->mutable_offset_m());
  }
  std::vector<double> rest = skeleton.RestPose();
  out->mutable_rest_pose()->Add(rest.begin(), rest.end());
  for (int s = 0; s < kNumSensorSites; ++s) {
    SensorSite site = static_cast<SensorSite>(s);
    v1::SiteAttachment* a = out->mutable_sensor_layout()->add_sites();
    a->set_site(static_cast<v1::SensorSite>(s + 1));
    a->set_joint(layout.site(site).joint_name);
    a->set_joint_index(layout.joint(site));
    ToProto(layout.site(site).offset, a->mutable_offset());
  }
  ToProto(body.get(), out->mutable_calibration());
}

void ToProto(const CalibrationSessions::Started& started, v1::StartCalibrationResponse* out) {
  out->set_session_id(started.session_id);
  for (size_t p = 0; p < started.poses.size(); ++p) {
    v1::CalibrationPose* pose = out->add_poses();
    pose->set_index(static_cast<int>(p));
    pose->set_name(started.poses[p].name);
    pose->set_instructions(started.poses[p].purpose);
    pose->mutable_dof_values()->Add(started.poses[p].pose.begin(), started.poses[p].pose.end());
  }
}

void ToProto(const CaptureOutcome& outcome, v1::CapturePoseResponse* out) {
  out->set_pose_index(outcome.pose_index);
  out->set_frames_used(outcome.frames_used);
  out->set_poses_captured(outcome.poses_captured);
  out->set_poses_remaining(outcome.poses_remaining);
  out->set_hold_s(outcome.hold_s);
  out->set_round(static_cast<uint32_t>(outcome.round));
  out->set_holds_captured(outcome.holds_captured);
}

void ToProto(const FinishOutcome& outcome, v1::CalibrationResult* out) {
  const synth::CalibrationResult& r = outcome.result;
  out->set_applied(outcome.applied);
  for (size_t b = 0; b < r.bone_names.size(); ++b) {
    v1::BoneLength* bone = out->add_bone_lengths();
    bone->set_joint(r.bone_names[b]);
    bone->set_length_m(r.bone_lengths_m[b]);
    bone->set_sd_m(r.bone_length_sd_m[b]);
    bone->set_observed(r.bone_observed[b]);
    bone->set_model_mean_m(r.prior_lengths_m[b]);
    ToProto(r.bone_directions[b], bone->mutable_direction());
    ToProto(r.prior_directions[b], bone->mutable_model_direction());
    bone->set_direction_change_deg(r.bone_direction_change_deg[b]);
    bone->set_direction_sd_deg(r.bone_direction_sd_deg[b]);
  }
  out->set_directions_calibrated(r.directions_calibrated);
  for (int s = 0; s < kNumSensorSites; ++s) {
    const synth::SensorCalibration& c = r.sensors[s];
    v1::SiteAttachment* a = out->mutable_sensor_layout()->add_sites();
    a->set_site(static_cast<v1::SensorSite>(s + 1));
    a->set_joint(c.joint);
    a->set_joint_index(r.layout.joint(kAllSensorSites[s]));
    ToProto(c.offset, a->mutable_offset());
    v1::SensorOffsetUncertainty* u = out->add_sensor_uncertainties();
    u->set_site(static_cast<v1::SensorSite>(s + 1));
    ToProto(c.translation_sd_m, u->mutable_translation_sd_m());
    u->set_rotation_sd_rad(DegToRad(c.rotation_sd_deg));
  }
  absl::StatusOr<std::vector<synth::CalibrationPose>> poses = synth::CalibrationPoses(r.skeleton);
  for (size_t i = 0; i < r.observations.size(); ++i) {
    v1::PoseResidual* p = out->add_pose_residuals();
    p->set_pose_index(r.observations[i].pose);
    p->set_round(static_cast<uint32_t>(r.observations[i].round));
    if (poses.ok()) p->set_name((*poses)[r.observations[i].pose].name);
    for (int s = 0; s < kNumSensorSites; ++s) {
      p->add_position_residual_m(1e-3 * r.position_residual_mm[i][s]);
      p->add_orientation_residual_rad(DegToRad(r.orientation_residual_deg[i][s]));
    }
  }
  out->set_rms_position_error_m(1e-3 * r.rms_position_mm);
  out->set_rms_orientation_error_rad(DegToRad(r.rms_orientation_deg));
  out->set_iterations(r.iterations);
  out->set_converged(r.converged);
  out->set_solve_s(r.solve_seconds);
  for (const std::string& w : r.warnings) out->add_warnings(w);
  out->set_message(StrCat(r.converged ? "converged" : "did not converge", " after ", r.iterations,
                          " iterations: ", r.termination,
                          outcome.applied ? "; applied to the actor" : "; not applied"));
}

void ToProto(bool was_calibrated, v1::ResetCalibrationResponse* out) {
  out->set_was_calibrated(was_calibrated);
}

void ToProto(const Engine::Imported& imported, v1::ImportCalibrationResponse* out) {
  out->set_was_calibrated(imported.was_calibrated);
  ToProto(imported.body.get(), out->mutable_calibration());
  if (!imported.saved.ok()) out->add_warnings(StateNotSavedWarning(imported.saved));
  for (const std::string& w : imported.warnings) out->add_warnings(w);
}

void ToProto(const ActorBody& body, v1::ExportCalibrationResponse* out) {
  out->set_calibration_json(body.file_text);
  ToProto(&body, out->mutable_calibration());
}

// --- Takes ----------------------------------------------------------------------------------

v1::TakeState ToProto(TakeState state) {
  return state == TakeState::kRecording  ? v1::TAKE_RECORDING
         : state == TakeState::kComplete ? v1::TAKE_COMPLETE
                                         : v1::TAKE_INTERRUPTED;
}

void ToProto(const TakeFileInfo& file, v1::TakeFile* out) {
  out->set_name(file.name);
  out->set_bytes(file.bytes);
}

void ToProto(const TakeInfo& info, v1::TakeInfo* out) {
  out->set_take(info.take);
  out->set_actor(info.actor);
  out->set_state(ToProto(info.state));
  out->set_started_unix_ns(info.started_unix_ns);
  out->set_stopped_unix_ns(info.stopped_unix_ns);
  out->set_frames(info.frames);
  out->set_dropped(info.dropped);
  out->set_frame_time_s(info.frame_time_s);
  out->set_end_reason(info.end_reason);
  out->set_calibrated(info.calibrated);
  out->set_sensor_frames(info.sensor_frames);
  out->set_sensor_frames_dropped(info.sensor_frames_dropped);
  out->set_filled_frames(info.filled_frames);
  out->set_timeline_breaks(info.timeline_breaks);
  for (const TakeFileInfo& f : info.files) ToProto(f, out->add_files());
}

// --- Stats ----------------------------------------------------------------------------------

void ToProto(const StatsInterval& interval, const ServiceMetrics& metrics, v1::ServerStats* out) {
  const StatsSnapshot& previous = interval.previous;
  const StatsSnapshot& now = interval.now;
  double interval_s = std::max(1e-9, (now.time_ns - previous.time_ns) * 1e-9);
  out->set_time_ns(now.time_ns);
  out->set_uptime_s((now.time_ns - interval.start_ns) * 1e-9);
  out->set_interval_s(interval_s);
  out->set_actors(static_cast<int32_t>(metrics.actors.value()));
  out->set_subscribers(static_cast<int32_t>(metrics.subscribers.value()));
  out->set_workers(static_cast<int32_t>(metrics.workers.value()));
  out->set_frames_in(now.frames_in);
  out->set_frames_out(now.frames_out);
  out->set_frames_dropped(metrics.frames_dropped.value());
  out->set_frames_missed(metrics.frames_missed.value());
  out->set_frames_rejected(metrics.frame_rejects());
  // A frame's reasons, in RejectKind order (kNonFinite … kNotReady).
  for (int k = 0; k <= static_cast<int>(RejectKind::kNotReady); ++k) {
    v1::RejectCount* rc = out->add_rejects();
    rc->set_reason(ToProto(static_cast<RejectKind>(k)));
    rc->set_count(metrics.rejects[k].value());
  }
  out->set_frames_in_per_s(static_cast<double>(now.frames_in - previous.frames_in) / interval_s);
  out->set_frames_out_per_s(static_cast<double>(now.frames_out - previous.frames_out) / interval_s);
  for (int i = 0; i < static_cast<int>(Stage::kCount); ++i) {
    Histogram::Snapshot d = now.stages[i].Minus(previous.stages[i]);
    v1::StageStats* st = out->add_stages();
    st->set_stage(std::string(StageName(static_cast<Stage>(i))));
    st->set_count(d.count);
    st->set_mean_s(d.Mean());
    st->set_p50_s(d.Quantile(0.5));
    st->set_p90_s(d.Quantile(0.9));
    st->set_p99_s(d.Quantile(0.99));
    st->set_max_s(d.MaxBound());
  }
  for (const ActorSnapshot& actor : interval.actors) {
    ToProto(actor, nullptr, out->add_actor_stats());
  }
  out->set_serving(interval.serving);
}

}  // namespace posecast::server
