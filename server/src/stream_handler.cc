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
    Engine::IngestResult result = service_->engine()->Ingest(in_, stream_id_, received_ns);
    if (result.actor && !actors_.count(result.actor.get())) {
      result.actor->AddPublisher(1);
      actors_.emplace(result.actor.get(), result.actor);
    }
    v1::PublishAck ack;
    ToProto(result, in_, received_ns, &ack);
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
// Subscribe: the actor's worker offers each pose; the queue keeps the newest `capacity` frames,
// counting the ones it discards; one write in flight, the next from OnWriteDone. Subscribe is a
// raw method: every write is the pose's shared encoding (EncodedPose, made once per pose) plus
// this subscriber's own fields as a short suffix (pose_wire.h), so fan-out neither copies nor
// serialises a PoseFrame per subscriber.

namespace {

// The shared encoding of a SolvedFrame (its `encoded`): slices that every write references.
struct EncodedPose {
  grpc::Slice base;
  grpc::Slice globals;  // empty unless the frame has globals
};

grpc::Slice SerializeToSlice(const google::protobuf::MessageLite& message) {
  const size_t size = message.ByteSizeLong();
  grpc_slice slice = grpc_slice_malloc(size);
  message.SerializeWithCachedSizesToArray(GRPC_SLICE_START_PTR(slice));
  return grpc::Slice(slice, grpc::Slice::STEAL_REF);
}

std::shared_ptr<const void> EncodePose(const SolvedFrame& frame) {
  auto encoded = std::make_shared<EncodedPose>();
  encoded->base = SerializeToSlice(frame.base);
  if (frame.has_globals) encoded->globals = SerializeToSlice(frame.globals);
  return encoded;
}

}  // namespace

class SubscribeReactor : public grpc::ServerWriteReactor<grpc::ByteBuffer>, public PoseSink {
 public:
  SubscribeReactor(StreamHandler* service, StreamAccess access, std::shared_ptr<Actor> actor,
                   bool globals, size_t capacity)
      : service_(service),
        access_(std::move(access)),
        actor_(std::move(actor)),
        globals_(globals),
        capacity_(capacity) {
    service_->metrics()->subscribers.Add(1);
    actor_->AddSubscriber(this);
  }

  bool wants_globals() const override { return globals_; }

  void Offer(const std::shared_ptr<const SolvedFrame>& frame) override {
    {
      std::unique_lock lock(mu_);
      if (finishing_ || cancelled_) return;
      if (grpc::Status allowed = access_.Check(); !allowed.ok()) {
        EndLocked(std::move(lock), std::move(allowed));
        return;
      }
      if (queue_.size() >= capacity_) {
        queue_.pop_front();
        ++missed_since_last_;
        service_->metrics()->frames_missed.Add();
      }
      queue_.push_back(frame);
      if (write_in_flight_) return;
      write_in_flight_ = true;
      PrepareLocked();
    }
    StartWrite(&out_);
  }

  void Drain(const absl::Status& status) override {
    std::unique_lock lock(mu_);
    if (drain_) return;  // the first reason stands (a deleted actor's, then the shutdown's)
    drain_ = true;
    drain_status_ = ToGrpc(status);
    MaybeFinishLocked(std::move(lock), grpc::Status::OK);
  }

  void OnWriteDone(bool ok) override {
    std::unique_lock lock(mu_);
    write_in_flight_ = false;
    if (!ok) {
      cancelled_ = true;
      queue_.clear();
      MaybeFinishLocked(std::move(lock), grpc::Status::CANCELLED);
      return;
    }
    service_->metrics()->frames_out.Add();
    if (!queue_.empty() && !cancelled_) {
      write_in_flight_ = true;
      PrepareLocked();
      lock.unlock();
      StartWrite(&out_);
      return;
    }
    MaybeFinishLocked(std::move(lock), grpc::Status::OK);
  }

  void OnCancel() override {
    std::unique_lock lock(mu_);
    EndLocked(std::move(lock), grpc::Status::CANCELLED);
  }

  void OnDone() override {
    actor_->RemoveSubscriber(this);
    service_->metrics()->subscribers.Add(-1);
    delete this;
  }

 private:
  void PrepareLocked() {
    std::shared_ptr<const SolvedFrame> frame = std::move(queue_.front());
    queue_.pop_front();
    // Every frame the engine delivers was encoded by the service's encoder; encode here only
    // if one somehow was not.
    std::shared_ptr<const void> holder = frame->encoded ? frame->encoded : EncodePose(*frame);
    const auto& encoded = *static_cast<const EncodedPose*>(holder.get());
    ++delivered_total_;
    missed_total_ += missed_since_last_;
    const int64_t sent_ns = NowNs();
    uint8_t suffix[kMaxSubscriberSuffixBytes];
    const v1::StageTimestamps& stages = frame->base.timestamps();
    const size_t suffix_size =
        EncodeSubscriberSuffix({.stamps = {.capture_ns = stages.capture_ns(),
                                           .received_ns = stages.received_ns(),
                                           .dequeued_ns = stages.dequeued_ns(),
                                           .solved_ns = stages.solved_ns(),
                                           .sent_ns = sent_ns},
                                .missed = missed_since_last_,
                                .delivered_total = delivered_total_,
                                .missed_total = missed_total_},
                               suffix);
    missed_since_last_ = 0;
    // The shared slices are referenced, not copied; the suffix (usually under grpc's inline
    // slice size) is copied.
    std::array<grpc::Slice, 3> slices;
    size_t n = 0;
    slices[n++] = encoded.base;
    if (globals_ && frame->has_globals) slices[n++] = encoded.globals;
    slices[n++] = grpc::Slice(suffix, suffix_size);
    grpc::ByteBuffer message(slices.data(), n);
    out_.Swap(&message);
    ServiceMetrics* m = service_->metrics();
    m->stage(Stage::kFanout).Observe((sent_ns - frame->solved_ns) * 1e-9);
    m->stage(Stage::kEndToEnd).Observe((sent_ns - frame->capture_ns) * 1e-9);
  }

  // Drops what is queued and finishes with `status` once no write is in flight.
  void EndLocked(std::unique_lock<std::mutex> lock, grpc::Status status) {
    cancelled_ = true;
    queue_.clear();
    if (end_status_.ok()) end_status_ = status;
    MaybeFinishLocked(std::move(lock), std::move(status));
  }

  void MaybeFinishLocked(std::unique_lock<std::mutex> lock, grpc::Status status) {
    if (finishing_ || write_in_flight_) return;
    if (!cancelled_ && !(drain_ && queue_.empty())) return;
    finishing_ = true;
    lock.unlock();
    Finish(!end_status_.ok() ? end_status_ : drain_ ? drain_status_ : status);
  }

  StreamHandler* const service_;
  StreamAccess access_;  // under mu_
  const std::shared_ptr<Actor> actor_;
  const bool globals_;
  const size_t capacity_;

  std::mutex mu_;
  std::deque<std::shared_ptr<const SolvedFrame>> queue_;
  grpc::ByteBuffer out_;  // the write in flight
  bool write_in_flight_ = false;
  bool finishing_ = false;
  bool cancelled_ = false;
  bool drain_ = false;
  grpc::Status drain_status_;  // what a drained stream ends with
  grpc::Status end_status_;    // why the stream was ended early (OK: it was not)
  uint64_t missed_since_last_ = 0;
  uint64_t missed_total_ = 0;
  uint64_t delivered_total_ = 0;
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
  return new SubscribeReactor(this, std::move(access), std::move(actor),
                              request->include_global_transforms(), capacity);
}

}  // namespace posecast::server
