// Every conversion between the wire messages (posecast.v1) and the SDK's plain types, one
// function per wire type: FromProto(message, &sdk_value) for what the server sends, ToProto(sdk
// value, &message) for what the client sends. Client methods only call these (requests built
// from a method's arguments are set where the call is made, and DownloadTake writes TakeChunks'
// bytes to disk as they come). Private to the SDK (and its tests): public headers never include
// Protobuf or gRPC.
//
// tests/client/wire_fields_test.cc walks every field of every posecast.v1 message and fails
// when one is neither converted here nor listed there as deliberately unconverted; a new proto
// field needs a line here (and a member in client.h) or a line there.
#ifndef POSECAST_CLIENT_SRC_PROTO_CONVERT_H_
#define POSECAST_CLIENT_SRC_PROTO_CONVERT_H_

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "posecast/client/client.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::client::internal {

absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& what);

// ---- server → client ------------------------------------------------------------------------

// An unset (all-zero) rotation reads as the identity.
void FromProto(const v1::Transform& transform, RigidTransform* out);
void FromProto(const v1::SiteAttachment& site, SiteAttachment* out);
// The sites in wire order (SensorSite order).
void FromProto(const v1::SensorLayout& layout, std::vector<SiteAttachment>* out);

void FromProto(const v1::ActorInfo& info, ActorInfo* out);
void FromProto(const v1::ListActorsResponse& response, std::vector<ActorInfo>* out);
void FromProto(const v1::DeleteActorResponse& response, DeletedActor* out);

// Rebuilds the skeleton with BuildSkeleton. Fails with what is wrong in the message (unknown
// Euler order or DOF type, a DOF pointing at a missing joint, joints not depth-first, DOFs not
// grouped by joint, or BuildSkeleton's own error); *out is then unspecified.
absl::Status FromProto(const v1::SkeletonInfo& info, ActorSkeleton* out);

void FromProto(const v1::CalibrationPose& pose, CalibrationPoseInfo* out);
void FromProto(const v1::StartCalibrationResponse& response, CalibrationSessionInfo* out);
void FromProto(const v1::CapturePoseResponse& response, CapturedPose* out);
void FromProto(const v1::BoneLength& bone, BoneLengthEstimate* out);
void FromProto(const v1::PoseResidual& residual, CalibrationPoseResidual* out);
void FromProto(const v1::CalibrationResult& result, CalibrationOutcome* out);
void FromProto(const v1::ResetCalibrationResponse& response, bool* was_calibrated);
void FromProto(const v1::ImportCalibrationResponse& response, ImportedCalibration* out);
void FromProto(const v1::ExportCalibrationResponse& response, ExportedCalibration* out);

// Values this SDK does not know read as kUnspecified.
void FromProto(v1::TakeState state, TakeState* out);
void FromProto(const v1::TakeFile& file, TakeFile* out);
void FromProto(const v1::TakeInfo& take, TakeInfo* out);
void FromProto(const v1::ListTakesResponse& response, std::vector<TakeInfo>* out);
void FromProto(const v1::DeleteTakeResponse& response, TakeInfo* out);

void FromProto(const v1::PoseStatus& status, PoseStatus* out);
// All but client_received_ns, which is the caller's.
void FromProto(const v1::StageTimestamps& timestamps, StageTimes* out);
// Fills everything but global_joints when the server did not send them (empty then);
// client_received_ns stamps times and gives latency_s. Reuses `out`'s vectors.
// The reading's status is not kept: position_valid/orientation_valid say what it says.
void FromProto(const v1::SiteReading& reading, SiteReading* out);
void FromProto(const v1::PoseFrame& frame, int64_t client_received_ns, Pose* out);

// Counts one ack into `stats` (acked, accepted or rejected and the reject's message).
void CountAck(const v1::PublishAck& ack, PublisherStats* stats);

// ---- client → server ------------------------------------------------------------------------

// The SDK's SensorFrame has no tracker status: a site with neither component valid is sent as
// NOT_TRACKING, any other as OK.
void ToProto(const SiteReading& reading, v1::SiteReading* out);
// Exactly six sites, in SensorSite order; reuses `out`'s sites.
void ToProto(const SensorFrame& frame, const std::string& actor, uint64_t sequence,
             int64_t t_capture_ns, v1::SensorFrame* out);
// Server-side global transforms only when both global_transforms and server_global_transforms.
void ToProto(const SubscribeOptions& options, v1::SubscribeRequest* out);

}  // namespace posecast::client::internal

#endif  // POSECAST_CLIENT_SRC_PROTO_CONVERT_H_
