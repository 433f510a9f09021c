#include "stream_handler.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <deque>
#include <map>

#include "posecast/core/str_cat.h"
#include "posecast/server/pose_wire.h"
#include "posecast/server/wire_convert.h"
#include "rpc_util.h"
#include "subscribe_reactor.h"

namespace posecast::server {
namespace {

constexpr size_t kMaxPendingAcks = 64;  // reading pauses beyond this (back-pressure)

}  // namespace

// ---------------------------------------------------------------------------------------------
// Publish: one read and one write (ack) in flight; acks are queued in frame order; reading pauses
// while kMaxPendingAcks acks wait, so a client that never reads its acks is slowed, not the
// server's memory grown.
class PublishReactor : public grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck> {
 public:
  PublishReactor(StreamHandler* service, StreamAccess access)
      : service_(service),
        access_(std::move(access)),
        stream_id_(service->engine()->NewStreamId()) {
    service_->metrics()->publishers.Add(1);
    StartRead(&in_);
  }

  void OnReadDone(bool ok) override {
    if (!ok) {
      std::unique_lock lock(mu_);
      reads_done_ = true;
      MaybeFinishLocked(std::move(lock), grpc::Status::OK);
      return;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const int64_t received_ns = NowNs();
    ServiceMetrics* m = service_->metrics();
    size_t bytes = in_.ByteSizeLong();
    if (bytes > static_cast<size_t>(service_->options().max_frame_bytes)) {
      m->reject(RejectKind::kOversized).Add();
      RequestFinish(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                 StrCat("sensor frame of ", bytes, " bytes exceeds the limit of ",
                                        service_->options().max_frame_bytes, " bytes")));
      return;
    }
    // A token reload since the stream opened, then the frame's actor (Authorizer, Publish).
    if (grpc::Status s = access_.Check(in_.actor()); !s.ok()) {
      RequestFinish(std::move(s));
      return;
    }
    v1::PublishAck ack;
    ClusterNode::Routed routed;
    if (ClusterNode* cluster = service_->cluster()) {
      routed = cluster->RouteFrame(in_, stream_id_, received_ns);
    }
    if (routed.route == ClusterNode::Route::kLocal) {
      Engine::IngestResult result = service_->engine()->Ingest(in_, stream_id_, received_ns);
      if (result.actor && !actors_.count(result.actor.get())) {
        result.actor->AddPublisher(1);
        actors_.emplace(result.actor.get(), result.actor);
      }
      ToProto(result, in_, received_ns, &ack);
    } else {
      // Forwarded to the actor's owner (accepted here; the owner's own checks apply there),
      // or refused: nobody owns the actor and it could not be claimed.
      ack.set_actor(in_.actor());
      ack.set_sequence(in_.sequence());
      ack.set_accepted(routed.route == ClusterNode::Route::kForwarded);
      if (!ack.accepted()) {
        ack.set_reason(v1::REJECT_REASON_NOT_READY);
        m->reject(RejectKind::kNotReady).Add();
      }
      ack.set_message(std::move(routed.message));
      ack.set_t_received_ns(received_ns);
    }
    m->stage(Stage::kIngest)
        .Observe(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());

    bool write = false;
    bool read = false;
    {
      std::lock_guard lock(mu_);
      if (finishing_ || finish_requested_) return;
      acks_.push_back(std::move(ack));
      if (!write_in_flight_) {
        write = true;
        write_in_flight_ = true;
        out_ = std::move(acks_.front());
        acks_.pop_front();
      }
      if (acks_.size() < kMaxPendingAcks) {
        read = true;
      } else {
        read_paused_ = true;
      }
    }
    if (write) StartWrite(&out_);
    if (read) StartRead(&in_);
  }

  void OnWriteDone(bool ok) override {
    std::unique_lock lock(mu_);
    write_in_flight_ = false;
    if (!ok) {
      acks_.clear();
      finish_requested_ = true;
      pending_status_ = grpc::Status(grpc::StatusCode::CANCELLED, "the client went away");
      MaybeFinishLocked(std::move(lock), pending_status_);
      return;
    }
    if (!acks_.empty()) {
      write_in_flight_ = true;
      out_ = std::move(acks_.front());
      acks_.pop_front();
      bool resume = read_paused_ && acks_.size() < kMaxPendingAcks / 2 && !finish_requested_;
      if (resume) read_paused_ = false;
      lock.unlock();
      StartWrite(&out_);
      if (resume) StartRead(&in_);
      return;
    }
    if (read_paused_ && !finish_requested_) {
      read_paused_ = false;
      lock.unlock();
      StartRead(&in_);
      return;
    }
    MaybeFinishLocked(std::move(lock), pending_status_);
  }

  // Finishes with `status` once the queued acks are written. Safe from any thread.
  void RequestFinish(grpc::Status status) {
    std::unique_lock lock(mu_);
    if (finish_requested_ || finishing_) return;
    finish_requested_ = true;
    pending_status_ = std::move(status);
    MaybeFinishLocked(std::move(lock), pending_status_);
  }

  void OnDone() override {
    service_->Unregister(this);
    for (auto& [ptr, actor] : actors_) actor->AddPublisher(-1);
    service_->metrics()->publishers.Add(-1);
    delete this;
  }

 private:
  // Finishes when nothing is being written and either the client half-closed or a finish was
  // requested. Finish runs outside the lock.
  void MaybeFinishLocked(std::unique_lock<std::mutex> lock, grpc::Status status) {
    if (finishing_ || write_in_flight_ || !acks_.empty()) return;
    if (!reads_done_ && !finish_requested_) return;
    finishing_ = true;
    grpc::Status final_status = finish_requested_ ? pending_status_ : status;
    lock.unlock();
    Finish(final_status);
  }

  StreamHandler* const service_;
  StreamAccess access_;  // touched only by OnReadDone
  const uint64_t stream_id_;
  v1::SensorFrame in_;
  // Touched only by OnReadDone (reads are serialised) and OnDone.
  std::map<const Actor*, std::shared_ptr<Actor>> actors_;

  std::mutex mu_;
  v1::PublishAck out_;
  std::deque<v1::PublishAck> acks_;
  bool write_in_flight_ = false;
  bool reads_done_ = false;
  bool read_paused_ = false;
  bool finish_requested_ = false;
  bool finishing_ = false;
  grpc::Status pending_status_;
};

// ---------------------------------------------------------------------------------------------

StreamHandler::StreamHandler(const ServiceOptions& options, Engine* engine, ServiceMetrics* metrics)
    : options_(options), engine_(engine), metrics_(metrics) {
  engine_->SetFrameEncoder(EncodePose);
}

void StreamHandler::Unregister(PublishReactor* r) {
  std::lock_guard lock(live_mu_);
  publishers_.erase(r);
}

void StreamHandler::StopPublishers() {
  std::lock_guard lock(live_mu_);
  publishers_stopped_ = true;
  for (PublishReactor* r : publishers_) r->RequestFinish(ShuttingDown());
}

grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck>* StreamHandler::Publish(
    StreamAccess access) {
  std::lock_guard lock(live_mu_);
  if (publishers_stopped_) return new RefusedBidi(ShuttingDown());
  auto* reactor = new PublishReactor(this, std::move(access));
  publishers_.insert(reactor);
  return reactor;
}

grpc::ServerWriteReactor<grpc::ByteBuffer>* StreamHandler::Subscribe(
    const grpc::ByteBuffer& raw_request, StreamAccess access) {
  using Refused = RefusedWriter<grpc::ByteBuffer>;
  v1::SubscribeRequest parsed;
  grpc::ByteBuffer raw_copy(raw_request);  // Deserialize consumes its buffer; this shares slices
  if (!grpc::SerializationTraits<v1::SubscribeRequest>::Deserialize(&raw_copy, &parsed).ok()) {
    return new Refused(
        grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                     "Subscribe: the request is not a posecast.v1.SubscribeRequest"));
  }
  const v1::SubscribeRequest* request = &parsed;
  if (!engine_->ready()) return new Refused(NotReady());
  std::lock_guard lock(live_mu_);
  if (publishers_stopped_) return new Refused(ShuttingDown());
  std::shared_ptr<Actor> actor = engine_->FindActor(request->actor());
  if (!actor) {
    if (!request->wait_for_actor() || !engine_->auto_create_actors()) {
      return new Refused(grpc::Status(grpc::StatusCode::NOT_FOUND,
                                      StrCat("no actor named '", request->actor(), "'")));
    }
    absl::StatusOr<std::shared_ptr<Actor>> created = engine_->GetOrCreateActor(request->actor());
    if (!created.ok()) {
      return new Refused(grpc::Status(created.status().code() == absl::StatusCode::kInvalidArgument
                                          ? grpc::StatusCode::INVALID_ARGUMENT
                                          : grpc::StatusCode::RESOURCE_EXHAUSTED,
                                      std::string(created.status().message())));
    }
    actor = *created;
  }
  size_t capacity = request->queue_size() == 0
                        ? options_.default_queue_size
                        : std::min<size_t>(request->queue_size(), options_.max_queue_size);
  return NewSubscribeReactor(metrics_, std::move(access), std::move(actor),
                             request->include_global_transforms(), capacity);
}

}  // namespace posecast::server
