// cluster_load_for_tests: posecast-bench's load for a cluster (docs/performance.md, "Cluster"):
// A actors published to servers (actor i to publish_servers[i % n]), S subscribers per actor
// spread over subscribe_servers (subscriber s of every actor on subscribe_servers[s % m], each
// subscriber index its own connection, as if each were its own machine), at R Hz for T seconds
// after a warm-up; end-to-end latency (capture → received) and delivered of expected per
// subscriber, from the PoseFrame timestamps. Configured by JSON (posecast-bench's flags for
// this come with the command-line parser's migration):
//   cluster_load_for_tests CONFIG.json REPORT.json
//   {"publish_servers": ["127.0.0.1:5001"], "subscribe_servers": ["127.0.0.1:5101", …],
//    "actors": 1, "subscribers": 1000, "rate": 40, "seconds": 20, "warmup": 2,
//    "actor_prefix": "load"}
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/client/latency_stats.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/sensor_signals.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT
using Clock = std::chrono::steady_clock;

int Fail(const std::string& message) {
  std::cerr << "cluster_load_for_tests: " << message << "\n";
  return 1;
}

struct SubscriberRecord {
  int actor_index = 0;
  int64_t window_start_ns = 0;
  int64_t window_end_ns = 0;
  std::atomic<uint64_t> last_seen{0};
  LatencyStats end_to_end;
  LatencyStats server_side;  // capture → sent (the server's or the edge's write)
  uint64_t delivered = 0;
  uint64_t missed = 0;
  std::unique_ptr<Subscription> subscription;

  void OnPose(const Pose& pose) {
    last_seen.store(pose.sequence, std::memory_order_relaxed);
    const StageTimes& t = pose.times;
    if (t.capture_ns < window_start_ns || t.capture_ns > window_end_ns) return;
    ++delivered;
    missed += pose.missed;
    end_to_end.Add(static_cast<double>(t.client_received_ns - t.capture_ns) * 1e-6);
    server_side.Add(static_cast<double>(t.sent_ns - t.capture_ns) * 1e-6);
  }
};

nlohmann::json Percentiles(const LatencyStats& stats) {
  const LatencySummary s = stats.Summarize();
  return {{"p50", s.p50}, {"p90", s.p90}, {"p99", s.p99}, {"max", s.max}, {"count", s.count}};
}

int Run(const nlohmann::json& config, const std::string& report_path) {
  const std::vector<std::string> publish = config.at("publish_servers");
  const std::vector<std::string> subscribe = config.at("subscribe_servers");
  const int actors = config.value("actors", 1);
  const int subscribers = config.value("subscribers", 1);
  const double rate = config.value("rate", 40.0);
  const double seconds = config.value("seconds", 10.0);
  const double warmup = config.value("warmup", 1.0);
  const std::string prefix = config.value("actor_prefix", std::string("load"));
  if (publish.empty() || subscribe.empty() || actors < 1 || subscribers < 0) {
    return Fail("publish_servers, subscribe_servers, actors >= 1 and subscribers >= 0 are needed");
  }
  auto db = BuildDefaultDatabase();
  if (!db.ok()) return Fail(db.status().ToString());
  auto layout = SensorLayout::DefaultFor(db->skeleton());
  if (!layout.ok()) return Fail(layout.status().ToString());
  std::vector<std::vector<SensorFrame>> frames(actors);
  for (int a = 0; a < actors; ++a) {
    SignalOptions signal;
    signal.seed = static_cast<uint64_t>(a) + 1;
    auto f = SynthesizeSignals(db->ExtractMotion(a % db->num_sequences()), *layout, signal);
    if (!f.ok()) return Fail(f.status().ToString());
    frames[a] = *std::move(f);
  }
  std::vector<std::unique_ptr<Client>> publish_clients;
  for (const std::string& server : publish) {
    ClientOptions o;
    o.server = server;
    auto c = Client::Connect(o);
    if (!c.ok()) return Fail(c.status().ToString());
    publish_clients.push_back(*std::move(c));
  }
  std::vector<std::unique_ptr<Client>> sub_clients;
  for (int s = 0; s < subscribers; ++s) {
    ClientOptions o;
    o.server = subscribe[s % subscribe.size()];
    o.dedicated_connection = true;
    auto c = Client::Connect(o);
    if (!c.ok()) return Fail(c.status().ToString());
    sub_clients.push_back(*std::move(c));
  }
  const double period_s = 1.0 / rate;
  const int64_t start_ns = NowUnixNs() + 2'000'000'000;  // time to open every stream first
  const int64_t window_start_ns = start_ns + static_cast<int64_t>(warmup * 1e9);
  const int64_t end_ns = window_start_ns + static_cast<int64_t>(seconds * 1e9);
  std::vector<std::unique_ptr<SubscriberRecord>> records;
  for (int a = 0; a < actors; ++a) {
    for (int s = 0; s < subscribers; ++s) {
      auto record = std::make_unique<SubscriberRecord>();
      record->actor_index = a;
      record->window_start_ns = window_start_ns;
      record->window_end_ns = end_ns;
      SubscribeOptions so;
      so.actor = prefix + "-" + std::to_string(a);
      so.wait_for_actor = true;
      SubscriberRecord* raw = record.get();
      auto sub = sub_clients[s]->Subscribe(so, [raw](const Pose& pose) { raw->OnPose(pose); });
      if (!sub.ok()) return Fail(sub.status().ToString());
      record->subscription = *std::move(sub);
      records.push_back(std::move(record));
    }
  }
  std::vector<uint64_t> published(actors, 0), window_published(actors, 0);
  std::vector<std::thread> threads;
  for (int a = 0; a < actors; ++a) {
    threads.emplace_back([&, a] {
      auto publisher =
          publish_clients[a % publish_clients.size()]->Publish(prefix + "-" + std::to_string(a));
      if (!publisher.ok()) {
        std::cerr << publisher.status() << "\n";
        return;
      }
      const int64_t phase_ns = static_cast<int64_t>(period_s * 1e9 * a / actors);
      const auto steady_start =
          Clock::now() + std::chrono::nanoseconds(start_ns + phase_ns - NowUnixNs());
      for (uint64_t i = 0;; ++i) {
        std::this_thread::sleep_until(
            steady_start + std::chrono::nanoseconds(static_cast<int64_t>(i * period_s * 1e9)));
        const int64_t now = NowUnixNs();
        if (now > end_ns) break;
        if (!(*publisher)->Send(frames[a][i % frames[a].size()], i + 1, now).ok()) break;
        ++published[a];
        if (now >= window_start_ns) ++window_published[a];
      }
      (*publisher)->WaitForAcks(published[a], std::chrono::seconds(5));
      (*publisher)->Finish().IgnoreError();
    });
  }
  for (std::thread& t : threads) t.join();
  const auto drain = Clock::now() + std::chrono::seconds(3);
  while (Clock::now() < drain) {
    bool all = true;
    for (const auto& r : records) all = all && r->last_seen.load() >= published[r->actor_index];
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (auto& r : records) r->subscription->Stop();
  LatencyStats e2e, server_side;
  uint64_t delivered = 0, missed = 0, expected = 0;
  for (const auto& r : records) {
    e2e.Merge(r->end_to_end);
    server_side.Merge(r->server_side);
    delivered += r->delivered;
    missed += r->missed;
    expected += window_published[r->actor_index];
  }
  nlohmann::json report = {{"actors", actors},
                           {"subscribers_per_actor", subscribers},
                           {"rate_hz", rate},
                           {"seconds", seconds},
                           {"expected", expected},
                           {"delivered", delivered},
                           {"missed", missed},
                           {"end_to_end_ms", Percentiles(e2e)},
                           {"capture_to_sent_ms", Percentiles(server_side)}};
  std::ofstream out(report_path);
  out << report.dump(1) << "\n";
  if (!out) return Fail(report_path + ": cannot write");
  const LatencySummary s = e2e.Summarize();
  std::fprintf(stderr, "cluster_load: delivered %llu of %llu, e2e ms p50 %.3f p99 %.3f\n",
               static_cast<unsigned long long>(delivered),
               static_cast<unsigned long long>(expected), s.p50, s.p99);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) return Fail("usage: cluster_load_for_tests CONFIG.json REPORT.json");
  std::ifstream in(argv[1]);
  if (!in) return Fail(std::string("cannot open ") + argv[1]);
  try {
    return Run(nlohmann::json::parse(in), argv[2]);
  } catch (const std::exception& e) {
    return Fail(std::string(argv[1]) + ": " + e.what());
  }
}
