// The streams of posecast.v1.PoseCast: Publish (sensor frames in, acks out) and Subscribe (the
// actor's poses out, each a shared encoding plus this subscriber's suffix, pose_wire.h). Both
// are callback-API reactors with one read and one write in flight; reactions never block and
// never synthesise. The service admits a stream (its role) and hands it a StreamAccess, which
// the reactor checks before each frame (a token reload; Publish: each frame's actor).
// Private to the service.
#ifndef POSECAST_SERVER_SRC_STREAM_HANDLER_H_
#define POSECAST_SERVER_SRC_STREAM_HANDLER_H_

#include <grpcpp/grpcpp.h>

#include <mutex>
#include <set>

#include "posecast/server/authorizer.h"
#include "posecast/server/cluster.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/service.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

class PublishReactor;

class StreamHandler {
 public:
  // Sets the engine's frame encoder (every pose encoded once, for every subscriber).
  StreamHandler(const ServiceOptions& options, Engine* engine, ServiceMetrics* metrics);

  // A Publish stream; UNAVAILABLE once StopPublishers ran.
  grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck>* Publish(StreamAccess access);
  // A Subscribe stream for the serialised SubscribeRequest `raw_request`: INVALID_ARGUMENT when
  // it does not parse, UNAVAILABLE while loading or shutting down, NOT_FOUND for an unknown
  // actor (unless it waits for it and actors are created on demand).
  grpc::ServerWriteReactor<grpc::ByteBuffer>* Subscribe(const grpc::ByteBuffer& raw_request,
                                                        StreamAccess access);
  // Ends every Publish stream with UNAVAILABLE "the server is shutting down"; later Publish and
  // Subscribe calls are refused the same way.
  void StopPublishers();

  // Frames are routed through the cluster (cluster.h) when one is set; set before serving.
  void SetCluster(ClusterNode* cluster) { cluster_ = cluster; }
  ClusterNode* cluster() { return cluster_; }

  // For the reactors.
  Engine* engine() { return engine_; }
  ServiceMetrics* metrics() { return metrics_; }
  const ServiceOptions& options() const { return options_; }
  void Unregister(PublishReactor* r);

 private:
  const ServiceOptions options_;
  Engine* const engine_;
  ServiceMetrics* const metrics_;
  ClusterNode* cluster_ = nullptr;

  std::mutex live_mu_;
  std::set<PublishReactor*> publishers_;
  bool publishers_stopped_ = false;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_STREAM_HANDLER_H_
