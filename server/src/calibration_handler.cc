#include "calibration_handler.h"

#include <algorithm>

#include "posecast/core/str_cat.h"
#include "posecast/server/wire_convert.h"
#include "rpc_util.h"

namespace posecast::server {

grpc::Status CalibrationHandler::SessionActor(const std::string& session_id,
                                              std::string* actor) const {
  if (!engine_->ready()) return NotReady();
  absl::StatusOr<std::string> found = calibrations_->ActorOf(session_id);
  if (!found.ok()) return ToGrpc(found.status());
  *actor = *std::move(found);
  return grpc::Status::OK;
}

grpc::Status CalibrationHandler::FindActor(const std::string& name, bool needs_model,
                                           std::shared_ptr<Actor>* actor) const {
  if (!engine_->ready()) return NotReady();
  if (needs_model && engine_->skeleton_model() == nullptr) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                        StrCat("calibration is unavailable: ", engine_->skeleton_model_error()));
  }
  *actor = engine_->FindActor(name);
  if (!*actor) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND, StrCat("no actor named '", name, "'"));
  }
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* CalibrationHandler::GetSkeleton(grpc::CallbackServerContext* context,
                                                          const v1::GetSkeletonRequest& request,
                                                          v1::SkeletonInfo* response) {
  std::shared_ptr<Actor> actor;
  if (!request.actor().empty()) {
    if (grpc::Status found = FindActor(request.actor(), /*needs_model=*/false, &actor);
        !found.ok()) {
      return Finished(context, found);
    }
  } else if (!engine_->ready()) {  // the reference skeleton: readable by every caller
    return Finished(context, NotReady());
  }
  ToProto(actor.get(), engine_->skeleton(), engine_->layout(), response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* CalibrationHandler::Start(grpc::CallbackServerContext* context,
                                                    const v1::StartCalibrationRequest& request,
                                                    v1::StartCalibrationResponse* response) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found = FindActor(request.actor(), /*needs_model=*/true, &actor); !found.ok()) {
    return Finished(context, found);
  }
  absl::StatusOr<CalibrationSessions::Started> started = calibrations_->Start(actor);
  if (!started.ok()) return Finished(context, ToGrpc(started.status()));
  ToProto(*started, response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* CalibrationHandler::Capture(grpc::CallbackServerContext* context,
                                                      const v1::CapturePoseRequest& request,
                                                      v1::CapturePoseResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Capture(request.session_id(), request.pose_index(),
                         static_cast<int>(std::min<uint32_t>(request.round(), 1u << 30)),
                         static_cast<int>(std::min<uint32_t>(request.frames(), 1u << 30)),
                         static_cast<int>(std::min<uint32_t>(request.timeout_ms(), 1u << 30)),
                         FinishWith<CaptureOutcome>(reactor, [response](CaptureOutcome& outcome) {
                           ToProto(outcome, response);
                         }));
  return reactor;
}

grpc::ServerUnaryReactor* CalibrationHandler::Finish(grpc::CallbackServerContext* context,
                                                     const v1::FinishCalibrationRequest& request,
                                                     v1::CalibrationResult* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Finish(request.session_id(), request.apply(),
                        FinishWith<FinishOutcome>(reactor, [response](FinishOutcome& outcome) {
                          ToProto(outcome, response);
                        }));
  return reactor;
}

grpc::ServerUnaryReactor* CalibrationHandler::Cancel(grpc::CallbackServerContext* context,
                                                     const v1::CancelCalibrationRequest& request) {
  return Finished(context, ToGrpc(calibrations_->Cancel(request.session_id())));
}

template <typename Result, typename Post, typename Fill>
grpc::ServerUnaryReactor* CalibrationHandler::OnCalibrationThread(
    grpc::CallbackServerContext* context, const std::string& name, Post post, Fill fill) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found = FindActor(name, /*needs_model=*/false, &actor); !found.ok()) {
    return Finished(context, found);
  }
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  post(std::move(actor), FinishWith<Result>(reactor, std::move(fill)));
  return reactor;
}

grpc::ServerUnaryReactor* CalibrationHandler::Reset(grpc::CallbackServerContext* context,
                                                    const v1::ResetCalibrationRequest& request,
                                                    v1::ResetCalibrationResponse* response) {
  return OnCalibrationThread<bool>(
      context, request.actor(),
      [this](std::shared_ptr<Actor> actor, CalibrationSessions::ResetDone done) {
        calibrations_->Reset(std::move(actor), std::move(done));
      },
      [response](bool was_calibrated) { ToProto(was_calibrated, response); });
}

grpc::ServerUnaryReactor* CalibrationHandler::Import(grpc::CallbackServerContext* context,
                                                     const v1::ImportCalibrationRequest& request,
                                                     v1::ImportCalibrationResponse* response) {
  return OnCalibrationThread<Engine::Imported>(
      context, request.actor(),
      [this, &request](std::shared_ptr<Actor> actor, CalibrationSessions::ImportDone done) {
        calibrations_->Import(std::move(actor), request.calibration_json(), std::move(done));
      },
      [response](const Engine::Imported& imported) { ToProto(imported, response); });
}

grpc::ServerUnaryReactor* CalibrationHandler::Export(grpc::CallbackServerContext* context,
                                                     const v1::ExportCalibrationRequest& request,
                                                     v1::ExportCalibrationResponse* response) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found = FindActor(request.actor(), /*needs_model=*/false, &actor); !found.ok()) {
    return Finished(context, found);
  }
  std::shared_ptr<const ActorBody> body = actor->body();
  if (!body) {
    return Finished(context, grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                          StrCat("actor '", actor->name(), "' is not calibrated")));
  }
  if (body->file_text.empty()) {
    return Finished(context,
                    grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                 StrCat("the calibration of actor '", actor->name(),
                                        "' cannot be written as a file (its skeleton has no ASF "
                                        "form)")));
  }
  ToProto(*body, response);
  return Finished(context, grpc::Status::OK);
}

}  // namespace posecast::server
