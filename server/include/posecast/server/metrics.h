// The service's counters, gauges and latency histograms (docs/metrics.md), lock-free to update
// from reactors and workers, rendered in the Prometheus text exposition format (version 0.0.4).
// All latencies are in seconds; every metric name starts with "posecast_".
#ifndef POSECAST_SERVER_METRICS_H_
#define POSECAST_SERVER_METRICS_H_

#include <array>
#include <atomic>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace posecast::server {

class Counter {
 public:
  void Add(uint64_t n = 1) { value_.fetch_add(n, std::memory_order_relaxed); }
  uint64_t value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<uint64_t> value_{0};
};

class Gauge {
 public:
  void Add(int64_t n) { value_.fetch_add(n, std::memory_order_relaxed); }
  void Set(int64_t n) { value_.store(n, std::memory_order_relaxed); }
  int64_t value() const { return value_.load(std::memory_order_relaxed); }

 private:
  std::atomic<int64_t> value_{0};
};

// Fixed upper bounds (seconds) shared by every latency histogram: 25 µs … 2.5 s.
std::span<const double> LatencyBucketBounds();

class Histogram {
 public:
  static constexpr int kMaxBuckets = 24;
  struct Snapshot {
    std::array<uint64_t, kMaxBuckets + 1> counts{};  // per bucket (not cumulative); last = +Inf
    uint64_t count = 0;
    double sum_s = 0.0;
    Snapshot Minus(const Snapshot& earlier) const;
    // Linear interpolation inside the bucket holding quantile q; 0 when empty. The +Inf bucket
    // reports the largest finite bound.
    double Quantile(double q) const;
    // Upper bound of the highest non-empty bucket (largest finite bound for +Inf); 0 when empty.
    double MaxBound() const;
    double Mean() const { return count == 0 ? 0.0 : sum_s / static_cast<double>(count); }
  };

  // Negative values (clock steps between machines) count as 0.
  void Observe(double seconds);
  Snapshot Take() const;

 private:
  std::array<std::atomic<uint64_t>, kMaxBuckets + 1> counts_{};
  std::atomic<uint64_t> sum_ns_{0};
};

// Why a frame or a call was refused; the label value of posecast_rejects_total{reason}.
enum class RejectKind : int {
  kNonFinite = 0,
  kWrongSiteCount,
  kNonUnitQuaternion,
  kStaleSequence,
  kDuplicateSequence,
  kUnknownActor,
  kInvalidActorName,
  kTooManyActors,
  kNotReady,
  kOversized,         // call ends RESOURCE_EXHAUSTED
  kUnauthenticated,   // call ends UNAUTHENTICATED
  kPermissionDenied,  // call ends PERMISSION_DENIED
  kCount
};
std::string_view RejectKindName(RejectKind kind);  // "non_finite", ...

enum class Stage : int { kIngest = 0, kQueueWait, kSolve, kFanout, kEndToEnd, kCount };
std::string_view StageName(Stage stage);  // "ingest", "queue_wait", "solve", "fanout", "end_to_end"

// Counter and histogram values at one instant, for the interval figures of WatchStats.
struct StatsSnapshot {
  int64_t time_ns = 0;
  uint64_t frames_in = 0;
  uint64_t frames_out = 0;
  std::array<Histogram::Snapshot, static_cast<int>(Stage::kCount)> stages;
};

struct ServiceMetrics {
  Counter frames_in;                   // accepted sensor frames
  Counter frames_solved;               // poses synthesised
  Counter frames_out;                  // pose frames written to subscribers
  Counter frames_dropped;              // superseded in a full actor input queue (newest wins)
  Counter frames_missed;               // discarded from subscriber queues (slow subscriber)
  Counter solve_failures;              // synthesiser could not be created or rejected the input
  Counter calibrations_restored;       // actors given their saved calibration at start-up
  Counter calibration_state_errors;    // calibration files not restored or not saved
  Counter token_reloads;               // --tokens file reloaded (SIGHUP)
  Counter token_reload_failures;       // a reload refused (the previous tokens stay in force)
  Counter take_poses_written;          // poses written into takes (--takes-dir)
  Counter take_poses_dropped;          // poses a take's writer fell too far behind to keep
  Counter take_write_errors;           // takes cut short by a failed write (disk full?)
  Counter take_sensor_frames_written;  // accepted sensor frames written into takes' sensors.pcrec
  Counter take_sensor_frames_dropped;  // ... lost: the writer fell behind or a write failed
  std::array<Counter, static_cast<int>(RejectKind::kCount)> rejects;
  Gauge actors;
  Gauge max_actors;  // --max-actors: beyond it new actors are refused (TOO_MANY_ACTORS)
  Gauge subscribers;
  Gauge publishers;
  Gauge ready;  // 1 once the database and the synthesis model are loaded
  Gauge workers;
  Gauge tokens_stale;     // 1 after a failed reload, until one succeeds
  Gauge takes_recording;  // takes being recorded now
  std::array<Histogram, static_cast<int>(Stage::kCount)> stages;

  Counter& reject(RejectKind k) { return rejects[static_cast<int>(k)]; }
  Histogram& stage(Stage s) { return stages[static_cast<int>(s)]; }
  uint64_t frame_rejects() const;  // sum of the per-frame reasons (not the call statuses)
  // frames in/out and every stage histogram now, stamped `time_ns`.
  StatsSnapshot Snapshot(int64_t time_ns) const;

  std::string RenderPrometheus() const;
};

// One actor's figures for the per-actor series (posecast_actor_*{actor="…"}). The registry holds
// at most --max-actors actors (a deleted one's series go with it), so these series are bounded
// by 5 × --max-actors.
struct ActorMetricsSample {
  std::string_view name;
  uint64_t frames_in = 0;        // accepted frames
  uint64_t frames_rejected = 0;  // frames refused in the ack (any reason) once the actor exists
  uint64_t frames_solved = 0;    // poses synthesised
  int64_t publishers = 0;        // open Publish streams that published to it
  int64_t subscribers = 0;       // open Subscribe streams
};

// Appends the per-actor families (HELP/TYPE lines even when there is no actor yet).
void AppendActorMetrics(std::span<const ActorMetricsSample> actors, std::string* out);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_METRICS_H_
