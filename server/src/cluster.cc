#include "posecast/server/cluster.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <random>

#include "posecast/core/str_cat.h"
#include "posecast/server/frame_validation.h"
#include "posecast/server/takes.h"
#include "posecast/server/wire_convert.h"
#include "spdlog/spdlog.h"
#include "subscribe_reactor.h"

namespace posecast::server {
namespace {

using std::chrono::milliseconds;

constexpr char kPoseMagic[2] = {'P', '1'};
// magic, owner length (u8), sequence (u64), capture, solved, published (i64), base length (u32)
constexpr size_t kPoseHeaderBytes = 2 + 1 + 8 * 4 + 4;

void PutU64(uint64_t v, std::string* out) {
  char b[8];
  for (int i = 0; i < 8; ++i) b[i] = static_cast<char>(v >> (8 * i));
  out->append(b, 8);
}
uint64_t GetU64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<uint64_t>(static_cast<uint8_t>(p[i])) << (8 * i);
  return v;
}

std::string NewNodeId() {
  std::random_device device;
  std::mt19937_64 rng((static_cast<uint64_t>(device()) << 32) ^ device() ^
                      static_cast<uint64_t>(NowNs()));
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

bool ValidClusterName(std::string_view name) {
  if (name.empty() || name.size() > 32) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
  });
}

std::string ActorKey(std::string_view actor) { return StrCat("actor.", actor); }
std::string TakeKey(std::string_view actor) { return StrCat("take.", actor); }

void AppendHistogram(std::string_view name, std::string_view help, std::string_view role,
                     const Histogram& histogram, std::string* out) {
  StrAppend(out, "# HELP ", name, " ", help, "\n# TYPE ", name, " histogram\n");
  const Histogram::Snapshot snap = histogram.Take();
  std::span<const double> bounds = LatencyBucketBounds();
  uint64_t cumulative = 0;
  char bound[32];
  for (size_t b = 0; b < bounds.size(); ++b) {
    cumulative += snap.counts[b];
    std::snprintf(bound, sizeof(bound), "%g", bounds[b]);
    StrAppend(out, name, "_bucket{role=\"", role, "\",le=\"", bound, "\"} ", cumulative, "\n");
  }
  cumulative += snap.counts[bounds.size()];
  StrAppend(out, name, "_bucket{role=\"", role, "\",le=\"+Inf\"} ", cumulative, "\n");
  char sum[32];
  std::snprintf(sum, sizeof(sum), "%.9g", snap.sum_s);
  StrAppend(out, name, "_sum{role=\"", role, "\"} ", sum, "\n");
  StrAppend(out, name, "_count{role=\"", role, "\"} ", cumulative, "\n");
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Names, options, framing

std::string PosesSubject(std::string_view cluster, std::string_view actor) {
  return StrCat(cluster, ".posecast.v1.poses.", actor);
}
std::string FramesSubject(std::string_view cluster, std::string_view actor) {
  return StrCat(cluster, ".posecast.v1.frames.", actor);
}
std::string AnnounceSubject(std::string_view cluster, std::string_view node) {
  return StrCat(cluster, ".posecast.v1.announce.", node);
}
std::string TakesSubject(std::string_view cluster) { return StrCat(cluster, ".posecast.v1.takes"); }
std::string DownloadSubject(std::string_view cluster, std::string_view node) {
  return StrCat(cluster, ".posecast.v1.takes.", node, ".download");
}
std::string BucketName(std::string_view cluster, std::string_view what) {
  return StrCat(cluster, "-", what);
}

absl::Status ValidateClusterOptions(const ClusterOptions& o) {
  if (!o.enabled()) return absl::OkStatus();
  if (!ValidClusterName(o.name)) {
    return absl::InvalidArgumentError(
        StrCat("--cluster '", o.name, "': 1-32 characters from [A-Za-z0-9_-]"));
  }
  if (o.role != "server" && o.role != "edge") {
    return absl::InvalidArgumentError(StrCat("--role '", o.role, "': server or edge"));
  }
  if (o.lease_ttl_ms < 200 || o.lease_ttl_ms > 60000) {
    return absl::InvalidArgumentError("--lease-ttl-ms must be in [200, 60000]");
  }
  if (o.heartbeat_ms < 10 || o.heartbeat_ms * 2 > o.lease_ttl_ms) {
    return absl::InvalidArgumentError(StrCat("--heartbeat-ms ", o.heartbeat_ms,
                                             " must be at least 10 and at most half of "
                                             "--lease-ttl-ms (",
                                             o.lease_ttl_ms,
                                             "): a lease must survive a lost renewal"));
  }
  if (o.announce_ms < 10 || o.announce_ms * 2 > o.lease_ttl_ms) {
    return absl::InvalidArgumentError(
        StrCat("--announce-ms ", o.announce_ms, " must be in [10, --lease-ttl-ms / 2]"));
  }
  if (o.kv_replicas < 1 || o.kv_replicas > 5) {
    return absl::InvalidArgumentError("--kv-replicas must be in [1, 5]");
  }
  return ValidateNatsOptions(o.nats);
}

void EncodeClusterPose(const ClusterPose& pose, std::string* out) {
  out->clear();
  const size_t owner = std::min<size_t>(pose.owner.size(), 255);
  out->append(kPoseMagic, 2);
  out->push_back(static_cast<char>(owner));
  PutU64(pose.sequence, out);
  PutU64(static_cast<uint64_t>(pose.capture_ns), out);
  PutU64(static_cast<uint64_t>(pose.solved_ns), out);
  PutU64(static_cast<uint64_t>(pose.published_ns), out);
  const uint32_t base = static_cast<uint32_t>(pose.base.size());
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>(base >> (8 * i)));
  out->append(pose.owner.data(), owner);
  out->append(pose.base);
  out->append(pose.globals);
}

absl::StatusOr<ClusterPose> DecodeClusterPose(std::string_view data) {
  if (data.size() < kPoseHeaderBytes || data[0] != kPoseMagic[0] || data[1] != kPoseMagic[1]) {
    return absl::InvalidArgumentError(
        StrCat("cluster pose: not a posecast pose framing (", data.size(), " bytes)"));
  }
  ClusterPose pose;
  const size_t owner = static_cast<uint8_t>(data[2]);
  const char* p = data.data() + 3;
  pose.sequence = GetU64(p);
  pose.capture_ns = static_cast<int64_t>(GetU64(p + 8));
  pose.solved_ns = static_cast<int64_t>(GetU64(p + 16));
  pose.published_ns = static_cast<int64_t>(GetU64(p + 24));
  uint32_t base = 0;
  for (int i = 0; i < 4; ++i)
    base |= static_cast<uint32_t>(static_cast<uint8_t>(p[32 + i])) << (8 * i);
  if (kPoseHeaderBytes + owner + base > data.size()) {
    return absl::InvalidArgumentError(StrCat("cluster pose: truncated (", data.size(),
                                             " bytes, the header says ",
                                             kPoseHeaderBytes + owner + base, " at least)"));
  }
  pose.owner = data.substr(kPoseHeaderBytes, owner);
  pose.base = data.substr(kPoseHeaderBytes + owner, base);
  pose.globals = data.substr(kPoseHeaderBytes + owner + base);
  return pose;
}

void ClusterMetrics::AppendPrometheus(std::string_view role, std::string* out) const {
  struct Family {
    std::string_view name, type, help;
    int64_t value;
  };
  const Family families[] = {
      {"posecast_cluster_lease_gains_total", "counter",
       "Actors this server claimed (new ones, or taken over from an owner whose lease expired).",
       static_cast<int64_t>(lease_gains.value())},
      {"posecast_cluster_lease_losses_total", "counter",
       "Leases this server lost: another server holds the actor now.",
       static_cast<int64_t>(lease_losses.value())},
      {"posecast_cluster_lease_renewal_failures_total", "counter",
       "Lease renewals that could not reach NATS.",
       static_cast<int64_t>(lease_renewal_failures.value())},
      {"posecast_cluster_frames_forwarded_total", "counter",
       "Sensor frames received here for an actor another server owns, forwarded to it over NATS.",
       static_cast<int64_t>(frames_forwarded.value())},
      {"posecast_cluster_forwarded_frames_in_total", "counter",
       "Sensor frames other servers forwarded to this owner.",
       static_cast<int64_t>(forwarded_frames_in.value())},
      {"posecast_cluster_frames_refused_total", "counter",
       "Sensor frames refused because the actor could not be claimed (NATS unreachable).",
       static_cast<int64_t>(frames_refused.value())},
      {"posecast_cluster_poses_published_total", "counter", "Poses published to NATS.",
       static_cast<int64_t>(poses_published.value())},
      {"posecast_cluster_publish_failures_total", "counter",
       "Publishes NATS refused (connection closed or its reconnect buffer full).",
       static_cast<int64_t>(publish_failures.value())},
      {"posecast_cluster_poses_received_total", "counter", "Poses received from NATS (edges).",
       static_cast<int64_t>(poses_received.value())},
      {"posecast_cluster_owner_changes_total", "counter",
       "Poses from a new owner of their actor (a failover), each marked restarted (edges).",
       static_cast<int64_t>(owner_changes.value())},
      {"posecast_cluster_malformed_messages_total", "counter",
       "Messages from NATS that did not parse.", static_cast<int64_t>(malformed.value())},
      {"posecast_cluster_nats_reconnects_total", "counter", "Reconnections to NATS.",
       static_cast<int64_t>(nats_reconnects.value())},
      {"posecast_cluster_enabled", "gauge",
       "1 when this node is a member of a cluster (posecast-server --nats).", enabled.value()},
      {"posecast_cluster_leases_held", "gauge", "Actors this server owns now.",
       leases_held.value()},
      {"posecast_cluster_nats_connected", "gauge", "1 while connected to NATS.",
       nats_connected.value()},
      {"posecast_cluster_actors", "gauge", "Actors this node knows of in the cluster.",
       cluster_actors.value()},
  };
  for (const Family& f : families) {
    StrAppend(out, "# HELP ", f.name, " ", f.help, "\n# TYPE ", f.name, " ", f.type, "\n", f.name,
              "{role=\"", role, "\"} ", f.value, "\n");
  }
  AppendHistogram("posecast_cluster_publish_seconds",
                  "From a solved pose to its publish on NATS returning (the owner).", role,
                  publish_latency, out);
  AppendHistogram("posecast_cluster_receive_seconds",
                  "From a pose's publish by its owner to its arrival here (the NATS hop).", role,
                  receive_latency, out);
}

// ---------------------------------------------------------------------------------------------
// The node

ClusterNode::ClusterNode(ClusterOptions options, Engine* engine, std::string grpc_address)
    : options_(std::move(options)),
      engine_(engine),
      grpc_address_(options_.advertise.empty() ? std::move(grpc_address) : options_.advertise),
      id_(NewNodeId()),
      started_ns_(NowNs()),
      ttl_(options_.lease_ttl_ms) {}

absl::StatusOr<std::unique_ptr<ClusterNode>> ClusterNode::Start(const ClusterOptions& options,
                                                                Engine* engine,
                                                                const std::string& grpc_address) {
  if (absl::Status s = ValidateClusterOptions(options); !s.ok()) return s;
  auto node = std::unique_ptr<ClusterNode>(new ClusterNode(options, engine, grpc_address));
  if (absl::Status s = node->Open(); !s.ok()) return s;
  return node;
}

absl::Status ClusterNode::Open() {
  NatsOptions nats = options_.nats;
  if (nats.name.empty()) nats.name = StrCat("posecast-server ", id_);
  absl::StatusOr<std::unique_ptr<NatsLink>> link = NatsLink::Connect(
      nats, {.disconnected =
                 [this] {
                   metrics_.nats_connected.Set(0);
                   spdlog::warn("cluster: NATS disconnected; reconnecting");
                 },
             .reconnected =
                 [this] {
                   metrics_.nats_connected.Set(1);
                   metrics_.nats_reconnects.Add();
                   spdlog::info("cluster: NATS reconnected ({})", nats_->connected_url());
                 }});
  if (!link.ok()) return link.status();
  nats_ = *std::move(link);
  metrics_.nats_connected.Set(1);
  metrics_.enabled.Set(1);
  const std::string& c = options_.name;
  auto open = [&](std::string_view what, milliseconds ttl, std::unique_ptr<KvBucket>* out) {
    absl::StatusOr<std::unique_ptr<KvBucket>> bucket =
        nats_->OpenBucket(BucketName(c, what), ttl, 1, options_.kv_replicas);
    if (!bucket.ok()) return bucket.status();
    *out = *std::move(bucket);
    return absl::OkStatus();
  };
  if (absl::Status s = open("leases", ttl_, &leases_kv_); !s.ok()) return s;
  if (absl::Status s = open("calibrations", milliseconds(0), &calibrations_kv_); !s.ok()) return s;
  if (absl::Status s = open("skeletons", milliseconds(0), &skeletons_kv_); !s.ok()) return s;
  if (absl::Status s = open("takes", milliseconds(0), &takes_kv_); !s.ok()) return s;
  absl::StatusOr<std::unique_ptr<NatsSubscription>> announcements = nats_->Subscribe(
      AnnounceSubject(c, "*"), [this](const NatsMessage& m) { OnAnnouncement(m); });
  if (!announcements.ok()) return announcements.status();
  announcements_ = *std::move(announcements);

  engine_->SetPoseObserver(
      [this](const Actor& actor, const SolvedFrame& frame) { OnPose(actor, frame); });
  engine_->SetCalibrationObserver([this](const std::string& actor, const std::string* text) {
    OnCalibrationChanged(actor, text);
  });
  heartbeat_ = std::thread([this] { HeartbeatLoop(); });
  spdlog::info("cluster '{}': server {} on NATS {} (advertised gRPC {}), leases of {} ms", c, id_,
               nats_->connected_url(), grpc_address_, options_.lease_ttl_ms);
  return absl::OkStatus();
}

ClusterNode::~ClusterNode() {
  {
    std::lock_guard lock(stop_mu_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  // Hand every actor over at once: delete our keys (a later owner need not wait for the TTL).
  std::vector<std::string> owned;
  std::vector<std::unique_ptr<NatsSubscription>> subscriptions;
  {
    std::lock_guard lock(mu_);
    for (auto& [name, lease] : leases_) {
      if (lease.state == Lease::State::kOwned) owned.push_back(name);
      if (lease.frames) subscriptions.push_back(std::move(lease.frames));
    }
    for (auto& retired : retired_) subscriptions.push_back(std::move(retired));
    retired_.clear();
  }
  subscriptions.clear();
  // Nothing to release when it never connected, or cannot now: the keys expire by themselves.
  if (!nats_ || !leases_kv_ || !nats_->connected()) owned.clear();
  for (const std::string& name : owned) {
    absl::StatusOr<std::optional<KvBucket::Entry>> entry = leases_kv_->Get(ActorKey(name));
    v1::ClusterLease lease;
    if (entry.ok() && entry->has_value() && lease.ParseFromString((*entry)->value) &&
        lease.owner() == id_) {
      if (leases_kv_->Delete(ActorKey(name)).ok()) {
        spdlog::info("cluster: actor '{}' released", name);
      }
    }
  }
  announcements_.reset();
  takes_list_.reset();
  takes_download_.reset();
  // Unregister the engine's observers' target before the link goes (the engine stopped first).
  nats_.reset();
}

std::string ClusterNode::LeaseValue(int64_t since_ns) const {
  v1::ClusterLease lease;
  lease.set_owner(id_);
  lease.set_grpc_address(grpc_address_);
  lease.set_since_ns(since_ns);
  lease.set_renewed_ns(NowNs());
  return lease.SerializeAsString();
}

std::string ClusterNode::OwnerOf(const std::string& actor) const {
  std::lock_guard lock(mu_);
  auto it = leases_.find(actor);
  if (it == leases_.end() || it->second.state != Lease::State::kRemote) return "";
  return it->second.owner;
}

bool ClusterNode::Owns(const std::string& actor) const {
  std::lock_guard lock(mu_);
  auto it = leases_.find(actor);
  return it != leases_.end() && it->second.state == Lease::State::kOwned;
}

ClusterNode::Routed ClusterNode::RouteFrame(const v1::SensorFrame& frame, uint64_t stream_id,
                                            int64_t received_ns) {
  const std::string& name = frame.actor();
  // A name the engine refuses is refused there, with its reason; so is a frame while loading.
  if (!IsValidActorName(name) || !engine_->ready()) return {};
  const Clock::time_point now = Clock::now();
  std::string owner;
  {
    std::lock_guard lock(mu_);
    Lease& lease = leases_[name];
    if (lease.state == Lease::State::kOwned) {
      if (now - lease.renewed < ttl_) return {};
      // Not renewed for a whole TTL (NATS unreachable): another server may own it by now.
      spdlog::warn("cluster: lease of actor '{}' lapsed (no renewal for {} ms)", name,
                   options_.lease_ttl_ms);
      LoseLocked(lease, "");
    }
    // An owner silent for half a TTL (two announcements at least) may be dead: try to claim
    // (a create, refused while its key lives) every announcement period until its key expires.
    const bool owner_alive = lease.state == Lease::State::kRemote && now - lease.heard < ttl_ / 2;
    if (!owner_alive && !lease.claiming && now >= lease.next_claim) {
      lease.claiming = true;
      lease.next_claim = now + milliseconds(std::max(50, options_.announce_ms));
    } else if (lease.state == Lease::State::kRemote) {
      owner = lease.owner;
    } else {
      metrics_.frames_refused.Add();
      return {Route::kRefused,
              StrCat("actor '", name, "' is being claimed in the cluster; frame not synthesised")};
    }
  }
  if (!owner.empty()) {
    Forward(frame, stream_id, received_ns);
    return {Route::kForwarded, StrCat("forwarded to server ", owner)};
  }
  std::string why;
  const bool owned = Claim(name, &why);
  {
    std::lock_guard lock(mu_);
    Lease& lease = leases_[name];
    lease.claiming = false;
    if (owned) return {};
    if (lease.state == Lease::State::kRemote) owner = lease.owner;
  }
  if (!owner.empty()) {
    Forward(frame, stream_id, received_ns);
    return {Route::kForwarded, StrCat("forwarded to server ", owner)};
  }
  metrics_.frames_refused.Add();
  return {Route::kRefused, why};
}

bool ClusterNode::Claim(const std::string& name, std::string* why) {
  if (!nats_->connected()) {
    *why = StrCat("the cluster's NATS is unreachable: actor '", name, "' cannot be claimed");
    return false;
  }
  const int64_t since = NowNs();
  absl::StatusOr<uint64_t> created = leases_kv_->Create(ActorKey(name), LeaseValue(since));
  if (created.ok()) {
    if (absl::Status s = TakeOwnership(name, *created, since); !s.ok()) {
      *why = std::string(s.message());
      return false;
    }
    return true;
  }
  if (created.status().code() != absl::StatusCode::kAlreadyExists) {
    *why = StrCat("actor '", name, "' cannot be claimed: ", created.status().message());
    return false;
  }
  // Somebody holds it: learn whom.
  absl::StatusOr<std::optional<KvBucket::Entry>> entry = leases_kv_->Get(ActorKey(name));
  v1::ClusterLease lease;
  if (!entry.ok() || !entry->has_value() || !lease.ParseFromString((*entry)->value)) {
    *why = StrCat("actor '", name, "' is held in the cluster by a server not known yet");
    return false;
  }
  if (lease.owner() == id_) {  // our own key (a renewal raced): we own it
    std::lock_guard lock(mu_);
    return leases_[name].state == Lease::State::kOwned;
  }
  std::lock_guard lock(mu_);
  Lease& l = leases_[name];
  if (l.state != Lease::State::kOwned &&
      !(l.state == Lease::State::kRemote && l.owner == lease.owner())) {
    // A new owner (the key's): forward to it. The same silent owner stays silent: its key
    // expires within a TTL of its last renewal, and the next attempt claims it.
    l.state = Lease::State::kRemote;
    l.owner = lease.owner();
    l.owner_address = lease.grpc_address();
    l.heard = Clock::now();
  }
  return false;
}

absl::Status ClusterNode::TakeOwnership(const std::string& name, uint64_t revision,
                                        int64_t since_ns) {
  absl::StatusOr<std::shared_ptr<Actor>> actor = engine_->GetOrCreateActor(name);
  if (!actor.ok()) {
    leases_kv_->Delete(ActorKey(name)).IgnoreError();
    return actor.status();
  }
  // The calibration follows the actor: restore it before the first frame is synthesised.
  absl::StatusOr<std::optional<KvBucket::Entry>> calibration =
      calibrations_kv_->Get(ActorKey(name));
  if (calibration.ok() && calibration->has_value()) {
    std::shared_ptr<const ActorBody> body = (*actor)->body();
    if (body == nullptr || body->file_text != (*calibration)->value) {
      absl::Status restored =
          engine_->RestoreCalibration(**actor, (*calibration)->value,
                                      StrCat("the cluster's calibration of actor '", name, "'"));
      if (!restored.ok()) {
        spdlog::error("cluster: actor '{}' stays uncalibrated: {}", name,
                      std::string(restored.message()));
      }
    }
  } else if (!calibration.ok()) {
    spdlog::warn("cluster: actor '{}': its calibration could not be read: {}", name,
                 std::string(calibration.status().message()));
  }
  absl::StatusOr<std::unique_ptr<NatsSubscription>> frames = nats_->Subscribe(
      FramesSubject(options_.name, name), [this](const NatsMessage& m) { OnForwarded(m); });
  if (!frames.ok()) {
    leases_kv_->Delete(ActorKey(name)).IgnoreError();
    return frames.status();
  }
  std::string previous;
  {
    std::lock_guard lock(mu_);
    Lease& lease = leases_[name];
    previous = lease.state == Lease::State::kRemote ? lease.owner : "";
    lease.state = Lease::State::kOwned;
    lease.revision = revision;
    lease.since_ns = since_ns;
    lease.renewed = Clock::now();
    lease.owner.clear();
    lease.actor = *actor;
    lease.frames = *std::move(frames);
  }
  metrics_.lease_gains.Add();
  metrics_.leases_held.Add(1);
  spdlog::info("cluster: actor '{}' claimed{}", name,
               previous.empty() ? std::string() : StrCat(" (from server ", previous, ")"));
  PutSkeleton(name);
  ContinueTake(name);
  Announce();
  return absl::OkStatus();
}

void ClusterNode::LoseLocked(Lease& lease, const std::string& new_owner) {
  if (lease.state == Lease::State::kOwned) metrics_.leases_held.Add(-1);
  // Unsubscribing waits for a running handler, which may wait for mu_: outside the lock.
  if (lease.frames) retired_.push_back(std::move(lease.frames));
  lease.actor.reset();
  lease.state = new_owner.empty() ? Lease::State::kNone : Lease::State::kRemote;
  lease.owner = new_owner;
  lease.heard = Clock::now();
}

void ClusterNode::Forward(const v1::SensorFrame& frame, uint64_t stream_id, int64_t received_ns) {
  thread_local v1::ClusterForwardedFrame forwarded;
  thread_local std::string buffer;
  thread_local std::string subject;
  forwarded.set_origin(StrCat(id_, "/", stream_id));
  forwarded.set_received_ns(received_ns);
  *forwarded.mutable_frame() = frame;
  buffer.clear();
  forwarded.SerializeToString(&buffer);
  subject.assign(options_.name).append(".posecast.v1.frames.").append(frame.actor());
  if (nats_->Publish(subject, buffer).ok()) {
    metrics_.frames_forwarded.Add();
  } else {
    metrics_.publish_failures.Add();
  }
}

void ClusterNode::OnForwarded(const NatsMessage& message) {
  v1::ClusterForwardedFrame forwarded;
  if (!forwarded.ParseFromArray(message.data.data(), static_cast<int>(message.data.size()))) {
    metrics_.malformed.Add();
    return;
  }
  uint64_t stream = 0;
  {
    std::lock_guard lock(mu_);
    auto it = leases_.find(forwarded.frame().actor());
    if (it == leases_.end() || it->second.state != Lease::State::kOwned) return;  // lost it
    auto [origin, inserted] = origins_.try_emplace(forwarded.origin(), 0);
    if (inserted) origin->second = engine_->NewStreamId();
    stream = origin->second;
    if (origins_.size() > 4096) origins_.clear();  // bounded: old streams' epochs are done
  }
  metrics_.forwarded_frames_in.Add();
  engine_->Ingest(forwarded.frame(), stream, forwarded.received_ns());
}

void ClusterNode::OnPose(const Actor& actor, const SolvedFrame& frame) {
  const auto* encoded = static_cast<const EncodedPose*>(frame.encoded.get());
  if (encoded == nullptr) return;
  thread_local std::string buffer;
  thread_local std::string subject;
  const int64_t published_ns = NowNs();
  EncodeClusterPose(
      {.owner = id_,
       .sequence = frame.base.sequence(),
       .capture_ns = frame.capture_ns,
       .solved_ns = frame.solved_ns,
       .published_ns = published_ns,
       .base = std::string_view(reinterpret_cast<const char*>(encoded->base.begin()),
                                encoded->base.size()),
       .globals = std::string_view(reinterpret_cast<const char*>(encoded->globals.begin()),
                                   encoded->globals.size())},
      &buffer);
  subject.assign(options_.name).append(".posecast.v1.poses.").append(actor.name());
  if (nats_->Publish(subject, buffer).ok()) {
    metrics_.poses_published.Add();
  } else {
    metrics_.publish_failures.Add();
  }
  metrics_.publish_latency.Observe((NowNs() - frame.solved_ns) * 1e-9);
}

void ClusterNode::OnCalibrationChanged(const std::string& actor, const std::string* text) {
  absl::Status s = text != nullptr ? calibrations_kv_->Put(ActorKey(actor), *text).status()
                                   : calibrations_kv_->Delete(ActorKey(actor));
  if (!s.ok()) {
    spdlog::error(
        "cluster: actor '{}': its calibration is not kept in the cluster: {} (a new "
        "owner would synthesise it uncalibrated)",
        actor, std::string(s.message()));
  }
  PutSkeleton(actor);
}

void ClusterNode::PutSkeleton(const std::string& name) {
  std::shared_ptr<Actor> actor = engine_->FindActor(name);
  if (!engine_->ready()) return;
  v1::SkeletonInfo info;
  ToProto(actor.get(), engine_->skeleton(), engine_->layout(), &info);
  if (actor && !skeletons_kv_->Put(ActorKey(name), info.SerializeAsString()).ok()) {
    spdlog::warn("cluster: the skeleton of actor '{}' is not kept in the cluster", name);
  }
  if (!reference_put_.exchange(true)) {
    v1::SkeletonInfo ref;
    ToProto(nullptr, engine_->skeleton(), engine_->layout(), &ref);
    skeletons_kv_->Put("reference", ref.SerializeAsString()).IgnoreError();
  }
}

// ---------------------------------------------------------------------------------------------
// Heartbeat: renew the leases, announce

void ClusterNode::HeartbeatLoop() {
  auto next_renew = Clock::now();
  auto next_announce = Clock::now();
  std::unique_lock lock(stop_mu_);
  while (!stopping_) {
    const auto now = Clock::now();
    {
      std::vector<std::unique_ptr<NatsSubscription>> retired;
      {
        std::lock_guard leases(mu_);
        retired.swap(retired_);
      }
    }
    if (now >= next_renew) {
      lock.unlock();
      Renew();
      lock.lock();
      next_renew = now + milliseconds(options_.heartbeat_ms);
    }
    if (now >= next_announce) {
      lock.unlock();
      Announce();
      lock.lock();
      next_announce = now + milliseconds(options_.announce_ms);
    }
    stop_cv_.wait_until(lock, std::min(next_renew, next_announce), [&] { return stopping_; });
  }
}

void ClusterNode::Renew() {
  struct Owned {
    std::string name;
    uint64_t revision;
    int64_t since_ns;
  };
  std::vector<Owned> owned;
  {
    std::lock_guard lock(mu_);
    for (const auto& [name, lease] : leases_) {
      if (lease.state == Lease::State::kOwned)
        owned.push_back({name, lease.revision, lease.since_ns});
    }
    int known = 0;
    for (const auto& [name, lease] : leases_) known += lease.state != Lease::State::kNone;
    metrics_.cluster_actors.Set(known);
  }
  for (const Owned& o : owned) {
    const std::string value = LeaseValue(o.since_ns);
    absl::StatusOr<uint64_t> renewed = leases_kv_->Update(ActorKey(o.name), value, o.revision);
    if (!renewed.ok() && renewed.status().code() == absl::StatusCode::kAborted) {
      // Expired (NATS was unreachable for a TTL) or taken: create it again if nobody has.
      renewed = leases_kv_->Create(ActorKey(o.name), value);
    }
    std::lock_guard lock(mu_);
    Lease& lease = leases_[o.name];
    if (lease.state != Lease::State::kOwned || lease.revision != o.revision) continue;
    if (renewed.ok()) {
      lease.revision = *renewed;
      lease.renewed = Clock::now();
    } else if (renewed.status().code() == absl::StatusCode::kAlreadyExists) {
      metrics_.lease_losses.Add();
      spdlog::warn("cluster: lease of actor '{}' lost: another server holds it", o.name);
      LoseLocked(lease, "");
    } else {
      metrics_.lease_renewal_failures.Add();
    }
  }
}

void ClusterNode::Announce() {
  v1::ClusterAnnouncement announcement;
  announcement.set_server(id_);
  announcement.set_role("server");
  announcement.set_grpc_address(grpc_address_);
  announcement.set_started_ns(started_ns_);
  announcement.set_sent_ns(NowNs());
  const Skeleton* skeleton = engine_->ready() ? &engine_->skeleton() : nullptr;
  {
    std::lock_guard lock(mu_);
    for (const auto& [name, lease] : leases_) {
      if (lease.state != Lease::State::kOwned || !lease.actor) continue;
      ToProto(lease.actor->Snapshot(), skeleton, announcement.add_actors());
    }
  }
  nats_->Publish(AnnounceSubject(options_.name, id_), announcement.SerializeAsString())
      .IgnoreError();
}

void ClusterNode::OnAnnouncement(const NatsMessage& message) {
  v1::ClusterAnnouncement announcement;
  if (!announcement.ParseFromArray(message.data.data(), static_cast<int>(message.data.size()))) {
    metrics_.malformed.Add();
    return;
  }
  if (announcement.server() == id_ || announcement.role() != "server") return;
  const Clock::time_point now = Clock::now();
  std::lock_guard lock(mu_);
  servers_heard_[announcement.server()] = now;
  for (const v1::ActorInfo& info : announcement.actors()) {
    Lease& lease = leases_[info.name()];
    if (lease.state == Lease::State::kOwned) continue;  // the next renewal settles a conflict
    lease.state = Lease::State::kRemote;
    lease.owner = announcement.server();
    lease.owner_address = announcement.grpc_address();
    lease.heard = now;
  }
}

int ClusterNode::LiveServers() const {
  std::lock_guard lock(mu_);
  int live = 0;
  const Clock::time_point now = Clock::now();
  for (const auto& [server, heard] : servers_heard_) live += now - heard < ttl_;
  return live;
}

// ---------------------------------------------------------------------------------------------
// Takes across the cluster

void ClusterNode::OnTakeStarted(const std::string& actor, const std::string& take,
                                int64_t started_unix_ns) {
  v1::ClusterTake record;
  record.set_take(take);
  record.set_segment(1);
  record.set_server(id_);
  record.set_started_unix_ns(started_unix_ns);
  if (!takes_kv_->Put(TakeKey(actor), record.SerializeAsString()).ok()) {
    spdlog::warn(
        "cluster: take '{}' is not kept in the cluster: a new owner of '{}' would not "
        "continue it",
        take, actor);
  }
}

void ClusterNode::OnTakeEnded(const std::string& actor) {
  takes_kv_->Delete(TakeKey(actor)).IgnoreError();
}

void ClusterNode::ContinueTake(const std::string& name) {
  if (takes_ == nullptr) return;
  absl::StatusOr<std::optional<KvBucket::Entry>> entry = takes_kv_->Get(TakeKey(name));
  if (!entry.ok() || !entry->has_value()) return;
  v1::ClusterTake record;
  if (!record.ParseFromString((*entry)->value) || record.server() == id_) return;
  std::shared_ptr<Actor> actor = engine_->FindActor(name);
  if (!actor) return;
  const int segment = record.segment() + 1;
  const std::string folder = StrCat(record.take(), ".seg", segment);
  absl::StatusOr<TakeInfo> started = takes_->Start(actor, engine_->skeleton(), folder);
  if (!started.ok()) {
    spdlog::error("cluster: take '{}' of actor '{}' not continued: {}", record.take(), name,
                  std::string(started.status().message()));
    return;
  }
  record.set_segment(segment);
  record.set_server(id_);
  record.set_started_unix_ns(started->started_unix_ns);
  takes_kv_->Put(TakeKey(name), record.SerializeAsString()).IgnoreError();
  spdlog::info("cluster: take '{}' of actor '{}' continues here as segment {} ({})", record.take(),
               name, segment, folder);
}

void ClusterNode::ServeTakes(ListLocal list, ReadLocal read) {
  absl::StatusOr<std::unique_ptr<NatsSubscription>> listing =
      nats_->Subscribe(TakesSubject(options_.name), [this, list](const NatsMessage& m) {
        v1::ClusterTakesRequest request;
        if (m.reply.empty() ||
            !request.ParseFromArray(m.data.data(), static_cast<int>(m.data.size()))) {
          metrics_.malformed.Add();
          return;
        }
        v1::ClusterTakesResponse response;
        response.set_server(id_);
        for (v1::TakeInfo& info : list(request.list())) *response.add_takes() = std::move(info);
        nats_->Publish(std::string(m.reply), response.SerializeAsString()).IgnoreError();
      });
  if (listing.ok()) takes_list_ = *std::move(listing);
  absl::StatusOr<std::unique_ptr<NatsSubscription>> download =
      nats_->Subscribe(DownloadSubject(options_.name, id_), [this, read](const NatsMessage& m) {
        v1::ClusterDownloadRequest request;
        if (m.reply.empty() ||
            !request.ParseFromArray(m.data.data(), static_cast<int>(m.data.size()))) {
          metrics_.malformed.Add();
          return;
        }
        nats_->Publish(std::string(m.reply), read(request).SerializeAsString()).IgnoreError();
      });
  if (download.ok()) takes_download_ = *std::move(download);
}

std::vector<v1::TakeInfo> ClusterNode::RemoteTakes(const v1::ListTakesRequest& request) {
  v1::ClusterTakesRequest ask;
  *ask.mutable_list() = request;
  std::vector<v1::TakeInfo> out;
  absl::StatusOr<std::vector<std::string>> replies = nats_->RequestAll(
      TakesSubject(options_.name), ask.SerializeAsString(), milliseconds(500), LiveServers() + 1);
  if (!replies.ok()) return out;
  for (const std::string& reply : *replies) {
    v1::ClusterTakesResponse response;
    if (!response.ParseFromString(reply) || response.server() == id_) continue;
    for (const v1::TakeInfo& info : response.takes()) out.push_back(info);
  }
  return out;
}

absl::StatusOr<v1::ClusterDownloadResponse> ClusterNode::RemoteDownload(
    const v1::DownloadTakeRequest& request, uint64_t offset, uint32_t max_bytes) {
  // Whose is it? Ask everyone for the take (one listing), then read from its server.
  v1::ClusterTakesRequest ask;
  absl::StatusOr<std::vector<std::string>> replies = nats_->RequestAll(
      TakesSubject(options_.name), ask.SerializeAsString(), milliseconds(500), LiveServers() + 1);
  if (!replies.ok()) return replies.status();
  for (const std::string& reply : *replies) {
    v1::ClusterTakesResponse response;
    if (!response.ParseFromString(reply) || response.server() == id_) continue;
    for (const v1::TakeInfo& info : response.takes()) {
      if (info.take() != request.take()) continue;
      v1::ClusterDownloadRequest read;
      *read.mutable_request() = request;
      read.set_offset(offset);
      read.set_max_bytes(max_bytes);
      absl::StatusOr<std::string> chunk =
          nats_->Request(DownloadSubject(options_.name, response.server()),
                         read.SerializeAsString(), milliseconds(5000));
      if (!chunk.ok()) return chunk.status();
      v1::ClusterDownloadResponse out;
      if (!out.ParseFromString(*chunk)) {
        return absl::InternalError("cluster: a take chunk from another server did not parse");
      }
      return out;
    }
  }
  return absl::NotFoundError(StrCat("no take '", request.take(), "' on any server of the cluster"));
}

}  // namespace posecast::server
