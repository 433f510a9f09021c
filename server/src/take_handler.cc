#include "take_handler.h"

#include <algorithm>
#include <cstdio>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/wire_convert.h"
#include "rpc_util.h"

namespace posecast::server {
namespace {

// Streams one file of an ended take from `request.offset()` (a resumed download, checked
// against `check_crc32` over the 64 KiB before it; the take's files never change once it ended).
class TakeDownloadReactor : public grpc::ServerWriteReactor<v1::TakeChunk> {
 public:
  static constexpr size_t kChunkBytes = 64 * 1024;
  static constexpr uint64_t kResumeCheckBytes = 64 * 1024;
  TakeDownloadReactor(const std::string& path, const v1::DownloadTakeRequest& request)
      : path_(path), file_(std::fopen(path.c_str(), "rb")) {
    if (file_ == nullptr) {
      Finish(grpc::Status(grpc::StatusCode::NOT_FOUND, StrCat("cannot open ", path_)));
      return;
    }
    std::fseek(file_, 0, SEEK_END);
    total_ = static_cast<uint64_t>(std::max(0L, std::ftell(file_)));
    const std::string what = StrCat("take '", request.take(), "' file '", request.file(), "'");
    if (request.offset() > total_) {
      Finish(grpc::Status(grpc::StatusCode::OUT_OF_RANGE,
                          StrCat("cannot resume at byte ", request.offset(), ": ", what, " has ",
                                 total_, " bytes")));
      return;
    }
    if (request.offset() > 0) {
      const uint64_t from = request.offset() - std::min(request.offset(), kResumeCheckBytes);
      std::string window(request.offset() - from, '\0');
      std::fseek(file_, static_cast<long>(from), SEEK_SET);
      if (std::fread(window.data(), 1, window.size(), file_) != window.size() ||
          Crc32(window) != request.check_crc32()) {
        Finish(grpc::Status(grpc::StatusCode::ABORTED,
                            StrCat("cannot resume at byte ", request.offset(),
                                   ": the bytes before "
                                   "it are not those of ",
                                   what, "; download it from the start")));
        return;
      }
    }
    std::fseek(file_, static_cast<long>(request.offset()), SEEK_SET);
    offset_ = request.offset();
    Next();
  }
  ~TakeDownloadReactor() override {
    if (file_ != nullptr) std::fclose(file_);
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the download was cancelled"));
      return;
    }
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    std::string* data = chunk_.mutable_data();
    data->resize(kChunkBytes);
    const size_t n = std::fread(data->data(), 1, kChunkBytes, file_);
    data->resize(n);
    if (n == 0) {
      Finish(offset_ == total_
                 ? grpc::Status::OK
                 : grpc::Status(grpc::StatusCode::DATA_LOSS,
                                StrCat(path_, " ended after ", offset_, " of ", total_, " bytes")));
      return;
    }
    chunk_.set_offset(offset_);
    chunk_.set_total_bytes(total_);
    offset_ += n;
    StartWrite(&chunk_);
  }

  const std::string path_;
  std::FILE* file_;
  uint64_t total_ = 0;
  uint64_t offset_ = 0;
  v1::TakeChunk chunk_;
};

}  // namespace

grpc::Status TakeHandler::Available() const {
  if (store_ == nullptr) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                        "this server records no takes (start it with --takes-dir DIR)");
  }
  if (!engine_->ready()) return NotReady();
  return grpc::Status::OK;
}

grpc::Status TakeHandler::TakeActor(const std::string& take, std::string* actor) const {
  if (grpc::Status available = Available(); !available.ok()) return available;
  absl::StatusOr<TakeInfo> found = store_->Get(take);
  if (!found.ok()) return ToGrpc(found.status());
  *actor = found->actor;
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* TakeHandler::Start(grpc::CallbackServerContext* context,
                                             const v1::StartTakeRequest& request,
                                             v1::TakeInfo* response) {
  if (grpc::Status available = Available(); !available.ok()) return Finished(context, available);
  std::shared_ptr<Actor> actor = engine_->FindActor(request.actor());
  if (!actor) {
    return Finished(context, grpc::Status(grpc::StatusCode::NOT_FOUND,
                                          StrCat("no actor named '", request.actor(), "'")));
  }
  absl::StatusOr<TakeInfo> started = store_->Start(actor, engine_->skeleton(), request.name());
  if (!started.ok()) return Finished(context, ToGrpc(started.status()));
  ToProto(*started, response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TakeHandler::Stop(grpc::CallbackServerContext* context,
                                            const v1::StopTakeRequest& request,
                                            v1::TakeInfo* response) {
  absl::StatusOr<TakeInfo> stopped = store_->Stop(request.take());
  if (!stopped.ok()) return Finished(context, ToGrpc(stopped.status()));
  ToProto(*stopped, response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TakeHandler::Delete(grpc::CallbackServerContext* context,
                                              const v1::DeleteTakeRequest& request,
                                              v1::DeleteTakeResponse* response) {
  absl::StatusOr<TakeInfo> deleted = store_->Delete(request.take());
  if (!deleted.ok()) return Finished(context, ToGrpc(deleted.status()));
  ToProto(*deleted, response->mutable_take());
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TakeHandler::List(
    grpc::CallbackServerContext* context, const v1::ListTakesRequest& request,
    const std::function<bool(std::string_view actor)>& visible, v1::ListTakesResponse* response) {
  if (grpc::Status available = Available(); !available.ok()) return Finished(context, available);
  for (const TakeInfo& take : store_->List(request.actor())) {
    if (visible(take.actor)) ToProto(take, response->add_takes());
  }
  return Finished(context, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::TakeChunk>* TakeHandler::Download(
    const v1::DownloadTakeRequest& request) {
  absl::StatusOr<std::string> path = store_->FilePath(request.take(), request.file());
  if (!path.ok()) return new RefusedWriter<v1::TakeChunk>(ToGrpc(path.status()));
  return new TakeDownloadReactor(*path, request);
}

}  // namespace posecast::server
