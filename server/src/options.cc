#include "posecast/server/options.h"

#include <charconv>
#include <functional>
#include <map>
#include <optional>
#include <string_view>

#include "posecast/core/str_cat.h"
#include "posecast/server/actor.h"

namespace posecast::server {
namespace {

absl::Status ParseIntFlag(std::string_view flag, std::string_view value, int min, int max,
                          int* out) {
  int parsed = 0;
  const char* end = value.data() + value.size();
  auto [ptr, ec] = std::from_chars(value.data(), end, parsed);
  if (ec != std::errc() || ptr != end) {
    return absl::InvalidArgumentError(StrCat(flag, ": expected an integer, got '", value, "'"));
  }
  if (parsed < min || parsed > max) {
    return absl::InvalidArgumentError(
        StrCat(flag, ": expected a value in [", min, ", ", max, "], got ", parsed));
  }
  *out = parsed;
  return absl::OkStatus();
}

// Splits "host:port" (host may be "[v6]"). Empty host on failure.
bool SplitHostPort(const std::string& host_port, std::string* host, std::string* port) {
  if (host_port.empty()) return false;
  if (host_port.front() == '[') {
    size_t close = host_port.find(']');
    if (close == std::string::npos || close + 1 >= host_port.size() ||
        host_port[close + 1] != ':') {
      return false;
    }
    *host = host_port.substr(1, close - 1);
    *port = host_port.substr(close + 2);
  } else {
    size_t colon = host_port.rfind(':');
    if (colon == std::string::npos || colon == 0) return false;
    *host = host_port.substr(0, colon);
    *port = host_port.substr(colon + 1);
  }
  return !port->empty() && port->find_first_not_of("0123456789") == std::string::npos;
}

}  // namespace

static_assert(ServerOptions{}.input_queue_frames == Actor::kDefaultInputQueueFrames);

std::string ServerUsage() {
  return R"(usage: posecast-server [flags]
  --db FILE                 motion database (memory-mapped); default: embedded procedural one
  --skeleton-model FILE     calibration prior (posecast-db skeleton-model); default: learnt
                            from the database's skeletons when it has two or more
  --state-dir DIR           keep every applied calibration in DIR/calibrations/ACTOR.json and
                            give it back to the actor when the server starts again (default:
                            none, calibrations are lost with the process)
  --takes-dir DIR           record takes (StartTake / StopTake, posecast-takes) into DIR/TAKE/:
                            motion.bvh, frames.csv, take.json (default: none, no takes)
  --listen HOST:PORT        gRPC address (default 127.0.0.1:50051; port 0 picks a free port)
  --metrics-listen HOST:PORT  Prometheus /metrics (default 127.0.0.1:9464; "off" disables)
  --tokens FILE             bearer tokens (admin / viewer / publish ACTOR); enforces auth;
                            SIGHUP reloads it (streams of removed tokens end)
  --tokens-watch-s N        also reload --tokens when its content changed, checked every N s
                            (for a Kubernetes Secret; default 0: only on SIGHUP)
  --tls-cert FILE --tls-key FILE   serve TLS
  --tls-client-ca FILE      require client certificates signed by this CA
  --insecure                allow a non-loopback --listen without --tokens
  --workers N               synthesis threads (default: one per core)
  --mirror-db               also learn from every database motion's left/right mirror image
                            (for actors whose handedness the database lacks; docs/synthesis.md)
  --log-json                JSON log lines instead of text
  --log-level LEVEL         trace|debug|info|warn|error (default info)
  --port-file FILE          write the chosen ports once listening
  --no-auto-create          reject frames for actors not created by CreateActor
  --max-actors N            (default 1024)
  --max-frame-bytes N       larger SensorFrames end the stream (default 16384)
  --queue-size N            default subscriber queue in frames (default 32)
  --input-queue N           unsynthesised frames kept per actor; when full the oldest is
                            superseded and counted as dropped (default 4, at most 64)
  --shutdown-grace-ms N     drain budget on SIGINT/SIGTERM (default 5000)
  --help
)";
}

absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args) {
  ServerOptions o;
  using Setter = std::function<absl::Status(std::string_view)>;
  auto str = [](std::string* field) {
    return Setter([field](std::string_view v) {
      *field = std::string(v);
      return absl::OkStatus();
    });
  };
  auto num = [](std::string_view flag, int* field, int min, int max) {
    return Setter([=](std::string_view v) { return ParseIntFlag(flag, v, min, max, field); });
  };
  const std::map<std::string_view, Setter> with_value = {
      {"--db", str(&o.db_path)},
      {"--skeleton-model", str(&o.skeleton_model_path)},
      {"--state-dir", str(&o.state_dir)},
      {"--takes-dir", str(&o.takes_dir)},
      {"--listen", str(&o.listen)},
      {"--metrics-listen", str(&o.metrics_listen)},
      {"--tokens", str(&o.tokens_path)},
      {"--tls-cert", str(&o.tls_cert_path)},
      {"--tls-key", str(&o.tls_key_path)},
      {"--tls-client-ca", str(&o.tls_client_ca_path)},
      {"--log-level", str(&o.log_level)},
      {"--port-file", str(&o.port_file)},
      {"--workers", num("--workers", &o.workers, 0, 256)},
      {"--max-actors", num("--max-actors", &o.max_actors, 1, 1000000)},
      {"--max-frame-bytes", num("--max-frame-bytes", &o.max_frame_bytes, 256, 1 << 20)},
      {"--queue-size", num("--queue-size", &o.default_queue_size, 1, 1024)},
      {"--input-queue",
       num("--input-queue", &o.input_queue_frames, 1, Actor::kMaxInputQueueFrames)},
      {"--shutdown-grace-ms", num("--shutdown-grace-ms", &o.shutdown_grace_ms, 0, 600000)},
      {"--tokens-watch-s", num("--tokens-watch-s", &o.tokens_watch_s, 0, 86400)},
  };
  const std::map<std::string_view, bool*> switches = {
      {"--insecure", &o.insecure}, {"--log-json", &o.log_json}, {"--mirror-db", &o.mirror_db}};

  for (size_t i = 1; i < args.size(); ++i) {
    std::string_view arg = args[i];
    if (arg == "--help" || arg == "-h") return absl::NotFoundError(ServerUsage());
    if (arg == "--no-auto-create") {
      o.auto_create_actors = false;
      continue;
    }
    std::string_view name = arg;
    std::optional<std::string_view> inline_value;
    if (size_t eq = arg.find('='); eq != std::string_view::npos && arg.starts_with("--")) {
      name = arg.substr(0, eq);
      inline_value = arg.substr(eq + 1);
    }
    if (auto s = switches.find(name); s != switches.end() && !inline_value) {
      *s->second = true;
      continue;
    }
    auto it = with_value.find(name);
    if (it == with_value.end()) {
      return absl::InvalidArgumentError(StrCat("unknown flag '", arg, "' (see --help)"));
    }
    std::string_view value;
    if (inline_value) {
      value = *inline_value;
    } else {
      if (i + 1 >= args.size()) {
        return absl::InvalidArgumentError(StrCat(name, ": expected a value"));
      }
      value = args[++i];
    }
    if (absl::Status s = it->second(value); !s.ok()) return s;
  }
  return o;
}

bool IsLoopbackAddress(const std::string& host_port) {
  std::string host, port;
  if (!SplitHostPort(host_port, &host, &port)) return false;
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

absl::Status ValidateServerOptions(const ServerOptions& o) {
  std::string host, port;
  if (!SplitHostPort(o.listen, &host, &port)) {
    return absl::InvalidArgumentError(StrCat("--listen: expected HOST:PORT, got '", o.listen, "'"));
  }
  if (o.metrics_listen != "off" && !SplitHostPort(o.metrics_listen, &host, &port)) {
    return absl::InvalidArgumentError(
        StrCat("--metrics-listen: expected HOST:PORT or 'off', got '", o.metrics_listen, "'"));
  }
  if (o.tls_cert_path.empty() != o.tls_key_path.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key must be given together");
  }
  if (!o.tls_client_ca_path.empty() && o.tls_cert_path.empty()) {
    return absl::InvalidArgumentError("--tls-client-ca needs --tls-cert and --tls-key");
  }
  if (o.tokens_watch_s > 0 && o.tokens_path.empty()) {
    return absl::InvalidArgumentError("--tokens-watch-s needs --tokens");
  }
  if (!IsLoopbackAddress(o.listen) && o.tokens_path.empty() && !o.insecure) {
    return absl::FailedPreconditionError(
        StrCat("refusing to listen on non-loopback address ", o.listen,
               " without --tokens; pass --insecure to allow unauthenticated access"));
  }
  static const char* const kLevels[] = {"trace", "debug",    "info", "warn",
                                        "error", "critical", "off"};
  bool level_ok = false;
  for (const char* l : kLevels) level_ok |= (o.log_level == l);
  if (!level_ok) {
    return absl::InvalidArgumentError(
        StrCat("--log-level: expected trace|debug|info|warn|error, got '", o.log_level, "'"));
  }
  return absl::OkStatus();
}

}  // namespace posecast::server
