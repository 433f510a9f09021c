#include "posecast/server/service.h"

#include <optional>
#include <string_view>

#include "actor_handler.h"
#include "calibration_handler.h"
#include "rpc_util.h"
#include "stats_handler.h"
#include "stream_handler.h"
#include "take_handler.h"

namespace posecast::server {

PoseCastService::PoseCastService(ServiceOptions options, Engine* engine, ServiceMetrics* metrics,
                                 const TokenStore* tokens)
    : engine_(engine),
      authorizer_(tokens, metrics),
      calibrations_(std::make_unique<CalibrationSessions>(engine)),
      streams_(std::make_unique<StreamHandler>(options, engine, metrics)),
      actors_(std::make_unique<ActorHandler>(engine, calibrations_.get())),
      calibration_(std::make_unique<CalibrationHandler>(engine, calibrations_.get())),
      takes_(std::make_unique<TakeHandler>(engine)),
      stats_(std::make_unique<StatsHandler>(engine, metrics, NowNs())) {}

PoseCastService::~PoseCastService() {
  calibrations_->Shutdown();
  stats_.reset();  // joins the ticker
}

void PoseCastService::SetTakeStore(std::unique_ptr<TakeStore> store) {
  takes_->SetStore(std::move(store));
}

void PoseCastService::SetCluster(ClusterNode* cluster) {
  streams_->SetCluster(cluster);
  takes_->SetCluster(cluster);
}

void PoseCastService::StopPublishers() {
  engine_->StopIngest();
  calibrations_->Shutdown();  // pending captures end with UNAVAILABLE
  streams_->StopPublishers();
}

void PoseCastService::DrainStreams() {
  engine_->DrainSubscribers();
  stats_->StopWatchers();
}

// ---------------------------------------------------------------------------------------------
// Authorisation: every RPC below authenticates, asks the Authorizer, and only then dispatches.

Caller PoseCastService::Authenticate(const grpc::CallbackServerContext* context) const {
  if (!authorizer_.enabled()) return Caller{};
  const auto& metadata = context->client_metadata();
  auto it = metadata.find("authorization");
  if (it == metadata.end()) return authorizer_.Authenticate(std::nullopt);
  return authorizer_.Authenticate(std::string_view(it->second.data(), it->second.size()));
}

grpc::Status PoseCastService::Admit(Rpc rpc, const Caller& caller,
                                    const std::string& request_actor) const {
  const AccessRule& rule = AccessRuleFor(rpc);
  const bool scoped = rule.actor == ScopeActor::kRequest ||
                      (rule.actor == ScopeActor::kRequestIfSet && !request_actor.empty());
  return authorizer_.Authorize(
      rpc, caller, scoped ? std::optional<std::string_view>(request_actor) : std::nullopt);
}

template <typename Lookup>
grpc::Status PoseCastService::AdmitLookedUp(Rpc rpc, const Caller& caller, Lookup lookup) const {
  if (grpc::Status s = authorizer_.Authorize(rpc, caller); !s.ok()) return s;
  std::string actor;
  if (grpc::Status s = lookup(&actor); !s.ok()) return s;
  return authorizer_.Authorize(rpc, caller, actor);
}

// ---------------------------------------------------------------------------------------------
// Streams

grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck>* PoseCastService::Publish(
    grpc::CallbackServerContext* context) {
  Caller caller = Authenticate(context);
  if (grpc::Status s = authorizer_.Authorize(Rpc::kPublish, caller); !s.ok()) {
    return new RefusedBidi(s);
  }
  return streams_->Publish(StreamAccess(&authorizer_, Rpc::kPublish, std::move(caller)));
}

grpc::ServerWriteReactor<grpc::ByteBuffer>* PoseCastService::Subscribe(
    grpc::CallbackServerContext* context, const grpc::ByteBuffer* raw_request) {
  Caller caller = Authenticate(context);
  if (grpc::Status s = authorizer_.Authorize(Rpc::kSubscribe, caller); !s.ok()) {
    return new RefusedWriter<grpc::ByteBuffer>(s);
  }
  return streams_->Subscribe(*raw_request,
                             StreamAccess(&authorizer_, Rpc::kSubscribe, std::move(caller)));
}

// ---------------------------------------------------------------------------------------------
// Actors

grpc::ServerUnaryReactor* PoseCastService::ListActors(grpc::CallbackServerContext* context,
                                                      const v1::ListActorsRequest* /*request*/,
                                                      v1::ListActorsResponse* response) {
  if (grpc::Status s = Admit(Rpc::kListActors, Authenticate(context), ""); !s.ok()) {
    return Finished(context, s);
  }
  return actors_->List(context, response);
}

grpc::ServerUnaryReactor* PoseCastService::GetActor(grpc::CallbackServerContext* context,
                                                    const v1::GetActorRequest* request,
                                                    v1::ActorInfo* response) {
  if (grpc::Status s = Admit(Rpc::kGetActor, Authenticate(context), request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  return actors_->Get(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::CreateActor(grpc::CallbackServerContext* context,
                                                       const v1::CreateActorRequest* request,
                                                       v1::ActorInfo* response) {
  if (grpc::Status s = Admit(Rpc::kCreateActor, Authenticate(context), request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  return actors_->Create(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::DeleteActor(grpc::CallbackServerContext* context,
                                                       const v1::DeleteActorRequest* request,
                                                       v1::DeleteActorResponse* response) {
  if (grpc::Status s = Admit(Rpc::kDeleteActor, Authenticate(context), request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  return actors_->Delete(context, *request, response);
}

// ---------------------------------------------------------------------------------------------
// Skeleton and calibration

grpc::ServerUnaryReactor* PoseCastService::GetSkeleton(grpc::CallbackServerContext* context,
                                                       const v1::GetSkeletonRequest* request,
                                                       v1::SkeletonInfo* response) {
  if (grpc::Status s = Admit(Rpc::kGetSkeleton, Authenticate(context), request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->GetSkeleton(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::StartCalibration(
    grpc::CallbackServerContext* context, const v1::StartCalibrationRequest* request,
    v1::StartCalibrationResponse* response) {
  if (grpc::Status s = Admit(Rpc::kStartCalibration, Authenticate(context), request->actor());
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Start(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::CapturePose(grpc::CallbackServerContext* context,
                                                       const v1::CapturePoseRequest* request,
                                                       v1::CapturePoseResponse* response) {
  if (grpc::Status s = AdmitLookedUp(Rpc::kCapturePose, Authenticate(context),
                                     [&](std::string* actor) {
                                       return calibration_->SessionActor(request->session_id(),
                                                                         actor);
                                     });
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Capture(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::FinishCalibration(
    grpc::CallbackServerContext* context, const v1::FinishCalibrationRequest* request,
    v1::CalibrationResult* response) {
  if (grpc::Status s = AdmitLookedUp(Rpc::kFinishCalibration, Authenticate(context),
                                     [&](std::string* actor) {
                                       return calibration_->SessionActor(request->session_id(),
                                                                         actor);
                                     });
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Finish(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::CancelCalibration(
    grpc::CallbackServerContext* context, const v1::CancelCalibrationRequest* request,
    v1::CancelCalibrationResponse* /*response*/) {
  if (grpc::Status s = AdmitLookedUp(Rpc::kCancelCalibration, Authenticate(context),
                                     [&](std::string* actor) {
                                       return calibration_->SessionActor(request->session_id(),
                                                                         actor);
                                     });
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Cancel(context, *request);
}

grpc::ServerUnaryReactor* PoseCastService::ResetCalibration(
    grpc::CallbackServerContext* context, const v1::ResetCalibrationRequest* request,
    v1::ResetCalibrationResponse* response) {
  if (grpc::Status s = Admit(Rpc::kResetCalibration, Authenticate(context), request->actor());
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Reset(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::ImportCalibration(
    grpc::CallbackServerContext* context, const v1::ImportCalibrationRequest* request,
    v1::ImportCalibrationResponse* response) {
  if (grpc::Status s = Admit(Rpc::kImportCalibration, Authenticate(context), request->actor());
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Import(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::ExportCalibration(
    grpc::CallbackServerContext* context, const v1::ExportCalibrationRequest* request,
    v1::ExportCalibrationResponse* response) {
  if (grpc::Status s = Admit(Rpc::kExportCalibration, Authenticate(context), request->actor());
      !s.ok()) {
    return Finished(context, s);
  }
  return calibration_->Export(context, *request, response);
}

// ---------------------------------------------------------------------------------------------
// Takes

grpc::ServerUnaryReactor* PoseCastService::StartTake(grpc::CallbackServerContext* context,
                                                     const v1::StartTakeRequest* request,
                                                     v1::TakeInfo* response) {
  if (grpc::Status s = Admit(Rpc::kStartTake, Authenticate(context), request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  return takes_->Start(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::StopTake(grpc::CallbackServerContext* context,
                                                    const v1::StopTakeRequest* request,
                                                    v1::TakeInfo* response) {
  if (grpc::Status s = AdmitLookedUp(
          Rpc::kStopTake, Authenticate(context),
          [&](std::string* actor) { return takes_->TakeActor(request->take(), actor); });
      !s.ok()) {
    return Finished(context, s);
  }
  return takes_->Stop(context, *request, response);
}

grpc::ServerUnaryReactor* PoseCastService::ListTakes(grpc::CallbackServerContext* context,
                                                     const v1::ListTakesRequest* request,
                                                     v1::ListTakesResponse* response) {
  Caller caller = Authenticate(context);
  if (grpc::Status s = Admit(Rpc::kListTakes, caller, request->actor()); !s.ok()) {
    return Finished(context, s);
  }
  // The list shows only the takes whose actor the caller may read.
  return takes_->List(
      context, *request,
      [&](std::string_view actor) { return authorizer_.InScope(Rpc::kListTakes, caller, actor); },
      response);
}

grpc::ServerUnaryReactor* PoseCastService::DeleteTake(grpc::CallbackServerContext* context,
                                                      const v1::DeleteTakeRequest* request,
                                                      v1::DeleteTakeResponse* response) {
  if (grpc::Status s = AdmitLookedUp(
          Rpc::kDeleteTake, Authenticate(context),
          [&](std::string* actor) { return takes_->TakeActor(request->take(), actor); });
      !s.ok()) {
    return Finished(context, s);
  }
  return takes_->Delete(context, *request, response);
}

grpc::ServerWriteReactor<v1::TakeChunk>* PoseCastService::DownloadTake(
    grpc::CallbackServerContext* context, const v1::DownloadTakeRequest* request) {
  if (grpc::Status s = AdmitLookedUp(
          Rpc::kDownloadTake, Authenticate(context),
          [&](std::string* actor) { return takes_->TakeActor(request->take(), actor); });
      !s.ok()) {
    return new RefusedWriter<v1::TakeChunk>(s);
  }
  return takes_->Download(*request);
}

// ---------------------------------------------------------------------------------------------
// Stats

grpc::ServerWriteReactor<v1::ServerStats>* PoseCastService::WatchStats(
    grpc::CallbackServerContext* context, const v1::WatchStatsRequest* request) {
  Caller caller = Authenticate(context);
  if (grpc::Status s = authorizer_.Authorize(Rpc::kWatchStats, caller); !s.ok()) {
    return new RefusedWriter<v1::ServerStats>(s);
  }
  return stats_->WatchStats(*request,
                            StreamAccess(&authorizer_, Rpc::kWatchStats, std::move(caller)));
}

}  // namespace posecast::server
