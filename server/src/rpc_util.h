// What every resource handler of the service shares: absl::Status to grpc::Status, the
// "still loading" refusal, finishing a unary call now or from another thread, and the reactors
// of streams refused before they started. Private to the service.
#ifndef POSECAST_SERVER_SRC_RPC_UTIL_H_
#define POSECAST_SERVER_SRC_RPC_UTIL_H_

#include <grpcpp/grpcpp.h>

#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

inline grpc::Status ToGrpc(const absl::Status& status) {
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

inline grpc::Status NotReady() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the database is still loading");
}

inline grpc::Status ShuttingDown() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");
}

// A unary call finished now with `status` (OK: the response is filled).
inline grpc::ServerUnaryReactor* Finished(grpc::CallbackServerContext* context,
                                          grpc::Status status) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(std::move(status));
  return reactor;
}

// The completion of a unary call whose result arrives later (from the calibration thread): the
// error finishes the call, or `fill(result)` writes the response and the call finishes OK.
template <typename Result, typename Fill>
auto FinishWith(grpc::ServerUnaryReactor* reactor, Fill fill) {
  return [reactor, fill = std::move(fill)](absl::StatusOr<Result> result) {
    if (!result.ok()) {
      reactor->Finish(ToGrpc(result.status()));
      return;
    }
    fill(*result);
    reactor->Finish(grpc::Status::OK);
  };
}

// A stream refused before it started.
template <typename Response>
class RefusedWriter : public grpc::ServerWriteReactor<Response> {
 public:
  explicit RefusedWriter(const grpc::Status& status) { this->Finish(status); }
  void OnDone() override { delete this; }
};

class RefusedBidi : public grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck> {
 public:
  explicit RefusedBidi(const grpc::Status& status) { Finish(status); }
  void OnDone() override { delete this; }
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_RPC_UTIL_H_
