#include "posecast/core/tracked_frame.h"

namespace posecast {

std::string_view TrackerStatusName(TrackerStatus status) {
  switch (status) {
    case TrackerStatus::kUnspecified:
      return "unspecified";
    case TrackerStatus::kOk:
      return "ok";
    case TrackerStatus::kDegraded:
      return "degraded";
    case TrackerStatus::kNotTracking:
      return "not_tracking";
    case TrackerStatus::kDisconnected:
      return "disconnected";
  }
  return "invalid";
}

int ValidSites(const TrackedFrame& frame) {
  int n = 0;
  for (const SiteReading& s : frame.sites) n += (s.position_valid || s.orientation_valid) ? 1 : 0;
  return n;
}

}  // namespace posecast
