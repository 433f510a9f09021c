// Groups per-station samples (an IS-900 record or a HID report each carries one station) into
// six-site frames through the station map. A frame is emitted as soon as every mapped station
// has reported since the previous frame; when a station reports a second time first (another
// station is silent or lost), the frame collected so far is emitted without the missing ones and
// the repeated sample starts the next frame. Sites without a sample in a frame are invalid with
// status DISCONNECTED. The frame's capture time is its earliest sample's. No allocation.
#ifndef POSECAST_CORE_FRAME_ASSEMBLER_H_
#define POSECAST_CORE_FRAME_ASSEMBLER_H_

#include <array>
#include <cstdint>

#include "posecast/core/station_map.h"
#include "posecast/core/tracked_frame.h"

namespace posecast {

// The tracking status byte of IS-900 output item 40 (and of the HID report): 0…255, 0 = lost.
// 0 → NOT_TRACKING with the position invalid (the orientation is inertial and stays valid);
// 1 … kDegradedTrackingStatus − 1 → DEGRADED (valid, noisier); otherwise OK. The threshold is
// our convention: the IS-900 documentation gives no scale for the byte beyond "0 = lost".
inline constexpr int kDegradedTrackingStatus = 64;
TrackerStatus ClassifyTrackingStatus(int tracking_status);
// Sets `sample`'s status and its reading's validity from the tracking status byte.
void ApplyTrackingStatus(int tracking_status, struct StationSample* sample);

struct StationSample {
  int station = 0;      // 1 … kMaxStations
  int64_t t_ns = 0;     // capture time, ns since the Unix epoch
  SiteReading reading;  // server frame, with validity
  TrackerStatus status = TrackerStatus::kOk;
};

struct AssemblerCounters {
  uint64_t samples = 0;
  uint64_t unmapped_samples = 0;  // station not in the map (ignored)
  uint64_t frames = 0;
  uint64_t incomplete_frames = 0;  // emitted with a mapped station missing
};

class FrameAssembler {
 public:
  explicit FrameAssembler(const StationMap& map);

  // True when a frame was completed into *out (see the header comment).
  bool Add(const StationSample& sample, TrackedFrame* out);
  // Emits the frame collected so far, if it has any sample (e.g. when the stream goes silent).
  bool Flush(TrackedFrame* out);

  const AssemblerCounters& counters() const { return counters_; }
  int mapped_stations() const { return mapped_; }

 private:
  void Emit(TrackedFrame* out);

  StationMap map_;
  int mapped_ = 0;
  TrackedFrame pending_;
  std::array<bool, kNumSensorSites> have_{};
  int have_count_ = 0;
  int64_t first_t_ns_ = 0;
  AssemblerCounters counters_;
};

}  // namespace posecast

#endif  // POSECAST_CORE_FRAME_ASSEMBLER_H_
