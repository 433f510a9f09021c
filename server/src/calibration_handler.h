// Skeleton and calibration: GetSkeleton and the calibration RPCs (Start, Capture, Finish,
// Cancel, Reset, Import, Export), once the service authorised the call. Session work (captures,
// solves, state files) runs on CalibrationSessions' thread and finishes the call from there.
// Private to the service.
#ifndef POSECAST_SERVER_SRC_CALIBRATION_HANDLER_H_
#define POSECAST_SERVER_SRC_CALIBRATION_HANDLER_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "posecast/server/calibration_sessions.h"
#include "posecast/server/engine.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::server {

class CalibrationHandler {
 public:
  CalibrationHandler(Engine* engine, CalibrationSessions* calibrations)
      : engine_(engine), calibrations_(calibrations) {}

  // The actor of a calibration session, for its authorisation: UNAVAILABLE while loading,
  // NOT_FOUND for an unknown session.
  grpc::Status SessionActor(const std::string& session_id, std::string* actor) const;

  // An empty actor: the reference skeleton. UNAVAILABLE while loading, NOT_FOUND.
  grpc::ServerUnaryReactor* GetSkeleton(grpc::CallbackServerContext* context,
                                        const v1::GetSkeletonRequest& request,
                                        v1::SkeletonInfo* response);
  // UNAVAILABLE, FAILED_PRECONDITION without a skeleton model, NOT_FOUND, then the sessions'.
  grpc::ServerUnaryReactor* Start(grpc::CallbackServerContext* context,
                                  const v1::StartCalibrationRequest& request,
                                  v1::StartCalibrationResponse* response);
  grpc::ServerUnaryReactor* Capture(grpc::CallbackServerContext* context,
                                    const v1::CapturePoseRequest& request,
                                    v1::CapturePoseResponse* response);
  grpc::ServerUnaryReactor* Finish(grpc::CallbackServerContext* context,
                                   const v1::FinishCalibrationRequest& request,
                                   v1::CalibrationResult* response);
  grpc::ServerUnaryReactor* Cancel(grpc::CallbackServerContext* context,
                                   const v1::CancelCalibrationRequest& request);
  // UNAVAILABLE, NOT_FOUND, then the calibration thread's statuses.
  grpc::ServerUnaryReactor* Reset(grpc::CallbackServerContext* context,
                                  const v1::ResetCalibrationRequest& request,
                                  v1::ResetCalibrationResponse* response);
  grpc::ServerUnaryReactor* Import(grpc::CallbackServerContext* context,
                                   const v1::ImportCalibrationRequest& request,
                                   v1::ImportCalibrationResponse* response);
  // UNAVAILABLE, NOT_FOUND, FAILED_PRECONDITION when uncalibrated or without a file form.
  grpc::ServerUnaryReactor* Export(grpc::CallbackServerContext* context,
                                   const v1::ExportCalibrationRequest& request,
                                   v1::ExportCalibrationResponse* response);

 private:
  // The actor `name`, or why not: the database loaded, a skeleton model (when `needs_model`),
  // the actor existing.
  grpc::Status FindActor(const std::string& name, bool needs_model,
                         std::shared_ptr<Actor>* actor) const;
  // Reset / Import: FindActor, then `post(actor, done)` queues the work on the calibration
  // thread; `done` gives `fill` the result and finishes the call (or finishes it with the error).
  template <typename Result, typename Post, typename Fill>
  grpc::ServerUnaryReactor* OnCalibrationThread(grpc::CallbackServerContext* context,
                                                const std::string& name, Post post, Fill fill);

  Engine* const engine_;
  CalibrationSessions* const calibrations_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_CALIBRATION_HANDLER_H_
