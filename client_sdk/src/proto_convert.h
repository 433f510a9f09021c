// Conversions between the wire messages (posecast.v1) and the SDK's plain types. Private to the
// SDK (and its tests): public headers never include Protobuf or gRPC.
#ifndef POSECAST_CLIENT_SRC_PROTO_CONVERT_H_
#define POSECAST_CLIENT_SRC_PROTO_CONVERT_H_

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/client/client.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::client::internal {

absl::Status FromGrpcStatus(const grpc::Status& status, const std::string& what);

// Rebuilds the skeleton with BuildSkeleton. Fails with what is wrong in the message (unknown
// Euler order or DOF type, a DOF pointing at a missing joint, or BuildSkeleton's own error).
absl::StatusOr<ActorSkeleton> SkeletonFromProto(const posecast::v1::SkeletonInfo& info);

ActorInfo ActorInfoFromProto(const posecast::v1::ActorInfo& info);

// Fills everything but global_joints when the server did not send them, and latency
// (client_received_ns is the caller's). Reuses `out`'s vectors.
void PoseFromProto(const posecast::v1::PoseFrame& frame, int64_t client_received_ns, Pose* out);

void SensorFrameToProto(const SensorFrame& frame, const std::string& actor, uint64_t sequence,
                        int64_t t_capture_ns, posecast::v1::SensorFrame* out);

RigidTransform TransformFromProto(const posecast::v1::Transform& t);

CalibrationOutcome CalibrationOutcomeFromProto(const posecast::v1::CalibrationResult& result);

}  // namespace posecast::client::internal

#endif  // POSECAST_CLIENT_SRC_PROTO_CONVERT_H_
