#include "posecast/server/edge.h"

#include <grpcpp/grpcpp.h>
#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/authorizer.h"
#include "posecast/server/cluster.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/nats_link.h"
#include "posecast/server/pose_wire.h"
#include "posecast/server/tokens.h"
#include "posecast/server/wire_convert.h"
#include "posecast/v1/cluster.pb.h"
#include "posecast/v1/posecast.grpc.pb.h"
#include "process_setup.h"
#include "rpc_util.h"
#include "spdlog/spdlog.h"
#include "stats_handler.h"
#include "subscribe_reactor.h"

namespace posecast::server {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

// The serialised PoseFrame {status {restarted: true}} merged into the first pose of a new owner.
grpc::Slice RestartedOverride() {
  v1::PoseFrame frame;
  frame.mutable_status()->set_restarted(true);
  return SerializeToSlice(frame);
}

// The edge's state: what the cluster has (announcements) and the local fan-out.
class Edge {
 public:
  Edge(const ServerOptions& options, ServiceMetrics* metrics)
      : options_(options), metrics_(metrics), id_(StrCat("edge-", NowNs() % 1000000007)) {}
  ~Edge() { Stop(); }

  absl::Status Start() {
    NatsOptions nats = options_.cluster.nats;
    if (nats.name.empty()) nats.name = StrCat("posecast-edge ", id_);
    absl::StatusOr<std::unique_ptr<NatsLink>> link = NatsLink::Connect(
        nats, {.disconnected =
                   [this] {
                     cluster_metrics_.nats_connected.Set(0);
                     spdlog::warn("edge: NATS disconnected; reconnecting (streams stay open)");
                   },
               .reconnected =
                   [this] {
                     cluster_metrics_.nats_connected.Set(1);
                     cluster_metrics_.nats_reconnects.Add();
                     spdlog::info("edge: NATS reconnected");
                   }});
    if (!link.ok()) return link.status();
    nats_ = *std::move(link);
    cluster_metrics_.nats_connected.Set(1);
    cluster_metrics_.enabled.Set(1);
    absl::StatusOr<std::unique_ptr<KvBucket>> skeletons =
        nats_->OpenBucket(BucketName(options_.cluster.name, "skeletons"), milliseconds(0), 1,
                          options_.cluster.kv_replicas);
    if (!skeletons.ok()) return skeletons.status();
    skeletons_ = *std::move(skeletons);
    absl::StatusOr<std::unique_ptr<NatsSubscription>> announcements =
        nats_->Subscribe(AnnounceSubject(options_.cluster.name, "*"),
                         [this](const NatsMessage& m) { OnAnnouncement(m); });
    if (!announcements.ok()) return announcements.status();
    announcements_ = *std::move(announcements);
    ticker_ = std::thread([this] { TickLoop(); });
    spdlog::info("edge {} of cluster '{}' on NATS {}", id_, options_.cluster.name,
                 nats_->connected_url());
    return absl::OkStatus();
  }

  void Stop() {
    {
      std::lock_guard lock(stop_mu_);
      if (stopped_) return;
      stopped_ = true;
    }
    stop_cv_.notify_all();
    if (ticker_.joinable()) ticker_.join();
    {
      std::lock_guard lock(mu_);
      for (auto& [name, local] : locals_) local.poses.reset();
    }
    announcements_.reset();
    skeletons_.reset();
    nats_.reset();
  }

  bool connected() const { return nats_ && nats_->connected(); }
  ClusterMetrics& cluster_metrics() { return cluster_metrics_; }
  const std::string& id() const { return id_; }

  // The actor's local fan-out, subscribing to its poses on first use; null when the actor is
  // unknown in the cluster and `create` is false.
  grpc::ServerWriteReactor<grpc::ByteBuffer>* Subscribe(const v1::SubscribeRequest& request,
                                                        StreamAccess access) {
    using Refused = RefusedWriter<grpc::ByteBuffer>;
    if (!IsValidActorNameForEdge(request.actor())) {
      return new Refused(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                      "actor name must be 1-64 characters from [A-Za-z0-9_.-]"));
    }
    std::lock_guard lock(mu_);
    if (draining_) return new Refused(ShuttingDown());
    if (!request.wait_for_actor() && !KnownLocked(request.actor())) {
      return new Refused(
          grpc::Status(grpc::StatusCode::NOT_FOUND,
                       StrCat("no actor named '", request.actor(), "' in the cluster")));
    }
    Local& local = locals_[request.actor()];
    if (!local.actor) {
      local.actor = std::make_shared<Actor>(request.actor(), NowNs());
      const std::string name = request.actor();
      absl::StatusOr<std::unique_ptr<NatsSubscription>> sub =
          nats_->Subscribe(PosesSubject(options_.cluster.name, name),
                           [this, actor = local.actor](const NatsMessage& m) { OnPose(actor, m); });
      if (!sub.ok()) {
        locals_.erase(request.actor());
        return new Refused(ToGrpc(sub.status()));
      }
      local.poses = *std::move(sub);
    }
    const size_t capacity =
        request.queue_size() == 0
            ? static_cast<size_t>(options_.default_queue_size)
            : std::min<size_t>(request.queue_size(), static_cast<size_t>(options_.max_queue_size));
    return NewSubscribeReactor(metrics_, std::move(access), local.actor,
                               request.include_global_transforms(), capacity);
  }

  // ListActors: every actor a live server owns, sorted by name.
  void List(v1::ListActorsResponse* response) {
    std::lock_guard lock(mu_);
    const auto now = Clock::now();
    for (const auto& [name, owned] : owned_) {
      if (now - owned.heard >= Ttl()) continue;
      FillLocked(name, owned, response->add_actors());
    }
  }
  grpc::Status Get(const std::string& name, v1::ActorInfo* out) {
    std::lock_guard lock(mu_);
    auto it = owned_.find(name);
    if (it == owned_.end() || Clock::now() - it->second.heard >= Ttl()) {
      return grpc::Status(grpc::StatusCode::NOT_FOUND,
                          StrCat("no actor named '", name, "' in the cluster"));
    }
    FillLocked(name, it->second, out);
    return grpc::Status::OK;
  }
  grpc::Status Skeleton(const std::string& actor, v1::SkeletonInfo* out) {
    if (!actor.empty()) {
      std::lock_guard lock(mu_);
      if (!KnownLocked(actor)) {
        return grpc::Status(grpc::StatusCode::NOT_FOUND,
                            StrCat("no actor named '", actor, "' in the cluster"));
      }
    }
    absl::StatusOr<std::optional<KvBucket::Entry>> entry =
        skeletons_->Get(actor.empty() ? std::string("reference") : StrCat("actor.", actor));
    if (!entry.ok()) return ToGrpc(entry.status());
    if (!entry->has_value() || !out->ParseFromString((*entry)->value)) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          actor.empty() ? std::string("no server of the cluster has published "
                                                      "the reference skeleton yet")
                                        : StrCat("actor '", actor,
                                                 "': its owner has not "
                                                 "published its skeleton yet"));
    }
    return grpc::Status::OK;
  }
  std::vector<ActorSnapshot> Snapshots() {
    std::vector<ActorSnapshot> out;
    v1::ListActorsResponse list;
    List(&list);
    for (const v1::ActorInfo& info : list.actors()) {
      ActorSnapshot s;
      s.name = info.name();
      s.publishers = info.publishers();
      s.subscribers = info.subscribers();
      s.frames_received = info.frames_received();
      s.frames_rejected = info.frames_rejected();
      s.frames_dropped = info.frames_dropped();
      s.frames_synthesized = info.frames_synthesized();
      s.last_sequence = info.last_sequence();
      s.last_frame_ns = info.last_frame_ns();
      s.created_ns = info.created_ns();
      s.calibrated = info.calibrated();
      s.recording_take = info.recording_take();
      out.push_back(std::move(s));
    }
    return out;
  }

  // Drains every local subscriber (OK: the edge is shutting down).
  void Drain() {
    std::lock_guard lock(mu_);
    draining_ = true;
    for (auto& [name, local] : locals_) local.actor->DrainSubscribers();
  }

 private:
  struct Owned {
    std::string owner;
    std::string owner_address;
    v1::ActorInfo info;
    Clock::time_point heard;
  };
  struct EdgeFigures {
    std::map<std::string, int> subscribers;  // by actor
    Clock::time_point heard;
  };
  struct Local {
    std::shared_ptr<Actor> actor;
    std::unique_ptr<NatsSubscription> poses;
    int64_t dropped_seen = 0;
  };

  static bool IsValidActorNameForEdge(std::string_view name) {
    if (name.empty() || name.size() > 64) return false;
    return std::all_of(name.begin(), name.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
             c == '_' || c == '.' || c == '-';
    });
  }
  milliseconds Ttl() const { return milliseconds(options_.cluster.lease_ttl_ms); }
  bool KnownLocked(const std::string& name) const {
    auto it = owned_.find(name);
    return (it != owned_.end() && Clock::now() - it->second.heard < Ttl()) || locals_.count(name);
  }

  void FillLocked(const std::string& name, const Owned& owned, v1::ActorInfo* out) const {
    *out = owned.info;
    int subscribers = owned.info.subscribers();
    const auto now = Clock::now();
    for (const auto& [edge, figures] : edges_) {
      if (now - figures.heard >= Ttl()) continue;
      auto it = figures.subscribers.find(name);
      if (it != figures.subscribers.end()) subscribers += it->second;
    }
    auto local = locals_.find(name);
    if (local != locals_.end()) subscribers += local->second.actor->num_subscribers();
    out->set_subscribers(subscribers);
  }

  void OnAnnouncement(const NatsMessage& message) {
    v1::ClusterAnnouncement a;
    if (!a.ParseFromArray(message.data.data(), static_cast<int>(message.data.size()))) {
      cluster_metrics_.malformed.Add();
      return;
    }
    if (a.server() == id_) return;
    std::lock_guard lock(mu_);
    const auto now = Clock::now();
    if (a.role() == "edge") {
      EdgeFigures& figures = edges_[a.server()];
      figures.heard = now;
      figures.subscribers.clear();
      for (const v1::ActorInfo& info : a.actors())
        figures.subscribers[info.name()] = info.subscribers();
      return;
    }
    for (const v1::ActorInfo& info : a.actors()) {
      Owned& owned = owned_[info.name()];
      if (owned.owner != a.server() && !owned.owner.empty() && now - owned.heard < Ttl()) {
        // Two servers announce one actor: the newer claim (the KV's) wins as soon as the other
        // one's lease is lost; meanwhile keep the latest.
      }
      owned.owner = a.server();
      owned.owner_address = a.grpc_address();
      owned.info = info;
      owned.heard = now;
    }
  }

  void OnPose(const std::shared_ptr<Actor>& actor, const NatsMessage& message) {
    const int64_t received_ns = NowNs();
    absl::StatusOr<ClusterPose> pose = DecodeClusterPose(message.data);
    if (!pose.ok()) {
      cluster_metrics_.malformed.Add();
      return;
    }
    cluster_metrics_.poses_received.Add();
    metrics_->frames_in.Add();
    cluster_metrics_.receive_latency.Observe((received_ns - pose->published_ns) * 1e-9);
    // One delivery thread per subscription at a time: `last_owner` needs no lock of its own,
    // but the map is shared, so the owner is kept beside the actor.
    auto encoded = std::make_shared<EncodedPose>();
    encoded->base = grpc::Slice(pose->base.data(), pose->base.size());
    if (!pose->globals.empty())
      encoded->globals = grpc::Slice(pose->globals.data(), pose->globals.size());
    {
      std::lock_guard lock(owners_mu_);
      std::string& last = last_owner_[actor.get()];
      if (!last.empty() && last != pose->owner) {
        encoded->overrides = RestartedOverride();
        cluster_metrics_.owner_changes.Add();
        spdlog::info(
            "edge: actor '{}' is synthesised by server {} now (was {}); its subscribers "
            "see a restart",
            actor->name(), std::string(pose->owner), last);
      }
      last.assign(pose->owner);
    }
    auto solved = std::make_shared<SolvedFrame>();
    // The base stays unparsed; only its stamps are read, so that each subscriber's suffix can
    // repeat all five (pose_wire.h: protobufjs keeps only the last timestamps occurrence).
    StageStamps stamps;
    if (DecodeStageStamps(pose->base, &stamps)) {
      v1::StageTimestamps* t = solved->base.mutable_timestamps();
      t->set_capture_ns(stamps.capture_ns);
      t->set_received_ns(stamps.received_ns);
      t->set_dequeued_ns(stamps.dequeued_ns);
      t->set_solved_ns(stamps.solved_ns);
    }
    solved->has_globals = !pose->globals.empty();
    solved->capture_ns = pose->capture_ns;
    solved->solved_ns = pose->solved_ns;
    solved->encoded = std::move(encoded);
    actor->Deliver(solved);
  }

  void TickLoop() {
    std::unique_lock lock(stop_mu_);
    while (!stopped_) {
      stop_cv_.wait_for(lock, milliseconds(options_.cluster.announce_ms), [&] { return stopped_; });
      if (stopped_) break;
      lock.unlock();
      Tick();
      lock.lock();
    }
  }

  void Tick() {
    v1::ClusterAnnouncement a;
    a.set_server(id_);
    a.set_role("edge");
    a.set_grpc_address(options_.listen);
    a.set_sent_ns(NowNs());
    {
      std::lock_guard lock(mu_);
      int known = 0;
      const auto now = Clock::now();
      for (const auto& [name, owned] : owned_) known += now - owned.heard < Ttl();
      cluster_metrics_.cluster_actors.Set(known);
      for (auto it = locals_.begin(); it != locals_.end();) {
        Local& local = it->second;
        const int64_t dropped = local.poses ? local.poses->dropped() : 0;
        if (dropped > local.dropped_seen) {
          metrics_->frames_missed.Add(static_cast<uint64_t>(dropped - local.dropped_seen));
          local.dropped_seen = dropped;
        }
        const int subscribers = local.actor->num_subscribers();
        if (subscribers == 0 && !draining_) {
          // The last local subscriber left: stop receiving the actor's poses.
          {
            std::lock_guard owners(owners_mu_);
            last_owner_.erase(local.actor.get());
          }
          it = locals_.erase(it);
          continue;
        }
        v1::ActorInfo* info = a.add_actors();
        info->set_name(it->first);
        info->set_subscribers(subscribers);
        ++it;
      }
    }
    nats_->Publish(AnnounceSubject(options_.cluster.name, id_), a.SerializeAsString())
        .IgnoreError();
  }

  const ServerOptions options_;
  ServiceMetrics* const metrics_;
  const std::string id_;
  ClusterMetrics cluster_metrics_;
  std::unique_ptr<NatsLink> nats_;
  std::unique_ptr<KvBucket> skeletons_;
  std::unique_ptr<NatsSubscription> announcements_;

  std::mutex mu_;
  std::map<std::string, Owned> owned_;
  std::map<std::string, EdgeFigures> edges_;
  std::map<std::string, Local> locals_;
  bool draining_ = false;

  std::mutex owners_mu_;
  std::map<const Actor*, std::string> last_owner_;

  std::mutex stop_mu_;
  std::condition_variable stop_cv_;
  bool stopped_ = false;
  std::thread ticker_;
};

// The edge's gRPC face: the read RPCs, each authorised as by the server.
class EdgeService final
    : public v1::PoseCast::WithRawCallbackMethod_Subscribe<v1::PoseCast::CallbackService> {
 public:
  EdgeService(Edge* edge, ServiceMetrics* metrics, const TokenStore* tokens)
      : edge_(edge),
        metrics_(metrics),
        authorizer_(tokens, metrics),
        stats_(std::make_unique<StatsHandler>(
            StatsHandler::Source{.serving = [edge] { return edge->connected(); },
                                 .actors = [edge] { return edge->Snapshots(); }},
            metrics, NowNs())) {}
  ~EdgeService() override { stats_.reset(); }

  void Drain() {
    edge_->Drain();
    stats_->StopWatchers();
  }

  grpc::ServerWriteReactor<grpc::ByteBuffer>* Subscribe(grpc::CallbackServerContext* context,
                                                        const grpc::ByteBuffer* raw) override {
    Caller caller = Authenticate(context);
    if (grpc::Status s = authorizer_.Authorize(Rpc::kSubscribe, caller); !s.ok()) {
      return new RefusedWriter<grpc::ByteBuffer>(s);
    }
    v1::SubscribeRequest request;
    grpc::ByteBuffer copy(*raw);
    if (!grpc::SerializationTraits<v1::SubscribeRequest>::Deserialize(&copy, &request).ok()) {
      return new RefusedWriter<grpc::ByteBuffer>(
          grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                       "Subscribe: the request is not a posecast.v1.SubscribeRequest"));
    }
    return edge_->Subscribe(request,
                            StreamAccess(&authorizer_, Rpc::kSubscribe, std::move(caller)));
  }
  grpc::ServerUnaryReactor* ListActors(grpc::CallbackServerContext* context,
                                       const v1::ListActorsRequest*,
                                       v1::ListActorsResponse* response) override {
    if (grpc::Status s = Admit(Rpc::kListActors, context, ""); !s.ok()) return Finished(context, s);
    edge_->List(response);
    return Finished(context, grpc::Status::OK);
  }
  grpc::ServerUnaryReactor* GetActor(grpc::CallbackServerContext* context,
                                     const v1::GetActorRequest* request,
                                     v1::ActorInfo* response) override {
    if (grpc::Status s = Admit(Rpc::kGetActor, context, request->actor()); !s.ok()) {
      return Finished(context, s);
    }
    return Finished(context, edge_->Get(request->actor(), response));
  }
  grpc::ServerUnaryReactor* GetSkeleton(grpc::CallbackServerContext* context,
                                        const v1::GetSkeletonRequest* request,
                                        v1::SkeletonInfo* response) override {
    if (grpc::Status s = Admit(Rpc::kGetSkeleton, context, request->actor()); !s.ok()) {
      return Finished(context, s);
    }
    return Finished(context, edge_->Skeleton(request->actor(), response));
  }
  grpc::ServerWriteReactor<v1::ServerStats>* WatchStats(
      grpc::CallbackServerContext* context, const v1::WatchStatsRequest* request) override {
    Caller caller = Authenticate(context);
    if (grpc::Status s = authorizer_.Authorize(Rpc::kWatchStats, caller); !s.ok()) {
      return new RefusedWriter<v1::ServerStats>(s);
    }
    return stats_->WatchStats(*request,
                              StreamAccess(&authorizer_, Rpc::kWatchStats, std::move(caller)));
  }

 private:
  Caller Authenticate(const grpc::CallbackServerContext* context) const {
    if (!authorizer_.enabled()) return Caller{};
    const auto& metadata = context->client_metadata();
    auto it = metadata.find("authorization");
    if (it == metadata.end()) return authorizer_.Authenticate(std::nullopt);
    return authorizer_.Authenticate(std::string_view(it->second.data(), it->second.size()));
  }
  grpc::Status Admit(Rpc rpc, grpc::CallbackServerContext* context,
                     const std::string& actor) const {
    const AccessRule& rule = AccessRuleFor(rpc);
    const bool scoped = rule.actor == ScopeActor::kRequest ||
                        (rule.actor == ScopeActor::kRequestIfSet && !actor.empty());
    return authorizer_.Authorize(rpc, Authenticate(context),
                                 scoped ? std::optional<std::string_view>(actor) : std::nullopt);
  }

  Edge* const edge_;
  ServiceMetrics* const metrics_;
  const Authorizer authorizer_;
  std::unique_ptr<StatsHandler> stats_;
};

}  // namespace

int RunEdge(const ServerOptions& options) {
  if (absl::Status s = ValidateServerOptions(options); !s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  if (!options.cluster.enabled()) {
    spdlog::error("an edge needs a cluster: --nats URL[,URL…] (docs/scale-out.md)");
    return 1;
  }
  if (absl::Status s = ValidateClusterOptions(options.cluster); !s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  absl::StatusOr<std::unique_ptr<TokenStore>> loaded_tokens = LoadTokenStore(options, "subscribe");
  if (!loaded_tokens.ok()) {
    spdlog::error("{}", std::string(loaded_tokens.status().message()));
    return 1;
  }
  std::unique_ptr<TokenStore> tokens = *std::move(loaded_tokens);
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
      MakeServerCredentials(options);
  if (!credentials.ok()) {
    spdlog::error("{}", std::string(credentials.status().message()));
    return 1;
  }

  ServiceMetrics metrics;
  Edge edge(options, &metrics);
  if (absl::Status s = edge.Start(); !s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  EdgeService service(&edge, &metrics, tokens.get());

  int grpc_port = 0;
  std::unique_ptr<grpc::Server> grpc_server =
      StartGrpcServer(options, *credentials, &service, &grpc_port);
  if (!grpc_server) {
    spdlog::error("cannot listen on {}", options.listen);
    return 1;
  }
  SetServing(grpc_server.get(), true);
  metrics.ready.Set(1);

  MetricsEndpoint http;
  int metrics_port = 0;
  if (options.metrics_listen != "off") {
    absl::StatusOr<int> port = http.Start(
        options.metrics_listen,
        [&] {
          std::string text = metrics.RenderPrometheus();
          edge.cluster_metrics().AppendPrometheus("edge", &text);
          return text;
        },
        [&] {
          const bool ready = metrics.ready.value() == 1;
          return MetricsEndpoint::Readiness{ready, ready ? "ready\n" : "draining\n"};
        });
    if (!port.ok()) {
      spdlog::error("{}", std::string(port.status().message()));
      grpc_server->Shutdown();
      return 1;
    }
    metrics_port = *port;
  }
  spdlog::info("edge listening on {} (gRPC port {}), metrics port {}", options.listen, grpc_port,
               metrics_port);
  if (!options.port_file.empty()) WritePortFile(options.port_file, grpc_port, metrics_port);

  int signal_number = 0;
  while (sigwait(&signals, &signal_number) == 0) {
    if (signal_number != SIGHUP) break;
    ReloadTokens(options.tokens_path, ReadFileBytes(options.tokens_path), tokens.get(), &metrics);
  }
  spdlog::info("signal {}: draining (grace {} ms)", signal_number, options.shutdown_grace_ms);
  SetServing(grpc_server.get(), false);
  metrics.ready.Set(0);
  service.Drain();
  grpc_server->Shutdown(std::chrono::system_clock::now() + milliseconds(options.shutdown_grace_ms));
  grpc_server->Wait();
  edge.Stop();
  http.Stop();
  spdlog::info("stopped: {} poses in from NATS, {} out", metrics.frames_in.value(),
               metrics.frames_out.value());
  return 0;
}

}  // namespace posecast::server
