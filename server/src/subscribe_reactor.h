// Subscribe's reactor, shared by the server (its actors' poses) and the edge (poses from NATS):
// the actor offers each pose; the queue keeps the newest `capacity` frames, counting the ones it
// discards (posecast_frames_missed_total); one write in flight, the next from OnWriteDone. Every
// write is the pose's shared encoding (EncodedPose, made once per pose) plus this subscriber's
// own fields as a short suffix (pose_wire.h), so fan-out neither copies nor serialises a
// PoseFrame per subscriber. Private to the service.
#ifndef POSECAST_SERVER_SRC_SUBSCRIBE_REACTOR_H_
#define POSECAST_SERVER_SRC_SUBSCRIBE_REACTOR_H_

#include <grpcpp/grpcpp.h>

#include <memory>

#include "posecast/server/actor.h"
#include "posecast/server/authorizer.h"
#include "posecast/server/metrics.h"

namespace posecast::server {

// The shared encoding of a SolvedFrame (its `encoded`): slices that every write references.
struct EncodedPose {
  grpc::Slice base;
  grpc::Slice globals;    // empty unless the frame has globals
  grpc::Slice overrides;  // a PoseFrame merged after them for every subscriber (the edge's
                          // status.restarted after an owner change); usually empty
};

grpc::Slice SerializeToSlice(const google::protobuf::MessageLite& message);

// The engine's frame encoder (Engine::SetFrameEncoder): an EncodedPose of `frame`.
std::shared_ptr<const void> EncodePose(const SolvedFrame& frame);

// A Subscribe stream of `actor` (added to its subscribers now, removed when the stream is done).
grpc::ServerWriteReactor<grpc::ByteBuffer>* NewSubscribeReactor(ServiceMetrics* metrics,
                                                                StreamAccess access,
                                                                std::shared_ptr<Actor> actor,
                                                                bool globals, size_t capacity);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_SUBSCRIBE_REACTOR_H_
