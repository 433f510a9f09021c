// One interface for every tracker source (IS-900 serial/TCP, HID, replay, simulate): each
// produces timestamped six-site frames (frame.h) in the server frame. Sources that read a byte
// stream can also hand every chunk they read, with its arrival time, to a RawTap (--record).
#ifndef POSECAST_AGENT_SOURCE_H_
#define POSECAST_AGENT_SOURCE_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <span>
#include <string>

#include "absl/status/statusor.h"
#include "posecast/core/tracked_frame.h"

namespace posecast::agent {

enum class ReadResult {
  kFrame,    // *frame was filled
  kTimeout,  // nothing within the timeout (call again)
  kEnd,      // the source has no more frames (end of a replay, a simulation without --loop)
};

// Receives the raw bytes a byte-stream source read. Called on the source's reading thread.
class RawTap {
 public:
  virtual ~RawTap() = default;
  virtual void OnBytes(int64_t arrival_unix_ns, std::span<const uint8_t> bytes) = 0;
};

// Source-specific counters, reported with the agent's own (e.g. "records", "resyncs",
// "silent_stations"); names are snake_case.
using SourceCounters = std::map<std::string, uint64_t>;

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Waits up to `timeout` for the next frame. Errors are fatal for the source (the device
  // vanished, a recording is corrupt); a source that can recover by itself does so internally.
  virtual absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout,
                                          TrackedFrame* frame) = 0;
  // One line for logs, e.g. "simulate walk (procedural default) at 40 Hz".
  virtual std::string Describe() const = 0;
  virtual SourceCounters counters() const { return {}; }
  // Byte-stream sources (true) call the tap given to SetRawTap for every read from then on;
  // for the others the agent records decoded frames.
  virtual bool supports_raw_tap() const { return false; }
  virtual void SetRawTap(RawTap* tap) {}
  // Metadata a raw recording needs to be decoded again (e.g. the IS-900 output list and units).
  virtual std::map<std::string, std::string> RecordingMetadata() const { return {}; }
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_SOURCE_H_
