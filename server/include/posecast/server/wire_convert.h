// The server's wire converters: every conversion between the server's own types and the
// posecast.v1 messages it sends or reads, one per wire type, all named ToProto (server → wire:
// `ToProto(const X&, v1::Y* out)`, an enum returned) or FromProto (wire → server), so that a
// test walks them all (tests/server/wire_convert_test.cc checks that each one writes every
// field of its message). Units as on the wire (docs/service.md): metres, radians, seconds and
// nanoseconds. Pose encoding on the fan-out path is not here: the engine builds each
// SolvedFrame's PoseFrame once and pose_wire.h adds the per-subscriber fields.
//
// Converters only read their inputs and only write `out` (they clear nothing: fill a fresh or
// cleared message); each is safe from any thread for inputs no one is changing.
#ifndef POSECAST_SERVER_WIRE_CONVERT_H_
#define POSECAST_SERVER_WIRE_CONVERT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <string_view>

#include "posecast/core/forward_kinematics.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"
#include "posecast/server/actor.h"
#include "posecast/server/calibration_sessions.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/takes.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

// --- Geometry -------------------------------------------------------------------------------
void ToProto(const Eigen::Vector3d& v, v1::Vec3* out);
void ToProto(const Eigen::Quaterniond& q, v1::Quat* out);
void ToProto(const RigidTransform& t, v1::Transform* out);

// --- Ingest ---------------------------------------------------------------------------------
// Checks an incoming frame (docs/service.md, "Rejects": the actor name, six sites, finite
// values, unit quaternions for tracking sites) and converts it to the core frame the
// synthesiser consumes, captured at `capture_ns`. REJECT_REASON_UNSPECIFIED when it is good;
// else the reason, with `*message` naming the field and the value.
v1::RejectReason FromProto(const v1::SensorFrame& in, int64_t capture_ns, SensorFrame* out,
                           std::string* message);
// The ack of `frame`, ingested at `received_ns` with `result`.
void ToProto(const Engine::IngestResult& result, const v1::SensorFrame& frame, int64_t received_ns,
             v1::PublishAck* out);
// The metrics label of a frame's reject reason (anything unknown counts as not ready), and back.
RejectKind FromProto(v1::RejectReason reason);
v1::RejectReason ToProto(RejectKind kind);  // kind < kOversized (a frame's reasons)

// --- Actors ---------------------------------------------------------------------------------
// `skeleton` null: skeleton_name and num_dofs stay unset (the database is still loading; the
// stats' per-actor figures).
void ToProto(const ActorSnapshot& actor, const Skeleton* skeleton, v1::ActorInfo* out);
void ToProto(const Engine::Deleted& deleted, v1::DeleteActorResponse* out);

// --- Skeleton and calibration ---------------------------------------------------------------
// An actor's calibration state (body null: uncalibrated).
void ToProto(const ActorBody* body, v1::CalibrationState* out);
// The skeleton `actor`'s poses are on — its calibrated body's, else the reference skeleton and
// layout — or the reference itself (actor null).
void ToProto(const Actor* actor, const Skeleton& reference, const SensorLayout& reference_layout,
             v1::SkeletonInfo* out);
void ToProto(const CalibrationSessions::Started& started, v1::StartCalibrationResponse* out);
void ToProto(const CaptureOutcome& outcome, v1::CapturePoseResponse* out);
void ToProto(const FinishOutcome& outcome, v1::CalibrationResult* out);
// ResetCalibration's result: whether the actor had a calibration.
void ToProto(bool was_calibrated, v1::ResetCalibrationResponse* out);
void ToProto(const Engine::Imported& imported, v1::ImportCalibrationResponse* out);
// ExportCalibration: the body's calibration file and state.
void ToProto(const ActorBody& body, v1::ExportCalibrationResponse* out);

// --- Takes ----------------------------------------------------------------------------------
v1::TakeState ToProto(TakeState state);
void ToProto(const TakeFileInfo& file, v1::TakeFile* out);
void ToProto(const TakeInfo& info, v1::TakeInfo* out);

// --- Stats ----------------------------------------------------------------------------------
// One WatchStats figure: totals at `now`, rates and latency quantiles over previous → now.
struct StatsInterval {
  StatsSnapshot previous;
  StatsSnapshot now;
  int64_t start_ns = 0;               // when the service started (uptime)
  bool serving = false;               // the engine is ready
  std::vector<ActorSnapshot> actors;  // with include_actors (else empty)
};
// The gauges and the counters other than frames in/out are `metrics`' current values.
void ToProto(const StatsInterval& interval, const ServiceMetrics& metrics, v1::ServerStats* out);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_WIRE_CONVERT_H_
