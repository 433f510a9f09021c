#include "posecast/server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>
#include <vector>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/cluster.h"
#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/service.h"
#include "posecast/server/tokens.h"
#include "spdlog/pattern_formatter.h"
#include "spdlog/sinks/stdout_sinks.h"
#include "spdlog/spdlog.h"
// After Eigen (via posecast headers): httplib pulls in <resolv.h>, whose `_res` macro clashes
// with an Eigen parameter name.
#include <httplib.h>

namespace posecast::server {
namespace {

constexpr char kServiceName[] = "posecast.v1.PoseCast";

// %* in the JSON pattern: the message, escaped as a JSON string body.
class JsonEscapedMessage : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    for (char c : std::string_view(msg.payload.data(), msg.payload.size())) {
      switch (c) {
        case '"':
          dest.append(std::string_view("\\\""));
          break;
        case '\\':
          dest.append(std::string_view("\\\\"));
          break;
        case '\n':
          dest.append(std::string_view("\\n"));
          break;
        case '\r':
          dest.append(std::string_view("\\r"));
          break;
        case '\t':
          dest.append(std::string_view("\\t"));
          break;
        default:
          if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof(buf), "\\u%04x", c);
            dest.append(std::string_view(buf));
          } else {
            dest.push_back(c);
          }
      }
    }
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<JsonEscapedMessage>();
  }
};

absl::StatusOr<std::string> ReadTextFile(const std::string& path, std::string_view what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(StrCat(path, ": cannot open the ", what));
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

bool SplitHostPort(const std::string& host_port, std::string* host, int* port) {
  size_t colon = host_port.rfind(':');
  if (colon == std::string::npos) return false;
  *host = host_port.substr(0, colon);
  if (host->size() >= 2 && host->front() == '[') *host = host->substr(1, host->size() - 2);
  *port = std::atoi(host_port.c_str() + colon + 1);
  return true;
}

}  // namespace

void ConfigureLogging(bool json, const std::string& level) {
  auto logger = spdlog::stderr_logger_mt("posecast");
  auto formatter = std::make_unique<spdlog::pattern_formatter>(
      json ? spdlog::pattern_time_type::utc : spdlog::pattern_time_type::local);
  if (json) {
    formatter->add_flag<JsonEscapedMessage>('*').set_pattern(
        R"({"time":"%Y-%m-%dT%H:%M:%S.%fZ","level":"%l","thread":%t,"msg":"%*"})");
  } else {
    formatter->set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ [%t] %v");
  }
  logger->set_formatter(std::move(formatter));
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

namespace {

// Makes `text`, the tokens file as just read, the tokens in force. A file that could not be read
// or does not load changes nothing (the previous tokens stay in force); streams of removed
// tokens end at their next frame (Authorizer::Recheck).
void ReloadTokens(const std::string& path, const absl::StatusOr<std::string>& text,
                  TokenStore* tokens, ServiceMetrics* metrics) {
  if (tokens == nullptr) {
    spdlog::warn("SIGHUP: authentication is off (no --tokens), nothing to reload");
    return;
  }
  absl::StatusOr<TokenTable> table =
      text.ok() ? TokenTable::Parse(*text, path) : absl::StatusOr<TokenTable>(text.status());
  if (!table.ok()) {
    metrics->token_reload_failures.Add();
    metrics->tokens_stale.Set(1);
    spdlog::error("tokens not reloaded: {}; the previous {} tokens stay in force",
                  std::string(table.status().message()), tokens->size());
    return;
  }
  const int size = table->size();
  tokens->Replace(*std::move(table));
  metrics->token_reloads.Add();
  metrics->tokens_stale.Set(0);
  spdlog::info("tokens reloaded from {}: {} tokens; streams of removed tokens end", path, size);
}

}  // namespace

int RunServer(const ServerOptions& options) {
  if (absl::Status s = ValidateServerOptions(options); !s.ok()) {
    spdlog::error("{}", std::string(s.message()));
    return 1;
  }
  // Signals are taken by a dedicated thread (sigwait), so every thread started from here on
  // inherits the blocked mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);  // reloads the tokens file
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::unique_ptr<TokenStore> tokens;
  if (!options.tokens_path.empty()) {
    absl::StatusOr<TokenTable> table = TokenTable::Load(options.tokens_path);
    if (!table.ok()) {
      spdlog::error("{}", std::string(table.status().message()));
      return 1;
    }
    tokens = std::make_unique<TokenStore>(std::move(*table));
    spdlog::info("authentication on: {} tokens from {}", tokens->size(), options.tokens_path);
  } else {
    spdlog::warn("authentication off (no --tokens): anyone who can reach {} may publish",
                 options.listen);
  }

  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (!options.tls_cert_path.empty()) {
    absl::StatusOr<std::string> cert = ReadTextFile(options.tls_cert_path, "TLS certificate");
    absl::StatusOr<std::string> key = ReadTextFile(options.tls_key_path, "TLS key");
    if (!cert.ok() || !key.ok()) {
      spdlog::error("{}", std::string((cert.ok() ? key.status() : cert.status()).message()));
      return 1;
    }
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (!options.tls_client_ca_path.empty()) {
      absl::StatusOr<std::string> ca = ReadTextFile(options.tls_client_ca_path, "client CA");
      if (!ca.ok()) {
        spdlog::error("{}", std::string(ca.status().message()));
        return 1;
      }
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    credentials = grpc::SslServerCredentials(ssl);
  } else {
    credentials = grpc::InsecureServerCredentials();
  }

  ServiceMetrics metrics;
  EngineOptions engine_options;
  engine_options.auto_create_actors = options.auto_create_actors;
  engine_options.max_actors = options.max_actors;
  engine_options.skeleton_model_path = options.skeleton_model_path;
  engine_options.input_queue_frames = options.input_queue_frames;
  engine_options.mirror_database = options.mirror_db;
  engine_options.state_dir = options.state_dir;
  engine_options.workers =
      options.workers > 0 ? options.workers : std::max(1u, std::thread::hardware_concurrency());
  Engine engine(engine_options, &metrics);
  ServiceOptions service_options;
  service_options.max_frame_bytes = options.max_frame_bytes;
  service_options.default_queue_size = options.default_queue_size;
  service_options.max_queue_size = options.max_queue_size;
  auto service =
      std::make_unique<PoseCastService>(service_options, &engine, &metrics, tokens.get());
  if (!options.takes_dir.empty()) {
    TakeStoreOptions take_options;
    take_options.metrics = &metrics;
    absl::StatusOr<std::unique_ptr<TakeStore>> takes =
        TakeStore::Open(options.takes_dir, take_options);
    if (!takes.ok()) {
      spdlog::error("{}", std::string(takes.status().message()));
      return 1;
    }
    spdlog::info("takes are recorded into {}", options.takes_dir);
    service->SetTakeStore(*std::move(takes));
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int grpc_port = 0;
  builder.AddListeningPort(options.listen, credentials, &grpc_port);
  builder.RegisterService(service.get());
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  std::unique_ptr<grpc::Server> grpc_server = builder.BuildAndStart();
  if (!grpc_server || grpc_port == 0) {
    spdlog::error("cannot listen on {}", options.listen);
    return 1;
  }
  // A cluster member: NATS first (bad credentials or an unreachable NATS end the server here),
  // before the engine's workers start (the node observes every pose).
  std::unique_ptr<ClusterNode> cluster;
  if (options.cluster.enabled()) {
    std::string host;
    int unused = 0;
    SplitHostPort(options.listen, &host, &unused);
    if (host.empty() || host == "0.0.0.0" || host == "::") host = "127.0.0.1";
    absl::StatusOr<std::unique_ptr<ClusterNode>> node = ClusterNode::Start(
        options.cluster, &engine,
        StrCat(host.find(':') != std::string::npos ? StrCat("[", host, "]") : host, ":",
               grpc_port));
    if (!node.ok()) {
      spdlog::error("{}", std::string(node.status().message()));
      grpc_server->Shutdown(std::chrono::system_clock::now());
      return 1;
    }
    cluster = *std::move(node);
    service->SetCluster(cluster.get());
  }
  grpc::HealthCheckServiceInterface* health = grpc_server->GetHealthCheckService();
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);

  httplib::Server http;
  std::thread http_thread;
  int metrics_port = 0;
  if (options.metrics_listen != "off") {
    http.Get("/metrics", [&](const httplib::Request&, httplib::Response& res) {
      std::string text = metrics.RenderPrometheus();
      std::vector<std::shared_ptr<Actor>> actors = engine.Actors();
      std::vector<ActorSnapshot> figures(actors.size());
      std::vector<ActorMetricsSample> samples(actors.size());
      for (size_t i = 0; i < actors.size(); ++i) {
        figures[i] = actors[i]->Snapshot();
        samples[i] = {.name = figures[i].name,
                      .frames_in = figures[i].frames_received,
                      .frames_rejected = figures[i].frames_rejected,
                      .frames_solved = figures[i].frames_synthesized,
                      .publishers = figures[i].publishers,
                      .subscribers = figures[i].subscribers};
      }
      AppendActorMetrics(samples, &text);
      // The cluster's families, zero without a cluster (dashboards and alerts read them alike).
      static const ClusterMetrics kNoCluster;
      (cluster ? cluster->metrics() : kNoCluster).AppendPrometheus("server", &text);
      res.set_content(text, "text/plain; version=0.0.4; charset=utf-8");
    });
    http.Get("/healthz", [&](const httplib::Request&, httplib::Response& res) {
      res.set_content("ok\n", "text/plain");
    });
    http.Get("/readyz", [&](const httplib::Request&, httplib::Response& res) {
      // posecast_ready: 0 while loading, 1 while serving, 0 again once the drain began.
      bool ready = metrics.ready.value() == 1;
      res.status = ready ? 200 : 503;
      res.set_content(ready ? "ready\n" : (engine.ready() ? "draining\n" : "loading\n"),
                      "text/plain");
    });
    std::string host;
    int port = 0;
    SplitHostPort(options.metrics_listen, &host, &port);
    metrics_port =
        port == 0 ? http.bind_to_any_port(host) : (http.bind_to_port(host, port) ? port : -1);
    if (metrics_port <= 0) {
      spdlog::error("cannot listen for metrics on {}", options.metrics_listen);
      grpc_server->Shutdown();
      return 1;
    }
    http_thread = std::thread([&] { http.listen_after_bind(); });
  }
  spdlog::info("listening on {} (gRPC port {}, {}), metrics port {}", options.listen, grpc_port,
               credentials == nullptr || options.tls_cert_path.empty() ? "plaintext" : "TLS",
               metrics_port);
  if (!options.port_file.empty()) {
    std::string tmp = options.port_file + ".tmp";
    {
      std::ofstream out(tmp);
      out << "grpc_port=" << grpc_port << "\nmetrics_port=" << metrics_port << "\n";
    }
    std::rename(tmp.c_str(), options.port_file.c_str());
  }

  auto stop_http = [&] {
    if (http_thread.joinable()) {
      http.stop();
      http_thread.join();
    }
  };

  // Loading runs while health says NOT_SERVING; a signal during loading still exits cleanly.
  std::atomic<bool> load_done{false};
  absl::Status load_status;
  std::thread loader([&] {
    load_status = engine.Load(options.db_path);
    load_done.store(true);
    if (load_status.ok()) {
      health->SetServingStatus(true);
      health->SetServingStatus(kServiceName, true);
      spdlog::info("serving: {} DOFs, {} workers", engine.skeleton().num_dofs(), engine.workers());
    } else {
      spdlog::error("cannot start serving: {}", std::string(load_status.message()));
      kill(getpid(), SIGTERM);
    }
  });

  // SIGHUP reloads the tokens; with --tokens-watch-s, so does a change of the file's content
  // (checked on every timeout of the wait; a file that failed to load is not retried until its
  // content changes again). What is loaded is what the watch compares with: it is read once.
  std::string tokens_seen;
  if (options.tokens_watch_s > 0) tokens_seen = ReadFileBytes(options.tokens_path).value_or("");
  const timespec watch{.tv_sec = std::max(1, options.tokens_watch_s), .tv_nsec = 0};
  int signal_number = 0;
  while (true) {
    if (options.tokens_watch_s > 0) {
      signal_number = sigtimedwait(&signals, nullptr, &watch);  // -1: timed out (or EINTR)
    } else if (sigwait(&signals, &signal_number) != 0) {
      break;
    }
    if (signal_number > 0 && signal_number != SIGHUP) break;  // SIGINT / SIGTERM
    // SIGHUP, or the watch's timeout (only --tokens-watch-s waits with one).
    const absl::StatusOr<std::string> now = ReadFileBytes(options.tokens_path);
    if (signal_number != SIGHUP) {  // the watch: reload only a changed file
      if (!now.ok() || *now == tokens_seen) continue;
      spdlog::info("tokens file {} changed", options.tokens_path);
    }
    if (now.ok()) tokens_seen = *now;
    ReloadTokens(options.tokens_path, now, tokens.get(), &metrics);
  }
  loader.join();
  if (!load_status.ok()) {
    grpc_server->Shutdown(std::chrono::system_clock::now());
    stop_http();
    return 1;
  }
  spdlog::info("signal {}: draining (grace {} ms)", signal_number, options.shutdown_grace_ms);
  const auto grace = std::chrono::milliseconds(options.shutdown_grace_ms);
  const auto steady_deadline = std::chrono::steady_clock::now() + grace;
  health->SetServingStatus(false);
  health->SetServingStatus(kServiceName, false);
  metrics.ready.Set(0);  // mirrors health NOT_SERVING: load balancers and alerts see the drain
  service->StopPublishers();
  if (!engine.WaitIdle(steady_deadline)) spdlog::warn("synthesis did not drain in time");
  service->DrainStreams();
  grpc_server->Shutdown(std::chrono::system_clock::now() +
                        std::max(std::chrono::milliseconds(0),
                                 std::chrono::duration_cast<std::chrono::milliseconds>(
                                     steady_deadline - std::chrono::steady_clock::now())));
  grpc_server->Wait();
  engine.Stop();
  stop_http();
  cluster.reset();  // after the workers: it observes their poses; releases its leases
  spdlog::info("stopped: {} frames in, {} poses out", metrics.frames_in.value(),
               metrics.frames_out.value());
  return 0;
}

}  // namespace posecast::server
