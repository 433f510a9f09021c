#include "posecast/server/service.h"

#include <algorithm>
#include <cstdio>
#include <deque>

#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/pose_wire.h"
#include "proto_fill.h"
#include "spdlog/spdlog.h"

namespace posecast::server {
namespace {

constexpr size_t kMaxPendingAcks = 64;  // reading pauses beyond this (back-pressure)
constexpr std::chrono::milliseconds kTickerPeriod{20};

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

grpc::Status ToGrpc(const absl::Status& status) {
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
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

grpc::Status NotReady() {
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the database is still loading");
}

bool MayView(const TokenGrant* grant, std::string_view actor) {
  return grant == nullptr || grant->MayView(actor);
}
bool IsViewer(const TokenGrant* grant) { return grant == nullptr || grant->IsViewerOrAdmin(); }
bool MayAdminister(const TokenGrant* grant, std::string_view actor) {
  return grant == nullptr || grant->MayAdminister(actor);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Publish: one read and one write (ack) in flight; acks are queued in frame order; reading pauses
// while kMaxPendingAcks acks wait, so a client that never reads its acks is slowed, not the
// server's memory grown.
class PublishReactor : public grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck> {
 public:
  PublishReactor(PoseCastService* service, PoseCastService::Caller auth)
      : service_(service), auth_(std::move(auth)), stream_id_(service->engine()->NewStreamId()) {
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
    if (grpc::Status s = service_->Recheck(&auth_, PoseCastService::Stream::kPublish); !s.ok()) {
      RequestFinish(std::move(s));
      return;
    }
    if (auth_.grant != nullptr && !auth_.grant->MayPublish(in_.actor())) {
      m->reject(RejectKind::kPermissionDenied).Add();
      RequestFinish(grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                                 StrCat("this token may not publish actor '", in_.actor(), "'")));
      return;
    }
    Engine::IngestResult result = service_->engine()->Ingest(in_, stream_id_, received_ns);
    if (result.actor && !actors_.count(result.actor.get())) {
      result.actor->AddPublisher(1);
      actors_.emplace(result.actor.get(), result.actor);
    }
    v1::PublishAck ack;
    ack.set_actor(in_.actor());
    ack.set_sequence(in_.sequence());
    ack.set_accepted(result.reason == v1::REJECT_REASON_UNSPECIFIED);
    ack.set_reason(result.reason);
    ack.set_message(result.message);
    ack.set_t_received_ns(received_ns);
    if (result.actor) ack.set_actor_frames_dropped(result.actor->frames_dropped());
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

  PoseCastService* const service_;
  PoseCastService::Caller auth_;  // touched only by OnReadDone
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
  SubscribeReactor(PoseCastService* service, PoseCastService::Caller auth,
                   std::shared_ptr<Actor> actor, bool globals, size_t capacity)
      : service_(service),
        auth_(std::move(auth)),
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
      if (grpc::Status allowed = service_->Recheck(&auth_, PoseCastService::Stream::kSubscribe);
          !allowed.ok()) {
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

  PoseCastService* const service_;
  PoseCastService::Caller auth_;  // under mu_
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
// WatchStats: the service's ticker calls Tick(); a figure is written when the interval is due
// and no write is in flight.
class StatsReactor : public grpc::ServerWriteReactor<v1::ServerStats> {
 public:
  StatsReactor(PoseCastService* service, PoseCastService::Caller auth,
               std::chrono::milliseconds interval, bool include_actors)
      : service_(service),
        auth_(std::move(auth)),
        interval_(interval),
        include_actors_(include_actors) {
    previous_ = service_->TakeSnapshot();
    next_due_ = std::chrono::steady_clock::now() + interval_;
  }

  void Tick(std::chrono::steady_clock::time_point now) {
    {
      std::unique_lock lock(mu_);
      if (finishing_ || write_in_flight_ || now < next_due_) return;
      if (grpc::Status allowed = service_->Recheck(&auth_, PoseCastService::Stream::kWatchStats);
          !allowed.ok()) {
        stop_ = true;
        MaybeFinishLocked(std::move(lock), std::move(allowed));
        return;
      }
      next_due_ = now + interval_;
      write_in_flight_ = true;
      StatsSnapshot snapshot = service_->TakeSnapshot();
      out_.Clear();
      service_->FillStats(previous_, snapshot, include_actors_, &out_);
      previous_ = snapshot;
    }
    StartWrite(&out_);
  }

  void Stop() {
    std::unique_lock lock(mu_);
    stop_ = true;
    MaybeFinishLocked(std::move(lock), grpc::Status::OK);
  }

  void OnWriteDone(bool ok) override {
    std::unique_lock lock(mu_);
    write_in_flight_ = false;
    if (!ok) stop_ = true;
    MaybeFinishLocked(std::move(lock), ok ? grpc::Status::OK : grpc::Status::CANCELLED);
  }

  void OnCancel() override {
    std::unique_lock lock(mu_);
    stop_ = true;
    MaybeFinishLocked(std::move(lock), grpc::Status::CANCELLED);
  }

  void OnDone() override {
    service_->Unregister(this);
    delete this;
  }

 private:
  void MaybeFinishLocked(std::unique_lock<std::mutex> lock, grpc::Status status) {
    if (!stop_ || finishing_ || write_in_flight_) return;
    finishing_ = true;
    lock.unlock();
    Finish(status);
  }

  PoseCastService* const service_;
  PoseCastService::Caller auth_;  // under mu_
  const std::chrono::milliseconds interval_;
  const bool include_actors_;
  std::mutex mu_;
  StatsSnapshot previous_;
  std::chrono::steady_clock::time_point next_due_;
  v1::ServerStats out_;
  bool write_in_flight_ = false;
  bool stop_ = false;
  bool finishing_ = false;
};

// ---------------------------------------------------------------------------------------------

PoseCastService::PoseCastService(ServiceOptions options, Engine* engine, ServiceMetrics* metrics,
                                 const TokenStore* tokens)
    : options_(options),
      engine_(engine),
      metrics_(metrics),
      tokens_(tokens),
      start_ns_(NowNs()),
      calibrations_(std::make_unique<CalibrationSessions>(engine)),
      ticker_([this] { TickerLoop(); }) {
  engine_->SetFrameEncoder(EncodePose);
}

PoseCastService::~PoseCastService() {
  calibrations_->Shutdown();
  {
    std::lock_guard lock(ticker_mu_);
    ticker_stop_ = true;
  }
  ticker_cv_.notify_all();
  ticker_.join();
}

void PoseCastService::TickerLoop() {
  std::unique_lock lock(ticker_mu_);
  while (!ticker_stop_) {
    ticker_cv_.wait_for(lock, kTickerPeriod);
    if (ticker_stop_) break;
    lock.unlock();
    {
      std::lock_guard live(live_mu_);
      auto now = std::chrono::steady_clock::now();
      for (StatsReactor* r : watchers_) r->Tick(now);
    }
    lock.lock();
  }
}

PoseCastService::Caller PoseCastService::Authenticate(const grpc::CallbackServerContext* context) {
  Caller caller;
  if (tokens_ == nullptr) return caller;
  const auto& metadata = context->client_metadata();
  auto it = metadata.find("authorization");
  if (it == metadata.end()) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status = grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                                 "missing 'authorization: Bearer <token>' metadata");
    return caller;
  }
  std::string_view value(it->second.data(), it->second.size());
  std::optional<std::string_view> token = ParseBearer(value);
  if (!token) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status =
        grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "expected 'authorization: Bearer <token>'");
    return caller;
  }
  TokenStore::Lookup lookup = tokens_->Find(*token);
  if (lookup.grant == nullptr) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    caller.status = grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "unknown token");
    return caller;
  }
  caller.grant = lookup.grant;
  caller.table = std::move(lookup.table);
  caller.token = std::string(*token);
  caller.generation = lookup.generation;
  return caller;
}

grpc::Status PoseCastService::MayStream(const Caller& caller, Stream stream) {
  if (caller.grant == nullptr) return grpc::Status::OK;
  switch (stream) {
    case Stream::kPublish:
      if (caller.grant->role != Role::kViewer) return grpc::Status::OK;
      return Forbidden("a viewer token may not publish");
    case Stream::kSubscribe:
      if (caller.grant->IsViewerOrAdmin()) return grpc::Status::OK;
      return Forbidden("subscribing needs a viewer or admin token");
    case Stream::kWatchStats:
      if (caller.grant->IsViewerOrAdmin()) return grpc::Status::OK;
      return Forbidden("watching stats needs a viewer or admin token");
  }
  return grpc::Status::OK;
}

grpc::Status PoseCastService::Recheck(Caller* caller, Stream stream) {
  if (tokens_ == nullptr || caller->generation == tokens_->generation()) return grpc::Status::OK;
  TokenStore::Lookup lookup = tokens_->Find(caller->token);
  if (lookup.grant == nullptr) {
    metrics_->reject(RejectKind::kUnauthenticated).Add();
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "the token was revoked (the server reloaded its tokens file)");
  }
  caller->grant = lookup.grant;
  caller->table = std::move(lookup.table);
  caller->generation = lookup.generation;
  return MayStream(*caller, stream);
}

grpc::Status PoseCastService::Forbidden(std::string what) {
  metrics_->reject(RejectKind::kPermissionDenied).Add();
  return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, std::move(what));
}

grpc::ServerUnaryReactor* PoseCastService::Refuse(grpc::CallbackServerContext* context,
                                                  grpc::Status status) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  reactor->Finish(std::move(status));
  return reactor;
}

void PoseCastService::Unregister(PublishReactor* r) {
  std::lock_guard lock(live_mu_);
  publishers_.erase(r);
}

void PoseCastService::Unregister(StatsReactor* r) {
  std::lock_guard lock(live_mu_);
  watchers_.erase(r);
}

void PoseCastService::StopPublishers() {
  engine_->StopIngest();
  calibrations_->Shutdown();  // pending captures end with UNAVAILABLE
  std::lock_guard lock(live_mu_);
  publishers_stopped_ = true;
  for (PublishReactor* r : publishers_) {
    r->RequestFinish(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"));
  }
}

void PoseCastService::DrainStreams() {
  engine_->DrainSubscribers();
  std::lock_guard lock(live_mu_);
  watchers_stopped_ = true;
  for (StatsReactor* r : watchers_) r->Stop();
}

grpc::ServerBidiReactor<v1::SensorFrame, v1::PublishAck>* PoseCastService::Publish(
    grpc::CallbackServerContext* context) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return new RefusedBidi(caller.status);
  if (grpc::Status allowed = MayStream(caller, Stream::kPublish); !allowed.ok()) {
    return new RefusedBidi(allowed);
  }
  std::lock_guard lock(live_mu_);
  if (publishers_stopped_) {
    return new RefusedBidi(
        grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"));
  }
  auto* reactor = new PublishReactor(this, std::move(caller));
  publishers_.insert(reactor);
  return reactor;
}

grpc::ServerWriteReactor<grpc::ByteBuffer>* PoseCastService::Subscribe(
    grpc::CallbackServerContext* context, const grpc::ByteBuffer* raw_request) {
  using Refused = RefusedWriter<grpc::ByteBuffer>;
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return new Refused(caller.status);
  if (grpc::Status allowed = MayStream(caller, Stream::kSubscribe); !allowed.ok()) {
    return new Refused(allowed);
  }
  v1::SubscribeRequest parsed;
  grpc::ByteBuffer raw_copy(*raw_request);  // Deserialize consumes its buffer; this shares slices
  if (!grpc::SerializationTraits<v1::SubscribeRequest>::Deserialize(&raw_copy, &parsed).ok()) {
    return new Refused(
        grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                     "Subscribe: the request is not a posecast.v1.SubscribeRequest"));
  }
  const v1::SubscribeRequest* request = &parsed;
  if (!engine_->ready()) return new Refused(NotReady());
  std::lock_guard lock(live_mu_);
  if (publishers_stopped_) {
    return new Refused(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"));
  }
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
  return new SubscribeReactor(this, std::move(caller), std::move(actor),
                              request->include_global_transforms(), capacity);
}

grpc::ServerUnaryReactor* PoseCastService::ListActors(grpc::CallbackServerContext* context,
                                                      const v1::ListActorsRequest* request,
                                                      v1::ListActorsResponse* response) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return Refuse(context, caller.status);
  if (!IsViewer(caller.grant)) {
    return Refuse(context, Forbidden("listing actors needs a viewer or admin token"));
  }
  for (const std::shared_ptr<Actor>& actor : engine_->Actors()) {
    v1::ActorInfo* info = response->add_actors();
    actor->FillInfo(info);
    if (engine_->ready()) {
      info->set_skeleton_name(engine_->skeleton().name());
      info->set_num_dofs(engine_->skeleton().num_dofs());
    }
  }
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::GetActor(grpc::CallbackServerContext* context,
                                                    const v1::GetActorRequest* request,
                                                    v1::ActorInfo* response) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return Refuse(context, caller.status);
  if (!MayView(caller.grant, request->actor())) {
    return Refuse(context,
                  Forbidden(StrCat("this token may not read actor '", request->actor(), "'")));
  }
  std::shared_ptr<Actor> actor = engine_->FindActor(request->actor());
  if (!actor) {
    return Refuse(context, grpc::Status(grpc::StatusCode::NOT_FOUND,
                                        StrCat("no actor named '", request->actor(), "'")));
  }
  actor->FillInfo(response);
  if (engine_->ready()) {
    response->set_skeleton_name(engine_->skeleton().name());
    response->set_num_dofs(engine_->skeleton().num_dofs());
  }
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::CreateActor(grpc::CallbackServerContext* context,
                                                       const v1::CreateActorRequest* request,
                                                       v1::ActorInfo* response) {
  if (grpc::Status allowed = AdminOnly(Authenticate(context), "creating actors"); !allowed.ok()) {
    return Refuse(context, allowed);
  }
  bool created = false;
  absl::StatusOr<std::shared_ptr<Actor>> actor =
      engine_->GetOrCreateActor(request->actor(), &created);
  if (!actor.ok()) {
    bool bad_name = actor.status().code() == absl::StatusCode::kInvalidArgument;
    return Refuse(context, grpc::Status(bad_name ? grpc::StatusCode::INVALID_ARGUMENT
                                                 : grpc::StatusCode::RESOURCE_EXHAUSTED,
                                        std::string(actor.status().message())));
  }
  if (!created) {
    return Refuse(context, grpc::Status(grpc::StatusCode::ALREADY_EXISTS,
                                        StrCat("actor '", request->actor(), "' already exists")));
  }
  (*actor)->FillInfo(response);
  response->set_skeleton_name(engine_->skeleton().name());
  response->set_num_dofs(engine_->skeleton().num_dofs());
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::DeleteActor(grpc::CallbackServerContext* context,
                                                       const v1::DeleteActorRequest* request,
                                                       v1::DeleteActorResponse* response) {
  if (grpc::Status allowed = AdminOnly(Authenticate(context), "deleting actors"); !allowed.ok()) {
    return Refuse(context, allowed);
  }
  // On the calibration thread: it removes the state file and ends the actor's sessions, in
  // order with imports and resets.
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Delete(
      request->actor(), FinishWith<Engine::Deleted>(reactor, [response](Engine::Deleted& deleted) {
        response->set_was_calibrated(deleted.was_calibrated);
        response->set_calibration_json(std::move(deleted.calibration_json));
        response->set_subscribers_ended(deleted.subscribers_ended);
        response->set_calibration_sessions_cancelled(deleted.calibration_sessions_cancelled);
      }));
  return reactor;
}

grpc::Status PoseCastService::AdminOnly(const Caller& caller, std::string_view doing) {
  if (!caller.status.ok()) return caller.status;
  if (caller.grant != nullptr && caller.grant->role != Role::kAdmin) {
    return Forbidden(StrCat(doing, " needs the admin token"));
  }
  if (!engine_->ready()) return NotReady();
  return grpc::Status::OK;
}

grpc::Status PoseCastService::ViewableActor(const Caller& caller, const std::string& name,
                                            std::shared_ptr<Actor>* actor) {
  if (!caller.status.ok()) return caller.status;
  if (!MayView(caller.grant, name)) {
    return Forbidden(StrCat("this token may not read actor '", name, "'"));
  }
  if (!engine_->ready()) return NotReady();
  *actor = engine_->FindActor(name);
  if (!*actor) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND, StrCat("no actor named '", name, "'"));
  }
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* PoseCastService::GetSkeleton(grpc::CallbackServerContext* context,
                                                       const v1::GetSkeletonRequest* request,
                                                       v1::SkeletonInfo* response) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return Refuse(context, caller.status);
  std::shared_ptr<Actor> actor;
  if (!request->actor().empty()) {
    if (grpc::Status found = ViewableActor(caller, request->actor(), &actor); !found.ok()) {
      return Refuse(context, found);
    }
  } else if (!engine_->ready()) {  // the reference skeleton: readable by every caller
    return Refuse(context, NotReady());
  }
  engine_->FillSkeleton(actor.get(), response);
  return Refuse(context, grpc::Status::OK);
}

namespace {

void FillCalibrationResult(const FinishOutcome& outcome, v1::CalibrationResult* out) {
  const synth::CalibrationResult& r = outcome.result;
  out->set_applied(outcome.applied);
  for (size_t b = 0; b < r.bone_names.size(); ++b) {
    v1::BoneLength* bone = out->add_bone_lengths();
    bone->set_joint(r.bone_names[b]);
    bone->set_length_m(r.bone_lengths_m[b]);
    bone->set_sd_m(r.bone_length_sd_m[b]);
    bone->set_observed(r.bone_observed[b]);
    bone->set_model_mean_m(r.prior_lengths_m[b]);
    SetVec3(r.bone_directions[b], bone->mutable_direction());
    SetVec3(r.prior_directions[b], bone->mutable_model_direction());
    bone->set_direction_change_deg(r.bone_direction_change_deg[b]);
    bone->set_direction_sd_deg(r.bone_direction_sd_deg[b]);
  }
  out->set_directions_calibrated(r.directions_calibrated);
  for (int s = 0; s < kNumSensorSites; ++s) {
    const synth::SensorCalibration& c = r.sensors[s];
    v1::SiteAttachment* a = out->mutable_sensor_layout()->add_sites();
    a->set_site(static_cast<v1::SensorSite>(s + 1));
    a->set_joint(c.joint);
    a->set_joint_index(r.layout.joint(kAllSensorSites[s]));
    SetTransform(c.offset, a->mutable_offset());
    v1::SensorOffsetUncertainty* u = out->add_sensor_uncertainties();
    u->set_site(static_cast<v1::SensorSite>(s + 1));
    SetVec3(c.translation_sd_m, u->mutable_translation_sd_m());
    u->set_rotation_sd_rad(DegToRad(c.rotation_sd_deg));
  }
  absl::StatusOr<std::vector<synth::CalibrationPose>> poses = synth::CalibrationPoses(r.skeleton);
  for (size_t i = 0; i < r.observations.size(); ++i) {
    v1::PoseResidual* p = out->add_pose_residuals();
    p->set_pose_index(r.observations[i].pose);
    p->set_round(static_cast<uint32_t>(r.observations[i].round));
    if (poses.ok()) p->set_name((*poses)[r.observations[i].pose].name);
    for (int s = 0; s < kNumSensorSites; ++s) {
      p->add_position_residual_m(1e-3 * r.position_residual_mm[i][s]);
      p->add_orientation_residual_rad(DegToRad(r.orientation_residual_deg[i][s]));
    }
  }
  out->set_rms_position_error_m(1e-3 * r.rms_position_mm);
  out->set_rms_orientation_error_rad(DegToRad(r.rms_orientation_deg));
  out->set_iterations(r.iterations);
  out->set_converged(r.converged);
  out->set_solve_s(r.solve_seconds);
  for (const std::string& w : r.warnings) out->add_warnings(w);
  out->set_message(StrCat(r.converged ? "converged" : "did not converge", " after ", r.iterations,
                          " iterations: ", r.termination,
                          outcome.applied ? "; applied to the actor" : "; not applied"));
}

}  // namespace

// Calibration: the caller needs the admin token or a publish token for the session's actor.
grpc::Status PoseCastService::MayCalibrate(const Caller& caller, const std::string& actor) {
  return MayAdministerActor(caller, actor, "calibration", "calibrate");
}

grpc::Status PoseCastService::MayAdministerActor(const Caller& caller, const std::string& actor,
                                                 std::string_view what, std::string_view verb) {
  if (caller.grant != nullptr && caller.grant->role == Role::kViewer) {
    return Forbidden(StrCat(what, " needs the admin or a publish token"));
  }
  if (!MayAdminister(caller.grant, actor)) {
    return Forbidden(StrCat("this token may not ", verb, " actor '", actor, "'"));
  }
  return grpc::Status::OK;
}

grpc::Status PoseCastService::SessionAccess(const Caller& caller, const std::string& session_id) {
  if (!caller.status.ok()) return caller.status;
  if (caller.grant != nullptr && caller.grant->role == Role::kViewer) {
    return Forbidden("calibration needs the admin or a publish token");
  }
  if (!engine_->ready()) return NotReady();
  absl::StatusOr<std::string> actor = calibrations_->ActorOf(session_id);
  if (!actor.ok()) return ToGrpc(actor.status());
  return MayCalibrate(caller, *actor);
}

grpc::Status PoseCastService::CalibratableActor(grpc::CallbackServerContext* context,
                                                const std::string& name, bool needs_model,
                                                std::shared_ptr<Actor>* actor) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return caller.status;
  if (grpc::Status allowed = MayCalibrate(caller, name); !allowed.ok()) return allowed;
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

grpc::ServerUnaryReactor* PoseCastService::StartCalibration(
    grpc::CallbackServerContext* context, const v1::StartCalibrationRequest* request,
    v1::StartCalibrationResponse* response) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found =
          CalibratableActor(context, request->actor(), /*needs_model=*/true, &actor);
      !found.ok()) {
    return Refuse(context, found);
  }
  absl::StatusOr<CalibrationSessions::Started> started = calibrations_->Start(actor);
  if (!started.ok()) return Refuse(context, ToGrpc(started.status()));
  response->set_session_id(started->session_id);
  for (size_t p = 0; p < started->poses.size(); ++p) {
    v1::CalibrationPose* pose = response->add_poses();
    pose->set_index(static_cast<int>(p));
    pose->set_name(started->poses[p].name);
    pose->set_instructions(started->poses[p].purpose);
    pose->mutable_dof_values()->Add(started->poses[p].pose.begin(), started->poses[p].pose.end());
  }
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::CapturePose(grpc::CallbackServerContext* context,
                                                       const v1::CapturePoseRequest* request,
                                                       v1::CapturePoseResponse* response) {
  Caller caller = Authenticate(context);
  if (grpc::Status allowed = SessionAccess(caller, request->session_id()); !allowed.ok()) {
    return Refuse(context, allowed);
  }
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Capture(request->session_id(), request->pose_index(),
                         static_cast<int>(std::min<uint32_t>(request->round(), 1u << 30)),
                         static_cast<int>(std::min<uint32_t>(request->frames(), 1u << 30)),
                         static_cast<int>(std::min<uint32_t>(request->timeout_ms(), 1u << 30)),
                         FinishWith<CaptureOutcome>(reactor, [response](CaptureOutcome& outcome) {
                           response->set_pose_index(outcome.pose_index);
                           response->set_frames_used(outcome.frames_used);
                           response->set_poses_captured(outcome.poses_captured);
                           response->set_poses_remaining(outcome.poses_remaining);
                           response->set_hold_s(outcome.hold_s);
                           response->set_round(static_cast<uint32_t>(outcome.round));
                           response->set_holds_captured(outcome.holds_captured);
                         }));
  return reactor;
}

grpc::ServerUnaryReactor* PoseCastService::FinishCalibration(
    grpc::CallbackServerContext* context, const v1::FinishCalibrationRequest* request,
    v1::CalibrationResult* response) {
  Caller caller = Authenticate(context);
  if (grpc::Status allowed = SessionAccess(caller, request->session_id()); !allowed.ok()) {
    return Refuse(context, allowed);
  }
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  calibrations_->Finish(request->session_id(), request->apply(),
                        FinishWith<FinishOutcome>(reactor, [response](FinishOutcome& outcome) {
                          FillCalibrationResult(outcome, response);
                        }));
  return reactor;
}

grpc::ServerUnaryReactor* PoseCastService::CancelCalibration(
    grpc::CallbackServerContext* context, const v1::CancelCalibrationRequest* request,
    v1::CancelCalibrationResponse* /*response*/) {
  Caller caller = Authenticate(context);
  if (grpc::Status allowed = SessionAccess(caller, request->session_id()); !allowed.ok()) {
    return Refuse(context, allowed);
  }
  return Refuse(context, ToGrpc(calibrations_->Cancel(request->session_id())));
}

template <typename Result, typename Post, typename Fill>
grpc::ServerUnaryReactor* PoseCastService::OnCalibrationThread(grpc::CallbackServerContext* context,
                                                               const std::string& name, Post post,
                                                               Fill fill) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found = CalibratableActor(context, name, /*needs_model=*/false, &actor);
      !found.ok()) {
    return Refuse(context, found);
  }
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  post(std::move(actor), FinishWith<Result>(reactor, std::move(fill)));
  return reactor;
}

grpc::ServerUnaryReactor* PoseCastService::ResetCalibration(
    grpc::CallbackServerContext* context, const v1::ResetCalibrationRequest* request,
    v1::ResetCalibrationResponse* response) {
  return OnCalibrationThread<bool>(
      context, request->actor(),
      [this](std::shared_ptr<Actor> actor, CalibrationSessions::ResetDone done) {
        calibrations_->Reset(std::move(actor), std::move(done));
      },
      [response](bool was_calibrated) { response->set_was_calibrated(was_calibrated); });
}

grpc::ServerUnaryReactor* PoseCastService::ImportCalibration(
    grpc::CallbackServerContext* context, const v1::ImportCalibrationRequest* request,
    v1::ImportCalibrationResponse* response) {
  return OnCalibrationThread<Engine::Imported>(
      context, request->actor(),
      [this, request](std::shared_ptr<Actor> actor, CalibrationSessions::ImportDone done) {
        calibrations_->Import(std::move(actor), request->calibration_json(), std::move(done));
      },
      [response](const Engine::Imported& imported) {
        response->set_was_calibrated(imported.was_calibrated);
        SetCalibrationState(imported.body.get(), response->mutable_calibration());
        if (!imported.saved.ok()) response->add_warnings(StateNotSavedWarning(imported.saved));
        for (const std::string& w : imported.warnings) response->add_warnings(w);
      });
}

grpc::ServerUnaryReactor* PoseCastService::ExportCalibration(
    grpc::CallbackServerContext* context, const v1::ExportCalibrationRequest* request,
    v1::ExportCalibrationResponse* response) {
  std::shared_ptr<Actor> actor;
  if (grpc::Status found = ViewableActor(Authenticate(context), request->actor(), &actor);
      !found.ok()) {
    return Refuse(context, found);
  }
  std::shared_ptr<const ActorBody> body = actor->body();
  if (!body) {
    return Refuse(context, grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                        StrCat("actor '", actor->name(), "' is not calibrated")));
  }
  if (body->file_text.empty()) {
    return Refuse(context,
                  grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                               StrCat("the calibration of actor '", actor->name(),
                                      "' cannot be written as a file (its skeleton has no ASF "
                                      "form)")));
  }
  response->set_calibration_json(body->file_text);
  SetCalibrationState(body.get(), response->mutable_calibration());
  return Refuse(context, grpc::Status::OK);
}

// ---------------------------------------------------------------------------------------------
// Takes

namespace {

void FillTake(const TakeInfo& info, v1::TakeInfo* out) {
  out->set_take(info.take);
  out->set_actor(info.actor);
  out->set_state(info.state == TakeState::kRecording  ? v1::TAKE_RECORDING
                 : info.state == TakeState::kComplete ? v1::TAKE_COMPLETE
                                                      : v1::TAKE_INTERRUPTED);
  out->set_started_unix_ns(info.started_unix_ns);
  out->set_stopped_unix_ns(info.stopped_unix_ns);
  out->set_frames(info.frames);
  out->set_dropped(info.dropped);
  out->set_frame_time_s(info.frame_time_s);
  out->set_end_reason(info.end_reason);
  out->set_calibrated(info.calibrated);
  out->set_sensor_frames(info.sensor_frames);
  out->set_sensor_frames_dropped(info.sensor_frames_dropped);
  out->set_filled_frames(info.filled_frames);
  out->set_timeline_breaks(info.timeline_breaks);
  for (const TakeFileInfo& f : info.files) {
    v1::TakeFile* file = out->add_files();
    file->set_name(f.name);
    file->set_bytes(f.bytes);
  }
}

// Streams one file in chunks of kChunkBytes, one write in flight.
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

grpc::Status PoseCastService::TakesAvailable() const {
  if (takes_ == nullptr) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                        "this server records no takes (start it with --takes-dir DIR)");
  }
  if (!engine_->ready()) return NotReady();
  return grpc::Status::OK;
}

grpc::Status PoseCastService::TakeAccess(const Caller& caller, const std::string& take,
                                         bool administer) {
  if (!caller.status.ok()) return caller.status;
  if (grpc::Status available = TakesAvailable(); !available.ok()) return available;
  absl::StatusOr<TakeInfo> found = takes_->Get(take);
  if (!found.ok()) return ToGrpc(found.status());
  if (administer) {
    if (grpc::Status allowed =
            MayAdministerActor(caller, found->actor, "recording takes", "record");
        !allowed.ok()) {
      return allowed;
    }
  } else if (!MayView(caller.grant, found->actor)) {
    return Forbidden(StrCat("this token may not read actor '", found->actor, "'"));
  }
  return grpc::Status::OK;
}

grpc::ServerUnaryReactor* PoseCastService::StartTake(grpc::CallbackServerContext* context,
                                                     const v1::StartTakeRequest* request,
                                                     v1::TakeInfo* response) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return Refuse(context, caller.status);
  if (grpc::Status allowed =
          MayAdministerActor(caller, request->actor(), "recording takes", "record");
      !allowed.ok()) {
    return Refuse(context, allowed);
  }
  if (grpc::Status available = TakesAvailable(); !available.ok()) {
    return Refuse(context, available);
  }
  std::shared_ptr<Actor> actor = engine_->FindActor(request->actor());
  if (!actor) {
    return Refuse(context, grpc::Status(grpc::StatusCode::NOT_FOUND,
                                        StrCat("no actor named '", request->actor(), "'")));
  }
  absl::StatusOr<TakeInfo> started = takes_->Start(actor, engine_->skeleton(), request->name());
  if (!started.ok()) return Refuse(context, ToGrpc(started.status()));
  FillTake(*started, response);
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::AdministerTake(
    grpc::CallbackServerContext* context, const std::string& take,
    absl::StatusOr<TakeInfo> (TakeStore::*act)(const std::string&), v1::TakeInfo* response) {
  if (grpc::Status allowed = TakeAccess(Authenticate(context), take, /*administer=*/true);
      !allowed.ok()) {
    return Refuse(context, allowed);
  }
  absl::StatusOr<TakeInfo> done = (takes_.get()->*act)(take);
  if (!done.ok()) return Refuse(context, ToGrpc(done.status()));
  FillTake(*done, response);
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* PoseCastService::StopTake(grpc::CallbackServerContext* context,
                                                    const v1::StopTakeRequest* request,
                                                    v1::TakeInfo* response) {
  return AdministerTake(context, request->take(), &TakeStore::Stop, response);
}

grpc::ServerUnaryReactor* PoseCastService::DeleteTake(grpc::CallbackServerContext* context,
                                                      const v1::DeleteTakeRequest* request,
                                                      v1::DeleteTakeResponse* response) {
  return AdministerTake(context, request->take(), &TakeStore::Delete, response->mutable_take());
}

grpc::ServerUnaryReactor* PoseCastService::ListTakes(grpc::CallbackServerContext* context,
                                                     const v1::ListTakesRequest* request,
                                                     v1::ListTakesResponse* response) {
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return Refuse(context, caller.status);
  if (!request->actor().empty() && !MayView(caller.grant, request->actor())) {
    return Refuse(context,
                  Forbidden(StrCat("this token may not read actor '", request->actor(), "'")));
  }
  if (grpc::Status available = TakesAvailable(); !available.ok()) {
    return Refuse(context, available);
  }
  for (const TakeInfo& take : takes_->List(request->actor())) {
    if (MayView(caller.grant, take.actor)) FillTake(take, response->add_takes());
  }
  return Refuse(context, grpc::Status::OK);
}

grpc::ServerWriteReactor<v1::TakeChunk>* PoseCastService::DownloadTake(
    grpc::CallbackServerContext* context, const v1::DownloadTakeRequest* request) {
  using Refused = RefusedWriter<v1::TakeChunk>;
  if (grpc::Status found = TakeAccess(Authenticate(context), request->take(), false); !found.ok()) {
    return new Refused(found);
  }
  absl::StatusOr<std::string> path = takes_->FilePath(request->take(), request->file());
  if (!path.ok()) return new Refused(ToGrpc(path.status()));
  return new TakeDownloadReactor(*path, *request);
}

grpc::ServerWriteReactor<v1::ServerStats>* PoseCastService::WatchStats(
    grpc::CallbackServerContext* context, const v1::WatchStatsRequest* request) {
  using Refused = RefusedWriter<v1::ServerStats>;
  Caller caller = Authenticate(context);
  if (!caller.status.ok()) return new Refused(caller.status);
  if (grpc::Status allowed = MayStream(caller, Stream::kWatchStats); !allowed.ok()) {
    return new Refused(allowed);
  }
  uint32_t ms = request->interval_ms() == 0 ? 1000 : request->interval_ms();
  ms = std::clamp<uint32_t>(ms, 100, 60000);
  std::lock_guard lock(live_mu_);
  if (watchers_stopped_) {
    return new Refused(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"));
  }
  auto* reactor = new StatsReactor(this, std::move(caller), std::chrono::milliseconds(ms),
                                   request->include_actors());
  watchers_.insert(reactor);
  return reactor;
}

StatsSnapshot PoseCastService::TakeSnapshot() const {
  StatsSnapshot s;
  s.time_ns = NowNs();
  s.frames_in = metrics_->frames_in.value();
  s.frames_out = metrics_->frames_out.value();
  for (int i = 0; i < static_cast<int>(Stage::kCount); ++i)
    s.stages[i] = metrics_->stages[i].Take();
  return s;
}

void PoseCastService::FillStats(const StatsSnapshot& previous, const StatsSnapshot& now,
                                bool include_actors, v1::ServerStats* out) const {
  double interval_s = std::max(1e-9, (now.time_ns - previous.time_ns) * 1e-9);
  out->set_time_ns(now.time_ns);
  out->set_uptime_s((now.time_ns - start_ns_) * 1e-9);
  out->set_interval_s(interval_s);
  out->set_actors(static_cast<int32_t>(metrics_->actors.value()));
  out->set_subscribers(static_cast<int32_t>(metrics_->subscribers.value()));
  out->set_workers(static_cast<int32_t>(metrics_->workers.value()));
  out->set_frames_in(now.frames_in);
  out->set_frames_out(now.frames_out);
  out->set_frames_dropped(metrics_->frames_dropped.value());
  out->set_frames_missed(metrics_->frames_missed.value());
  out->set_frames_rejected(metrics_->frame_rejects());
  static constexpr std::array<v1::RejectReason, 9> kReasons = {
      v1::REJECT_REASON_NON_FINITE,
      v1::REJECT_REASON_WRONG_SITE_COUNT,
      v1::REJECT_REASON_NON_UNIT_QUATERNION,
      v1::REJECT_REASON_STALE_SEQUENCE,
      v1::REJECT_REASON_DUPLICATE_SEQUENCE,
      v1::REJECT_REASON_UNKNOWN_ACTOR,
      v1::REJECT_REASON_INVALID_ACTOR_NAME,
      v1::REJECT_REASON_TOO_MANY_ACTORS,
      v1::REJECT_REASON_NOT_READY};
  for (size_t k = 0; k < kReasons.size(); ++k) {
    v1::RejectCount* rc = out->add_rejects();
    rc->set_reason(kReasons[k]);
    rc->set_count(metrics_->rejects[k].value());
  }
  out->set_frames_in_per_s(static_cast<double>(now.frames_in - previous.frames_in) / interval_s);
  out->set_frames_out_per_s(static_cast<double>(now.frames_out - previous.frames_out) / interval_s);
  for (int i = 0; i < static_cast<int>(Stage::kCount); ++i) {
    Histogram::Snapshot d = now.stages[i].Minus(previous.stages[i]);
    v1::StageStats* st = out->add_stages();
    st->set_stage(std::string(StageName(static_cast<Stage>(i))));
    st->set_count(d.count);
    st->set_mean_s(d.Mean());
    st->set_p50_s(d.Quantile(0.5));
    st->set_p90_s(d.Quantile(0.9));
    st->set_p99_s(d.Quantile(0.99));
    st->set_max_s(d.MaxBound());
  }
  if (include_actors) {
    for (const std::shared_ptr<Actor>& actor : engine_->Actors()) {
      actor->FillInfo(out->add_actor_stats());
    }
  }
  out->set_serving(engine_->ready());
}

}  // namespace posecast::server
