#include "posecast/server/server.h"

#include <grpcpp/grpcpp.h>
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
#include "process_setup.h"
#include "spdlog/pattern_formatter.h"
#include "spdlog/sinks/stdout_sinks.h"
#include "spdlog/spdlog.h"

namespace posecast::server {
namespace {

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

  absl::StatusOr<std::unique_ptr<TokenStore>> loaded_tokens = LoadTokenStore(options, "publish");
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

  int grpc_port = 0;
  std::unique_ptr<grpc::Server> grpc_server =
      StartGrpcServer(options, *credentials, service.get(), &grpc_port);
  if (!grpc_server) {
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
  SetServing(grpc_server.get(), false);

  MetricsEndpoint http;
  int metrics_port = 0;
  if (options.metrics_listen != "off") {
    const auto render = [&] {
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
      return text;
    };
    const auto readiness = [&] {
      // posecast_ready: 0 while loading, 1 while serving, 0 again once the drain began.
      const bool ready = metrics.ready.value() == 1;
      return MetricsEndpoint::Readiness{
          ready, ready ? "ready\n" : (engine.ready() ? "draining\n" : "loading\n")};
    };
    absl::StatusOr<int> port = http.Start(options.metrics_listen, render, readiness);
    if (!port.ok()) {
      spdlog::error("{}", std::string(port.status().message()));
      grpc_server->Shutdown();
      return 1;
    }
    metrics_port = *port;
  }
  spdlog::info("listening on {} (gRPC port {}, {}), metrics port {}", options.listen, grpc_port,
               options.tls_cert_path.empty() ? "plaintext" : "TLS", metrics_port);
  if (!options.port_file.empty()) WritePortFile(options.port_file, grpc_port, metrics_port);

  // Loading runs while health says NOT_SERVING; a signal during loading still exits cleanly.
  std::atomic<bool> load_done{false};
  absl::Status load_status;
  std::thread loader([&] {
    load_status = engine.Load(options.db_path);
    load_done.store(true);
    if (load_status.ok()) {
      SetServing(grpc_server.get(), true);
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
    http.Stop();
    return 1;
  }
  spdlog::info("signal {}: draining (grace {} ms)", signal_number, options.shutdown_grace_ms);
  const auto grace = std::chrono::milliseconds(options.shutdown_grace_ms);
  const auto steady_deadline = std::chrono::steady_clock::now() + grace;
  SetServing(grpc_server.get(), false);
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
  http.Stop();
  cluster.reset();  // after the workers: it observes their poses; releases its leases
  spdlog::info("stopped: {} frames in, {} poses out", metrics.frames_in.value(),
               metrics.frames_out.value());
  return 0;
}

}  // namespace posecast::server
