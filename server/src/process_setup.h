// What posecast-server and an edge (posecast-server --role edge) share to become a process:
// the tokens file, TLS credentials, the gRPC server with its health and reflection services and
// keepalive policy, the Prometheus/health HTTP endpoint, the port file and token reloads. One
// definition, so a server and an edge start, listen and reload alike.
#ifndef POSECAST_SERVER_SRC_PROCESS_SETUP_H_
#define POSECAST_SERVER_SRC_PROCESS_SETUP_H_

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <thread>

#include "absl/status/statusor.h"
#include "posecast/server/metrics.h"
#include "posecast/server/options.h"
#include "posecast/server/tokens.h"

namespace httplib {
class Server;
}

namespace posecast::server {

inline constexpr char kPoseCastServiceName[] = "posecast.v1.PoseCast";

// "host:port" (host may be "[v6]") split; the port 0 when it is not a number. False without a
// colon.
bool SplitHostPort(const std::string& host_port, std::string* host, int* port);

// The tokens of --tokens (nullptr without it: authentication off, logged as a warning naming
// what anyone may then do, e.g. "publish").
absl::StatusOr<std::unique_ptr<TokenStore>> LoadTokenStore(const ServerOptions& options,
                                                           std::string_view anyone_may);

// TLS from --tls-cert/--tls-key (and --tls-client-ca: client certificates required), else
// insecure credentials. Errors name the file.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerOptions& options);

// Builds and starts the gRPC server on --listen with `service`, the health and reflection
// services, the message size and keepalive policy; *port is the bound port. Null on failure.
std::unique_ptr<grpc::Server> StartGrpcServer(const ServerOptions& options,
                                              const std::shared_ptr<grpc::ServerCredentials>& creds,
                                              grpc::Service* service, int* port);

// Health of the whole server and of posecast.v1.PoseCast, set together.
void SetServing(grpc::Server* server, bool serving);

// Makes `text`, the tokens file as just read, the tokens in force. A file that could not be read
// or does not load changes nothing (the previous tokens stay in force); streams of removed
// tokens end at their next frame (Authorizer::Recheck).
void ReloadTokens(const std::string& path, const absl::StatusOr<std::string>& text,
                  TokenStore* tokens, ServiceMetrics* metrics);

// Writes "grpc_port=N\nmetrics_port=M\n" to `path` atomically (temporary file + rename).
void WritePortFile(const std::string& path, int grpc_port, int metrics_port);

// /metrics, /healthz and /readyz on --metrics-listen, served on a thread of its own.
class MetricsEndpoint {
 public:
  struct Readiness {
    bool ready = false;
    std::string body;  // "ready\n", "loading\n", "draining\n"
  };
  MetricsEndpoint();
  ~MetricsEndpoint();  // stops
  // Binds `listen` ("host:port", port 0: any free one) and starts serving: the bound port, or
  // an error naming the address.
  absl::StatusOr<int> Start(const std::string& listen, std::function<std::string()> render,
                            std::function<Readiness()> readiness);
  void Stop();

 private:
  std::unique_ptr<httplib::Server> http_;
  std::thread thread_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SRC_PROCESS_SETUP_H_
