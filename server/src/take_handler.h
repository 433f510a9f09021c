// Takes: StartTake, StopTake, ListTakes, DeleteTake, DownloadTake (64 KiB chunks, one write in
// flight, resumable), once the service authorised the call. Without a TakeStore (no
// --takes-dir) every take RPC is FAILED_PRECONDITION. Private to the service.
#ifndef POSECAST_SERVER_SRC_TAKE_HANDLER_H_
#define POSECAST_SERVER_SRC_TAKE_HANDLER_H_

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "posecast/server/cluster.h"
#include "posecast/server/engine.h"
#include "posecast/server/takes.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

class TakeHandler {
 public:
  explicit TakeHandler(Engine* engine) : engine_(engine) {}

  // Set before serving.
  void SetStore(std::unique_ptr<TakeStore> store) { store_ = std::move(store); }
  // A cluster member (after SetStore): takes are kept in the cluster while they record (a new
  // owner of the actor continues them as the next segment), listed from every server, and
  // downloaded from the server that holds them; this server answers the others' listings and
  // reads.
  void SetCluster(ClusterNode* cluster);

  // The actor of a take, for its authorisation: FAILED_PRECONDITION without a store,
  // UNAVAILABLE while loading, NOT_FOUND for an unknown take.
  grpc::Status TakeActor(const std::string& take, std::string* actor) const;

  // FAILED_PRECONDITION without a store, UNAVAILABLE, NOT_FOUND, then the store's statuses.
  grpc::ServerUnaryReactor* Start(grpc::CallbackServerContext* context,
                                  const v1::StartTakeRequest& request, v1::TakeInfo* response);
  // Stop, Delete and Download act on a take TakeActor found (so the store exists): the
  // store's statuses.
  grpc::ServerUnaryReactor* Stop(grpc::CallbackServerContext* context,
                                 const v1::StopTakeRequest& request, v1::TakeInfo* response);
  grpc::ServerUnaryReactor* Delete(grpc::CallbackServerContext* context,
                                   const v1::DeleteTakeRequest& request,
                                   v1::DeleteTakeResponse* response);
  // The takes (of request.actor() when set) whose actor `visible` admits.
  grpc::ServerUnaryReactor* List(grpc::CallbackServerContext* context,
                                 const v1::ListTakesRequest& request,
                                 const std::function<bool(std::string_view actor)>& visible,
                                 v1::ListTakesResponse* response);
  // A take's file: the store's statuses, NOT_FOUND (cannot open), OUT_OF_RANGE / ABORTED (a
  // resume that does not fit), DATA_LOSS (the file shrank).
  grpc::ServerWriteReactor<v1::TakeChunk>* Download(const v1::DownloadTakeRequest& request);

 private:
  // The store for a take RPC, or why not (no --takes-dir, not ready).
  grpc::Status Available() const;

  // The take this server records of `take`: itself, or its latest segment here (TAKE.segN,
  // continued after a failover); `take` when there is none.
  std::string Resolve(const std::string& take) const;

  Engine* const engine_;
  std::unique_ptr<TakeStore> store_;  // null: no --takes-dir
  ClusterNode* cluster_ = nullptr;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_TAKE_HANDLER_H_
