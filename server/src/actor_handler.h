// Actors: ListActors, GetActor, CreateActor, DeleteActor, once the service authorised the call.
// DeleteActor runs on the calibration thread (it removes the actor's state file and ends its
// sessions, in order with imports and resets). Private to the service.
#ifndef POSECAST_SERVER_SRC_ACTOR_HANDLER_H_
#define POSECAST_SERVER_SRC_ACTOR_HANDLER_H_

#include <grpcpp/grpcpp.h>

#include "posecast/server/calibration_sessions.h"
#include "posecast/server/engine.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

class ActorHandler {
 public:
  ActorHandler(Engine* engine, CalibrationSessions* calibrations)
      : engine_(engine), calibrations_(calibrations) {}

  // Every actor, sorted by name.
  grpc::ServerUnaryReactor* List(grpc::CallbackServerContext* context,
                                 v1::ListActorsResponse* response);
  // NOT_FOUND "no actor named 'x'".
  grpc::ServerUnaryReactor* Get(grpc::CallbackServerContext* context,
                                const v1::GetActorRequest& request, v1::ActorInfo* response);
  // UNAVAILABLE while loading; INVALID_ARGUMENT (bad name), RESOURCE_EXHAUSTED (--max-actors),
  // ALREADY_EXISTS.
  grpc::ServerUnaryReactor* Create(grpc::CallbackServerContext* context,
                                   const v1::CreateActorRequest& request, v1::ActorInfo* response);
  // UNAVAILABLE while loading; then Engine::DeleteActor's statuses.
  grpc::ServerUnaryReactor* Delete(grpc::CallbackServerContext* context,
                                   const v1::DeleteActorRequest& request,
                                   v1::DeleteActorResponse* response);

 private:
  Engine* const engine_;
  CalibrationSessions* const calibrations_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_ACTOR_HANDLER_H_
