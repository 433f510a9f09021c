#include "subscribe_reactor.h"

#include <array>
#include <deque>
#include <mutex>

#include "posecast/server/engine.h"
#include "posecast/server/pose_wire.h"
#include "posecast/server/wire_convert.h"
#include "rpc_util.h"

namespace posecast::server {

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

// One Subscribe stream (subscribe_reactor.h).
class SubscribeReactor : public grpc::ServerWriteReactor<grpc::ByteBuffer>, public PoseSink {
 public:
  SubscribeReactor(ServiceMetrics* metrics, StreamAccess access, std::shared_ptr<Actor> actor,
                   bool globals, size_t capacity)
      : metrics_(metrics),
        access_(std::move(access)),
        actor_(std::move(actor)),
        globals_(globals),
        capacity_(capacity) {
    metrics_->subscribers.Add(1);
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
        metrics_->frames_missed.Add();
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
    metrics_->frames_out.Add();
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
    metrics_->subscribers.Add(-1);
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
    // The whole StageTimestamps again (pose_wire.h says why); an edge's frames hold the stamps
    // it read from the shared encoding (DecodeStageStamps).
    const v1::StageTimestamps& stages = frame->base.timestamps();
    const size_t suffix_size =
        EncodeSubscriberSuffix({.stamps = {.capture_ns = frame->capture_ns,
                                           .received_ns = stages.received_ns(),
                                           .dequeued_ns = stages.dequeued_ns(),
                                           .solved_ns = frame->solved_ns,
                                           .sent_ns = sent_ns},
                                .missed = missed_since_last_,
                                .delivered_total = delivered_total_,
                                .missed_total = missed_total_},
                               suffix);
    missed_since_last_ = 0;
    // The shared slices are referenced, not copied; the suffix (usually under grpc's inline
    // slice size) is copied.
    std::array<grpc::Slice, 4> slices;
    size_t n = 0;
    slices[n++] = encoded.base;
    if (globals_ && frame->has_globals) slices[n++] = encoded.globals;
    if (encoded.overrides.size() > 0) slices[n++] = encoded.overrides;
    slices[n++] = grpc::Slice(suffix, suffix_size);
    grpc::ByteBuffer message(slices.data(), n);
    out_.Swap(&message);
    ServiceMetrics* m = metrics_;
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

  ServiceMetrics* const metrics_;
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

grpc::ServerWriteReactor<grpc::ByteBuffer>* NewSubscribeReactor(ServiceMetrics* metrics,
                                                                StreamAccess access,
                                                                std::shared_ptr<Actor> actor,
                                                                bool globals, size_t capacity) {
  return new SubscribeReactor(metrics, std::move(access), std::move(actor), globals, capacity);
}

}  // namespace posecast::server
