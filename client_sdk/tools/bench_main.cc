// posecast-bench: A actors × S subscribers at R Hz for T seconds against a running
// posecast-server on loopback. Its own publishers replay the embedded default database's motions
// as simulated sensor frames (SynthesizeSignals), paced at the rate; every subscriber records
// end-to-end and per-stage latency from the PoseFrame timestamps. Writes a JSON report.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/client/latency_stats.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/sensor_signals.h"
#include "tool_flags.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT
using Clock = std::chrono::steady_clock;

// Stage names match the server's metrics (posecast_stage_seconds{stage=...}).
constexpr int kNumStages = 6;
constexpr const char* kStageNames[kNumStages] = {"ingest", "queue_wait", "solve",
                                                 "fanout", "delivery",   "end_to_end"};

int Fail(const std::string& message) { return ToolFail("posecast-bench", message); }

struct SubscriberRecord {
  std::string actor;
  int actor_index = 0;
  int index = 0;
  std::atomic<uint64_t> last_seen{0};  // for the drain wait on the main thread
  int64_t window_start_ns = 0;
  int64_t window_end_ns = 0;
  // Written by the subscription's callback only (callbacks never overlap); read after Stop().
  LatencyStats stages[kNumStages];
  uint64_t delivered = 0;
  uint64_t missed = 0;
  uint64_t sequence_gaps = 0;
  uint64_t last_sequence = 0;
  bool have_last = false;
  std::unique_ptr<Subscription> subscription;

  void OnPose(const Pose& pose) {
    const int64_t capture = pose.times.capture_ns;
    if (have_last && pose.sequence > last_sequence + 1 && capture >= window_start_ns) {
      const uint64_t skipped = pose.sequence - last_sequence - 1;
      if (skipped > pose.missed) sequence_gaps += skipped - pose.missed;
    }
    have_last = true;
    last_sequence = pose.sequence;
    last_seen.store(pose.sequence, std::memory_order_relaxed);
    if (capture < window_start_ns || capture > window_end_ns) return;
    ++delivered;
    missed += pose.missed;
    const StageTimes& t = pose.times;
    const auto ms = [](int64_t a, int64_t b) { return static_cast<double>(b - a) * 1e-6; };
    stages[0].Add(ms(t.capture_ns, t.received_ns));
    stages[1].Add(ms(t.received_ns, t.dequeued_ns));
    stages[2].Add(ms(t.dequeued_ns, t.solved_ns));
    stages[3].Add(ms(t.solved_ns, t.sent_ns));
    stages[4].Add(ms(t.sent_ns, t.client_received_ns));
    stages[5].Add(ms(t.capture_ns, t.client_received_ns));
  }
};

struct PublisherRecord {
  std::string actor;
  std::vector<SensorFrame> frames;
  uint64_t published = 0;  // all frames sent
  uint64_t window_published = 0;
  PublisherStats stats;
  absl::Status status;
};

nlohmann::json Percentiles(const LatencyStats& stats) {
  const LatencySummary s = stats.Summarize();
  return {{"p50", s.p50}, {"p90", s.p90},   {"p99", s.p99},
          {"max", s.max}, {"mean", s.mean}, {"count", s.count}};
}

int Run(const std::vector<std::string>& args) {
  ToolCommandLine line(
      "posecast-bench",
      "Publishes A simulated actors at HZ to a loopback server, each watched by S subscribers,\n"
      "for T0 + T seconds; latencies count frames captured after T0. Publishers are staggered\n"
      "over one period, as independent agents are. Writes the report (docs/operations.md) as\n"
      "JSON.\n",
      kToolExitFailed);
  CLI::App& app = line.app();
  ConnectionFlags connection_flags;
  int64_t actors = 1, subscribers = 1;
  double rate = 40, seconds = 10, warmup = 1.0, malformed_rate = 0.0;
  std::string json_path, prefix = "bench";
  bool aligned = false;
  AddConnectionFlags(app, &connection_flags, /*tls=*/false);
  app.add_option("--actors", actors, "simulated actors (each replays another default motion)")
      ->type_name("A")
      ->required()
      ->transform(IntegerIn(1, 256));
  app.add_option("--subscribers", subscribers, "subscribers per actor")
      ->type_name("S")
      ->required()
      ->transform(IntegerIn(0, 256));
  app.add_option("--rate", rate, "frames per second of every actor")
      ->type_name("HZ")
      ->required()
      ->transform(NumberIn(0.1, 1000));
  app.add_option("--seconds", seconds, "measured seconds T, after the warm-up")
      ->type_name("T")
      ->required()
      ->transform(NumberIn(0.1, 3600));
  app.add_option("--json", json_path, "the report")->type_name("FILE")->required();
  app.add_option("--warmup", warmup, "seconds T0 before the measurement")
      ->type_name("T0")
      ->transform(NumberIn(0.0, 60))
      ->capture_default_str();
  app.add_option("--actor-prefix", prefix, "actors are named P-0, P-1, ...")
      ->type_name("P")
      ->capture_default_str();
  app.add_option("--malformed-rate", malformed_rate,
                 "one more stream sends malformed frames (NaN position, infinite\n"
                 "orientation, non-unit quaternion in turn) for actor P-malformed at\n"
                 "HZ alongside the load")
      ->type_name("HZ")
      ->transform(NumberIn(0.1, 100000));
  app.add_flag("--aligned", aligned,
               "all publishers capture and send at the same instant instead (the\n"
               "worst case for bursts)")
      ->disable_flag_override();
  if (std::optional<int> done = line.Parse(args)) return *done;
  const std::string& server = connection_flags.server;
  if (!IsLoopbackTarget(server)) {
    return Fail("--server must be a loopback address (127.0.0.1, ::1 or localhost), got " + server);
  }
  absl::StatusOr<ClientOptions> connection = ConnectionFromFlags(connection_flags);
  if (!connection.ok()) return Fail(std::string(connection.status().message()));
  const ClientOptions& options = *connection;

  // Simulated sensor streams: each actor replays another default motion with its own noise.
  std::fprintf(stderr, "posecast-bench: generating sensor streams from the default database\n");
  auto db = BuildDefaultDatabase();
  if (!db.ok()) return Fail(db.status().ToString());
  auto layout = SensorLayout::DefaultFor(db->skeleton());
  if (!layout.ok()) return Fail(layout.status().ToString());
  std::vector<PublisherRecord> publishers(actors);
  for (int a = 0; a < actors; ++a) {
    publishers[a].actor = prefix + "-" + std::to_string(a);
    const Motion motion = db->ExtractMotion(a % db->num_sequences());
    SignalOptions signal;
    signal.seed = static_cast<uint64_t>(a) + 1;
    auto frames = SynthesizeSignals(motion, *layout, signal);
    if (!frames.ok()) return Fail(frames.status().ToString());
    if (frames->empty()) return Fail("default motion " + motion.name + " has no frames");
    publishers[a].frames = *std::move(frames);
  }

  // One connection per subscriber index (each carrying that subscriber's stream of every actor)
  // as if every subscriber were its own machine; the publishers share another.
  auto publish_client = Client::Connect(options);
  if (!publish_client.ok()) return Fail(publish_client.status().ToString());
  std::vector<std::unique_ptr<Client>> sub_clients;
  for (int s = 0; s < subscribers; ++s) {
    ClientOptions o = options;
    o.dedicated_connection = true;
    auto c = Client::Connect(o);
    if (!c.ok()) return Fail(c.status().ToString());
    sub_clients.push_back(*std::move(c));
  }

  const double period_s = 1.0 / rate;
  const int64_t start_ns = NowUnixNs() + 300'000'000;  // time to open every stream first
  const int64_t window_start_ns = start_ns + static_cast<int64_t>(warmup * 1e9);
  const int64_t end_ns = window_start_ns + static_cast<int64_t>(seconds * 1e9);
  std::vector<std::unique_ptr<SubscriberRecord>> records;
  for (int a = 0; a < actors; ++a) {
    for (int s = 0; s < subscribers; ++s) {
      auto record = std::make_unique<SubscriberRecord>();
      record->actor = publishers[a].actor;
      record->actor_index = a;
      record->index = s;
      record->window_start_ns = window_start_ns;
      record->window_end_ns = end_ns;
      SubscribeOptions so;
      so.actor = record->actor;
      so.wait_for_actor = true;
      SubscriberRecord* raw = record.get();
      auto sub = sub_clients[s]->Subscribe(so, [raw](const Pose& pose) { raw->OnPose(pose); });
      if (!sub.ok()) return Fail(sub.status().ToString());
      record->subscription = *std::move(sub);
      records.push_back(std::move(record));
    }
  }

  std::fprintf(stderr,
               "posecast-bench: %lld actors x %lld subscribers at %.1f Hz for %.1f s "
               "(+%.1f s warm-up) against %s\n",
               static_cast<long long>(actors), static_cast<long long>(subscribers), rate, seconds,
               warmup, server.c_str());
  std::vector<std::thread> threads;
  for (int a = 0; a < actors; ++a) {
    threads.emplace_back([&, a] {
      PublisherRecord& p = publishers[a];
      auto publisher = (*publish_client)->Publish(p.actor);
      if (!publisher.ok()) {
        p.status = publisher.status();
        return;
      }
      // Stagger the actors over one period, as independent agents would be (unless --aligned).
      const int64_t phase_ns = aligned ? 0 : static_cast<int64_t>(period_s * 1e9 * a / actors);
      const auto steady_start =
          Clock::now() + std::chrono::nanoseconds(start_ns + phase_ns - NowUnixNs());
      for (uint64_t i = 0;; ++i) {
        const auto tick =
            steady_start + std::chrono::nanoseconds(static_cast<int64_t>(i * period_s * 1e9));
        std::this_thread::sleep_until(tick);
        const int64_t now = NowUnixNs();
        if (now > end_ns) break;
        const SensorFrame& frame = p.frames[i % p.frames.size()];
        if (absl::Status s = (*publisher)->Send(frame, i + 1, now); !s.ok()) {
          p.status = s;
          break;
        }
        ++p.published;
        if (now >= window_start_ns) ++p.window_published;
      }
      (*publisher)->WaitForAcks(p.published, std::chrono::seconds(5));
      p.stats = (*publisher)->stats();
      if (absl::Status s = (*publisher)->Finish(); !s.ok() && p.status.ok()) p.status = s;
    });
  }
  // A misbehaving agent: malformed frames on their own stream, from the start to the end.
  PublisherRecord malformed;
  malformed.actor = prefix + "-malformed";
  if (malformed_rate > 0) {
    threads.emplace_back([&] {
      auto publisher = (*publish_client)->Publish(malformed.actor);
      if (!publisher.ok()) {
        malformed.status = publisher.status();
        return;
      }
      const double bad_period_s = 1.0 / malformed_rate;
      const std::vector<SensorFrame>& good = publishers[0].frames;
      const auto steady_start = Clock::now() + std::chrono::nanoseconds(start_ns - NowUnixNs());
      for (uint64_t i = 0;; ++i) {
        std::this_thread::sleep_until(
            steady_start + std::chrono::nanoseconds(static_cast<int64_t>(i * bad_period_s * 1e9)));
        const int64_t now = NowUnixNs();
        if (now > end_ns) break;
        SensorFrame frame = good[i % good.size()];
        switch (i % 3) {
          case 0:
            frame.sites[0].position_m.x() = std::numeric_limits<double>::quiet_NaN();
            break;
          case 1:
            frame.sites[1].orientation.x() = std::numeric_limits<double>::infinity();
            break;
          default:
            frame.sites[2].orientation.coeffs() *= 0.5;
            break;
        }
        if (absl::Status s = (*publisher)->Send(frame, i + 1, now); !s.ok()) {
          malformed.status = s;
          break;
        }
        ++malformed.published;
      }
      (*publisher)->WaitForAcks(malformed.published, std::chrono::seconds(5));
      malformed.stats = (*publisher)->stats();
      if (absl::Status s = (*publisher)->Finish(); !s.ok() && malformed.status.ok()) {
        malformed.status = s;
      }
    });
  }
  for (std::thread& t : threads) t.join();
  // Let the last frames through synthesis and fan-out (bounded).
  const auto drain_deadline = Clock::now() + std::chrono::seconds(3);
  while (Clock::now() < drain_deadline) {
    bool all = true;
    for (const auto& r : records) {
      if (r->last_seen.load(std::memory_order_relaxed) < publishers[r->actor_index].published) {
        all = false;
      }
    }
    if (all) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::vector<ActorInfo> actor_infos;
  for (const PublisherRecord& p : publishers) {
    auto info = (*publish_client)->GetActor(p.actor);
    if (info.ok()) actor_infos.push_back(*info);
  }
  for (auto& r : records) r->subscription->Stop();

  LatencyStats stage_totals[kNumStages];
  nlohmann::json subs = nlohmann::json::array();
  uint64_t total_delivered = 0, total_missed = 0;
  for (const auto& r : records) {
    for (int k = 0; k < kNumStages; ++k) stage_totals[k].Merge(r->stages[k]);
    const PublisherRecord& p = publishers[r->actor_index];
    const SubscriptionStats st = r->subscription->stats();
    subs.push_back({{"actor", r->actor},
                    {"index", r->index},
                    {"delivered", r->delivered},
                    {"missed", r->missed},
                    {"rejected", p.stats.rejected},
                    {"expected", p.window_published},
                    {"sequence_gaps", r->sequence_gaps},
                    {"reconnects", st.reconnects},
                    {"latency_ms", Percentiles(r->stages[5])}});
    total_delivered += r->delivered;
    total_missed += r->missed;
  }
  uint64_t published = 0, window_published = 0, accepted = 0, rejected = 0;
  nlohmann::json pubs = nlohmann::json::array();
  for (const PublisherRecord& p : publishers) {
    published += p.published;
    window_published += p.window_published;
    accepted += p.stats.accepted;
    rejected += p.stats.rejected;
    nlohmann::json entry = {{"actor", p.actor},
                            {"published", p.published},
                            {"accepted", p.stats.accepted},
                            {"rejected", p.stats.rejected},
                            {"status", p.status.ok() ? "OK" : p.status.ToString()}};
    if (!p.stats.last_reject.empty()) entry["last_reject"] = p.stats.last_reject;
    for (const ActorInfo& info : actor_infos) {
      if (info.name == p.actor) {
        entry["dropped_before_synthesis"] = info.frames_dropped;
        entry["synthesized"] = info.frames_synthesized;
      }
    }
    pubs.push_back(std::move(entry));
  }
  nlohmann::json report;
  report["server"] = server;
  report["actors"] = actors;
  report["subscribers_per_actor"] = subscribers;
  report["rate_hz"] = rate;
  report["seconds"] = seconds;
  report["warmup_s"] = warmup;
  report["publishers_aligned"] = aligned;
  report["frames_published"] = published;
  report["frames_published_in_window"] = window_published;
  report["frames_accepted"] = accepted;
  report["frames_rejected"] = rejected;
  report["frames_delivered"] = total_delivered;
  report["frames_missed"] = total_missed;
  report["latency_ms"] = Percentiles(stage_totals[5]);
  nlohmann::json stages;
  for (int k = 0; k < kNumStages; ++k) stages[kStageNames[k]] = Percentiles(stage_totals[k]);
  report["stages"] = std::move(stages);
  report["publishers"] = std::move(pubs);
  if (malformed_rate > 0) {
    report["malformed"] = {{"actor", malformed.actor},
                           {"rate_hz", malformed_rate},
                           {"sent", malformed.published},
                           {"accepted", malformed.stats.accepted},
                           {"rejected", malformed.stats.rejected},
                           {"last_reject", malformed.stats.last_reject},
                           {"status", malformed.status.ok() ? "OK" : malformed.status.ToString()}};
  }
  report["subscribers"] = std::move(subs);
  std::ofstream out(json_path);
  out << report.dump(1) << "\n";
  if (!out) return Fail(json_path + ": cannot write");

  const LatencySummary e2e = stage_totals[5].Summarize();
  std::fprintf(stderr,
               "posecast-bench: published %llu (rejected %llu), delivered %llu, missed %llu; "
               "end-to-end ms p50 %.3f p90 %.3f p99 %.3f max %.3f\n",
               static_cast<unsigned long long>(published),
               static_cast<unsigned long long>(rejected),
               static_cast<unsigned long long>(total_delivered),
               static_cast<unsigned long long>(total_missed), e2e.p50, e2e.p90, e2e.p99, e2e.max);
  for (const PublisherRecord& p : publishers) {
    if (!p.status.ok()) return Fail(p.actor + ": " + p.status.ToString());
  }
  if (!malformed.status.ok()) return Fail(malformed.actor + ": " + malformed.status.ToString());
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Run(std::vector<std::string>(argv + 1, argv + argc)); }
