// A posecast server as a member of a cluster on NATS (posecast-server --nats URL,
// docs/scale-out.md). Without --nats none of this exists and the server is the single server it
// always was.
//
//   leases        JetStream KV bucket NAME-leases, key "actor.ACTOR" → ClusterLease (owner id,
//                 gRPC address, since), TTL --lease-ttl-ms (2 s). A server owns an actor while it
//                 renews the key (compare-and-set on its revision, every --heartbeat-ms); exactly
//                 one server synthesises an actor: the one whose create of the key succeeded.
//   routing       a frame for an actor this server owns is ingested here; for an actor another
//                 live server owns it is forwarded to the owner over NATS (ClusterForwardedFrame
//                 on NAME.posecast.v1.frames.ACTOR) and acknowledged here; for an actor nobody
//                 owns (new, or its owner's lease expired) this server claims it and ingests.
//   poses         every solved pose is published once on NAME.posecast.v1.poses.ACTOR: the
//                 shared encoding the server's own subscribers get (pose_wire.h), framed with
//                 the owner's id and its timestamps (ClusterPoseHeader).
//   announcements every --announce-ms on NAME.posecast.v1.announce.ID: the node, its role and
//                 the actors it owns with their figures (ClusterAnnouncement) — how servers
//                 learn who owns what between KV writes, and how edges list the actors.
//   calibrations  KV bucket NAME-calibrations, key "actor.ACTOR" → the calibration file, kept
//                 on every apply/import/reset; a server that claims the actor restores it
//                 before synthesising its first frame. Bucket NAME-skeletons holds each actor's
//                 SkeletonInfo (and "reference") for the edges' GetSkeleton.
//   takes         KV bucket NAME-takes, key "take.ACTOR" → ClusterTake while a take records;
//                 the next owner records the next segment (folder TAKE.segN) of the same take.
//
// Thread-safe. The routing call runs on gRPC's reactor threads and claims synchronously (one KV
// create, ~0.3 ms on loopback) but never waits for an unreachable NATS: while NATS is down
// frames of actors it does not own are refused (NOT_READY) and counted.
#ifndef POSECAST_SERVER_CLUSTER_H_
#define POSECAST_SERVER_CLUSTER_H_

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/nats_link.h"
#include "posecast/v1/cluster.pb.h"

namespace posecast::server {

class TakeStore;

struct ClusterOptions {
  NatsOptions nats;  // nats.urls empty: no cluster
  // --cluster: every subject starts with it and every bucket's name does ([A-Za-z0-9_-]).
  std::string name = "posecast";
  // "server" (synthesises, owns actors) or "edge" (serves the read side from NATS; edge.h).
  std::string role = "server";
  // The gRPC address other nodes and clients reach this node at (the lease's and the
  // announcement's); empty: the --listen address.
  std::string advertise;
  int lease_ttl_ms = 2000;
  int heartbeat_ms = 500;
  int announce_ms = 250;
  int kv_replicas = 1;  // 3 on a 3-node NATS (deploy/k8s)

  bool enabled() const { return !nats.urls.empty(); }
};

// Names and ranges: a valid cluster name, heartbeat < ttl/2, announce < ttl/2, NATS options.
absl::Status ValidateClusterOptions(const ClusterOptions& options);

// Subjects and bucket names of cluster `name`.
std::string PosesSubject(std::string_view cluster, std::string_view actor);
std::string FramesSubject(std::string_view cluster, std::string_view actor);
std::string AnnounceSubject(std::string_view cluster, std::string_view node);  // "*": all
std::string TakesSubject(std::string_view cluster);
std::string DownloadSubject(std::string_view cluster, std::string_view node);
std::string BucketName(std::string_view cluster, std::string_view what);  // NAME-what

// The framing of a pose on NAME.posecast.v1.poses.ACTOR: a fixed header, the owner's id, then
// the shared encoding's base PoseFrame and its global transforms (a PoseFrame holding only
// them), as the server's subscribers get them.
struct ClusterPose {
  std::string_view owner;
  uint64_t sequence = 0;
  int64_t capture_ns = 0;
  int64_t solved_ns = 0;
  int64_t published_ns = 0;
  std::string_view base;     // serialised PoseFrame without globals and per-subscriber fields
  std::string_view globals;  // serialised PoseFrame with only global_transforms (may be empty)
};
// Appends the framing of `pose` to `out` (cleared first; no allocation once it has the room).
void EncodeClusterPose(const ClusterPose& pose, std::string* out);
// Parses a framing; INVALID_ARGUMENT naming what is wrong. The views point into `data`.
absl::StatusOr<ClusterPose> DecodeClusterPose(std::string_view data);

// The cluster's figures (docs/metrics.md, "Cluster"), rendered after the service's.
struct ClusterMetrics {
  Counter lease_gains;             // actors claimed (new, or taken over from an expired owner)
  Counter lease_losses;            // leases lost: another server holds the key now
  Counter lease_renewal_failures;  // renewals that could not reach NATS
  Counter frames_forwarded;        // frames received here and forwarded to their owner
  Counter forwarded_frames_in;     // frames forwarded here by other servers
  Counter frames_refused;          // frames refused: nobody owns the actor and no claim could run
  Counter poses_published;
  Counter publish_failures;  // NATS refused a publish (closed, or its reconnect buffer full)
  Counter poses_received;    // edges: poses from NATS
  Counter owner_changes;     // edges: poses whose owner differs from the actor's previous pose's
  Counter malformed;         // messages from NATS that did not parse
  Counter nats_reconnects;
  Gauge enabled;  // 1 in a cluster member (the families are exported, zero, without a cluster)
  Gauge leases_held;
  Gauge nats_connected;
  Gauge cluster_actors;       // actors the node knows of in the cluster
  Histogram publish_latency;  // solved → handed to NATS (the publish call returned)
  Histogram receive_latency;  // edges: handed to NATS by the owner → received here (the hop)

  // The posecast_cluster_* families, `role` "server" or "edge" as a label.
  void AppendPrometheus(std::string_view role, std::string* out) const;
};

class ClusterNode {
 public:
  // Connects to NATS, opens (creates) the buckets and starts the heartbeat and announcement
  // threads. `grpc_address` is used when options.advertise is empty. Fails naming what.
  static absl::StatusOr<std::unique_ptr<ClusterNode>> Start(const ClusterOptions& options,
                                                            Engine* engine,
                                                            const std::string& grpc_address);
  // Releases every lease (another server may claim at once), then disconnects.
  ~ClusterNode();

  const std::string& id() const { return id_; }
  ClusterMetrics& metrics() { return metrics_; }
  const ClusterMetrics& metrics() const { return metrics_; }
  // Takes continue here as the next segment when this node claims an actor whose take was
  // recording elsewhere. Set before serving; may be null (no --takes-dir).
  void SetTakeStore(TakeStore* takes) { takes_ = takes; }

  enum class Route { kLocal, kForwarded, kRefused };
  struct Routed {
    Route route = Route::kLocal;
    std::string message;  // the ack's message (forwarded: to whom; refused: why)
  };
  // Where a frame of `frame.actor()` goes: ingested here (kLocal: the caller ingests it),
  // forwarded to its owner (done), or refused (NOT_READY, with why).
  Routed RouteFrame(const v1::SensorFrame& frame, uint64_t stream_id, int64_t received_ns);

  // The engine's observers (set by Start).
  void OnPose(const Actor& actor, const SolvedFrame& frame);
  void OnCalibrationChanged(const std::string& actor, const std::string* text);

  // A take of `actor` started / ended here (TakeHandler): kept in the takes bucket so that the
  // next owner continues it.
  void OnTakeStarted(const std::string& actor, const std::string& take, int64_t started_unix_ns);
  void OnTakeEnded(const std::string& actor);

  // Every server's takes (a scatter-gather over NATS), this one's included by the caller.
  std::vector<v1::TakeInfo> RemoteTakes(const v1::ListTakesRequest& request);
  // A chunk of a take held by another server, or NOT_FOUND when no server holds it.
  absl::StatusOr<v1::ClusterDownloadResponse> RemoteDownload(const v1::DownloadTakeRequest& request,
                                                             uint64_t offset, uint32_t max_bytes);
  // Answers other servers' RemoteTakes / RemoteDownload from `list` and `read` (the take
  // handler's store).
  using ListLocal = std::function<std::vector<v1::TakeInfo>(const v1::ListTakesRequest&)>;
  using ReadLocal = std::function<v1::ClusterDownloadResponse(const v1::ClusterDownloadRequest&)>;
  void ServeTakes(ListLocal list, ReadLocal read);

  // Which server owns `actor` as far as this node knows ("" when none or itself).
  std::string OwnerOf(const std::string& actor) const;
  bool Owns(const std::string& actor) const;

 private:
  ClusterNode(ClusterOptions options, Engine* engine, std::string grpc_address);
  struct Lease {
    enum class State { kNone, kOwned, kRemote } state = State::kNone;
    bool claiming = false;
    uint64_t revision = 0;
    int64_t since_ns = 0;
    std::chrono::steady_clock::time_point renewed;  // owned: the last successful renewal
    std::chrono::steady_clock::time_point heard;    // remote: the owner's last announcement
    std::chrono::steady_clock::time_point next_claim;
    std::string owner;
    std::string owner_address;
    std::shared_ptr<Actor> actor;
    std::unique_ptr<NatsSubscription> frames;
  };
  using Clock = std::chrono::steady_clock;

  absl::Status Open();
  // Tries to claim `name` (KV create); true when this node owns it now.
  bool Claim(const std::string& name, std::string* why);
  // Becomes the owner (subscriptions, calibration, take segment); under no lock.
  absl::Status TakeOwnership(const std::string& name, uint64_t revision, int64_t since_ns);
  void Forward(const v1::SensorFrame& frame, uint64_t stream_id, int64_t received_ns);
  void OnForwarded(const NatsMessage& message);
  void OnAnnouncement(const NatsMessage& message);
  void HeartbeatLoop();
  void Renew();
  void Announce();
  void LoseLocked(Lease& lease, const std::string& new_owner);
  std::string LeaseValue(int64_t since_ns) const;
  void PutSkeleton(const std::string& actor);
  void ContinueTake(const std::string& actor);
  int LiveServers() const;  // other servers heard within a TTL

  const ClusterOptions options_;
  Engine* const engine_;
  const std::string grpc_address_;
  const std::string id_;
  const int64_t started_ns_;
  const std::chrono::milliseconds ttl_;
  ClusterMetrics metrics_;
  TakeStore* takes_ = nullptr;
  std::atomic<bool> reference_put_{false};

  std::unique_ptr<NatsLink> nats_;
  std::unique_ptr<KvBucket> leases_kv_;
  std::unique_ptr<KvBucket> calibrations_kv_;
  std::unique_ptr<KvBucket> skeletons_kv_;
  std::unique_ptr<KvBucket> takes_kv_;
  std::unique_ptr<NatsSubscription> announcements_;
  std::unique_ptr<NatsSubscription> takes_list_;
  std::unique_ptr<NatsSubscription> takes_download_;

  mutable std::mutex mu_;
  std::map<std::string, Lease, std::less<>> leases_;
  std::map<std::string, uint64_t> origins_;  // forwarded streams → local stream ids
  std::map<std::string, Clock::time_point> servers_heard_;  // other servers' announcements
  std::vector<std::unique_ptr<NatsSubscription>> retired_;  // unsubscribed outside mu_

  std::mutex stop_mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::thread heartbeat_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_CLUSTER_H_
