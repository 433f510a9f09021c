// The gRPC face of the engine: posecast.v1.PoseCast as callback-API reactors (one read and one
// write in flight per stream, the next write started from OnWriteDone, OnDone deletes), bearer
// token checks, and the conversion of errors to grpc::Status. Reactions never synthesise: ingest
// only validates and hands the frame to the actor's input queue.
#ifndef POSECAST_SERVER_SERVICE_H_
#define POSECAST_SERVER_SERVICE_H_

#include <grpcpp/grpcpp.h>

#include <array>
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "posecast/server/calibration_sessions.h"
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

class PublishReactor;
class StatsReactor;

// Counter and histogram values at one instant, for the interval figures of WatchStats.
struct StatsSnapshot {
  int64_t time_ns = 0;
  uint64_t frames_in = 0;
  uint64_t frames_out = 0;
  std::array<Histogram::Snapshot, static_cast<int>(Stage::kCount)> stages;
};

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

  // Takes are recorded into `store` (posecast-server --takes-dir); without one the take RPCs
  // are FAILED_PRECONDITION. Set before serving.
  void SetTakeStore(std::unique_ptr<TakeStore> store) { takes_ = std::move(store); }
  grpc::ServerWriteReactor<v1::ServerStats>* WatchStats(
      grpc::CallbackServerContext* context, const v1::WatchStatsRequest* request) override;

  // Used by the reactors.
  struct Caller {
    grpc::Status status;                // not OK: refuse the call with it
    const TokenGrant* grant = nullptr;  // null when authentication is off
    // What the grant came from (it lives as long as `table`), for streams to check it again.
    std::shared_ptr<const TokenTable> table;
    std::string token;
    uint64_t generation = 0;
  };
  Caller Authenticate(const grpc::CallbackServerContext* context);
  // The streams, for the rule of who may hold one open (MayStream).
  enum class Stream { kPublish, kSubscribe, kWatchStats };
  // Whether `caller` (authenticated) may open or keep a stream of that kind: PERMISSION_DENIED,
  // counted, for a viewer publishing or a publisher subscribing / watching stats.
  grpc::Status MayStream(const Caller& caller, Stream stream);
  // For a stream, before each frame: MayStream again, once the tokens were reloaded since
  // `caller` authenticated and its token is still in force (then `caller` holds its current
  // grant); UNAUTHENTICATED, counted, when a reload removed the token.
  grpc::Status Recheck(Caller* caller, Stream stream);
  grpc::Status Forbidden(std::string what);
  StatsSnapshot TakeSnapshot() const;
  void FillStats(const StatsSnapshot& previous, const StatsSnapshot& now, bool include_actors,
                 v1::ServerStats* out) const;

  Engine* engine() { return engine_; }
  ServiceMetrics* metrics() { return metrics_; }
  const ServiceOptions& options() const { return options_; }
  void Unregister(PublishReactor* r);
  void Unregister(StatsReactor* r);

 private:
  void TickerLoop();
  grpc::ServerUnaryReactor* Refuse(grpc::CallbackServerContext* context, grpc::Status status);
  grpc::Status MayCalibrate(const Caller& caller, const std::string& actor);
  // The admin token, or a publish token for `actor`: "<what> needs the admin or a publish
  // token" for a viewer, "this token may not <verb> actor 'x'" for another actor's.
  grpc::Status MayAdministerActor(const Caller& caller, const std::string& actor,
                                  std::string_view what, std::string_view verb);
  // Auth + readiness + the session's existence and actor, for the session-based RPCs.
  grpc::Status SessionAccess(const Caller& caller, const std::string& session_id);
  // The actor `name` for GetSkeleton / ExportCalibration, or why not: the caller's token, its
  // right to read the actor, the database loaded, the actor existing.
  grpc::Status ViewableActor(const Caller& caller, const std::string& name,
                             std::shared_ptr<Actor>* actor);
  // CreateActor / DeleteActor: OK for the admin token (or without tokens), else why not
  // (`doing` names the call: "creating actors").
  grpc::Status AdminOnly(const Caller& caller, std::string_view doing);
  // The actor `name` for StartCalibration / ResetCalibration / ImportCalibration, or why not, in
  // this order: the caller's token, its right to calibrate the actor, the database loaded, a
  // skeleton model (when `needs_model`), the actor existing.
  grpc::Status CalibratableActor(grpc::CallbackServerContext* context, const std::string& name,
                                 bool needs_model, std::shared_ptr<Actor>* actor);
  // The take store for a take RPC, or why not (no --takes-dir, not ready).
  grpc::Status TakesAvailable() const;
  // Whether the caller may read (DownloadTake) or administer (StopTake, DeleteTake) the take,
  // which must exist.
  grpc::Status TakeAccess(const Caller& caller, const std::string& take, bool administer);
  // StopTake / DeleteTake: TakeAccess to administer, then `act` on the store.
  grpc::ServerUnaryReactor* AdministerTake(
      grpc::CallbackServerContext* context, const std::string& take,
      absl::StatusOr<TakeInfo> (TakeStore::*act)(const std::string&), v1::TakeInfo* response);
  // ResetCalibration / ImportCalibration: CalibratableActor's checks, then `post(actor, done)`
  // queues the work on the calibration thread; `done` gives `fill` the result and finishes the
  // call (or finishes it with the error).
  template <typename Result, typename Post, typename Fill>
  grpc::ServerUnaryReactor* OnCalibrationThread(grpc::CallbackServerContext* context,
                                                const std::string& name, Post post, Fill fill);

  const ServiceOptions options_;
  Engine* const engine_;
  ServiceMetrics* const metrics_;
  const TokenStore* const tokens_;
  const int64_t start_ns_;
  std::unique_ptr<CalibrationSessions> calibrations_;
  std::unique_ptr<TakeStore> takes_;  // null: no --takes-dir

  std::mutex live_mu_;
  std::set<PublishReactor*> publishers_;
  std::set<StatsReactor*> watchers_;
  bool publishers_stopped_ = false;
  bool watchers_stopped_ = false;

  std::mutex ticker_mu_;
  std::condition_variable ticker_cv_;
  bool ticker_stop_ = false;
  std::thread ticker_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SERVICE_H_
