#include "posecast/agent/uplink.h"

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "posecast/agent/frame_buffer.h"
#include "posecast/client/channel.h"
#include "posecast/core/str_cat.h"
#include "posecast/v1/posecast.grpc.pb.h"

namespace posecast::agent {
namespace pb = posecast::v1;
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

constexpr milliseconds kPollSlice{50};
constexpr std::string_view kReasonPrefix = "REJECT_REASON_";

bool IsPermanent(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAUTHENTICATED || code == grpc::StatusCode::PERMISSION_DENIED ||
         code == grpc::StatusCode::UNIMPLEMENTED;
}

absl::Status ToAbsl(const grpc::Status& s, const std::string& what) {
  return absl::Status(static_cast<absl::StatusCode>(s.error_code()),
                      StrCat(what, ": ", s.error_message()));
}

void ToProto(const BufferedFrame& in, const std::string& actor, pb::SensorFrame* out) {
  out->set_actor(actor);
  out->set_sequence(in.sequence);
  out->set_t_capture_ns(in.frame.t_capture_ns);
  if (out->sites_size() != kNumSensorSites) {
    out->clear_sites();
    for (int s = 0; s < kNumSensorSites; ++s) out->add_sites();
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& r = in.frame.sites[s];
    pb::SiteReading* site = out->mutable_sites(s);
    pb::Vec3* p = site->mutable_position_m();
    p->set_x(r.position_m.x());
    p->set_y(r.position_m.y());
    p->set_z(r.position_m.z());
    pb::Quat* q = site->mutable_orientation();
    q->set_w(r.orientation.w());
    q->set_x(r.orientation.x());
    q->set_y(r.orientation.y());
    q->set_z(r.orientation.z());
    site->set_position_valid(r.position_valid);
    site->set_orientation_valid(r.orientation_valid);
    site->set_status(static_cast<pb::TrackerStatus>(in.frame.status[s]));
  }
}

}  // namespace

absl::Status UplinkOptions::Validate() const {
  if (server.empty()) return absl::InvalidArgumentError("uplink: --server HOST:PORT is empty");
  if (actor.empty()) return absl::InvalidArgumentError("uplink: --actor is empty");
  if (buffer_frames == 0) return absl::InvalidArgumentError("uplink: buffer must hold >= 1 frame");
  if (tls.client_cert_pem.empty() != tls.client_key_pem.empty()) {
    return absl::InvalidArgumentError("uplink: a TLS client certificate needs both cert and key");
  }
  return backoff.Validate();
}

struct Uplink::State {
  explicit State(const UplinkOptions& o) : options(o), buffer(o.buffer_frames), token(o.token) {}

  UplinkOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::PoseCast::Stub> stub;
  FrameBuffer buffer;
  std::atomic<uint64_t> next_sequence{1};
  std::atomic<bool> stopping{false};
  std::atomic<bool> finished{false};
  std::atomic<Clock::rep> drain_deadline_ticks{0};  // set once, before `stopping`
  Clock::time_point drain_deadline() const {
    return Clock::time_point(Clock::duration(drain_deadline_ticks.load()));
  }

  mutable std::mutex mu;
  std::condition_variable finished_cv;
  UplinkCounters c;
  absl::Status fatal;
  bool stream_open = false;
  uint64_t stream_acked = 0;
  grpc::ClientContext* active_context = nullptr;
  bool outage_open = false;
  Clock::time_point outage_start;
  std::thread thread;

  // Stop trying: shutting down and either everything was delivered or the grace ran out.
  bool GiveUp() const {
    return stopping && (buffer.size() == 0 || Clock::now() >= drain_deadline());
  }
  // The uplink thread's: the token in force (the token file's, read again per stream) and the
  // one the last stream was opened with.
  std::string token;
  std::string token_used;
  std::string Token();

  void Run();
  bool WaitReady(milliseconds max_wait);
  void SleepUnlessStopping(milliseconds d);
  // Returns the acks the stream got and its final status.
  std::pair<uint64_t, grpc::Status> RunStream();
  void OnAck(const pb::PublishAck& ack);
};

void Uplink::State::SleepUnlessStopping(milliseconds d) {
  const auto until = Clock::now() + d;
  while (!GiveUp() && Clock::now() < until) {
    std::this_thread::sleep_for(std::min<Clock::duration>(kPollSlice, until - Clock::now()));
  }
}

bool Uplink::State::WaitReady(milliseconds max_wait) {
  const auto deadline = Clock::now() + max_wait;
  while (!GiveUp()) {
    const grpc_connectivity_state state = channel->GetState(/*try_to_connect=*/true);
    if (state == GRPC_CHANNEL_READY) return true;
    const auto now = Clock::now();
    if (now >= deadline) return false;
    const auto slice = std::min<Clock::duration>(kPollSlice, deadline - now);
    channel->WaitForStateChange(state, std::chrono::system_clock::now() + slice);
  }
  return false;
}

void Uplink::State::OnAck(const pb::PublishAck& ack) {
  std::lock_guard<std::mutex> lock(mu);
  ++c.acked;
  ++stream_acked;
  if (ack.accepted()) {
    ++c.accepted;
  } else {
    ++c.rejected;
    std::string reason = pb::RejectReason_Name(ack.reason());
    if (reason.starts_with(kReasonPrefix)) reason = reason.substr(kReasonPrefix.size());
    ++c.rejects_by_reason[reason];
    c.last_reject = ack.message();
  }
  if (outage_open && ack.accepted()) {  // publishing resumed (not just a NOT_READY reject)
    outage_open = false;
    c.last_outage_s = std::chrono::duration<double>(Clock::now() - outage_start).count();
    c.disconnected_s += c.last_outage_s;
  }
}

std::string Uplink::State::Token() {
  if (!options.token_file.empty()) {
    absl::StatusOr<std::string> read = client::ReadTokenFile(options.token_file);
    if (read.ok()) token = *std::move(read);
  }
  return token;
}

std::pair<uint64_t, grpc::Status> Uplink::State::RunStream() {
  grpc::ClientContext context;
  token_used = Token();
  if (!token_used.empty()) context.AddMetadata("authorization", "Bearer " + token_used);
  std::unique_ptr<grpc::ClientReaderWriter<pb::SensorFrame, pb::PublishAck>> stream =
      stub->Publish(&context);
  {
    std::lock_guard<std::mutex> lock(mu);
    active_context = &context;
    stream_open = true;
    stream_acked = 0;
    ++c.streams;
    if (c.streams > 1) ++c.reconnects;
    c.connected = true;
  }
  std::atomic<bool> reader_done{false};
  std::thread reader([&] {
    pb::PublishAck ack;
    while (stream->Read(&ack)) OnAck(ack);
    reader_done = true;
  });
  pb::SensorFrame message;
  BufferedFrame frame;
  uint64_t stream_sent = 0;
  uint64_t unwritten = 0;
  bool writes_done = false;
  while (!reader_done) {
    if (stopping) {
      // Drain what is buffered, then half-close and let the acks come in.
      while (!reader_done && buffer.Pop(milliseconds(0), &frame)) {
        ToProto(frame, options.actor, &message);
        if (!stream->Write(message)) {
          ++unwritten;
          break;
        }
        ++stream_sent;
        std::lock_guard<std::mutex> lock(mu);
        ++c.sent;
      }
      writes_done = stream->WritesDone();
      break;
    }
    if (!buffer.Pop(kPollSlice, &frame)) continue;
    ToProto(frame, options.actor, &message);
    if (!stream->Write(message)) {
      ++unwritten;  // the stream broke under this frame
      break;
    }
    ++stream_sent;
    std::lock_guard<std::mutex> lock(mu);
    ++c.sent;
  }
  if (writes_done) {
    while (!reader_done && Clock::now() < drain_deadline())
      std::this_thread::sleep_for(milliseconds(5));
  }
  if (!reader_done) context.TryCancel();
  reader.join();
  const grpc::Status status = stream->Finish();
  std::lock_guard<std::mutex> lock(mu);
  active_context = nullptr;
  stream_open = false;
  c.connected = false;
  const uint64_t acked = stream_acked;
  c.lost_in_flight += unwritten + (stream_sent > acked ? stream_sent - acked : 0);
  c.last_error = status.ok() ? "stream closed" : ToAbsl(status, "Publish").ToString();
  if (!stopping && !outage_open) {
    outage_open = true;
    outage_start = Clock::now();
  }
  return {acked, status};
}

void Uplink::State::Run() {
  client::Backoff backoff(options.backoff);
  while (!GiveUp()) {
    {
      std::lock_guard<std::mutex> lock(mu);
      ++c.connect_attempts;
    }
    if (!WaitReady(backoff.NextDelay())) continue;
    if (GiveUp()) break;
    auto [acks, status] = RunStream();
    // Refused for its token while the token file now holds another one: try that one.
    const bool rotated = status.error_code() == grpc::StatusCode::UNAUTHENTICATED &&
                         !options.token_file.empty() && Token() != token_used;
    if (IsPermanent(status.error_code()) && !rotated) {
      std::lock_guard<std::mutex> lock(mu);
      fatal = absl::Status(
          static_cast<absl::StatusCode>(status.error_code()),
          StrCat("Publish to ", options.server, " as '", options.actor, "' refused (",
                 absl::StatusCodeToString(static_cast<absl::StatusCode>(status.error_code())),
                 "): ", status.error_message()));
      break;
    }
    if (acks > 0) {
      backoff.Reset();
    } else if (!stopping) {
      SleepUnlessStopping(backoff.NextDelay());  // a server that takes streams but fails them
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    c.unsent_at_exit = buffer.size();
    finished = true;
  }
  finished_cv.notify_all();
}

absl::StatusOr<std::unique_ptr<Uplink>> Uplink::Start(const UplinkOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  auto state = std::make_unique<State>(options);
  state->channel = client::CreatePosecastChannel(options.server, options.tls);
  state->stub = pb::PoseCast::NewStub(state->channel);
  State* raw = state.get();
  state->thread = std::thread([raw] { raw->Run(); });
  return std::unique_ptr<Uplink>(new Uplink(std::move(state)));
}

Uplink::Uplink(std::unique_ptr<State> state) : state_(std::move(state)) {}

Uplink::~Uplink() { Shutdown(milliseconds(0)); }

bool Uplink::WaitForRoom(milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (true) {
    if (state_->buffer.size() < state_->buffer.capacity()) return true;
    if (fatal_error().code() != absl::StatusCode::kOk) return true;  // nobody will drain it
    if (Clock::now() >= deadline) return false;
    std::this_thread::sleep_for(milliseconds(1));
  }
}

void Uplink::Submit(const TrackedFrame& frame) {
  BufferedFrame entry;
  entry.sequence = state_->next_sequence.fetch_add(1);
  entry.frame = frame;
  const bool dropped = state_->buffer.Push(entry);
  std::lock_guard<std::mutex> lock(state_->mu);
  ++state_->c.submitted;
  if (dropped) {
    if (state_->stream_open) {
      ++state_->c.dropped_connected;
    } else {
      ++state_->c.dropped_disconnected;
    }
  }
}

UplinkCounters Uplink::counters() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  UplinkCounters c = state_->c;
  c.buffered = state_->buffer.size();
  return c;
}

absl::Status Uplink::fatal_error() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->fatal;
}

void Uplink::Shutdown(milliseconds grace) {
  if (!state_->thread.joinable()) return;
  state_->drain_deadline_ticks = (Clock::now() + grace).time_since_epoch().count();
  state_->stopping = true;
  {
    std::unique_lock<std::mutex> lock(state_->mu);
    state_->finished_cv.wait_until(lock, state_->drain_deadline() + kPollSlice * 4,
                                   [&] { return state_->finished.load(); });
    if (!state_->finished && state_->active_context != nullptr) {
      state_->active_context->TryCancel();  // a Write stuck on a server that stopped reading
    }
  }
  state_->thread.join();
  state_->buffer.Close();
}

}  // namespace posecast::agent
