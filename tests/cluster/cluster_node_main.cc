// cluster_node_for_tests: runs posecast-server's RunServer (or RunEdge) on a ServerOptions read
// from a JSON file, so that the cluster tests start real server and edge processes with the
// cluster options set directly (docs/scale-out.md lists the options; posecast-server's flags
// for them come with the command-line parser's migration).
//   cluster_node_for_tests OPTIONS.json
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "nlohmann/json.hpp"
#include "posecast/server/edge.h"
#include "posecast/server/nats_link.h"
#include "posecast/server/options.h"
#include "posecast/server/server.h"

namespace {

template <typename T>
void Take(const nlohmann::json& j, const char* key, T* out) {
  if (j.contains(key)) *out = j.at(key).get<T>();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: cluster_node_for_tests OPTIONS.json\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  if (!in) {
    std::fprintf(stderr, "cluster_node_for_tests: cannot open %s\n", argv[1]);
    return 2;
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cluster_node_for_tests: %s: %s\n", argv[1], e.what());
    return 2;
  }
  posecast::server::ServerOptions o;
  Take(j, "db_path", &o.db_path);
  Take(j, "skeleton_model_path", &o.skeleton_model_path);
  Take(j, "state_dir", &o.state_dir);
  Take(j, "takes_dir", &o.takes_dir);
  Take(j, "listen", &o.listen);
  Take(j, "metrics_listen", &o.metrics_listen);
  Take(j, "tokens_path", &o.tokens_path);
  Take(j, "port_file", &o.port_file);
  Take(j, "workers", &o.workers);
  Take(j, "log_level", &o.log_level);
  Take(j, "default_queue_size", &o.default_queue_size);
  Take(j, "input_queue_frames", &o.input_queue_frames);
  Take(j, "shutdown_grace_ms", &o.shutdown_grace_ms);
  posecast::server::ClusterOptions& c = o.cluster;
  std::string nats;
  Take(j, "nats", &nats);
  c.nats.urls = posecast::server::SplitUrls(nats);
  Take(j, "cluster", &c.name);
  Take(j, "role", &c.role);
  Take(j, "advertise", &c.advertise);
  Take(j, "lease_ttl_ms", &c.lease_ttl_ms);
  Take(j, "heartbeat_ms", &c.heartbeat_ms);
  Take(j, "announce_ms", &c.announce_ms);
  Take(j, "nats_user", &c.nats.user);
  Take(j, "nats_password_file", &c.nats.password_file);
  Take(j, "nats_nkey_file", &c.nats.nkey_seed_file);
  Take(j, "nats_creds", &c.nats.creds_file);
  Take(j, "nats_tls_ca", &c.nats.tls_ca_file);
  posecast::server::ConfigureLogging(false, o.log_level);
  if (c.role == "edge") return posecast::server::RunEdge(o);
  return posecast::server::RunServer(o);
}
