// A tracked frame: what every sensor-agent source produces, the uplink publishes, recordings
// (recording.h) store and offline tools solve. Six sites in
// SensorSite order (HEAD, TORSO, LEFT_HAND, RIGHT_HAND, LEFT_ANKLE, RIGHT_ANKLE), each a core
// SiteReading in the server frame (metres, world Y up, orientation sensor → world) with its
// validity flags, plus what the tracker hardware says about the station (TrackerStatus, the
// wire enum's values). gRPC-free.
#ifndef POSECAST_CORE_TRACKED_FRAME_H_
#define POSECAST_CORE_TRACKED_FRAME_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "posecast/core/sensor_model.h"

namespace posecast {

// Same numbers as posecast.v1.TrackerStatus.
enum class TrackerStatus : uint8_t {
  kUnspecified = 0,
  kOk = 1,
  kDegraded = 2,      // tracking, but the tracker reports low quality
  kNotTracking = 3,   // station present, no fix (IS-900 status item 0)
  kDisconnected = 4,  // station absent: not reporting, or no station mapped to the site
};
inline constexpr int kMaxTrackerStatus = 4;

// "unspecified", "ok", "degraded", "not_tracking", "disconnected".
std::string_view TrackerStatusName(TrackerStatus status);

struct TrackedFrame {
  // When the trackers sampled the frame, ns since the Unix epoch (0 = unknown).
  int64_t t_capture_ns = 0;
  std::array<SiteReading, kNumSensorSites> sites;
  std::array<TrackerStatus, kNumSensorSites> status{};

  SiteReading& site(SensorSite s) { return sites[static_cast<int>(s)]; }
  const SiteReading& site(SensorSite s) const { return sites[static_cast<int>(s)]; }
};

// Sites with a valid position or orientation.
int ValidSites(const TrackedFrame& frame);

}  // namespace posecast

#endif  // POSECAST_CORE_TRACKED_FRAME_H_
