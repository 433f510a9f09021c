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

// Streams a take file that another server of the cluster holds, a chunk per NATS request.
class RemoteDownloadReactor : public grpc::ServerWriteReactor<v1::TakeChunk> {
 public:
  RemoteDownloadReactor(ClusterNode* cluster, const v1::DownloadTakeRequest& request)
      : cluster_(cluster), request_(request), offset_(request.offset()) {
    Next();
  }
  void OnWriteDone(bool ok) override {
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the download was cancelled"));
      return;
    }
    if (last_) {
      Finish(grpc::Status::OK);
      return;
    }
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    absl::StatusOr<v1::ClusterDownloadResponse> chunk = cluster_->RemoteDownload(
        request_, offset_, static_cast<uint32_t>(TakeDownloadReactor::kChunkBytes));
    if (!chunk.ok()) {
      Finish(ToGrpc(chunk.status()));
      return;
    }
    if (!chunk->error().empty()) {
      Finish(grpc::Status(static_cast<grpc::StatusCode>(chunk->error_code()), chunk->error()));
      return;
    }
    last_ = chunk->last();
    if (chunk->data().empty()) {
      Finish(grpc::Status::OK);
      return;
    }
    out_.set_offset(offset_);
    out_.set_total_bytes(chunk->file_bytes());
    offset_ += chunk->data().size();
    *out_.mutable_data() = std::move(*chunk->mutable_data());
    StartWrite(&out_);
  }

  ClusterNode* const cluster_;
  const v1::DownloadTakeRequest request_;
  uint64_t offset_;
  bool last_ = false;
  v1::TakeChunk out_;
};

// One chunk of a local take file for another server (ClusterNode::ServeTakes).
v1::ClusterDownloadResponse ReadChunk(const TakeStore& store,
                                      const v1::ClusterDownloadRequest& read) {
  v1::ClusterDownloadResponse out;
  auto fail = [&](grpc::StatusCode code, std::string message) {
    out.set_error_code(code);
    out.set_error(std::move(message));
    return out;
  };
  const v1::DownloadTakeRequest& request = read.request();
  absl::StatusOr<std::string> path = store.FilePath(request.take(), request.file());
  if (!path.ok()) {
    return fail(static_cast<grpc::StatusCode>(path.status().code()),
                std::string(path.status().message()));
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(*path);
  if (!bytes.ok()) return fail(grpc::StatusCode::NOT_FOUND, StrCat("cannot open ", *path));
  const std::string what = StrCat("take '", request.take(), "' file '", request.file(), "'");
  if (read.offset() > bytes->size()) {
    return fail(grpc::StatusCode::OUT_OF_RANGE,
                StrCat("cannot resume at byte ", read.offset(), ": ", what, " has ", bytes->size(),
                       " bytes"));
  }
  if (read.offset() == request.offset() && request.offset() > 0) {
    const uint64_t from =
        request.offset() -
        std::min<uint64_t>(request.offset(), TakeDownloadReactor::kResumeCheckBytes);
    if (Crc32(std::string_view(*bytes).substr(from, request.offset() - from)) !=
        request.check_crc32()) {
      return fail(grpc::StatusCode::ABORTED, StrCat("cannot resume at byte ", request.offset(),
                                                    ": the bytes before it are not those of ", what,
                                                    "; download it from the start"));
    }
  }
  const size_t n = std::min<size_t>(read.max_bytes(), bytes->size() - read.offset());
  out.set_data(bytes->substr(read.offset(), n));
  out.set_last(read.offset() + n == bytes->size());
  out.set_file_bytes(bytes->size());
  return out;
}

}  // namespace

void TakeHandler::SetCluster(ClusterNode* cluster) {
  cluster_ = cluster;
  if (store_ == nullptr) return;
  cluster_->SetTakeStore(store_.get());
  cluster_->ServeTakes(
      [this](const v1::ListTakesRequest& request) {
        std::vector<v1::TakeInfo> out;
        for (const TakeInfo& take : store_->List(request.actor()))
          ToProto(take, &out.emplace_back());
        return out;
      },
      [this](const v1::ClusterDownloadRequest& read) { return ReadChunk(*store_, read); });
}

std::string TakeHandler::Resolve(const std::string& take) const {
  if (cluster_ == nullptr || store_->Get(take).ok()) return take;
  std::string latest = take;
  int latest_segment = 0;
  const std::string prefix = StrCat(take, ".seg");
  for (const TakeInfo& info : store_->List("")) {
    if (!info.take.starts_with(prefix)) continue;
    const int segment = std::atoi(info.take.c_str() + prefix.size());
    if (segment > latest_segment) {
      latest_segment = segment;
      latest = info.take;
    }
  }
  return latest;
}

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
  absl::StatusOr<TakeInfo> found = store_->Get(Resolve(take));
  if (!found.ok() && found.status().code() == absl::StatusCode::kNotFound && cluster_ != nullptr) {
    // Held by another server of the cluster.
    v1::ListTakesRequest all;
    for (const v1::TakeInfo& info : cluster_->RemoteTakes(all)) {
      if (info.take() == take) {
        *actor = info.actor();
        return grpc::Status::OK;
      }
    }
  }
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
  if (cluster_ != nullptr) {
    cluster_->OnTakeStarted(started->actor, started->take, started->started_unix_ns);
  }
  ToProto(*started, response);
  return Finished(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* TakeHandler::Stop(grpc::CallbackServerContext* context,
                                            const v1::StopTakeRequest& request,
                                            v1::TakeInfo* response) {
  absl::StatusOr<TakeInfo> stopped = store_->Stop(Resolve(request.take()));
  if (!stopped.ok()) return Finished(context, ToGrpc(stopped.status()));
  if (cluster_ != nullptr) cluster_->OnTakeEnded(stopped->actor);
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
  if (cluster_ != nullptr) {
    for (v1::TakeInfo& take : cluster_->RemoteTakes(request)) {
      if (visible(take.actor())) *response->add_takes() = std::move(take);
    }
    // Newest first, over every server's.
    std::stable_sort(response->mutable_takes()->begin(), response->mutable_takes()->end(),
                     [](const v1::TakeInfo& a, const v1::TakeInfo& b) {
                       return a.started_unix_ns() > b.started_unix_ns();
                     });
  }
  return Finished(context, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::TakeChunk>* TakeHandler::Download(
    const v1::DownloadTakeRequest& request) {
  absl::StatusOr<std::string> path = store_->FilePath(request.take(), request.file());
  if (!path.ok() && path.status().code() == absl::StatusCode::kNotFound && cluster_ != nullptr &&
      !store_->Get(request.take()).ok()) {
    return new RemoteDownloadReactor(cluster_, request);
  }
  if (!path.ok()) return new RefusedWriter<v1::TakeChunk>(ToGrpc(path.status()));
  return new TakeDownloadReactor(*path, request);
}

}  // namespace posecast::server
