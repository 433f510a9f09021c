#include "posecast/server/metrics.h"

#include <algorithm>
#include <cmath>

#include "posecast/core/str_cat.h"

namespace posecast::server {
namespace {

constexpr std::array<double, 18> kBounds = {25e-6, 50e-6,  100e-6, 250e-6, 500e-6, 750e-6,
                                            1e-3,  1.5e-3, 2e-3,   3e-3,   5e-3,   7.5e-3,
                                            10e-3, 20e-3,  50e-3,  100e-3, 500e-3, 2.5};
static_assert(kBounds.size() <= Histogram::kMaxBuckets);
constexpr int kNumBounds = static_cast<int>(kBounds.size());

std::string FormatDouble(double v) {
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

void Header(std::string* out, std::string_view name, std::string_view type, std::string_view help) {
  StrAppend(out, "# HELP ", name, " ", help, "\n# TYPE ", name, " ", type, "\n");
}

void Scalar(std::string* out, std::string_view name, std::string_view type, std::string_view help,
            double value) {
  Header(out, name, type, help);
  StrAppend(out, name, " ", FormatDouble(value), "\n");
}

}  // namespace

std::span<const double> LatencyBucketBounds() { return kBounds; }

void Histogram::Observe(double seconds) {
  if (!(seconds > 0.0)) seconds = 0.0;  // also maps NaN to 0
  int bucket =
      static_cast<int>(std::lower_bound(kBounds.begin(), kBounds.end(), seconds) - kBounds.begin());
  counts_[bucket].fetch_add(1, std::memory_order_relaxed);
  sum_ns_.fetch_add(static_cast<uint64_t>(std::min(seconds, 1e6) * 1e9), std::memory_order_relaxed);
}

Histogram::Snapshot Histogram::Take() const {
  Snapshot s;
  for (int i = 0; i <= kNumBounds; ++i) {
    s.counts[i] = counts_[i].load(std::memory_order_relaxed);
    s.count += s.counts[i];
  }
  s.sum_s = static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) * 1e-9;
  return s;
}

Histogram::Snapshot Histogram::Snapshot::Minus(const Snapshot& earlier) const {
  Snapshot d;
  for (int i = 0; i <= kNumBounds; ++i) {
    d.counts[i] = counts[i] >= earlier.counts[i] ? counts[i] - earlier.counts[i] : 0;
    d.count += d.counts[i];
  }
  d.sum_s = std::max(0.0, sum_s - earlier.sum_s);
  return d;
}

double Histogram::Snapshot::Quantile(double q) const {
  if (count == 0) return 0.0;
  double rank = std::clamp(q, 0.0, 1.0) * static_cast<double>(count);
  uint64_t seen = 0;
  for (int i = 0; i <= kNumBounds; ++i) {
    if (counts[i] == 0) continue;
    if (static_cast<double>(seen + counts[i]) >= rank) {
      if (i == kNumBounds) return kBounds.back();
      double lo = i == 0 ? 0.0 : kBounds[i - 1];
      double hi = kBounds[i];
      double frac = (rank - static_cast<double>(seen)) / static_cast<double>(counts[i]);
      return lo + std::clamp(frac, 0.0, 1.0) * (hi - lo);
    }
    seen += counts[i];
  }
  return kBounds.back();
}

double Histogram::Snapshot::MaxBound() const {
  for (int i = kNumBounds; i >= 0; --i) {
    if (counts[i] != 0) return i == kNumBounds ? kBounds.back() : kBounds[i];
  }
  return 0.0;
}

std::string_view RejectKindName(RejectKind kind) {
  switch (kind) {
    case RejectKind::kNonFinite:
      return "non_finite";
    case RejectKind::kWrongSiteCount:
      return "wrong_site_count";
    case RejectKind::kNonUnitQuaternion:
      return "non_unit_quaternion";
    case RejectKind::kStaleSequence:
      return "stale_sequence";
    case RejectKind::kDuplicateSequence:
      return "duplicate_sequence";
    case RejectKind::kUnknownActor:
      return "unknown_actor";
    case RejectKind::kInvalidActorName:
      return "invalid_actor_name";
    case RejectKind::kTooManyActors:
      return "too_many_actors";
    case RejectKind::kNotReady:
      return "not_ready";
    case RejectKind::kOversized:
      return "oversized";
    case RejectKind::kUnauthenticated:
      return "unauthenticated";
    case RejectKind::kPermissionDenied:
      return "permission_denied";
    case RejectKind::kCount:
      break;
  }
  return "unknown";
}

std::string_view StageName(Stage stage) {
  switch (stage) {
    case Stage::kIngest:
      return "ingest";
    case Stage::kQueueWait:
      return "queue_wait";
    case Stage::kSolve:
      return "solve";
    case Stage::kFanout:
      return "fanout";
    case Stage::kEndToEnd:
      return "end_to_end";
    case Stage::kCount:
      break;
  }
  return "unknown";
}

uint64_t ServiceMetrics::frame_rejects() const {
  uint64_t total = 0;
  for (int k = 0; k <= static_cast<int>(RejectKind::kNotReady); ++k) total += rejects[k].value();
  return total;
}

StatsSnapshot ServiceMetrics::Snapshot(int64_t time_ns) const {
  StatsSnapshot s;
  s.time_ns = time_ns;
  s.frames_in = frames_in.value();
  s.frames_out = frames_out.value();
  for (int i = 0; i < static_cast<int>(Stage::kCount); ++i) s.stages[i] = stages[i].Take();
  return s;
}

std::string ServiceMetrics::RenderPrometheus() const {
  std::string out;
  out.reserve(8192);
  Scalar(&out, "posecast_frames_in_total", "counter", "Sensor frames accepted.",
         static_cast<double>(frames_in.value()));
  Scalar(&out, "posecast_frames_solved_total", "counter", "Poses synthesised.",
         static_cast<double>(frames_solved.value()));
  Scalar(&out, "posecast_frames_out_total", "counter", "Pose frames written to subscribers.",
         static_cast<double>(frames_out.value()));
  Scalar(&out, "posecast_frames_dropped_total", "counter",
         "Sensor frames superseded in a full actor input queue before synthesis (newest wins).",
         static_cast<double>(frames_dropped.value()));
  Scalar(&out, "posecast_frames_missed_total", "counter",
         "Pose frames discarded from slow subscribers' queues.",
         static_cast<double>(frames_missed.value()));
  Scalar(&out, "posecast_solve_failures_total", "counter",
         "Frames the synthesiser could not process.", static_cast<double>(solve_failures.value()));
  Scalar(&out, "posecast_calibrations_restored_total", "counter",
         "Actors given their saved calibration from the state directory at start-up.",
         static_cast<double>(calibrations_restored.value()));
  Scalar(&out, "posecast_calibration_state_errors_total", "counter",
         "Calibration files of the state directory that could not be restored, saved or removed.",
         static_cast<double>(calibration_state_errors.value()));
  Scalar(&out, "posecast_take_poses_written_total", "counter",
         "Poses written into takes (--takes-dir).",
         static_cast<double>(take_poses_written.value()));
  Scalar(&out, "posecast_take_poses_dropped_total", "counter",
         "Poses lost from takes because their writer fell too far behind (the disk is slow).",
         static_cast<double>(take_poses_dropped.value()));
  Scalar(&out, "posecast_take_sensor_frames_written_total", "counter",
         "Sensor frames written into takes (their sensors.pcrec).",
         static_cast<double>(take_sensor_frames_written.value()));
  Scalar(&out, "posecast_take_sensor_frames_dropped_total", "counter",
         "Sensor frames lost from takes (the writer fell too far behind, or a write failed).",
         static_cast<double>(take_sensor_frames_dropped.value()));
  Scalar(&out, "posecast_take_write_errors_total", "counter",
         "Takes cut short by a failed write (the disk under --takes-dir is full or failing).",
         static_cast<double>(take_write_errors.value()));
  Scalar(&out, "posecast_takes_recording", "gauge", "Takes being recorded.",
         static_cast<double>(takes_recording.value()));
  Header(
      &out, "posecast_token_reloads_total", "counter",
      "Reloads of the --tokens file (SIGHUP) by result; a failed one keeps the previous tokens.");
  StrAppend(&out, "posecast_token_reloads_total{result=\"ok\"} ", token_reloads.value(), "\n");
  StrAppend(&out, "posecast_token_reloads_total{result=\"error\"} ", token_reload_failures.value(),
            "\n");
  Header(&out, "posecast_rejects_total", "counter",
         "Frames rejected in the ack and calls refused with a status, by reason.");
  for (int k = 0; k < static_cast<int>(RejectKind::kCount); ++k) {
    StrAppend(&out, "posecast_rejects_total{reason=\"", RejectKindName(static_cast<RejectKind>(k)),
              "\"} ", rejects[k].value(), "\n");
  }
  Scalar(&out, "posecast_tokens_stale", "gauge",
         "1 when the last reload of the --tokens file failed: the tokens in force are older than "
         "the file.",
         static_cast<double>(tokens_stale.value()));
  Scalar(&out, "posecast_actors", "gauge", "Actors in the registry.",
         static_cast<double>(actors.value()));
  Scalar(&out, "posecast_max_actors", "gauge",
         "The --max-actors limit: beyond it new actors are refused (TOO_MANY_ACTORS).",
         static_cast<double>(max_actors.value()));
  Scalar(&out, "posecast_subscribers", "gauge", "Open Subscribe streams.",
         static_cast<double>(subscribers.value()));
  Scalar(&out, "posecast_publishers", "gauge", "Open Publish streams.",
         static_cast<double>(publishers.value()));
  Scalar(&out, "posecast_ready", "gauge", "1 once the database and synthesis model are loaded.",
         static_cast<double>(ready.value()));
  Scalar(&out, "posecast_workers", "gauge", "Synthesis worker threads.",
         static_cast<double>(workers.value()));

  static constexpr std::array<std::string_view, static_cast<int>(Stage::kCount)> kHelp = {
      "Validation and hand-off of a sensor frame to its actor's input queue.",
      "Time a frame waited in its actor's input queue for a synthesis worker.",
      "Synthesis of one pose (KNN, local model, solve, pose frame assembly).",
      "From a solved pose to the start of its write to one subscriber.",
      "From capture (agent clock) to the start of the write to one subscriber."};
  for (int s = 0; s < static_cast<int>(Stage::kCount); ++s) {
    std::string name = StrCat("posecast_", StageName(static_cast<Stage>(s)), "_seconds");
    Header(&out, name, "histogram", kHelp[s]);
    Histogram::Snapshot snap = stages[s].Take();
    uint64_t cumulative = 0;
    for (int b = 0; b < kNumBounds; ++b) {
      cumulative += snap.counts[b];
      StrAppend(&out, name, "_bucket{le=\"", FormatDouble(kBounds[b]), "\"} ", cumulative, "\n");
    }
    cumulative += snap.counts[kNumBounds];
    StrAppend(&out, name, "_bucket{le=\"+Inf\"} ", cumulative, "\n");
    StrAppend(&out, name, "_sum ", FormatDouble(snap.sum_s), "\n");
    StrAppend(&out, name, "_count ", cumulative, "\n");
  }
  return out;
}

void AppendActorMetrics(std::span<const ActorMetricsSample> actors, std::string* out) {
  struct Family {
    std::string_view name;
    std::string_view type;
    std::string_view help;
    double (*value)(const ActorMetricsSample&);
  };
  static constexpr Family kFamilies[] = {
      {"posecast_actor_frames_in_total", "counter", "Sensor frames accepted, per actor.",
       [](const ActorMetricsSample& a) { return static_cast<double>(a.frames_in); }},
      {"posecast_actor_frames_rejected_total", "counter",
       "Sensor frames rejected in the ack, per actor (frames naming an unknown actor are not "
       "attributed).",
       [](const ActorMetricsSample& a) { return static_cast<double>(a.frames_rejected); }},
      {"posecast_actor_poses_total", "counter", "Poses synthesised, per actor.",
       [](const ActorMetricsSample& a) { return static_cast<double>(a.frames_solved); }},
      {"posecast_actor_publishers", "gauge", "Open Publish streams publishing to the actor.",
       [](const ActorMetricsSample& a) { return static_cast<double>(a.publishers); }},
      {"posecast_actor_subscribers", "gauge", "Open Subscribe streams on the actor.",
       [](const ActorMetricsSample& a) { return static_cast<double>(a.subscribers); }},
  };
  for (const Family& family : kFamilies) {
    Header(out, family.name, family.type, family.help);
    for (const ActorMetricsSample& actor : actors) {
      // Actor names are [A-Za-z0-9_.-] (IsValidActorName), so the label needs no escaping.
      StrAppend(out, family.name, "{actor=\"", actor.name, "\"} ",
                FormatDouble(family.value(actor)), "\n");
    }
  }
}

}  // namespace posecast::server
