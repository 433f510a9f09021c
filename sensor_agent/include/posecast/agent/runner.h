// The agent's main loop, independent of the transport: read frames from a source, record what
// was read (--record), apply the boresight, hand frames to a sink (the gRPC uplink), print the
// counters periodically, stop on --duration / --frames / end of source / a stop request
// (SIGINT, SIGTERM) / a fatal sink error. gRPC-free; the uplink implements FrameSink.
#ifndef POSECAST_AGENT_RUNNER_H_
#define POSECAST_AGENT_RUNNER_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include "absl/status/status.h"
#include "posecast/agent/boresight.h"
#include "posecast/agent/source.h"
#include "posecast/core/recording.h"

namespace posecast::agent {

// What the uplink did, for the periodic line, the exit summary and --stats-json.
struct UplinkCounters {
  uint64_t submitted = 0;  // frames handed to the uplink
  uint64_t sent = 0;       // written to a Publish stream
  uint64_t acked = 0;
  uint64_t accepted = 0;
  uint64_t rejected = 0;
  std::map<std::string, uint64_t> rejects_by_reason;  // e.g. "NON_UNIT_QUATERNION" → 3
  std::string last_reject;                            // the server's message for the latest reject
  uint64_t dropped_disconnected = 0;  // discarded from the full buffer while disconnected
  uint64_t dropped_connected = 0;     // discarded while connected (the link was slower)
  uint64_t lost_in_flight = 0;        // written on a stream that broke before their ack came
  uint64_t buffered = 0;              // in the buffer now
  uint64_t unsent_at_exit = 0;        // still buffered when the agent stopped disconnected
  uint64_t streams = 0;               // Publish streams opened
  uint64_t reconnects = 0;            // streams opened after the first
  uint64_t connect_attempts = 0;
  bool connected = false;
  double disconnected_s = 0.0;  // sum of outages (see last_outage_s)
  double last_outage_s = 0.0;   // latest stream break → the first accepted ack after it
  std::string last_error;       // why the latest stream ended
};

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  // Queues a frame for sending; never blocks.
  virtual void Submit(const TrackedFrame& frame) = 0;
  // For sources that are not live (a replay as fast as possible): waits up to `timeout` while
  // the buffer is full (connected or not: the replay waits for the server instead of dropping),
  // so nothing is dropped for speed. True when there is room or the sink gave up.
  virtual bool WaitForRoom(std::chrono::milliseconds timeout) { return true; }
  virtual UplinkCounters counters() const = 0;
  // Non-OK once the sink gave up for good (e.g. the server refused the token).
  virtual absl::Status fatal_error() const = 0;
  // Sends what is buffered while connected, waits up to `grace` for the acks, closes.
  virtual void Shutdown(std::chrono::milliseconds grace) = 0;
};

struct RunControl {
  std::atomic<bool> stop{false};    // set by SIGINT / SIGTERM
  std::atomic<bool> rezero{false};  // set by SIGUSR1: boresight on the next usable frame
};

struct RunOptions {
  double duration_s = 0.0;        // 0: no limit
  uint64_t max_frames = 0;        // 0: no limit
  double stats_interval_s = 5.0;  // 0: no periodic line
  bool zero_at_start = false;     // boresight on the first usable frame
  bool wait_for_room = false;     // the source is not live: see FrameSink::WaitForRoom
  BoresightOptions boresight;
  std::chrono::milliseconds shutdown_grace{3000};
  std::function<void(const std::string&)> log;  // periodic lines and notices (stderr)
};

struct RunReport {
  absl::Status status;      // OK unless the source or the sink failed
  std::string stop_reason;  // "duration", "frames", "end of source", "signal", "error"
  uint64_t frames_read = 0;
  uint64_t frames_recorded = 0;
  uint64_t boresight_captures = 0;
  double elapsed_s = 0.0;
  double cpu_user_s = 0.0;  // getrusage of the whole process
  double cpu_system_s = 0.0;
  std::string source;
  SourceCounters source_counters;
  UplinkCounters uplink;
};

// `recorder` (may be null) receives decoded frames when it is a frame recording; a raw
// recording is fed by the source through RecorderTap instead.
RunReport RunAgent(FrameSource& source, FrameSink& sink, RecordingWriter* recorder,
                   const RunOptions& options, RunControl& control);

// One line: frames, rates, acks, rejects, drops, reconnects.
std::string FormatStatsLine(const RunReport& report);
// The --stats-json document (docs/agent.md lists the fields).
std::string StatsJson(const RunReport& report);

// Feeds a source's raw reads into a raw recording (times relative to the recording's start).
class RecorderTap : public RawTap {
 public:
  RecorderTap(RecordingWriter* writer, int64_t start_unix_ns)
      : writer_(writer), start_unix_ns_(start_unix_ns) {}
  // A write error is kept by the writer and returned by its Close().
  void OnBytes(int64_t arrival_unix_ns, std::span<const uint8_t> bytes) override;

 private:
  RecordingWriter* writer_;
  int64_t start_unix_ns_;
};

int64_t UnixNowNs();
// std::chrono::steady_clock in nanoseconds (device clocks are mapped onto it).
int64_t SteadyNowNs();

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_RUNNER_H_
