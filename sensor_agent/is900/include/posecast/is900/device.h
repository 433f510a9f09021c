// Is900Device: the IS-900 driver over a Link. Open() runs the setup sequence (each step with a
// timeout; a failure names the step), then ReadCycle() streams decoded records grouped into
// per-cycle frames of the enabled stations, with a watchdog for silent stations and a
// TrackerClock mapping tracker time to host time.
//
// Setup sequence (every command ends with CR LF; `W` and ^K are never sent):
//    1 c                stop continuous output, then discard input until the line is quiet
//    2 S                read the status record (proves a tracker answers)
//    3 l<n>,1 / l<n>,0  enable the configured stations (and disable the others, optional)
//    4 l*               verify the station states
//    5 O<n>,<list>      output list of each enabled station (2,11,21,40,1 by default)
//    6 u / U            centimetres / inches
//    7 f / F            binary / ASCII
//    8 MT               millisecond timestamps
//    9 MZ               zero the tracker clock
//   10 S                verify format and units in the status flags
//   11 P                poll one record set: it must decode with the configured lists
//   12 C                continuous output
//
// Cycle grouping: the tracker sends the enabled stations of a cycle in ascending order. A frame
// is complete when every enabled, non-silent station has reported, or when the next cycle
// begins: a station reports a second time, a record's timestamp differs from the frame's by more
// than `same_cycle_time_s`, or (records without timestamps) the station number does not
// increase. A frame therefore never mixes two cycles; a stall of the whole tracker longer than
// the silence timeout can split one cycle into two frames. A station is silent when its last record
// is `silence_timeout` older than the newest record of any station (while data flows), or than now
// (when the link is idle); it stays in frames with fresh = false and silent = true. Judging
// against the newest arrival keeps a reader that fell behind (a burst of buffered cycles) from
// declaring live stations silent.
//
// Times: host times are nanoseconds of std::chrono::steady_clock (or the injected clock).
#ifndef POSECAST_IS900_DEVICE_H_
#define POSECAST_IS900_DEVICE_H_

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "posecast/is900/clock.h"
#include "posecast/is900/decoder.h"
#include "posecast/is900/link.h"
#include "posecast/is900/protocol.h"
#include "posecast/is900/status_record.h"

namespace posecast::is900 {

struct DeviceOptions {
  std::vector<int> stations = {1, 2, 3, 4, 5, 6};
  OutputList output_list = OutputList::Recommended();
  Format format = Format::kBinary;
  Units units = Units::kCentimetres;
  bool disable_other_stations = true;
  absl::Duration reply_timeout = absl::Seconds(1);        // each setup reply
  absl::Duration quiet_period = absl::Milliseconds(100);  // after `c`, input must pause this long
  absl::Duration drain_limit = absl::Seconds(2);          // … within this time
  absl::Duration silence_timeout = absl::Milliseconds(250);
  int min_tracking_status = 1;
  // Records whose timestamps differ by at most this belong to the same cycle (assumption: the
  // stations of a cycle share, or nearly share, a timestamp; cycles are ≥ 5 ms apart).
  double same_cycle_time_s = 0.002;
  TrackerClockOptions clock;
  // Fails naming the field: no or invalid/duplicate stations, empty list, list without
  // position or orientation, non-positive timeouts, clock options.
  absl::Status Validate() const;
};

struct StationState {
  bool enabled = false;
  bool fresh = false;   // a record of this station arrived in this frame
  bool silent = false;  // no record for silence_timeout
  bool ever_seen = false;
  StationRecord record;    // the latest record (from an earlier frame when !fresh)
  int64_t arrival_ns = 0;  // host time the latest record was read
};

struct CycleFrame {
  uint64_t sequence = 0;        // 0, 1, 2, … per emitted frame
  int64_t capture_ns = 0;       // host time of the cycle: TrackerClock(tracker time), else arrival
  int64_t arrival_ns = 0;       // host time the last record of the frame was read
  double tracker_time_s = 0.0;  // tracker time of the frame's first record with a timestamp
  bool has_tracker_time = false;
  int fresh_stations = 0;
  int silent_stations = 0;
  std::array<StationState, kMaxStations> stations{};  // index = station − 1
};

struct SetupReport {
  StatusRecord initial_status;        // step 2
  StatusRecord final_status;          // step 10
  uint64_t drained_bytes = 0;         // discarded after `c`
  std::vector<int> polled_stations;   // stations that answered `P`
  std::vector<int> missing_stations;  // enabled stations that did not answer `P`
  std::vector<std::string> commands;  // everything sent, in order (without CR LF)
};

struct DeviceStats {
  uint64_t frames = 0;
  uint64_t frames_dropped = 0;  // completed frames overwritten before ReadCycle took them
  uint64_t bytes_read = 0;
};

class Is900Device {
 public:
  using HostClock = std::function<int64_t()>;  // nanoseconds, monotonic

  // Runs the setup sequence over `link`. Fails naming the step number, command and what was
  // missing (e.g. "IS-900 setup step 2 (S, read status) on memory link (a): no status record
  // within 1s (0 bytes received)").
  static absl::StatusOr<std::unique_ptr<Is900Device>> Open(std::unique_ptr<Link> link,
                                                           const DeviceOptions& options,
                                                           HostClock host_clock = nullptr);

  // Waits up to `timeout` for the next complete cycle and fills *frame. DeadlineExceeded when
  // no frame completed in time (naming how long the link was silent); Unavailable when the link
  // failed. Allocation-free.
  absl::Status ReadCycle(absl::Duration timeout, CycleFrame* frame);

  // Sends `c` (stop continuous output).
  absl::Status Stop();

  const SetupReport& setup_report() const { return report_; }
  const DecoderStats& decoder_stats() const { return decoder_.stats(); }
  const DeviceStats& stats() const { return stats_; }
  const TrackerClock& clock() const { return clock_; }
  const DeviceOptions& options() const { return options_; }
  Link* link() { return link_.get(); }

 private:
  Is900Device(std::unique_ptr<Link> link, const DeviceOptions& options, Decoder decoder,
              HostClock host_clock);
  absl::Status Setup();
  absl::Status Send(std::string_view command);
  void OnRecord(const StationRecord& record, int64_t arrival_ns);
  void CompletePending(int64_t now_ns);
  // Marks stations silent relative to `reference_ns` (newest arrival, or now when idle).
  void UpdateWatchdog(int64_t reference_ns);
  bool PendingComplete() const;

  std::unique_ptr<Link> link_;
  DeviceOptions options_;
  Decoder decoder_;
  HostClock host_clock_;
  TrackerClock clock_;
  SetupReport report_;
  DeviceStats stats_;
  int64_t streaming_since_ns_ = 0;
  int64_t last_byte_ns_ = 0;
  std::array<StationState, kMaxStations> stations_{};
  CycleFrame pending_;
  bool pending_any_ = false;
  int pending_last_station_ = 0;
  // Bytes are fed in chunks of kFeedChunk while fewer than kQueue / 2 frames wait, so a chunk
  // (≤ 4 records of the shortest list, plus one buffered) can never overflow the queue.
  static constexpr int kQueue = 32;
  static constexpr size_t kFeedChunk = 16;
  std::array<CycleFrame, kQueue> ready_{};
  int ready_head_ = 0, ready_count_ = 0;
  uint64_t next_sequence_ = 0;
  std::array<uint8_t, 4096> read_buffer_{};
  size_t unfed_begin_ = 0, unfed_end_ = 0;  // read but not yet fed to the decoder
  int64_t unfed_arrival_ns_ = 0;
  int64_t newest_arrival_ns_ = 0;
};

}  // namespace posecast::is900

#endif  // POSECAST_IS900_DEVICE_H_
