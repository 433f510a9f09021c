// The fixed transform between the tracker frame and posecast's server (world) frame, and the
// default wiring of body sites to IS-900 stations.
//
// Tracker frame: right-handed, X forward, Y right, Z down (IS-900 convention; positions here in
// metres — the decoder already converted inches/cm). Server frame: metres, right-handed, Y up
// (docs/conventions.md). The axis map is fixed:
//
//   tracker +X (forward) → server +Z
//   tracker +Y (right)   → server −X
//   tracker +Z (down)    → server −Y
//
// i.e. p_server = M · p_tracker + origin, with M = [[0,−1,0],[0,0,−1],[1,0,0]] (rows = server
// x,y,z), and an orientation R (station → tracker) becomes M·R·Mᵀ (station → server), so a
// station at the tracker's identity orientation is at the server's identity too. `origin` is
// the tracker origin's position in the server frame (e.g. the ceiling reference point at
// height h: (0, h, 0)); zero by default.
//
// Wiring (default): station 1 head, 2 torso, 3 left hand, 4 right hand, 5 left ankle,
// 6 right ankle — station = SensorSite index + 1.
#ifndef POSECAST_IS900_FRAME_TRANSFORM_H_
#define POSECAST_IS900_FRAME_TRANSFORM_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

#include "posecast/core/sensor_model.h"

namespace posecast::is900 {

struct Pose {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

struct TrackerFrame {
  Eigen::Vector3d origin_server_m = Eigen::Vector3d::Zero();  // tracker origin, server frame
};

// M: tracker axes → server axes (see header comment).
Eigen::Matrix3d TrackerToServerAxes();

// Tracker-frame pose → server-frame pose, and the exact inverse.
Pose TrackerToServer(const Pose& tracker, const TrackerFrame& frame = {});
Pose ServerToTracker(const Pose& server, const TrackerFrame& frame = {});

// Default wiring: the station a site's tracker is plugged into (1…6), and back (nullopt for
// stations 7…12 and invalid numbers).
int DefaultStationForSite(SensorSite site);
std::optional<SensorSite> DefaultSiteForStation(int station);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_FRAME_TRANSFORM_H_
