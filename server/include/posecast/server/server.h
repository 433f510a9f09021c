// posecast-server's lifetime: logging, listening (gRPC with health and reflection, Prometheus
// over HTTP), loading the database while health says NOT_SERVING, serving, and the graceful
// drain on SIGINT/SIGTERM. main.cc only parses flags and calls RunServer().
#ifndef POSECAST_SERVER_SERVER_H_
#define POSECAST_SERVER_SERVER_H_

#include "posecast/server/options.h"

namespace posecast::server {

// Configures spdlog's default logger (text or one JSON object per line) at `level`.
void ConfigureLogging(bool json, const std::string& level);

// Runs until SIGINT or SIGTERM; SIGHUP reloads the --tokens file. Returns the process exit code
// (0 after a clean drain, 1 when the options, the tokens, the TLS files or the database cannot
// be used, or a port cannot be bound). Blocks SIGINT/SIGTERM/SIGHUP in the calling thread (and
// the threads it starts).
int RunServer(const ServerOptions& options);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_SERVER_H_
