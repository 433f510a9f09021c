// posecast-server's configuration: the command line (docs/service.md) parsed into one struct, and
// the checks that must pass before the server listens (e.g. no unauthenticated non-loopback
// listener unless --insecure).
#ifndef POSECAST_SERVER_OPTIONS_H_
#define POSECAST_SERVER_OPTIONS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/server/cluster.h"

namespace posecast::server {

struct ServerOptions {
  std::string db_path;              // empty: the embedded procedural default database
  std::string skeleton_model_path;  // calibration prior; empty: learnt from the database
  std::string state_dir;            // applied calibrations kept here; empty: in memory only
  std::string takes_dir;            // takes recorded here; empty: no takes
  std::string listen = "127.0.0.1:50051";
  std::string metrics_listen = "127.0.0.1:9464";  // "off" disables the HTTP endpoint
  std::string tokens_path;                        // empty: no authentication
  int tokens_watch_s = 0;  // > 0: reload tokens_path when its content changed, checked this often
  std::string tls_cert_path;
  std::string tls_key_path;
  std::string tls_client_ca_path;  // given: clients must present a certificate signed by it
  bool insecure = false;           // allow a non-loopback listener without tokens
  int workers = 0;                 // 0: one per hardware thread
  bool log_json = false;
  bool mirror_db = false;  // also learn from the database's left/right mirror images
  std::string log_level = "info";
  std::string port_file;  // written once listening: "grpc_port=N\nmetrics_port=M\n"
  bool auto_create_actors = true;
  int max_actors = 1024;
  int max_frame_bytes = 16 * 1024;      // larger SensorFrames end the stream
  int max_message_bytes = 1024 * 1024;  // gRPC's own receive limit
  int default_queue_size = 32;          // per subscriber, in frames
  int input_queue_frames = 4;  // per actor, newest wins when full (Actor::kDefaultInputQueueFrames)
  int max_queue_size = 1024;
  int shutdown_grace_ms = 5000;  // drain budget on SIGINT/SIGTERM
  int keepalive_time_ms = 20000;
  int keepalive_timeout_ms = 10000;
  // A member of a cluster on NATS (docs/scale-out.md); cluster.nats.urls empty: a single server.
  ClusterOptions cluster;
};

// Parses argv (argv[0] is the program) with CLI11; the flags, their defaults (ServerOptions')
// and the --help text are defined once, in options.cc. Fails naming the flag on an unknown flag,
// a missing value or a malformed number. `--help` yields a NotFound status whose message is the
// usage text.
absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args);

// The usage text printed by --help.
std::string ServerUsage();

// Consistency checks that need no I/O: TLS cert and key come together, a client CA needs them,
// a non-loopback --listen needs --tokens or --insecure, numbers are in range.
absl::Status ValidateServerOptions(const ServerOptions& options);

// True for "127.x.x.x:port", "localhost:port", "[::1]:port".
bool IsLoopbackAddress(const std::string& host_port);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_OPTIONS_H_
