// The gRPC face of the engine: posecast.v1.PoseCast. This class only authorises and dispatches:
// each call is authenticated and checked against the Authorizer's table (authorizer.h) before
// the handler of its resource runs — streams (Publish, Subscribe), actors, skeleton and
// calibration, takes, stats (server/src/*_handler.cc; docs/service.md, "Code map"). Streams get
// their StreamAccess from here and check it again before each frame. The handlers are
// callback-API reactors (one read and one write in flight per stream, the next write started
// from OnWriteDone, OnDone deletes) whose reactions never block nor synthesise: ingest only
// validates and hands the frame to the actor's input queue; slow work runs on the engine's
// workers and the calibration thread.
#ifndef POSECAST_SERVER_SERVICE_H_
#define POSECAST_SERVER_SERVICE_H_

#include <grpcpp/grpcpp.h>

#include <memory>

#include "posecast/server/authorizer.h"
#include "posecast/server/calibration_sessions.h"
#include "posecast/server/cluster.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/takes.h"
#include "posecast/server/tokens.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

struct ServiceOptions {
  int max_frame_bytes = 16 * 1024;
  int default_queue_size = 32;
  int max_queue_size = 1024;
};

// The resource handlers (private to the service: server/src/).
class StreamHandler;
class ActorHandler;
class CalibrationHandler;
class TakeHandler;
class StatsHandler;

// Subscribe is a raw method (ByteBuffer writes) so that fan-out shares one encoding of each pose
// among the actor's subscribers (pose_wire.h); its wire messages are posecast.v1 PoseFrames.
class PoseCastService final
    : public v1::PoseCast::WithRawCallbackMethod_Subscribe<v1::PoseCast::CallbackService> {
 public:
  // `tokens` null: no authentication. The store may be replaced while serving (a reload); a
  // stream whose token a reload removed ends with UNAUTHENTICATED at its next frame.
  PoseCastService(ServiceOptions options, Engine* engine, ServiceMetrics* metrics,
                  const TokenStore* tokens);
  ~PoseCastService() override;

  // Ends every Publish stream (UNAVAILABLE) and stops ingest.
  void StopPublishers();
  // Subscribers finish once their queues are written; stats watchers finish now.
  void DrainStreams();
  // Takes are recorded into `store` (posecast-server --takes-dir); without one the take RPCs
  // are FAILED_PRECONDITION. Set before serving.
  void SetTakeStore(std::unique_ptr<TakeStore> store);
  // A member of a cluster: frames are routed by `cluster` (forwarded to their actor's owner),
  // takes are listed and downloaded across the cluster and continued by a new owner. Set after
  // SetTakeStore and before serving; `cluster` outlives the service's streams.
  void SetCluster(ClusterNode* cluster);

  const Authorizer& authorizer() const { return authorizer_; }

  grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck>* Publish(
      grpc::CallbackServerContext* context) override;
  // The request is a serialised SubscribeRequest (INVALID_ARGUMENT when it does not parse).
  grpc::ServerWriteReactor<grpc::ByteBuffer>* Subscribe(
      grpc::CallbackServerContext* context, const grpc::ByteBuffer* raw_request) override;
  grpc::ServerUnaryReactor* ListActors(grpc::CallbackServerContext* context,
                                       const v1::ListActorsRequest* request,
                                       v1::ListActorsResponse* response) override;
  grpc::ServerUnaryReactor* GetActor(grpc::CallbackServerContext* context,
                                     const v1::GetActorRequest* request,
                                     v1::ActorInfo* response) override;
  grpc::ServerUnaryReactor* CreateActor(grpc::CallbackServerContext* context,
                                        const v1::CreateActorRequest* request,
                                        v1::ActorInfo* response) override;
  grpc::ServerUnaryReactor* DeleteActor(grpc::CallbackServerContext* context,
                                        const v1::DeleteActorRequest* request,
                                        v1::DeleteActorResponse* response) override;
  grpc::ServerUnaryReactor* GetSkeleton(grpc::CallbackServerContext* context,
                                        const v1::GetSkeletonRequest* request,
                                        v1::SkeletonInfo* response) override;
  grpc::ServerUnaryReactor* StartCalibration(grpc::CallbackServerContext* context,
                                             const v1::StartCalibrationRequest* request,
                                             v1::StartCalibrationResponse* response) override;
  grpc::ServerUnaryReactor* CapturePose(grpc::CallbackServerContext* context,
                                        const v1::CapturePoseRequest* request,
                                        v1::CapturePoseResponse* response) override;
  grpc::ServerUnaryReactor* FinishCalibration(grpc::CallbackServerContext* context,
                                              const v1::FinishCalibrationRequest* request,
                                              v1::CalibrationResult* response) override;
  grpc::ServerUnaryReactor* CancelCalibration(grpc::CallbackServerContext* context,
                                              const v1::CancelCalibrationRequest* request,
                                              v1::CancelCalibrationResponse* response) override;
  grpc::ServerUnaryReactor* ResetCalibration(grpc::CallbackServerContext* context,
                                             const v1::ResetCalibrationRequest* request,
                                             v1::ResetCalibrationResponse* response) override;
  grpc::ServerUnaryReactor* ImportCalibration(grpc::CallbackServerContext* context,
                                              const v1::ImportCalibrationRequest* request,
                                              v1::ImportCalibrationResponse* response) override;
  grpc::ServerUnaryReactor* ExportCalibration(grpc::CallbackServerContext* context,
                                              const v1::ExportCalibrationRequest* request,
                                              v1::ExportCalibrationResponse* response) override;
  grpc::ServerUnaryReactor* StartTake(grpc::CallbackServerContext* context,
                                      const v1::StartTakeRequest* request,
                                      v1::TakeInfo* response) override;
  grpc::ServerUnaryReactor* StopTake(grpc::CallbackServerContext* context,
                                     const v1::StopTakeRequest* request,
                                     v1::TakeInfo* response) override;
  grpc::ServerUnaryReactor* ListTakes(grpc::CallbackServerContext* context,
                                      const v1::ListTakesRequest* request,
                                      v1::ListTakesResponse* response) override;
  grpc::ServerUnaryReactor* DeleteTake(grpc::CallbackServerContext* context,
                                       const v1::DeleteTakeRequest* request,
                                       v1::DeleteTakeResponse* response) override;
  grpc::ServerWriteReactor<v1::TakeChunk>* DownloadTake(
      grpc::CallbackServerContext* context, const v1::DownloadTakeRequest* request) override;
  grpc::ServerWriteReactor<v1::ServerStats>* WatchStats(
      grpc::CallbackServerContext* context, const v1::WatchStatsRequest* request) override;

 private:
  // The caller of `context`, from its "authorization" metadata.
  Caller Authenticate(const grpc::CallbackServerContext* context) const;
  // The rule of `rpc` for `request_actor` (ScopeActor::kRequest; kRequestIfSet when it is not
  // empty; nothing for the other sources).
  grpc::Status Admit(Rpc rpc, const Caller& caller, const std::string& request_actor) const;
  // For a session's or a take's actor: the rule before the lookup (its role, unless the rule
  // looks up first), then `lookup(&actor)` (its refusal stands), then the rule for that actor.
  template <typename Lookup>
  grpc::Status AdmitLookedUp(Rpc rpc, const Caller& caller, Lookup lookup) const;

  Engine* const engine_;
  const Authorizer authorizer_;
  std::unique_ptr<CalibrationSessions> calibrations_;  // the calibration thread, shared
  std::unique_ptr<StreamHandler> streams_;
  std::unique_ptr<ActorHandler> actors_;
  std::unique_ptr<CalibrationHandler> calibration_;
  std::unique_ptr<TakeHandler> takes_;
  std::unique_ptr<StatsHandler> stats_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SERVICE_H_
