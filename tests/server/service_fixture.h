// An in-process posecast server for service unit tests: the real PoseCastService and Engine
// (the embedded procedural default database or a given file, one worker) serving real gRPC on a
// free loopback port inside the test process, with stubs that send a given bearer token. Unlike
// ServerProcess (server_test_util.h) it needs no binary, and a test can reach the engine, the
// metrics and the tokens in force directly (e.g. to reload the tokens, as SIGHUP does).
#ifndef POSECAST_TESTS_SERVER_SERVICE_FIXTURE_H_
#define POSECAST_TESTS_SERVER_SERVICE_FIXTURE_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "posecast/server/engine.h"
#include "posecast/server/metrics.h"
#include "posecast/server/service.h"
#include "posecast/server/tokens.h"
#include "posecast/v1/posecast.grpc.pb.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {

struct InProcessServerOptions {
  // A tokens file's text (docs/service.md, "Tokens file"); empty: no authentication.
  std::string tokens;
  // Record takes into a temporary directory (posecast-server --takes-dir).
  bool takes = false;
  // Load the database before serving; false: serve while it is still loading (call Load()).
  bool load = true;
  // The motion database file (posecast-server --db); empty: the embedded procedural default.
  std::string db_path;
  server::EngineOptions engine = [] {
    server::EngineOptions options;
    options.workers = 1;
    return options;
  }();
  server::ServiceOptions service;
};

class InProcessServer {
 public:
  // Builds, loads (unless options.load is false) and serves; check ok() (a test that cannot
  // start fails with ADD_FAILURE naming why).
  explicit InProcessServer(InProcessServerOptions options = {});
  // Shuts down as posecast-server does: publishers stopped, streams drained, gRPC shut down,
  // the engine stopped.
  ~InProcessServer();
  InProcessServer(const InProcessServer&) = delete;
  InProcessServer& operator=(const InProcessServer&) = delete;

  bool ok() const { return server_ != nullptr; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

  // A stub whose every call sends "authorization: Bearer <token>" (none when `token` is empty).
  std::unique_ptr<v1::PoseCast::Stub> Stub(const std::string& token = "") const;
  // A stub whose every call sends "authorization: <value>" as given (a malformed header).
  std::unique_ptr<v1::PoseCast::Stub> StubWithAuthorization(const std::string& value) const;

  // Loads the database (for a server built with options.load false).
  absl::Status Load();
  // Makes `text` the tokens in force, as a SIGHUP reload does (authentication must be on).
  absl::Status ReloadTokens(const std::string& text);

  server::Engine& engine() { return *engine_; }
  server::ServiceMetrics& metrics() { return metrics_; }
  server::PoseCastService& service() { return *service_; }
  uint64_t rejects(server::RejectKind kind) const {
    return metrics_.rejects[static_cast<int>(kind)].value();
  }
  const std::string& takes_dir() const { return takes_dir_; }

 private:
  std::shared_ptr<grpc::Channel> Channel(std::optional<std::string> authorization) const;

  TempDir dir_;
  server::ServiceMetrics metrics_;
  std::unique_ptr<server::TokenStore> tokens_;
  std::unique_ptr<server::Engine> engine_;
  std::unique_ptr<server::PoseCastService> service_;
  std::unique_ptr<grpc::Server> server_;
  std::string takes_dir_;
  std::string db_path_;
  int port_ = 0;
  bool loaded_ = false;
};

// A deadline for one call of a test (default 10 s), set on `context`.
void SetDeadline(grpc::ClientContext* context,
                 std::chrono::milliseconds timeout = std::chrono::seconds(10));

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_SERVICE_FIXTURE_H_
