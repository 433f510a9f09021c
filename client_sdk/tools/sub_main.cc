// posecast-sub: subscribe to one actor from the command line; prints the live pose rate and
// latency percentiles, and optionally writes per-frame latencies (JSON), the stream as BVH, and
// the latest pose as a stick-figure PNG.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pose_recorder.h"
#include "posecast/client/client.h"
#include "posecast/client/latency_stats.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "stick_figure.h"
#include "tool_flags.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT
using Clock = std::chrono::steady_clock;

std::atomic<bool> interrupted{false};
void OnSignal(int) { interrupted = true; }

struct FrameRecord {
  uint64_t sequence;
  int64_t capture_ns;
  int64_t client_received_ns;
  double latency_ms;
  uint64_t missed;
  int sites_missing;
  double position_error_m;
};

int Fail(const std::string& message) { return ToolFail("posecast-sub", message); }

int Run(const std::vector<std::string>& args) {
  ToolCommandLine line("posecast-sub",
                       "Subscribes to one actor: prints the pose rate and latency percentiles once "
                       "a second\nand a summary at the end. Stops after N poses or T seconds "
                       "(whichever first;\nneither: until Ctrl-C); exits 2 when --count was not "
                       "reached.\n",
                       kToolExitFailed);
  CLI::App& app = line.app();
  ConnectionFlags connection;
  std::string actor;
  std::optional<int64_t> count;
  std::optional<double> seconds;
  std::optional<std::string> json_path, bvh_path, png_path;
  bool quiet = false;
  AddConnectionFlags(app, &connection);
  app.add_option("--actor", actor, "the actor to subscribe to")->type_name("NAME")->required();
  app.add_option("--count", count, "stop after N poses")
      ->type_name("N")
      ->transform(IntegerIn(1, int64_t{1} << 40));
  app.add_option("--seconds", seconds, "stop after T seconds")
      ->type_name("T")
      ->transform(NumberIn(0.001, 1e7));
  app.add_option("--json", json_path,
                 "write every pose's sequence, times, latency, missed count and the\n"
                 "percentiles as JSON")
      ->type_name("FILE");
  app.add_option("--bvh", bvh_path, "record the stream as BVH on the actor's skeleton")
      ->type_name("FILE");
  app.add_option("--png", png_path, "render the last pose as a stick figure")->type_name("FILE");
  app.add_flag("--quiet", quiet, "no per-second lines")->disable_flag_override();
  if (std::optional<int> done = line.Parse(args)) return *done;

  absl::StatusOr<ClientOptions> options = ConnectionFromFlags(connection);
  if (!options.ok()) return Fail(std::string(options.status().message()));
  auto client = Client::Connect(*options);
  if (!client.ok()) return Fail(client.status().ToString());

  const bool want_skeleton = bvh_path || png_path;
  std::optional<ActorSkeleton> skeleton;
  if (want_skeleton) {
    auto fetched = (*client)->GetSkeleton(actor);
    if (!fetched.ok() && fetched.status().code() == absl::StatusCode::kNotFound) {
      fetched = (*client)->GetSkeleton("");  // not created yet: the reference skeleton
    }
    if (!fetched.ok()) return Fail(fetched.status().ToString());
    skeleton = *std::move(fetched);
  }

  SubscribeOptions sub_options;
  sub_options.actor = actor;
  sub_options.pull_queue_capacity = 1024;
  auto subscription = (*client)->SubscribePull(sub_options);
  if (!subscription.ok()) return Fail(subscription.status().ToString());

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::optional<PoseRecorder> recorder;
  if (bvh_path) recorder.emplace(skeleton->skeleton);
  std::vector<FrameRecord> frames;
  LatencyStats all_ms;
  LatencyStats window_ms;
  std::optional<Pose> last;
  uint64_t received = 0, missed = 0, window_poses = 0, bvh_mismatch = 0;
  const Clock::time_point start = Clock::now();
  Clock::time_point window_start = start;
  // Without --seconds there is no deadline (time_point::max(): never reached).
  const Clock::time_point deadline = seconds ? start + std::chrono::duration_cast<Clock::duration>(
                                                           std::chrono::duration<double>(*seconds))
                                             : Clock::time_point::max();
  while (!interrupted) {
    if (count && received >= static_cast<uint64_t>(*count)) break;
    const Clock::time_point now = Clock::now();
    if (now >= deadline) break;
    if (now - window_start >= std::chrono::seconds(1)) {
      const double dt = std::chrono::duration<double>(now - window_start).count();
      const LatencySummary s = window_ms.Summarize();
      if (!quiet) {
        std::fprintf(stderr,
                     "%s: %.1f poses/s  latency ms p50 %.2f p90 %.2f p99 %.2f max %.2f  "
                     "(total %llu, missed %llu, reconnects %d)\n",
                     actor.c_str(), window_poses / dt, s.p50, s.p90, s.p99, s.max,
                     static_cast<unsigned long long>(received),
                     static_cast<unsigned long long>(missed), (*subscription)->stats().reconnects);
      }
      window_ms.Clear();
      window_poses = 0;
      window_start = now;
    }
    std::chrono::milliseconds wait(200);
    if (deadline != Clock::time_point::max()) {
      wait = std::min(wait, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) +
                                std::chrono::milliseconds(1));
    }
    std::optional<Pose> pose = (*subscription)->Pop(wait);
    if (!pose.has_value()) {
      const SubscriptionStats stats = (*subscription)->stats();
      if (stats.finished) return Fail("subscription ended: " + stats.last_error.ToString());
      continue;
    }
    ++received;
    ++window_poses;
    missed += pose->missed;
    const double ms = pose->latency_s * 1e3;
    all_ms.Add(ms);
    window_ms.Add(ms);
    if (json_path) {
      frames.push_back({pose->sequence, pose->times.capture_ns, pose->times.client_received_ns, ms,
                        pose->missed, pose->status.sites_missing, pose->status.position_error_m});
    }
    if (recorder.has_value() && !recorder->Add(*pose)) ++bvh_mismatch;
    last = std::move(pose);
  }
  const SubscriptionStats stats = (*subscription)->stats();
  (*subscription)->Stop();
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  const LatencySummary summary = all_ms.Summarize();
  std::fprintf(stderr,
               "%s: %llu poses in %.2f s (%.1f/s), missed %llu, reconnects %d; latency ms p50 "
               "%.3f p90 %.3f p99 %.3f max %.3f\n",
               actor.c_str(), static_cast<unsigned long long>(received), elapsed,
               received / std::max(elapsed, 1e-9), static_cast<unsigned long long>(missed),
               stats.reconnects, summary.p50, summary.p90, summary.p99, summary.max);

  if (json_path) {
    nlohmann::json j;
    j["server"] = options->server;
    j["actor"] = actor;
    j["poses"] = received;
    j["missed"] = missed;
    j["reconnects"] = stats.reconnects;
    j["seconds"] = elapsed;
    j["latency_ms"] = {{"p50", summary.p50},
                       {"p90", summary.p90},
                       {"p99", summary.p99},
                       {"max", summary.max},
                       {"mean", summary.mean}};
    nlohmann::json list = nlohmann::json::array();
    for (const FrameRecord& f : frames) {
      list.push_back({{"sequence", f.sequence},
                      {"capture_ns", f.capture_ns},
                      {"client_received_ns", f.client_received_ns},
                      {"latency_ms", f.latency_ms},
                      {"missed", f.missed},
                      {"sites_missing", f.sites_missing},
                      {"position_error_m", f.position_error_m}});
    }
    j["frames"] = std::move(list);
    std::ofstream out(*json_path);
    out << j.dump(1) << "\n";
    if (!out) return Fail(*json_path + ": cannot write");
  }
  if (recorder.has_value()) {
    if (bvh_mismatch > 0) {
      std::cerr << "posecast-sub: " << bvh_mismatch
                << " poses did not match the skeleton's DOF count and were not recorded\n";
    }
    if (recorder->filled() > 0 || recorder->breaks() > 0) {
      std::cerr << "posecast-sub: --bvh: " << recorder->filled()
                << " missing poses interpolated to keep the capture timeline"
                << (recorder->breaks() > 0
                        ? ", " + std::to_string(recorder->breaks()) + " gaps over 10 s not filled"
                        : std::string())
                << "\n";
    }
    std::ofstream out(*bvh_path);
    out << WriteBvh(recorder->ToMotion(actor));
    if (!out) return Fail(*bvh_path + ": cannot write");
  }
  if (png_path) {
    if (!last.has_value()) return Fail("--png: no pose received");
    GlobalPose global(skeleton->skeleton);
    if (!ForwardKinematics(skeleton->skeleton, std::span<const double>(last->dof_values),
                           &global)) {
      return Fail("--png: the pose does not match the skeleton");
    }
    StickFigureOptions png;
    png.caption = actor + " #" + std::to_string(last->sequence);
    if (auto s = RenderStickFigurePng(skeleton->skeleton, global, *png_path, png); !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  if (count && received < static_cast<uint64_t>(*count)) {
    std::cerr << "posecast-sub: only " << received << " of " << *count << " poses arrived\n";
    return 2;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Run(std::vector<std::string>(argv + 1, argv + argc)); }
