#include "posecast/server/actor.h"

#include <algorithm>

#include "posecast/core/str_cat.h"
#include "posecast/server/wire_convert.h"

namespace posecast::server {

Actor::Actor(std::string name, int64_t created_ns, int input_queue_frames)
    : name_(std::move(name)),
      created_ns_(created_ns),
      queue_(static_cast<size_t>(std::clamp(input_queue_frames, 1, kMaxInputQueueFrames))) {}

Actor::IngestOutcome Actor::Ingest(PendingFrame frame, uint64_t stream_id) {
  IngestOutcome out;
  std::lock_guard lock(slot_mu_);
  if (has_sequence_ && stream_id == last_stream_id_) {
    if (frame.sequence == last_sequence_) {
      out.reason = v1::REJECT_REASON_DUPLICATE_SEQUENCE;
      out.message = StrCat("sequence ", frame.sequence, " was already accepted");
    } else if (frame.sequence < last_sequence_) {
      out.reason = v1::REJECT_REASON_STALE_SEQUENCE;
      out.message =
          StrCat("sequence ", frame.sequence, " is older than the last accepted ", last_sequence_);
    }
    if (out.reason != v1::REJECT_REASON_UNSPECIFIED) {
      frames_rejected_.fetch_add(1, std::memory_order_relaxed);
      return out;
    }
  }
  has_sequence_ = true;
  last_stream_id_ = stream_id;
  last_sequence_ = frame.sequence;
  last_sequence_seen_.store(frame.sequence, std::memory_order_relaxed);
  last_frame_ns_.store(frame.received_ns, std::memory_order_relaxed);
  frames_received_.fetch_add(1, std::memory_order_relaxed);
  if (num_taps_.load(std::memory_order_acquire) > 0) {
    std::lock_guard taps(taps_mu_);
    for (const std::shared_ptr<SensorTap>& tap : taps_) tap->Add(frame);
  }
  if (queue_count_ == queue_.size()) {
    // Full: the oldest waiting frame gives way (synthesis fell behind; the newest wins).
    queue_head_ = (queue_head_ + 1) % queue_.size();
    --queue_count_;
    out.superseded = true;
    frames_dropped_.fetch_add(1, std::memory_order_relaxed);
  }
  queue_[(queue_head_ + queue_count_) % queue_.size()] = std::move(frame);
  ++queue_count_;
  if (!scheduled_) {
    scheduled_ = true;
    out.schedule = true;
  }
  return out;
}

bool Actor::TakePending(PendingFrame* out) {
  std::lock_guard lock(slot_mu_);
  if (queue_count_ == 0) {
    scheduled_ = false;
    return false;
  }
  *out = std::move(queue_[queue_head_]);
  queue_head_ = (queue_head_ + 1) % queue_.size();
  --queue_count_;
  busy_ = true;
  return true;
}

int Actor::frames_waiting() const {
  std::lock_guard lock(slot_mu_);
  return static_cast<int>(queue_count_);
}

bool Actor::FinishWork() {
  std::lock_guard lock(slot_mu_);
  busy_ = false;
  if (queue_count_ > 0) return true;
  scheduled_ = false;
  return false;
}

void Actor::AddSubscriber(PoseSink* sink) {
  std::lock_guard lock(subscribers_mu_);
  subscribers_.push_back(sink);
  if (sink->is_subscription()) ++subscriptions_;
  if (sink->wants_globals()) wants_globals_.fetch_add(1, std::memory_order_relaxed);
  if (!closed_.ok()) sink->Drain(closed_);  // subscribed as the actor was being deleted
}

void Actor::RemoveSubscriber(PoseSink* sink) {
  std::lock_guard lock(subscribers_mu_);
  auto it = std::find(subscribers_.begin(), subscribers_.end(), sink);
  if (it == subscribers_.end()) return;
  subscribers_.erase(it);
  if (sink->is_subscription()) --subscriptions_;
  if (sink->wants_globals()) wants_globals_.fetch_sub(1, std::memory_order_relaxed);
}

int Actor::num_subscribers() const {
  std::lock_guard lock(subscribers_mu_);
  return subscriptions_;
}

void Actor::Deliver(const std::shared_ptr<const SolvedFrame>& frame) {
  std::lock_guard lock(subscribers_mu_);
  for (PoseSink* sink : subscribers_) sink->Offer(frame);
}

int Actor::DrainSubscribersWith(const absl::Status& status, bool close) {
  std::lock_guard lock(subscribers_mu_);
  if (close) closed_ = status;
  for (PoseSink* sink : subscribers_) sink->Drain(status);
  return subscriptions_;
}

ActorSnapshot Actor::Snapshot() const {
  ActorSnapshot out;
  out.name = name_;
  out.publishers = publishers();
  out.subscribers = num_subscribers();
  out.frames_received = frames_received_.load(std::memory_order_relaxed);
  out.frames_rejected = frames_rejected_.load(std::memory_order_relaxed);
  out.frames_dropped = frames_dropped_.load(std::memory_order_relaxed);
  out.frames_synthesized = frames_synthesized_.load(std::memory_order_relaxed);
  out.last_sequence = last_sequence_seen_.load(std::memory_order_relaxed);
  out.last_frame_ns = last_frame_ns_.load(std::memory_order_relaxed);
  out.created_ns = created_ns_;
  std::lock_guard lock(body_mu_);
  out.calibrated = body_ != nullptr;
  out.recording_take = recording_take_;
  return out;
}

void Actor::FillInfo(v1::ActorInfo* info) const { ToProto(Snapshot(), nullptr, info); }

std::shared_ptr<const ActorBody> Actor::BeginRecording(const std::string& take) {
  std::lock_guard lock(body_mu_);
  recording_take_ = take;
  return body_;
}

std::string Actor::recording_take() const {
  std::lock_guard lock(body_mu_);
  return recording_take_;
}

void Actor::EndRecording(const std::string& take) {
  std::lock_guard lock(body_mu_);
  if (recording_take_ == take) recording_take_.clear();
}

absl::Status Actor::ChangeBody(std::shared_ptr<const ActorBody> body,
                               const std::function<absl::Status()>& commit) {
  std::lock_guard lock(body_mu_);
  if (!recording_take_.empty()) {
    return absl::FailedPreconditionError(StrCat("actor '", name_, "' is being recorded (take '",
                                                recording_take_,
                                                "'); stop the take before changing its "
                                                "calibration"));
  }
  if (commit) {
    if (absl::Status s = commit(); !s.ok()) return s;
  }
  body_ = std::move(body);
  body_version_.fetch_add(1, std::memory_order_acq_rel);
  return absl::OkStatus();
}

void Actor::SetBody(std::shared_ptr<const ActorBody> body) {
  std::lock_guard lock(body_mu_);
  body_ = std::move(body);
  body_version_.fetch_add(1, std::memory_order_acq_rel);
}

std::shared_ptr<const ActorBody> Actor::body() const {
  std::lock_guard lock(body_mu_);
  return body_;
}

void Actor::AddTap(std::shared_ptr<SensorTap> tap) {
  std::lock_guard lock(taps_mu_);
  taps_.push_back(std::move(tap));
  num_taps_.store(static_cast<int>(taps_.size()), std::memory_order_release);
}

void Actor::RemoveTap(const SensorTap* tap) {
  std::lock_guard lock(taps_mu_);
  std::erase_if(taps_, [tap](const std::shared_ptr<SensorTap>& t) { return t.get() == tap; });
  num_taps_.store(static_cast<int>(taps_.size()), std::memory_order_release);
}

void FrameTap::Add(const PendingFrame& frame) {
  std::lock_guard lock(mu_);
  if (samples_.size() < max_frames_) samples_.push_back({frame.frame, frame.capture_ns});
}

std::vector<FrameTap::Sample> FrameTap::Snapshot() const {
  std::lock_guard lock(mu_);
  return samples_;
}

}  // namespace posecast::server
