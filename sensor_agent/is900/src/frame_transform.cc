#include "posecast/is900/frame_transform.h"

namespace posecast::is900 {
namespace {

const Eigen::Quaterniond& AxesRotation() {
  static const Eigen::Quaterniond q(TrackerToServerAxes());
  return q;
}

}  // namespace

Eigen::Matrix3d TrackerToServerAxes() {
  Eigen::Matrix3d m;
  // Columns are the images of tracker X, Y, Z in server coordinates.
  m << 0, -1, 0,  //
      0, 0, -1,   //
      1, 0, 0;
  return m;
}

Pose TrackerToServer(const Pose& tracker, const TrackerFrame& frame) {
  const Eigen::Quaterniond& m = AxesRotation();
  Pose server;
  server.position_m = m * tracker.position_m + frame.origin_server_m;
  server.orientation = (m * tracker.orientation * m.conjugate()).normalized();
  return server;
}

Pose ServerToTracker(const Pose& server, const TrackerFrame& frame) {
  const Eigen::Quaterniond& m = AxesRotation();
  Pose tracker;
  tracker.position_m = m.conjugate() * (server.position_m - frame.origin_server_m);
  tracker.orientation = (m.conjugate() * server.orientation * m).normalized();
  return tracker;
}

int DefaultStationForSite(SensorSite site) { return static_cast<int>(site) + 1; }

std::optional<SensorSite> DefaultSiteForStation(int station) {
  if (station < 1 || station > kNumSensorSites) return std::nullopt;
  return static_cast<SensorSite>(station - 1);
}

}  // namespace posecast::is900
