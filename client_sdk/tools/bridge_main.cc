// posecast-bridge: subscribes to actors and re-emits every pose as VMC (VSeeFace, Warudo, VNyan,
// EVMC4U), VRChat OSC trackers and a BVH stream (MotionBuilder, Houdini, Axis-style receivers).
// The flags are parsed here (CLI11); the work is posecast/bridge/bridge.h. docs/bridges.md.
#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "posecast/bridge/bridge.h"
#include "posecast/client/client.h"
#include "posecast/core/file_io.h"

namespace {

using posecast::bridge::Bridge;
using posecast::bridge::BridgeOptions;
using posecast::bridge::Destination;

constexpr int kExitFailed = 1;
constexpr int kExitUsage = 2;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

int Fail(const std::string& message, int code) {
  std::fprintf(stderr, "posecast-bridge: %s\n", message.c_str());
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "posecast-bridge: subscribes to actors on a posecast-server and re-emits every pose as VMC\n"
      "(OSC over UDP: VSeeFace, Warudo, VNyan, EVMC4U), VRChat OSC trackers (UDP) and a BVH\n"
      "stream (TCP: MotionBuilder, Houdini). UDP carries no token: poses go only to the\n"
      "destinations given. Prints a status line per second. docs/bridges.md.\n"
      "Exit: 0 done (--duration or Ctrl-C), 1 failed (the message says why), 2 usage.",
      "posecast-bridge"};
  std::string server, token_file, tls_ca, tls_server_name, stats_json, vrchat_trackers;
  bool tls = false;
  std::vector<std::string> actors, vmc, vrchat, bvh_stream;
  double max_rate_hz = 0.0, duration_s = 0.0, status_interval_s = 1.0;
  int reconnect_max_ms = 5000;
  app.add_option("--server", server, "posecast-server to subscribe to")
      ->required()
      ->type_name("HOST:PORT");
  app.add_option("--token-file", token_file, "viewer token (first line of FILE)")
      ->type_name("FILE");
  app.add_flag("--tls", tls, "connect with TLS (system roots unless --tls-ca)");
  app.add_option("--tls-ca", tls_ca, "PEM roots to verify the server with (implies --tls)")
      ->type_name("FILE");
  app.add_option("--tls-server-name", tls_server_name, "name to check in the server certificate")
      ->type_name("NAME");
  app.add_option("--actor", actors, "actor to subscribe to (repeatable)")
      ->required()
      ->type_name("NAME");
  app.add_option("--vmc", vmc,
                 "send VMC bundles to this receiver (repeatable: several apps at once; ACTOR= "
                 "picks the actor when there are several)")
      ->type_name("[ACTOR=]HOST:PORT");
  app.add_option("--vrchat", vrchat, "send VRChat OSC trackers (repeatable)")
      ->expected(0, 1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
      ->default_str("127.0.0.1:9000")
      ->type_name("[ACTOR=]HOST:PORT");
  app.add_option("--vrchat-trackers", vrchat_trackers,
                 "trackers to send, numbered 1… in this order (default hip,chest,left_foot,"
                 "right_foot,left_knee,right_knee,left_elbow,right_elbow,head)")
      ->type_name("LIST");
  app.add_option("--bvh-stream", bvh_stream,
                 "serve a BVH stream on this TCP address (host default 127.0.0.1; repeatable)")
      ->type_name("[ACTOR=][HOST:]PORT");
  app.add_option("--max-rate", max_rate_hz, "emit at most this many poses per second (0: all)")
      ->check(CLI::Range(0.0, 100000.0))
      ->type_name("HZ");
  app.add_option("--duration", duration_s, "stop after S seconds (default: until Ctrl-C)")
      ->check(CLI::Range(0.0, 1e9))
      ->type_name("S");
  app.add_option("--status-interval", status_interval_s,
                 "seconds between status lines (default 1; 0: none)")
      ->check(CLI::Range(0.0, 3600.0))
      ->type_name("S");
  app.add_option("--stats-json", stats_json, "write the final counters as JSON at exit")
      ->type_name("FILE");
  app.add_option("--reconnect-max-ms", reconnect_max_ms,
                 "longest reconnect backoff (default 5000; starts at 100)")
      ->check(CLI::Range(100, 3600000))
      ->type_name("MS");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }

  BridgeOptions options;
  options.client.server = server;
  options.client.token_file = token_file;
  options.client.reconnect.max_delay = std::chrono::milliseconds(reconnect_max_ms);
  if (tls || !tls_ca.empty()) {
    options.client.tls.enabled = true;
    if (!tls_ca.empty()) {
      absl::StatusOr<std::string> pem = posecast::ReadFileBytes(tls_ca);
      if (!pem.ok()) return Fail("--tls-ca: " + std::string(pem.status().message()), kExitUsage);
      options.client.tls.root_ca_pem = *pem;
    }
    options.client.tls.server_name_override = tls_server_name;
  }
  options.actors = actors;
  const auto destinations = [](const std::vector<std::string>& specs, const char* flag,
                               std::vector<Destination>* out) -> absl::Status {
    for (const std::string& spec : specs) {
      absl::StatusOr<Destination> d = posecast::bridge::ParseDestination(spec, flag, "127.0.0.1");
      if (!d.ok()) return d.status();
      out->push_back(*std::move(d));
    }
    return absl::OkStatus();
  };
  for (absl::Status s :
       {destinations(vmc, "--vmc", &options.vmc), destinations(vrchat, "--vrchat", &options.vrchat),
        destinations(bvh_stream, "--bvh-stream", &options.bvh_stream)}) {
    if (!s.ok()) return Fail(std::string(s.message()), kExitUsage);
  }
  if (!vrchat_trackers.empty()) {
    absl::StatusOr<std::vector<posecast::bridge::VrchatTracker>> chosen =
        posecast::bridge::ParseVrchatTrackers(vrchat_trackers);
    if (!chosen.ok()) {
      return Fail("--vrchat-trackers: " + std::string(chosen.status().message()), kExitUsage);
    }
    options.vrchat_trackers = *std::move(chosen);
  }
  options.max_rate_hz = max_rate_hz;
  options.duration_s = duration_s;
  options.status_interval_s = status_interval_s;
  if (absl::Status s = options.Validate(); !s.ok()) {
    return Fail(std::string(s.message()), kExitUsage);
  }

  absl::StatusOr<std::unique_ptr<Bridge>> bridge = Bridge::Start(options);
  if (!bridge.ok()) return Fail(std::string(bridge.status().message()), kExitFailed);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  (*bridge)->Run(g_stop, std::cout);
  (*bridge)->Stop();
  if (!stats_json.empty()) {
    if (absl::Status s = posecast::WriteFileBytes(stats_json, (*bridge)->StatsJson()); !s.ok()) {
      return Fail(std::string(s.message()), kExitFailed);
    }
  }
  return 0;
}
