// Replaying the agent's own recordings (recording.h), at the recorded pace (--realtime) or as
// fast as the consumer takes them. Recorded times are shifted to the replay's start: a frame
// captured d ns after the recording started is stamped replay_start + d, so the server sees a
// live-looking stream. Frame recordings replay as a FrameSource; raw-byte recordings are paced
// chunk by chunk (ReplayChunks), each chunk exactly as it arrived, and decoded by the source the
// bytes came from (IS-900: is900_source.h).
#ifndef POSECAST_AGENT_REPLAY_H_
#define POSECAST_AGENT_REPLAY_H_

#include <chrono>
#include <memory>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"
#include "posecast/core/recording.h"

namespace posecast::agent {

// Pacing shared by both replays: item i with recorded time t_i (ns since the recording's start)
// is due at replay_start + (t_i − t_0).
class ReplayClock {
 public:
  explicit ReplayClock(bool realtime);
  // Waits until `t_ns` is due. False (after sleeping `timeout`) when it is due later than that.
  bool WaitUntilDue(int64_t t_ns, std::chrono::milliseconds timeout);
  // The replay-time Unix stamp of recorded time t_ns.
  int64_t UnixNs(int64_t t_ns);
  bool realtime() const { return realtime_; }

 private:
  void Start(int64_t t_ns);
  bool realtime_;
  bool started_ = false;
  int64_t t0_ns_ = 0;
  int64_t start_unix_ns_ = 0;
  std::chrono::steady_clock::time_point start_steady_;
};

class ReplayFrameSource : public FrameSource {
 public:
  // Fails unless the recording holds frames.
  static absl::StatusOr<std::unique_ptr<ReplayFrameSource>> Create(Recording recording,
                                                                   bool realtime);
  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override;
  SourceCounters counters() const override { return {{"replayed_frames", next_}}; }

 private:
  ReplayFrameSource(Recording recording, bool realtime)
      : recording_(std::move(recording)), clock_(realtime) {}
  Recording recording_;
  ReplayClock clock_;
  size_t next_ = 0;
};

// The chunks of a raw-byte recording, one per call, paced like the original reads.
class ReplayChunks {
 public:
  // `recording` must hold raw bytes and outlive this object.
  ReplayChunks(const Recording* recording, bool realtime);
  // kFrame: *bytes is the next chunk and *arrival_unix_ns its replay-time arrival stamp.
  ReadResult Next(std::chrono::milliseconds timeout, std::string_view* bytes,
                  int64_t* arrival_unix_ns);
  size_t delivered() const { return next_; }

 private:
  const Recording* recording_;
  ReplayClock clock_;
  size_t next_ = 0;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_REPLAY_H_
