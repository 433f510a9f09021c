#include "actor_handler.h"

#include "posecast/core/str_cat.h"
#include "posecast/server/wire_convert.h"
#include "rpc_util.h"

namespace posecast::server {

grpc::ServerUnaryReactor* ActorHandler::List(grpc::CallbackServerContext* context,
                                             v1::ListActorsResponse* response) {
  const Skeleton* skeleton = engine_->ready() ? &engine_->skeleton() : nullptr;
  for (const std::shared_ptr<Actor>& actor : engine_->Actors()) {
    ToProto(actor->Snapshot(), skeleton, response->add_actors());
  }
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* ActorHandler::Get(grpc::CallbackServerContext* context,
                                            const v1::GetActorRequest& request,
                                            v1::ActorInfo* response) {
  std::shared_ptr<Actor> actor = engine_->FindActor(request.actor());
  if (!actor) {
    return Finished(context, grpc::Status(grpc::StatusCode::NOT_FOUND,
                                          StrCat("no actor named '", request.actor(), "'")));
  }
  ToProto(actor->Snapshot(), engine_->ready() ? &engine_->skeleton() : nullptr, response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* ActorHandler::Create(grpc::CallbackServerContext* context,
                                               const v1::CreateActorRequest& request,
                                               v1::ActorInfo* response) {
  if (!engine_->ready()) return Finished(context, NotReady());
  bool created = false;
  absl::StatusOr<std::shared_ptr<Actor>> actor =
      engine_->GetOrCreateActor(request.actor(), &created);
  if (!actor.ok()) {
    bool bad_name = actor.status().code() == absl::StatusCode::kInvalidArgument;
    return Finished(context, grpc::Status(bad_name ? grpc::StatusCode::INVALID_ARGUMENT
                                                   : grpc::StatusCode::RESOURCE_EXHAUSTED,
                                          std::string(actor.status().message())));
  }
  if (!created) {
    return Finished(context, grpc::Status(grpc::StatusCode::ALREADY_EXISTS,
                                          StrCat("actor '", request.actor(), "' already exists")));
  }
  ToProto((*actor)->Snapshot(), &engine_->skeleton(), response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* ActorHandler::Delete(grpc::CallbackServerContext* context,
                                               const v1::DeleteActorRequest& request,
                                               v1::DeleteActorResponse* response) {
  if (!engine_->ready()) return Finished(context, NotReady());
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Delete(request.actor(),
                        FinishWith<Engine::Deleted>(reactor, [response](Engine::Deleted& deleted) {
                          ToProto(deleted, response);
                        }));
  return reactor;
}

}  // namespace posecast::server
