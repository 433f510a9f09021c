// Encodes IS-900 data records (the tracker side of the protocol), for the emulator, tests and
// benchmarks. Inverse of the Decoder: positions are given in metres in the tracker frame and
// written in the configured unit; the orientation (station → tracker frame) is written as a
// quaternion (item 11) and/or Euler angles (item 4, yaw pitch roll in degrees, Z-Y-X).
//
// ASCII mode writes each float right-aligned in 7 characters with the item's preferred decimals
// (position 2, Euler 2, quaternion 4, timestamp 3), dropping decimals when the value would not
// fit; buttons and tracking status are 3 decimal characters. No allocation.
#ifndef POSECAST_IS900_ENCODER_H_
#define POSECAST_IS900_ENCODER_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <span>

#include "posecast/is900/protocol.h"

namespace posecast::is900 {

struct StationSample {
  int station = 1;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();             // tracker frame
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // station → tracker frame
  double tracker_time_s = 0.0;
  uint8_t buttons = 0;
  uint8_t tracking_status = 255;  // 0 = lost
};

// Writes one record for `sample` into `out` and returns its length (list.RecordLength(format)).
// Returns 0 when `out` is too small, the station is not 1…12, the list is empty, or in ASCII
// mode a value does not fit in 7 characters even without decimals (|x| ≥ 1e7 or 1e6 if < 0).
size_t EncodeRecord(const StationSample& sample, const OutputList& list, Format format, Units units,
                    std::span<uint8_t> out);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_ENCODER_H_
