#include "posecast/client/client.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <tuple>
#include <utility>

#include "posecast/client/backoff.h"
#include "posecast/client/channel.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/v1/posecast.grpc.pb.h"
#include "proto_convert.h"

namespace posecast::client {
namespace pb = posecast::v1;
using internal::FromGrpcStatus;
using internal::FromProto;

int64_t NowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

absl::Status ClientOptions::Validate() const {
  if (server.empty()) return absl::InvalidArgumentError("client: server (HOST:PORT) is empty");
  if (!token.empty() && !token_file.empty()) {
    return absl::InvalidArgumentError("client: give token or token_file, not both");
  }
  if (rpc_timeout.count() <= 0) {
    return absl::InvalidArgumentError(
        StrCat("client: rpc_timeout must be > 0 ms, got ", rpc_timeout.count()));
  }
  if (connect_timeout.count() <= 0) {
    return absl::InvalidArgumentError(
        StrCat("client: connect_timeout must be > 0 ms, got ", connect_timeout.count()));
  }
  if (tls.client_cert_pem.empty() != tls.client_key_pem.empty()) {
    return absl::InvalidArgumentError(
        "client: a TLS client certificate needs both client_cert_pem and client_key_pem");
  }
  if (!tls.enabled && (!tls.root_ca_pem.empty() || !tls.client_cert_pem.empty())) {
    return absl::InvalidArgumentError("client: TLS certificates given but tls.enabled is false");
  }
  return reconnect.Validate();
}

absl::StatusOr<std::string> ReadTokenFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(StrCat(path, ": cannot open token file"));
  std::string line;
  std::getline(in, line);
  const auto is_space = [](unsigned char c) { return std::isspace(c) != 0; };
  line.erase(line.begin(), std::find_if_not(line.begin(), line.end(), is_space));
  line.erase(std::find_if_not(line.rbegin(), line.rend(), is_space).base(), line.end());
  if (line.empty()) {
    return absl::InvalidArgumentError(StrCat(path, ":1: expected a token on the first line"));
  }
  return line;
}

// ---------------------------------------------------------------------------------------------

struct Client::Core {
  ClientOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<pb::PoseCast::Stub> stub;

  // The token in force: options.token, or the token file's, read again on every call (a few
  // bytes; calls and stream starts are rare next to frames) so that a rotated file takes effect
  // at the next call; a file that cannot be read meanwhile keeps the last token read.
  std::string Token() const {
    if (options.token_file.empty()) return options.token;
    absl::StatusOr<std::string> read = ReadTokenFile(options.token_file);
    std::lock_guard lock(token_mu);
    if (read.ok()) file_token = *std::move(read);
    return file_token;
  }

  // Returns the token the call carries.
  std::string Prepare(grpc::ClientContext* context, bool unary) const {
    std::string token = Token();
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    if (unary) context->set_deadline(std::chrono::system_clock::now() + options.rpc_timeout);
    return token;
  }

  mutable std::mutex token_mu;
  mutable std::string file_token;  // the last token read from options.token_file

  absl::StatusOr<ActorSkeleton> GetSkeleton(const std::string& actor) const {
    grpc::ClientContext context;
    Prepare(&context, true);
    pb::GetSkeletonRequest request;
    request.set_actor(actor);
    pb::SkeletonInfo info;
    grpc::Status status = stub->GetSkeleton(&context, request, &info);
    if (!status.ok()) return FromGrpcStatus(status, StrCat("GetSkeleton('", actor, "')"));
    ActorSkeleton skeleton;
    if (absl::Status read = FromProto(info, &skeleton); !read.ok()) return read;
    return skeleton;
  }
};

std::shared_ptr<grpc::Channel> CreatePosecastChannel(const std::string& server,
                                                     const TlsOptions& tls,
                                                     bool dedicated_connection) {
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  grpc::ChannelArguments args;
  if (tls.enabled) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = tls.root_ca_pem;
    ssl.pem_cert_chain = tls.client_cert_pem;
    ssl.pem_private_key = tls.client_key_pem;
    credentials = grpc::SslCredentials(ssl);
    if (!tls.server_name_override.empty()) args.SetSslTargetNameOverride(tls.server_name_override);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, 20000);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10000);
  args.SetInt(GRPC_ARG_MAX_RECEIVE_MESSAGE_LENGTH, 16 << 20);
  // No bandwidth-delay-product probing: pose streams are a few hundred bytes at tens of Hz, far
  // inside the default 64 KiB window, and the probe costs a PING round trip (a server write and
  // a client read, each with its wake-ups) for nearly every burst of poses received.
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  if (dedicated_connection) args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(server, credentials, args);
}

absl::StatusOr<std::unique_ptr<Client>> Client::Connect(const ClientOptions& options) {
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  auto core = std::make_shared<Core>();
  core->options = options;
  if (!options.token_file.empty()) {
    absl::StatusOr<std::string> token = ReadTokenFile(options.token_file);
    if (!token.ok()) return token.status();
    core->file_token = *std::move(token);
  }
  core->channel = CreatePosecastChannel(options.server, options.tls, options.dedicated_connection);
  core->stub = pb::PoseCast::NewStub(core->channel);
  if (!core->channel->WaitForConnected(std::chrono::system_clock::now() +
                                       options.connect_timeout)) {
    return absl::UnavailableError(StrCat("cannot reach posecast server at ", options.server,
                                         " within ", options.connect_timeout.count(), " ms"));
  }
  return std::unique_ptr<Client>(new Client(std::move(core)));
}

Client::Client(std::shared_ptr<Core> core) : core_(std::move(core)) {}
Client::~Client() = default;

absl::StatusOr<std::vector<ActorInfo>> Client::ListActors() {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::ListActorsResponse response;
  grpc::Status status = core_->stub->ListActors(&context, pb::ListActorsRequest(), &response);
  if (!status.ok()) return FromGrpcStatus(status, "ListActors");
  std::vector<ActorInfo> actors;
  FromProto(response, &actors);
  return actors;
}

absl::StatusOr<ActorInfo> Client::GetActor(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::GetActorRequest request;
  request.set_actor(actor);
  pb::ActorInfo info;
  grpc::Status status = core_->stub->GetActor(&context, request, &info);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("GetActor('", actor, "')"));
  ActorInfo out;
  FromProto(info, &out);
  return out;
}

absl::StatusOr<ActorInfo> Client::CreateActor(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::CreateActorRequest request;
  request.set_actor(actor);
  pb::ActorInfo info;
  grpc::Status status = core_->stub->CreateActor(&context, request, &info);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("CreateActor('", actor, "')"));
  ActorInfo out;
  FromProto(info, &out);
  return out;
}

absl::StatusOr<DeletedActor> Client::DeleteActor(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::DeleteActorRequest request;
  request.set_actor(actor);
  pb::DeleteActorResponse response;
  grpc::Status status = core_->stub->DeleteActor(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("DeleteActor('", actor, "')"));
  DeletedActor out;
  FromProto(response, &out);
  return out;
}

absl::StatusOr<ActorSkeleton> Client::GetSkeleton(const std::string& actor) {
  return core_->GetSkeleton(actor);
}

absl::StatusOr<CalibrationSessionInfo> Client::StartCalibration(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::StartCalibrationRequest request;
  request.set_actor(actor);
  pb::StartCalibrationResponse response;
  grpc::Status status = core_->stub->StartCalibration(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("StartCalibration('", actor, "')"));
  CalibrationSessionInfo out;
  FromProto(response, &out);
  return out;
}

absl::StatusOr<CapturedPose> Client::CapturePose(const std::string& session_id, int pose_index,
                                                 std::chrono::milliseconds timeout, int min_frames,
                                                 int round) {
  if (timeout.count() < 0 || min_frames < 0 || round < 0) {
    return absl::InvalidArgumentError("CapturePose: timeout, min_frames and round must be >= 0");
  }
  grpc::ClientContext context;
  core_->Prepare(&context, false);
  // The call lasts as long as the hold takes: the server's timeout plus the RPC budget.
  const auto wait = timeout.count() > 0 ? timeout : std::chrono::milliseconds(10000);
  context.set_deadline(std::chrono::system_clock::now() + wait + core_->options.rpc_timeout);
  pb::CapturePoseRequest request;
  request.set_session_id(session_id);
  request.set_pose_index(pose_index);
  request.set_timeout_ms(static_cast<uint32_t>(timeout.count()));
  request.set_frames(static_cast<uint32_t>(min_frames));
  request.set_round(static_cast<uint32_t>(round));
  pb::CapturePoseResponse response;
  grpc::Status status = core_->stub->CapturePose(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("CapturePose(", pose_index, ")"));
  CapturedPose out;
  FromProto(response, &out);
  return out;
}

absl::StatusOr<CalibrationOutcome> Client::FinishCalibration(const std::string& session_id,
                                                             bool apply) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::FinishCalibrationRequest request;
  request.set_session_id(session_id);
  request.set_apply(apply);
  pb::CalibrationResult r;
  grpc::Status status = core_->stub->FinishCalibration(&context, request, &r);
  if (!status.ok()) return FromGrpcStatus(status, "FinishCalibration");
  CalibrationOutcome out;
  FromProto(r, &out);
  return out;
}

absl::Status Client::CancelCalibration(const std::string& session_id) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::CancelCalibrationRequest request;
  request.set_session_id(session_id);
  pb::CancelCalibrationResponse response;
  grpc::Status status = core_->stub->CancelCalibration(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, "CancelCalibration");
  return absl::OkStatus();
}

absl::StatusOr<bool> Client::ResetCalibration(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::ResetCalibrationRequest request;
  request.set_actor(actor);
  pb::ResetCalibrationResponse response;
  grpc::Status status = core_->stub->ResetCalibration(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, "ResetCalibration");
  bool was_calibrated = false;
  FromProto(response, &was_calibrated);
  return was_calibrated;
}

absl::StatusOr<ImportedCalibration> Client::ImportCalibration(const std::string& actor,
                                                              const std::string& calibration_json) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::ImportCalibrationRequest request;
  request.set_actor(actor);
  request.set_calibration_json(calibration_json);
  pb::ImportCalibrationResponse response;
  grpc::Status status = core_->stub->ImportCalibration(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, "ImportCalibration");
  ImportedCalibration out;
  FromProto(response, &out);
  return out;
}

absl::StatusOr<ExportedCalibration> Client::ExportCalibration(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::ExportCalibrationRequest request;
  request.set_actor(actor);
  pb::ExportCalibrationResponse response;
  grpc::Status status = core_->stub->ExportCalibration(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, "ExportCalibration");
  ExportedCalibration out;
  FromProto(response, &out);
  return out;
}

namespace {

TakeInfo Take(const pb::TakeInfo& message) {
  TakeInfo out;
  FromProto(message, &out);
  return out;
}

}  // namespace

absl::StatusOr<TakeInfo> Client::StartTake(const std::string& actor, const std::string& name) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::StartTakeRequest request;
  request.set_actor(actor);
  request.set_name(name);
  pb::TakeInfo response;
  grpc::Status status = core_->stub->StartTake(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("StartTake('", actor, "')"));
  return Take(response);
}

absl::StatusOr<TakeInfo> Client::StopTake(const std::string& take) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::StopTakeRequest request;
  request.set_take(take);
  pb::TakeInfo response;
  grpc::Status status = core_->stub->StopTake(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("StopTake('", take, "')"));
  return Take(response);
}

absl::StatusOr<TakeInfo> Client::DeleteTake(const std::string& take) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::DeleteTakeRequest request;
  request.set_take(take);
  pb::DeleteTakeResponse response;
  grpc::Status status = core_->stub->DeleteTake(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, StrCat("DeleteTake('", take, "')"));
  TakeInfo out;
  FromProto(response, &out);
  return out;
}

absl::StatusOr<std::vector<TakeInfo>> Client::ListTakes(const std::string& actor) {
  grpc::ClientContext context;
  core_->Prepare(&context, true);
  pb::ListTakesRequest request;
  request.set_actor(actor);
  pb::ListTakesResponse response;
  grpc::Status status = core_->stub->ListTakes(&context, request, &response);
  if (!status.ok()) return FromGrpcStatus(status, "ListTakes");
  std::vector<TakeInfo> takes;
  FromProto(response, &takes);
  return takes;
}

absl::StatusOr<uint64_t> Client::DownloadTake(const std::string& take, const std::string& file,
                                              const std::string& path) {
  absl::StatusOr<TakeDownload> done = DownloadTake(take, file, path, TakeDownloadOptions{});
  if (!done.ok()) return done.status();
  return done->bytes;
}

namespace {

constexpr uint64_t kResumeCheckBytes = 64 * 1024;  // as the server's TakeDownloadReactor

// The size of `part` and the CRC-32 of its last kResumeCheckBytes (what DownloadTakeRequest
// checks); 0 bytes when it is missing or unreadable.
std::pair<uint64_t, uint32_t> PartialFile(const std::string& part) {
  std::ifstream in(part, std::ios::binary | std::ios::ate);
  if (!in) return {0, 0};
  const auto size = static_cast<uint64_t>(std::max<std::streamoff>(0, in.tellg()));
  const uint64_t from = size - std::min(size, kResumeCheckBytes);
  std::string window(size - from, '\0');
  in.seekg(static_cast<std::streamoff>(from));
  if (!in.read(window.data(), static_cast<std::streamsize>(window.size()))) return {0, 0};
  return {size, Crc32(window)};
}

}  // namespace

absl::StatusOr<TakeDownload> Client::DownloadTake(const std::string& take, const std::string& file,
                                                  const std::string& path,
                                                  const TakeDownloadOptions& options) {
  const std::string what = StrCat("DownloadTake('", take, "', '", file, "')");
  // Written as it arrives into PATH.part, renamed once complete: a take can be large, and the
  // final name never holds a truncated file.
  const std::string part = path + ".part";
  TakeDownload result;
  auto [received, crc] = options.resume ? PartialFile(part) : std::pair<uint64_t, uint32_t>{0, 0};
  result.resumed_at = received;
  Backoff backoff(core_->options.reconnect);
  absl::Status failed;
  bool restarted = false;  // the server refused to resume: started again from 0
  // This machine's side (the disk under PATH): never retried. Not UNAVAILABLE, which callers
  // read as the server's.
  const auto local_failure = [&](const std::string& doing) {
    return absl::InternalError(StrCat(what, ": cannot ", doing, " ", part));
  };
  while (true) {
    ++result.attempts;
    std::ofstream out(part, std::ios::binary | (received > 0 ? std::ios::app : std::ios::trunc));
    if (!out) return local_failure("create");
    grpc::ClientContext context;
    core_->Prepare(&context, false);  // as long as the file takes
    pb::DownloadTakeRequest request;
    request.set_take(take);
    request.set_file(file);
    request.set_offset(received);
    request.set_check_crc32(crc);
    std::unique_ptr<grpc::ClientReader<pb::TakeChunk>> reader =
        core_->stub->DownloadTake(&context, request);
    failed = absl::OkStatus();
    pb::TakeChunk chunk;
    while (failed.ok() && reader->Read(&chunk)) {
      if (chunk.offset() != received) {
        failed = absl::DataLossError(
            StrCat(what, ": chunk at ", chunk.offset(), " after ", received, " bytes"));
        context.TryCancel();
        break;
      }
      out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
      if (!out) {
        failed = local_failure("write");
        context.TryCancel();
        break;
      }
      received += chunk.data().size();
      result.bytes = chunk.total_bytes();
      if (options.on_progress) options.on_progress(received, chunk.total_bytes());
    }
    const grpc::Status status = reader->Finish();
    out.close();
    if (failed.ok() && !status.ok()) failed = FromGrpcStatus(status, what);
    if (failed.ok() && !out) failed = local_failure("write");
    if (failed.ok()) break;
    const absl::StatusCode code = failed.code();
    if ((code == absl::StatusCode::kAborted || code == absl::StatusCode::kOutOfRange) &&
        received > 0 && !restarted) {
      // PATH.part is not the start of this file (another take's, or longer): start again.
      restarted = true;
      received = 0;
      crc = 0;
      result.resumed_at = 0;
      continue;
    }
    if (code != absl::StatusCode::kUnavailable || result.attempts >= options.max_attempts) break;
    std::this_thread::sleep_for(backoff.NextDelay());
    std::tie(received, crc) = PartialFile(part);  // resume after what reached the disk
  }
  std::error_code ec;
  if (failed.ok()) {
    result.bytes = received;
    std::filesystem::rename(part, path, ec);
    if (!ec) return result;
    failed = absl::InternalError(StrCat(what, ": cannot write ", path, ": ", ec.message()));
  }
  // Keep what arrived for a later resume; an empty or unusable part goes.
  if (received == 0 || failed.code() == absl::StatusCode::kDataLoss) {
    std::filesystem::remove(part, ec);
  }
  return failed;
}

// ---------------------------------------------------------------------------------------------
// Subscriptions: a supervisor thread per subscription runs one callback-API stream at a time
// and sleeps the backoff between streams; frames are delivered from gRPC's reactor threads.

namespace {

bool IsPermanent(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kNotFound:
    case absl::StatusCode::kUnimplemented:
      return true;
    default:
      return false;
  }
}

}  // namespace

struct Subscription::State {
  std::shared_ptr<Client::Core> core;
  SubscribeOptions options;
  PoseCallback callback;  // empty in pull mode
  bool pull = false;

  mutable std::mutex mu;
  // Two condition variables, so that a pose wakes only the threads that wait for poses: `cv`
  // for Pop() and WaitConnected() callers (queued poses, connected, finished), `supervisor_cv`
  // for the supervisor (stream done, stop). One shared variable woke the supervisor on every
  // pose — a futex wake and two context switches per pose per subscription.
  std::condition_variable cv;
  std::condition_variable supervisor_cv;
  bool stop = false;
  SubscriptionStats stats;
  std::deque<Pose> queue;
  grpc::ClientContext* active_context = nullptr;  // the open stream's, for Stop()
  std::thread supervisor;

  // Touched only by the supervisor between streams and by the one reaction in flight.
  std::optional<ActorSkeleton> skeleton;
  GlobalPose global;
  Pose pose;
  bool have_last_sequence = false;
  uint64_t last_sequence = 0;

  void MarkConnected() {
    std::lock_guard<std::mutex> lock(mu);
    if (stats.connected) return;
    stats.connected = true;
    cv.notify_all();
  }

  void Deliver(const pb::PoseFrame& frame) {
    FromProto(frame, NowUnixNs(), &pose);
    bool fk_failed = false;
    if (options.global_transforms && !pose.global_joints_from_server) {
      if (skeleton.has_value() &&
          ForwardKinematics(skeleton->skeleton, std::span<const double>(pose.dof_values),
                            &global)) {
        pose.global_joints.assign(global.joints.begin(), global.joints.end());
      } else {
        fk_failed = true;
      }
    }
    uint64_t gap = 0;
    if (have_last_sequence && pose.sequence > last_sequence + 1) {
      const uint64_t skipped = pose.sequence - last_sequence - 1;
      gap = skipped > pose.missed ? skipped - pose.missed : 0;
    }
    have_last_sequence = true;
    last_sequence = pose.sequence;
    std::unique_lock<std::mutex> lock(mu);
    ++stats.poses;
    stats.server_missed += pose.missed;
    stats.sequence_gaps += gap;
    if (fk_failed) ++stats.fk_failures;
    const bool was_connected = stats.connected;
    stats.connected = true;
    if (pull) {
      if (queue.size() >= std::max<size_t>(1, options.pull_queue_capacity)) {
        queue.pop_front();
        ++stats.pull_dropped;
      }
      queue.push_back(pose);
      cv.notify_all();
      return;
    }
    if (!was_connected) cv.notify_all();
    lock.unlock();
    callback(pose);
  }

  void Run();
};

namespace {

class SubscribeReactor : public grpc::ClientReadReactor<pb::PoseFrame> {
 public:
  SubscribeReactor(Subscription::State* state, const pb::SubscribeRequest& request)
      : state_(state), request_(request), token_(state_->core->Prepare(&context_, false)) {}

  grpc::ClientContext* context() { return &context_; }
  const std::string& token() const { return token_; }  // the one the stream was opened with

  void Start() {
    state_->core->stub->async()->Subscribe(&context_, &request_, this);
    StartRead(&frame_);
    StartCall();
  }

  void OnReadInitialMetadataDone(bool ok) override {
    if (ok) state_->MarkConnected();
  }

  void OnReadDone(bool ok) override {
    if (!ok) return;  // OnDone follows with the status
    state_->Deliver(frame_);
    StartRead(&frame_);
  }

  void OnDone(const grpc::Status& status) override {
    std::lock_guard<std::mutex> lock(state_->mu);
    status_ = status;
    done_ = true;
    state_->supervisor_cv.notify_all();
  }

  // Call with state_->mu held.
  bool done() const { return done_; }
  const grpc::Status& status() const { return status_; }

 private:
  Subscription::State* state_;
  grpc::ClientContext context_;
  pb::SubscribeRequest request_;
  const std::string token_;
  pb::PoseFrame frame_;
  bool done_ = false;
  grpc::Status status_;
};

}  // namespace

void Subscription::State::Run() {
  Backoff backoff(core->options.reconnect);
  pb::SubscribeRequest request;
  internal::ToProto(options, &request);
  const bool need_skeleton = options.global_transforms && !options.server_global_transforms;

  while (true) {
    absl::Status result;
    uint64_t poses_before = 0;
    {
      std::lock_guard<std::mutex> lock(mu);
      if (stop) break;
      poses_before = stats.poses;
    }
    if (need_skeleton) {
      // Per stream, as a calibration applied while we were away changes bone lengths.
      absl::StatusOr<ActorSkeleton> fetched = core->GetSkeleton(options.actor);
      if (!fetched.ok() && fetched.status().code() == absl::StatusCode::kNotFound) {
        fetched = core->GetSkeleton("");  // actor not created yet: the reference skeleton
      }
      if (fetched.ok()) {
        global = GlobalPose(fetched->skeleton);
        skeleton = *std::move(fetched);
      } else {
        result = fetched.status();
      }
    }
    std::string token_used;  // to tell a rotated token file from a refused one
    if (result.ok()) {
      auto reactor = std::make_unique<SubscribeReactor>(this, request);
      token_used = reactor->token();
      {
        std::lock_guard<std::mutex> lock(mu);
        if (stop) break;
        active_context = reactor->context();
        ++stats.streams_started;
        if (stats.streams_started > 1) ++stats.reconnects;
      }
      have_last_sequence = false;
      reactor->Start();
      std::unique_lock<std::mutex> lock(mu);
      supervisor_cv.wait(lock, [&] { return reactor->done(); });
      active_context = nullptr;
      stats.connected = false;
      result = reactor->status().ok()
                   ? absl::UnavailableError("Subscribe: the server ended the stream")
                   : FromGrpcStatus(reactor->status(), "Subscribe");
      if (stats.poses > poses_before) backoff.Reset();
    }
    // Refused for its token while the token file now holds another one: try that one.
    const bool rotated = result.code() == absl::StatusCode::kUnauthenticated &&
                         !core->options.token_file.empty() && core->Token() != token_used;
    bool permanent = false;
    {
      std::lock_guard<std::mutex> lock(mu);
      if (stop) break;
      stats.last_error = result;
      permanent = IsPermanent(result.code()) && !rotated;
      if (permanent) {
        stats.finished = true;
        cv.notify_all();
      }
    }
    if (options.on_disconnect) options.on_disconnect(result);
    if (permanent) return;
    std::unique_lock<std::mutex> lock(mu);
    supervisor_cv.wait_for(lock, backoff.NextDelay(), [&] { return stop; });
  }
  std::lock_guard<std::mutex> lock(mu);
  stats.finished = true;
  stats.connected = false;
  cv.notify_all();
}

Subscription::Subscription(std::shared_ptr<State> state) : state_(std::move(state)) {}

Subscription::~Subscription() { Stop(); }

void Subscription::Stop() {
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->stop = true;
    if (state_->active_context != nullptr) state_->active_context->TryCancel();
    state_->cv.notify_all();
    state_->supervisor_cv.notify_all();
  }
  if (state_->supervisor.joinable()) state_->supervisor.join();
}

std::optional<Pose> Subscription::Pop(std::chrono::milliseconds timeout) {
  if (!state_->pull) return std::nullopt;
  std::unique_lock<std::mutex> lock(state_->mu);
  state_->cv.wait_for(lock, timeout,
                      [&] { return !state_->queue.empty() || state_->stats.finished; });
  if (state_->queue.empty()) return std::nullopt;
  Pose pose = std::move(state_->queue.front());
  state_->queue.pop_front();
  return pose;
}

bool Subscription::WaitConnected(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(state_->mu);
  return state_->cv.wait_for(lock, timeout, [&] { return state_->stats.connected; });
}

SubscriptionStats Subscription::stats() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->stats;
}

const std::string& Subscription::actor() const { return state_->options.actor; }

absl::StatusOr<std::unique_ptr<Subscription>> Client::Subscribe(const SubscribeOptions& options,
                                                                PoseCallback callback) {
  if (options.actor.empty()) return absl::InvalidArgumentError("Subscribe: actor is empty");
  if (!callback) return absl::InvalidArgumentError("Subscribe: callback is empty");
  auto state = std::make_shared<Subscription::State>();
  state->core = core_;
  state->options = options;
  state->callback = std::move(callback);
  state->supervisor = std::thread([s = state.get()] { s->Run(); });
  return std::make_unique<Subscription>(std::move(state));
}

absl::StatusOr<std::unique_ptr<Subscription>> Client::SubscribePull(
    const SubscribeOptions& options) {
  if (options.actor.empty()) return absl::InvalidArgumentError("SubscribePull: actor is empty");
  if (options.pull_queue_capacity == 0) {
    return absl::InvalidArgumentError("SubscribePull: pull_queue_capacity must be > 0");
  }
  auto state = std::make_shared<Subscription::State>();
  state->core = core_;
  state->options = options;
  state->pull = true;
  state->supervisor = std::thread([s = state.get()] { s->Run(); });
  return std::make_unique<Subscription>(std::move(state));
}

// ---------------------------------------------------------------------------------------------

// A Publish stream on the callback API: one write in flight (Send waits only while the previous
// frame is still being handed to the transport) and one ack read in flight, both completed on
// gRPC's threads. The former sync stream needed a thread per publisher blocked in Read(), and
// every such thread joined gRPC's pollers, which cost wake-ups for every connection's traffic.
class PublishReactor : public grpc::ClientBidiReactor<pb::SensorFrame, pb::PublishAck> {
 public:
  explicit PublishReactor(Publisher::State* state) : state_(state) {}
  void Start();
  void OnWriteDone(bool ok) override;
  void OnReadDone(bool ok) override;
  void OnWritesDoneDone(bool /*ok*/) override {}
  void OnDone(const grpc::Status& status) override;

  grpc::ClientContext context;
  pb::SensorFrame message;  // the write in flight (not touched again until OnWriteDone)

 private:
  Publisher::State* const state_;
  pb::PublishAck ack_;
};

struct Publisher::State {
  std::shared_ptr<Client::Core> core;
  std::string actor;
  PublishReactor reactor{this};
  bool finished = false;  // Finish() was called (sending thread only)

  mutable std::mutex mu;
  std::condition_variable cv;
  PublisherStats stats;
  bool write_in_flight = false;
  bool broken = false;  // a write failed: the stream is gone
  bool done = false;    // OnDone ran
  grpc::Status final_status;
};

void PublishReactor::Start() {
  state_->core->stub->async()->Publish(&context, this);
  StartRead(&ack_);
  // Send() and Finish() start operations from outside the reactions; the hold keeps OnDone
  // from running before Finish() is done with the call (released there).
  AddHold();
  StartCall();
}

void PublishReactor::OnWriteDone(bool ok) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->write_in_flight = false;
  if (ok) {
    ++state_->stats.sent;
  } else {
    state_->broken = true;
  }
  state_->cv.notify_all();
}

void PublishReactor::OnReadDone(bool ok) {
  if (!ok) {  // the server ended the stream: no more sends (OnDone follows once Finish() ran)
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->broken = true;
    state_->cv.notify_all();
    return;
  }
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    internal::CountAck(ack_, &state_->stats);
    state_->cv.notify_all();
  }
  StartRead(&ack_);
}

void PublishReactor::OnDone(const grpc::Status& status) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->final_status = status;
  state_->done = true;
  state_->broken = true;
  state_->cv.notify_all();
}

absl::StatusOr<std::unique_ptr<Publisher>> Client::Publish(const std::string& actor) {
  if (actor.empty()) return absl::InvalidArgumentError("Publish: actor is empty");
  auto state = std::make_unique<Publisher::State>();
  state->core = core_;
  state->actor = actor;
  core_->Prepare(&state->reactor.context, false);
  state->reactor.Start();
  return std::make_unique<Publisher>(std::move(state));
}

Publisher::Publisher(std::unique_ptr<State> state) : state_(std::move(state)) {}

Publisher::~Publisher() { Finish().IgnoreError(); }

absl::Status Publisher::Send(const SensorFrame& frame, uint64_t sequence, int64_t t_capture_ns) {
  if (state_->finished) return absl::FailedPreconditionError("Publish: stream already finished");
  {
    std::unique_lock<std::mutex> lock(state_->mu);
    state_->cv.wait(lock, [&] { return !state_->write_in_flight || state_->broken; });
    if (state_->broken) {
      return absl::UnavailableError("Publish: the stream is broken (server gone?)");
    }
    state_->write_in_flight = true;
  }
  // The previous write completed, so the reactor no longer reads `message`.
  internal::ToProto(frame, state_->actor, sequence, t_capture_ns, &state_->reactor.message);
  state_->reactor.StartWrite(&state_->reactor.message);
  return absl::OkStatus();
}

absl::Status Publisher::Finish() {
  if (!state_->finished) {
    state_->finished = true;
    {
      std::unique_lock<std::mutex> lock(state_->mu);
      state_->cv.wait(lock, [&] { return !state_->write_in_flight || state_->broken; });
    }
    // Half-close; the server finishes once it has acked everything, which ends the read loop,
    // and OnDone follows with the stream's status.
    state_->reactor.StartWritesDone();
    state_->reactor.RemoveHold();
    std::unique_lock<std::mutex> lock(state_->mu);
    state_->cv.wait(lock, [&] { return state_->done; });
  }
  std::lock_guard<std::mutex> lock(state_->mu);
  return FromGrpcStatus(state_->final_status, "Publish");
}

bool Publisher::WaitForAcks(uint64_t n, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(state_->mu);
  return state_->cv.wait_for(lock, timeout, [&] {
    return state_->stats.acked >= n || state_->done;
  }) && state_->stats.acked >= n;
}

PublisherStats Publisher::stats() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->stats;
}

}  // namespace posecast::client
