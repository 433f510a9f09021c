#include "process_setup.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "spdlog/spdlog.h"

// After Eigen (via posecast headers): httplib's <resolv.h> `_res` macro clashes with Eigen.
#include <httplib.h>

namespace posecast::server {
namespace {

absl::StatusOr<std::string> ReadNamedFile(const std::string& path, std::string_view what) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return absl::NotFoundError(StrCat(path, ": cannot open the ", what));
  return text;
}

}  // namespace

bool SplitHostPort(const std::string& host_port, std::string* host, int* port) {
  size_t colon = host_port.rfind(':');
  if (colon == std::string::npos) return false;
  *host = host_port.substr(0, colon);
  if (host->size() >= 2 && host->front() == '[') *host = host->substr(1, host->size() - 2);
  *port = std::atoi(host_port.c_str() + colon + 1);
  return true;
}

absl::StatusOr<std::unique_ptr<TokenStore>> LoadTokenStore(const ServerOptions& options,
                                                           std::string_view anyone_may) {
  if (options.tokens_path.empty()) {
    spdlog::warn("authentication off (no --tokens): anyone who can reach {} may {}", options.listen,
                 anyone_may);
    return nullptr;
  }
  absl::StatusOr<TokenTable> table = TokenTable::Load(options.tokens_path);
  if (!table.ok()) return table.status();
  auto tokens = std::make_unique<TokenStore>(std::move(*table));
  spdlog::info("authentication on: {} tokens from {}", tokens->size(), options.tokens_path);
  return tokens;
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerOptions& options) {
  if (options.tls_cert_path.empty()) return grpc::InsecureServerCredentials();
  absl::StatusOr<std::string> cert = ReadNamedFile(options.tls_cert_path, "TLS certificate");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadNamedFile(options.tls_key_path, "TLS key");
  if (!key.ok()) return key.status();
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({*key, *cert});
  if (!options.tls_client_ca_path.empty()) {
    absl::StatusOr<std::string> ca = ReadNamedFile(options.tls_client_ca_path, "client CA");
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(ssl);
}

std::unique_ptr<grpc::Server> StartGrpcServer(const ServerOptions& options,
                                              const std::shared_ptr<grpc::ServerCredentials>& creds,
                                              grpc::Service* service, int* port) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, creds, port);
  builder.RegisterService(service);
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, options.keepalive_time_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, options.keepalive_timeout_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 5000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || *port == 0) return nullptr;
  return server;
}

void SetServing(grpc::Server* server, bool serving) {
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  health->SetServingStatus(serving);
  health->SetServingStatus(kPoseCastServiceName, serving);
}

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

void WritePortFile(const std::string& path, int grpc_port, int metrics_port) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << "grpc_port=" << grpc_port << "\nmetrics_port=" << metrics_port << "\n";
  }
  std::rename(tmp.c_str(), path.c_str());
}

MetricsEndpoint::MetricsEndpoint() : http_(std::make_unique<httplib::Server>()) {}

MetricsEndpoint::~MetricsEndpoint() { Stop(); }

absl::StatusOr<int> MetricsEndpoint::Start(const std::string& listen,
                                           std::function<std::string()> render,
                                           std::function<Readiness()> readiness) {
  http_->Get("/metrics", [render](const httplib::Request&, httplib::Response& res) {
    res.set_content(render(), "text/plain; version=0.0.4; charset=utf-8");
  });
  http_->Get("/healthz", [](const httplib::Request&, httplib::Response& res) {
    res.set_content("ok\n", "text/plain");
  });
  http_->Get("/readyz", [readiness](const httplib::Request&, httplib::Response& res) {
    const Readiness r = readiness();
    res.status = r.ready ? 200 : 503;
    res.set_content(r.body, "text/plain");
  });
  std::string host;
  int port = 0;
  SplitHostPort(listen, &host, &port);
  const int bound =
      port == 0 ? http_->bind_to_any_port(host) : (http_->bind_to_port(host, port) ? port : -1);
  if (bound <= 0) return absl::UnavailableError(StrCat("cannot listen for metrics on ", listen));
  thread_ = std::thread([this] { http_->listen_after_bind(); });
  return bound;
}

void MetricsEndpoint::Stop() {
  if (thread_.joinable()) {
    http_->stop();
    thread_.join();
  }
}

}  // namespace posecast::server
