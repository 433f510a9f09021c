// posecast-bridge's engine: subscribes to actors with the client SDK (which reconnects with
// backoff) and re-emits every pose as VMC bundles and VRChat OSC trackers (UDP, to the
// destinations given and no others) and as a BVH stream (a TCP server). docs/bridges.md.
//
// Threading: each actor's poses are handled on the SDK's thread for its subscription, one at a
// time (humanoid solve, encoding and sends; nothing allocates per pose once warmed up); Run()
// prints the status lines and refreshes a skeleton that changed, on the caller's thread.
//
// Added latency is measured per pose from the SDK's receive stamp (Pose::times.
// client_received_ns, taken when the PoseFrame was read) to the return of the last send.
#ifndef POSECAST_BRIDGE_BRIDGE_H_
#define POSECAST_BRIDGE_BRIDGE_H_

#include <atomic>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/bridge/net.h"
#include "posecast/bridge/vmc.h"
#include "posecast/client/client.h"

namespace posecast::bridge {

// A destination "[ACTOR=]HOST:PORT": the actor it carries (empty: the only actor).
struct Destination {
  std::string actor;
  HostPort address;
};
absl::StatusOr<Destination> ParseDestination(std::string_view spec, std::string_view flag,
                                             std::string_view default_host);

struct BridgeOptions {
  client::ClientOptions client;
  std::vector<std::string> actors;
  std::vector<Destination> vmc;
  std::vector<Destination> vrchat;
  std::vector<VrchatTracker> vrchat_trackers = DefaultVrchatTrackers();
  std::vector<Destination> bvh_stream;  // listen addresses
  double max_rate_hz = 0.0;             // 0: every pose
  double duration_s = 0.0;              // 0: until stopped
  double status_interval_s = 1.0;       // 0: no status lines
  // Fails naming the problem: no actor, no output, a repeated actor, a destination without an
  // actor prefix while there are several actors or with an actor not subscribed, a negative
  // rate.
  absl::Status Validate() const;
};

struct LatencyFigures {
  uint64_t count = 0;
  double p50_ms = 0.0;
  double p99_ms = 0.0;
  double max_ms = 0.0;
};

struct ActorStats {
  std::string actor;
  uint64_t poses_in = 0;
  uint64_t poses_out = 0;
  uint64_t skipped_rate = 0;      // over --max-rate
  uint64_t skipped_skeleton = 0;  // pose did not match the skeleton (refetched)
  uint64_t send_errors = 0;
  int reconnects = 0;
  bool connected = false;
  std::string last_error;  // the subscription's or a send's
  LatencyFigures added;    // over the whole run
};

struct OutputStats {
  std::string kind;  // "vmc", "vrchat", "bvh-stream"
  std::string actor;
  std::string address;
  uint64_t datagrams = 0;  // BVH stream: lines sent (over all clients)
  uint64_t bytes = 0;
  uint64_t errors = 0;  // BVH stream: lines a client missed
  int clients = 0;      // BVH stream only
  std::string last_error;
};

class Bridge {
 public:
  // Opens every socket, connects, fetches every actor's skeleton (waiting up to 5 minutes for a
  // server that is still loading its database) and subscribes. Fails naming the actor or the
  // destination.
  static absl::StatusOr<std::unique_ptr<Bridge>> Start(const BridgeOptions& options);
  ~Bridge();

  // Until options.duration_s passed or `stop` is set: a status line per interval on `status`.
  void Run(const std::atomic<bool>& stop, std::ostream& status);
  void Stop();

  std::vector<ActorStats> actor_stats() const;
  std::vector<OutputStats> output_stats() const;
  // Everything above as JSON (--stats-json).
  std::string StatsJson() const;
  // The BVH stream servers' bound ports, in option order (for ":0").
  std::vector<int> bvh_stream_ports() const;

  struct Link;

 private:
  Bridge() = default;
  std::string StatusLine(double interval_s);

  BridgeOptions options_;
  std::unique_ptr<client::Client> client_;
  std::vector<std::unique_ptr<Link>> links_;
  int64_t start_unix_ns_ = 0;
};

}  // namespace posecast::bridge

#endif  // POSECAST_BRIDGE_BRIDGE_H_
