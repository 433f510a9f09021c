#include "posecast/server/options.h"

#include <CLI/CLI.hpp>
#include <charconv>
#include <memory>
#include <string_view>

#include "posecast/core/str_cat.h"
#include "posecast/server/actor.h"
#include "posecast/server/nats_link.h"

namespace posecast::server {
namespace {

// An integer flag in [min, max]; CLI11 reports a failure as "--flag: <this message>". Applied
// with ->transform(): the value is rewritten as read, decimal (CLI11 would read "010" as octal).
CLI::Validator IntegerIn(int min, int max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        int value = 0;
        const char* end = text.data() + text.size();
        auto [ptr, ec] = std::from_chars(text.data(), end, value);
        if (ec != std::errc() || ptr != end) return StrCat("expected an integer, got '", text, "'");
        if (value < min || value > max) {
          return StrCat("expected a value in [", min, ", ", max, "], got ", value);
        }
        text = StrCat(value);  // what CLI11 converts: decimal (it would read "010" as octal)
        return "";
      },
      StrCat("[", min, ", ", max, "]"));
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

// The cluster's flags (docs/scale-out.md), in their own --help section.
void AddClusterFlags(CLI::App* app, ClusterOptions* c) {
  const std::string group = "Cluster on NATS (docs/scale-out.md)";
  const auto text = [&](const std::string& name, std::string* field, const std::string& type,
                        const std::string& help) {
    return app->add_option(name, *field, help)->type_name(type)->group(group);
  };
  const auto number = [&](const std::string& name, int* field, int min, int max,
                          const std::string& help) {
    return app->add_option(name, *field, help)
        ->type_name("N")
        ->transform(IntegerIn(min, max))
        ->group(group)
        ->capture_default_str();
  };
  app->add_option_function<std::string>(
         "--nats", [c](const std::string& urls) { c->nats.urls = SplitUrls(urls); },
         "join a cluster: NATS URLs (nats://HOST:PORT or tls://…), comma-\n"
         "separated (default: none, a single server)")
      ->type_name("URL[,URL...]")
      ->group(group);
  text("--cluster", &c->name, "NAME", "the cluster's name: prefixes every subject and bucket")
      ->capture_default_str();
  text("--role", &c->role, "ROLE",
       "server (owns and synthesises actors) or edge (serves Subscribe,\n"
       "ListActors, GetActor, GetSkeleton, WatchStats for the cluster)")
      ->capture_default_str();
  text("--advertise", &c->advertise, "HOST:PORT",
       "the gRPC address other nodes and clients are told (default: --listen)");
  number("--lease-ttl-ms", &c->lease_ttl_ms, 200, 60000,
         "an actor's lease lapses this long after its owner's last renewal");
  number("--heartbeat-ms", &c->heartbeat_ms, 10, 300000, "lease renewal period");
  number("--announce-ms", &c->announce_ms, 10, 300000, "announcement period");
  number("--kv-replicas", &c->kv_replicas, 1, 5, "JetStream replicas of the buckets");
  text("--nats-user", &c->nats.user, "USER", "NATS user (with --nats-password-file)");
  text("--nats-password-file", &c->nats.password_file, "FILE",
       "the NATS user's password (the file's first line)");
  text("--nats-nkey-file", &c->nats.nkey_seed_file, "FILE", "NATS nkey seed file (SU...)");
  text("--nats-creds", &c->nats.creds_file, "FILE", "NATS JWT credentials file (.creds)");
  text("--nats-tls-ca", &c->nats.tls_ca_file, "FILE", "verify the NATS server with this CA (TLS)");
  text("--nats-tls-cert", &c->nats.tls_cert_file, "FILE", "client certificate for NATS TLS");
  text("--nats-tls-key", &c->nats.tls_key_file, "FILE", "its private key");
}

// The command line, defined once: the parser, its --help and its defaults (those of
// ServerOptions, shown as "=VALUE") all come from here.
std::unique_ptr<CLI::App> MakeApp(ServerOptions* o) {
  auto app = std::make_unique<CLI::App>(
      "Synthesises full-body poses from the sensor frames agents publish and streams them to\n"
      "subscribers over gRPC (docs/service.md).\n",
      "posecast-server");
  app->get_formatter()->label("Usage", "usage");
  app->get_formatter()->column_width(30);
  app->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  const auto text = [&](const std::string& name, std::string* field, const std::string& type,
                        const std::string& help) {
    return app->add_option(name, *field, help)->type_name(type);
  };
  const auto number = [&](const std::string& name, int* field, int min, int max,
                          const std::string& help) {
    return app->add_option(name, *field, help)->type_name("N")->transform(IntegerIn(min, max));
  };
  text("--db", &o->db_path, "FILE",
       "motion database (memory-mapped); default: the embedded procedural one");
  text("--skeleton-model", &o->skeleton_model_path, "FILE",
       "calibration prior (posecast-db skeleton-model); default: learnt\n"
       "from the database's skeletons when it has two or more");
  text("--state-dir", &o->state_dir, "DIR",
       "keep every applied calibration in DIR/calibrations/ACTOR.json and\n"
       "give it back to the actor when the server starts again (default:\n"
       "none, calibrations are lost with the process)");
  text("--takes-dir", &o->takes_dir, "DIR",
       "record takes (StartTake / StopTake, posecast-takes) into DIR/TAKE/:\n"
       "motion.bvh, frames.csv, take.json (default: none, no takes)");
  text("--listen", &o->listen, "HOST:PORT", "gRPC address (port 0 picks a free port)")
      ->capture_default_str();
  text("--metrics-listen", &o->metrics_listen, "HOST:PORT",
       "Prometheus /metrics (\"off\" disables)")
      ->capture_default_str();
  text("--tokens", &o->tokens_path, "FILE",
       "bearer tokens (admin / viewer / publish ACTOR); enforces auth;\n"
       "SIGHUP reloads it (streams of removed tokens end)");
  number("--tokens-watch-s", &o->tokens_watch_s, 0, 86400,
         "also reload --tokens when its content changed, checked every N s\n"
         "(for a Kubernetes Secret; 0: only on SIGHUP)")
      ->capture_default_str();
  text("--tls-cert", &o->tls_cert_path, "FILE", "serve TLS with this certificate (with --tls-key)");
  text("--tls-key", &o->tls_key_path, "FILE", "the TLS certificate's private key");
  text("--tls-client-ca", &o->tls_client_ca_path, "FILE",
       "require client certificates signed by this CA");
  app->add_flag("--insecure", o->insecure, "allow a non-loopback --listen without --tokens")
      ->disable_flag_override();
  number("--workers", &o->workers, 0, 256, "synthesis threads (default: one per core)");
  app->add_flag("--mirror-db", o->mirror_db,
                "also learn from every database motion's left/right mirror image\n"
                "(for actors whose handedness the database lacks; docs/synthesis.md)")
      ->disable_flag_override();
  app->add_flag("--log-json", o->log_json, "JSON log lines instead of text")
      ->disable_flag_override();
  text("--log-level", &o->log_level, "LEVEL", "trace|debug|info|warn|error")->capture_default_str();
  text("--port-file", &o->port_file, "FILE", "write the chosen ports once listening");
  app->add_flag_callback(
         "--no-auto-create", [o] { o->auto_create_actors = false; },
         "reject frames for actors not created by CreateActor")
      ->disable_flag_override();
  number("--max-actors", &o->max_actors, 1, 1000000, "actors at most")->capture_default_str();
  number("--max-frame-bytes", &o->max_frame_bytes, 256, 1 << 20,
         "larger SensorFrames end the stream")
      ->capture_default_str();
  number("--queue-size", &o->default_queue_size, 1, 1024, "default subscriber queue in frames")
      ->capture_default_str();
  number("--input-queue", &o->input_queue_frames, 1, Actor::kMaxInputQueueFrames,
         "unsynthesised frames kept per actor; when full the oldest is\n"
         "superseded and counted as dropped")
      ->capture_default_str();
  number("--shutdown-grace-ms", &o->shutdown_grace_ms, 0, 600000, "drain budget on SIGINT/SIGTERM")
      ->capture_default_str();
  AddClusterFlags(app.get(), &o->cluster);
  return app;
}

}  // namespace

static_assert(ServerOptions{}.input_queue_frames == Actor::kDefaultInputQueueFrames);

std::string ServerUsage() {
  ServerOptions defaults;
  return MakeApp(&defaults)->help();
}

absl::StatusOr<ServerOptions> ParseServerFlags(const std::vector<std::string>& args) {
  ServerOptions o;
  std::unique_ptr<CLI::App> app = MakeApp(&o);
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 pops from the back
  if (!reversed.empty()) reversed.pop_back();                     // argv[0]
  std::string error;
  try {
    app->parse(std::move(reversed));
  } catch (const CLI::CallForHelp&) {
    return absl::NotFoundError(app->help());
  } catch (const CLI::ParseError& e) {
    // --help wins over a bad value too (CLI11 checks the values before it looks at --help).
    if (app->get_help_ptr()->count() > 0) {
      return absl::NotFoundError(app->help());
    }
    error = e.what();
  }
  // An argument nobody takes is named first: it is likely why anything else went wrong.
  if (!app->remaining().empty()) {
    return absl::InvalidArgumentError(
        StrCat("unknown flag '", app->remaining().front(), "' (see --help)"));
  }
  if (!error.empty()) return absl::InvalidArgumentError(error);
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
  if (o.cluster.role != "server" && o.cluster.role != "edge") {
    return absl::InvalidArgumentError(
        StrCat("--role: expected server or edge, got '", o.cluster.role, "'"));
  }
  if (o.cluster.role == "edge" && !o.cluster.enabled()) {
    return absl::InvalidArgumentError(
        "--role edge needs --nats URL[,URL...]: an edge serves a cluster (docs/scale-out.md)");
  }
  if (o.cluster.enabled()) {
    if (absl::Status s = ValidateClusterOptions(o.cluster); !s.ok()) return s;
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
