#include "posecast/bridge/bridge.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>
#include <utility>

#include "absl/strings/str_format.h"
#include "posecast/bridge/humanoid.h"
#include "posecast/client/latency_stats.h"
#include "posecast/core/bvh.h"
#include "posecast/core/str_cat.h"

namespace posecast::bridge {

struct Bridge::Link {
  std::string actor;
  mutable std::mutex mu;  // everything below; the pose callback holds it while it works
  client::ActorSkeleton skeleton;
  std::optional<HumanoidRig> rig;
  HumanoidPose humanoid;
  OscWriter vmc_bundle;
  std::optional<VrchatWriter> vrchat;
  std::vector<std::span<const uint8_t>> vrchat_datagrams;  // reused: one sendmmsg per pose
  std::optional<BvhWriter> bvh;
  std::string bvh_line;
  std::vector<std::unique_ptr<UdpSender>> vmc;
  std::vector<std::unique_ptr<UdpSender>> vrchat_to;
  std::vector<std::unique_ptr<BvhStreamServer>> bvh_stream;
  int64_t min_interval_ns = 0;
  int64_t last_emitted_ns = 0;
  int64_t start_unix_ns = 0;
  bool skeleton_stale = false;
  int reconnects_seen = 0;
  ActorStats stats;
  std::vector<double> interval_latency_ms;  // since the last status line
  client::LatencyStats total_latency_ms;
  uint64_t interval_in = 0;
  uint64_t interval_out = 0;
  std::unique_ptr<client::Subscription> subscription;  // last: stopped first

  void OnPose(const client::Pose& pose);
  absl::Status Rebuild(const client::ActorSkeleton& fresh, const BridgeOptions& options);
};

namespace {

using client::NowUnixNs;

// How long Start() waits for a server that is still loading its database.
constexpr auto kDatabaseLoadTimeout = std::chrono::minutes(5);

LatencyFigures Figures(const client::LatencyStats& stats) {
  const client::LatencySummary s = stats.Summarize();
  return {s.count, s.p50, s.p99, s.max};
}

}  // namespace

absl::StatusOr<Destination> ParseDestination(std::string_view spec, std::string_view flag,
                                             std::string_view default_host) {
  Destination d;
  const size_t eq = spec.find('=');
  if (eq != std::string_view::npos) {
    d.actor = std::string(spec.substr(0, eq));
    if (d.actor.empty()) {
      return absl::InvalidArgumentError(
          StrCat(flag, " '", spec, "': expected ACTOR=HOST:PORT, the actor is empty"));
    }
    spec = spec.substr(eq + 1);
  }
  absl::StatusOr<HostPort> address = ParseHostPort(spec, flag, default_host);
  if (!address.ok()) return address.status();
  d.address = *std::move(address);
  return d;
}

absl::Status BridgeOptions::Validate() const {
  if (absl::Status s = client.Validate(); !s.ok()) return s;
  if (actors.empty()) return absl::InvalidArgumentError("no actor: give --actor NAME");
  std::set<std::string> unique(actors.begin(), actors.end());
  if (unique.size() != actors.size()) {
    return absl::InvalidArgumentError("an actor is given twice with --actor");
  }
  if (vmc.empty() && vrchat.empty() && bvh_stream.empty()) {
    return absl::InvalidArgumentError(
        "no output: give --vmc HOST:PORT, --vrchat [HOST:PORT] or --bvh-stream [HOST:]PORT");
  }
  for (const auto& [flag, list] : {std::pair{"--vmc", &vmc}, std::pair{"--vrchat", &vrchat},
                                   std::pair{"--bvh-stream", &bvh_stream}}) {
    for (const Destination& d : *list) {
      if (d.actor.empty() && actors.size() > 1) {
        return absl::InvalidArgumentError(StrCat(flag, " ", d.address.ToString(),
                                                 ": with several actors, name the actor of "
                                                 "each output: ACTOR=HOST:PORT"));
      }
      if (!d.actor.empty() && unique.count(d.actor) == 0) {
        return absl::InvalidArgumentError(StrCat(flag, " ", d.actor, "=", d.address.ToString(),
                                                 ": actor '", d.actor,
                                                 "' is not subscribed (--actor)"));
      }
    }
  }
  if (!(max_rate_hz >= 0.0)) {
    return absl::InvalidArgumentError(StrCat("--max-rate: expected Hz >= 0, got ", max_rate_hz));
  }
  if (!(duration_s >= 0.0) || !(status_interval_s >= 0.0)) {
    return absl::InvalidArgumentError("--duration and the status interval must be >= 0");
  }
  return absl::OkStatus();
}

absl::Status Bridge::Link::Rebuild(const client::ActorSkeleton& fresh,
                                   const BridgeOptions& options) {
  absl::StatusOr<HumanoidRig> made = HumanoidRig::Create(fresh.skeleton, CmuHumanoidMap());
  if (!made.ok()) {
    return absl::FailedPreconditionError(StrCat("actor '", actor, "': ", made.status().message()));
  }
  std::optional<VrchatWriter> vrchat_writer;
  if (!vrchat_to.empty()) {
    absl::StatusOr<VrchatWriter> w = VrchatWriter::Create(*made, options.vrchat_trackers);
    if (!w.ok()) {
      return absl::InvalidArgumentError(StrCat("actor '", actor, "': ", w.status().message()));
    }
    vrchat_writer = *std::move(w);
  }
  std::lock_guard lock(mu);
  skeleton = fresh;
  rig = *std::move(made);
  humanoid = rig->MakePose();
  vrchat = std::move(vrchat_writer);
  // The BVH stream keeps the hierarchy its clients were sent; a skeleton of another size stops
  // its lines (counted in skipped_skeleton) rather than corrupting them.
  if (!bvh_stream.empty() && !bvh) bvh.emplace(fresh.skeleton);
  skeleton_stale = false;
  return absl::OkStatus();
}

void Bridge::Link::OnPose(const client::Pose& pose) {
  std::lock_guard lock(mu);
  ++stats.poses_in;
  ++interval_in;
  if (min_interval_ns > 0) {
    const int64_t t =
        pose.times.capture_ns != 0 ? pose.times.capture_ns : pose.times.client_received_ns;
    // A little slack, so that a stream at exactly the limit is not thinned by clock jitter.
    if (last_emitted_ns != 0 && t - last_emitted_ns < min_interval_ns - min_interval_ns / 20) {
      ++stats.skipped_rate;
      return;
    }
    last_emitted_ns = t;
  }
  if (!rig || !rig->Solve(pose.global_joints, &humanoid)) {
    ++stats.skipped_skeleton;
    skeleton_stale = true;
    return;
  }
  if (!vmc.empty()) {
    const float t_s = static_cast<float>((pose.times.client_received_ns - start_unix_ns) * 1e-9);
    WriteVmcBundle(*rig, humanoid, t_s, &vmc_bundle);
    for (auto& to : vmc) {
      if (!to->Send(vmc_bundle.bytes())) ++stats.send_errors;
    }
  }
  if (vrchat) {
    vrchat->Write(humanoid);
    vrchat_datagrams.clear();
    for (const OscWriter& message : vrchat->messages()) vrchat_datagrams.push_back(message.bytes());
    for (auto& to : vrchat_to) {
      const uint64_t errors_before = to->counters().errors;
      to->SendBatch(vrchat_datagrams);
      stats.send_errors += to->counters().errors - errors_before;
    }
  }
  if (bvh) {
    if (pose.dof_values.size() == static_cast<size_t>(bvh->skeleton().num_dofs())) {
      bvh_line.clear();
      bvh->AppendFrame(pose.dof_values, &bvh_line);
      for (auto& server : bvh_stream) server->Broadcast(bvh_line);
    } else {
      ++stats.skipped_skeleton;
    }
  }
  ++stats.poses_out;
  ++interval_out;
  const double added_ms = (NowUnixNs() - pose.times.client_received_ns) * 1e-6;
  interval_latency_ms.push_back(added_ms);
  total_latency_ms.Add(added_ms);
}

absl::StatusOr<std::unique_ptr<Bridge>> Bridge::Start(const BridgeOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<Bridge> bridge(new Bridge());
  bridge->options_ = options;
  bridge->start_unix_ns_ = NowUnixNs();
  // The destinations first: a typo in a host fails before anything connects.
  for (const std::string& actor : options.actors) {
    auto link = std::make_unique<Link>();
    link->actor = actor;
    link->stats.actor = actor;
    link->start_unix_ns = bridge->start_unix_ns_;
    link->min_interval_ns =
        options.max_rate_hz > 0 ? static_cast<int64_t>(1e9 / options.max_rate_hz) : 0;
    link->interval_latency_ms.reserve(4096);
    auto mine = [&](const Destination& d) { return d.actor.empty() || d.actor == actor; };
    for (const Destination& d : options.vmc) {
      if (!mine(d)) continue;
      absl::StatusOr<std::unique_ptr<UdpSender>> s = UdpSender::Open(d.address);
      if (!s.ok()) return absl::Status(s.status().code(), StrCat("--vmc ", s.status().message()));
      link->vmc.push_back(*std::move(s));
    }
    for (const Destination& d : options.vrchat) {
      if (!mine(d)) continue;
      absl::StatusOr<std::unique_ptr<UdpSender>> s = UdpSender::Open(d.address);
      if (!s.ok()) {
        return absl::Status(s.status().code(), StrCat("--vrchat ", s.status().message()));
      }
      link->vrchat_to.push_back(*std::move(s));
    }
    bridge->links_.push_back(std::move(link));
  }
  absl::StatusOr<std::unique_ptr<client::Client>> connected =
      client::Client::Connect(options.client);
  if (!connected.ok()) {
    return absl::Status(connected.status().code(), StrCat("cannot reach ", options.client.server,
                                                          ": ", connected.status().message()));
  }
  bridge->client_ = *std::move(connected);
  const double frame_time_s = options.max_rate_hz > 0 ? 1.0 / options.max_rate_hz : 1.0 / 40;
  for (auto& link : bridge->links_) {
    const std::string& actor = link->actor;
    auto mine = [&](const Destination& d) { return d.actor.empty() || d.actor == actor; };
    // The skeleton (the actor may not exist yet: then the database's, which a new actor gets).
    // A server still loading its database answers UNAVAILABLE: wait for it.
    absl::StatusOr<client::ActorSkeleton> skeleton = bridge->client_->GetSkeleton(actor);
    const auto loading_deadline = std::chrono::steady_clock::now() + kDatabaseLoadTimeout;
    while (!skeleton.ok() && skeleton.status().code() == absl::StatusCode::kUnavailable &&
           std::chrono::steady_clock::now() < loading_deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      skeleton = bridge->client_->GetSkeleton(actor);
    }
    if (!skeleton.ok() && skeleton.status().code() == absl::StatusCode::kNotFound) {
      skeleton = bridge->client_->GetSkeleton("");
    }
    if (!skeleton.ok()) {
      return absl::Status(
          skeleton.status().code(),
          StrCat("actor '", actor, "': GetSkeleton: ", skeleton.status().message()));
    }
    const bool wants_bvh = std::any_of(options.bvh_stream.begin(), options.bvh_stream.end(), mine);
    if (wants_bvh) {
      BvhWriter writer(skeleton->skeleton);
      const std::string header = writer.hierarchy() + BvhWriter::MotionHeader(0, frame_time_s);
      for (const Destination& d : options.bvh_stream) {
        if (!mine(d)) continue;
        absl::StatusOr<std::unique_ptr<BvhStreamServer>> s =
            BvhStreamServer::Listen(d.address, header);
        if (!s.ok()) {
          return absl::Status(s.status().code(), StrCat("--bvh-stream ", s.status().message()));
        }
        link->bvh_stream.push_back(*std::move(s));
      }
    }
    if (absl::Status s = link->Rebuild(*skeleton, options); !s.ok()) return s;
  }
  for (auto& link : bridge->links_) {
    client::SubscribeOptions sub;
    sub.actor = link->actor;
    sub.global_transforms = true;
    sub.wait_for_actor = true;
    Link* raw = link.get();
    sub.on_disconnect = [raw](const absl::Status& status) {
      std::lock_guard lock(raw->mu);
      raw->stats.last_error = status.ToString();
    };
    absl::StatusOr<std::unique_ptr<client::Subscription>> s =
        bridge->client_->Subscribe(sub, [raw](const client::Pose& pose) { raw->OnPose(pose); });
    if (!s.ok()) {
      return absl::Status(s.status().code(),
                          StrCat("actor '", link->actor, "': subscribe: ", s.status().message()));
    }
    link->subscription = *std::move(s);
  }
  return bridge;
}

Bridge::~Bridge() { Stop(); }

void Bridge::Stop() {
  for (auto& link : links_) {
    if (link->subscription) link->subscription->Stop();
  }
}

std::string Bridge::StatusLine(double interval_s) {
  std::string line;
  for (auto& link : links_) {
    std::vector<double> latency;
    uint64_t in = 0, out = 0;
    ActorStats stats;
    client::SubscriptionStats sub;
    {
      std::lock_guard lock(link->mu);
      latency.swap(link->interval_latency_ms);
      link->interval_latency_ms.reserve(4096);
      in = std::exchange(link->interval_in, 0);
      out = std::exchange(link->interval_out, 0);
      stats = link->stats;
    }
    if (link->subscription) sub = link->subscription->stats();
    std::sort(latency.begin(), latency.end());
    uint64_t errors = stats.send_errors;
    int clients = 0;
    for (const auto& s : link->bvh_stream) clients += s->clients();
    if (!line.empty()) line += "\n";
    line += absl::StrFormat(
        "posecast-bridge: %s %s in %.0f/s out %.0f/s | added p50 %.3f ms p99 %.3f ms | "
        "skipped %llu (rate) %llu (skeleton) | errors %llu | reconnects %d",
        link->actor, sub.connected ? "connected" : "waiting", in / interval_s, out / interval_s,
        client::PercentileOfSorted(latency, 50), client::PercentileOfSorted(latency, 99),
        static_cast<unsigned long long>(stats.skipped_rate),
        static_cast<unsigned long long>(stats.skipped_skeleton),
        static_cast<unsigned long long>(errors), sub.reconnects);
    if (!link->bvh_stream.empty()) line += absl::StrFormat(" | bvh clients %d", clients);
    if (!sub.connected && !sub.last_error.ok()) {
      line += " | " + std::string(sub.last_error.message());
    }
  }
  return line;
}

void Bridge::Run(const std::atomic<bool>& stop, std::ostream& status) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const auto interval = std::chrono::duration<double>(
      options_.status_interval_s > 0 ? options_.status_interval_s : 1.0);
  Clock::time_point next = start + std::chrono::duration_cast<Clock::duration>(interval);
  while (!stop) {
    const Clock::time_point now = Clock::now();
    if (options_.duration_s > 0 &&
        now - start >= std::chrono::duration<double>(options_.duration_s)) {
      break;
    }
    // A skeleton that no longer matches the poses (the actor was calibrated since), or a
    // reconnect (the server may have restarted with another calibration): fetch it again.
    for (auto& link : links_) {
      const int reconnects = link->subscription ? link->subscription->stats().reconnects : 0;
      bool stale = false;
      {
        std::lock_guard lock(link->mu);
        stale = link->skeleton_stale || reconnects != link->reconnects_seen;
        link->reconnects_seen = reconnects;
      }
      if (!stale) continue;
      absl::StatusOr<client::ActorSkeleton> fresh = client_->GetSkeleton(link->actor);
      absl::Status rebuilt = fresh.ok() ? link->Rebuild(*fresh, options_) : fresh.status();
      if (!rebuilt.ok()) {
        std::lock_guard lock(link->mu);
        link->stats.last_error = rebuilt.ToString();
      }
    }
    if (now >= next) {
      if (options_.status_interval_s > 0) status << StatusLine(interval.count()) << std::endl;
      next += std::chrono::duration_cast<Clock::duration>(interval);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

std::vector<ActorStats> Bridge::actor_stats() const {
  std::vector<ActorStats> out;
  for (const auto& link : links_) {
    ActorStats s;
    {
      std::lock_guard lock(link->mu);
      s = link->stats;
      s.added = Figures(link->total_latency_ms);
    }
    if (link->subscription) {
      const client::SubscriptionStats sub = link->subscription->stats();
      s.reconnects = sub.reconnects;
      s.connected = sub.connected;
      if (!sub.last_error.ok() && s.last_error.empty()) s.last_error = sub.last_error.ToString();
    }
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<OutputStats> Bridge::output_stats() const {
  std::vector<OutputStats> out;
  for (const auto& link : links_) {
    std::lock_guard lock(link->mu);
    for (const auto& [kind, list] :
         {std::pair{"vmc", &link->vmc}, std::pair{"vrchat", &link->vrchat_to}}) {
      for (const auto& s : *list) {
        const SendCounters& c = s->counters();
        out.push_back({kind, link->actor, s->destination().ToString(), c.datagrams, c.bytes,
                       c.errors, 0, c.last_error});
      }
    }
    for (const auto& s : link->bvh_stream) {
      out.push_back({"bvh-stream", link->actor, StrCat(":", s->port()), s->lines_sent(), 0,
                     s->lines_missed(), s->clients(), ""});
    }
  }
  return out;
}

std::vector<int> Bridge::bvh_stream_ports() const {
  std::vector<int> ports;
  for (const auto& link : links_) {
    for (const auto& s : link->bvh_stream) ports.push_back(s->port());
  }
  return ports;
}

std::string Bridge::StatsJson() const {
  nlohmann::ordered_json j;
  j["server"] = options_.client.server;
  j["actors"] = nlohmann::ordered_json::array();
  for (const ActorStats& s : actor_stats()) {
    j["actors"].push_back({{"actor", s.actor},
                           {"poses_in", s.poses_in},
                           {"poses_out", s.poses_out},
                           {"skipped_rate", s.skipped_rate},
                           {"skipped_skeleton", s.skipped_skeleton},
                           {"send_errors", s.send_errors},
                           {"reconnects", s.reconnects},
                           {"connected", s.connected},
                           {"last_error", s.last_error},
                           {"added_latency_ms",
                            {{"count", s.added.count},
                             {"p50", s.added.p50_ms},
                             {"p99", s.added.p99_ms},
                             {"max", s.added.max_ms}}}});
  }
  j["outputs"] = nlohmann::ordered_json::array();
  for (const OutputStats& o : output_stats()) {
    nlohmann::ordered_json e = {{"kind", o.kind},      {"actor", o.actor}, {"address", o.address},
                                {"sent", o.datagrams}, {"bytes", o.bytes}, {"errors", o.errors}};
    if (o.kind == "bvh-stream") e["clients"] = o.clients;
    if (!o.last_error.empty()) e["last_error"] = o.last_error;
    j["outputs"].push_back(std::move(e));
  }
  return j.dump(2) + "\n";
}

}  // namespace posecast::bridge
