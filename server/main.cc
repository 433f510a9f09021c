// posecast-server: flags → ServerOptions → RunServer, or RunEdge for an edge of a cluster
// (docs/service.md, docs/scale-out.md).
#include <cstdio>
#include <string>
#include <vector>

#include "posecast/server/edge.h"
#include "posecast/server/options.h"
#include "posecast/server/server.h"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  absl::StatusOr<posecast::server::ServerOptions> options =
      posecast::server::ParseServerFlags(args);
  if (!options.ok()) {
    bool help = options.status().code() == absl::StatusCode::kNotFound;
    std::fprintf(help ? stdout : stderr, "%s%s\n",
                 help ? "" : "posecast-server: ", std::string(options.status().message()).c_str());
    return help ? 0 : 2;
  }
  posecast::server::ConfigureLogging(options->log_json, options->log_level);
  if (options->cluster.role == "edge") return posecast::server::RunEdge(*options);
  return posecast::server::RunServer(*options);
}
