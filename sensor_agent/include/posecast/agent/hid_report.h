// The HID input report posecast-agent decodes for InterSense-style USB trackers.
//
// No public source documents an IS-900 HID report (InterSense's USB products are other trackers,
// and their reports are proprietary), so this is a small format of our own, documented here and
// in docs/agent.md, that a USB bridge or firmware can produce. One report carries one station:
//
//   offset  size  field
//   [0]     1     report id (only when the device numbers its reports; hidapi returns it as
//                 byte 0); default 0x01
//   0       1     station 1…12
//   1       1     tracking status 0…255 (0 = lost), as IS-900 output item 40
//   2       2     sample counter, u16 little-endian, +1 per sample of this station (wraps)
//   4       4     device time, u32 little-endian microseconds (wraps after 71.6 min)
//   8       12    position x, y, z: i32 little-endian, units of 0.1 mm, tracker frame
//                 (X forward, Y right, Z down)
//   20      8     orientation w, x, y, z: i16 little-endian Q14 (value / 16384), station →
//                 tracker frame
//   28      4     reserved, zero
//
// 32 bytes of payload (33 with the report id). Longer reports (the device's fixed report size)
// are accepted; bytes past 32 are ignored. An orientation whose norm is not within
// kHidQuaternionNormTolerance of 1 is decoded as invalid (Q14 rounding alone stays below 2e-4).
// gRPC-free, allocation-free.
#ifndef POSECAST_AGENT_HID_REPORT_H_
#define POSECAST_AGENT_HID_REPORT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <span>

#include "absl/status/statusor.h"

namespace posecast::agent {

inline constexpr size_t kHidPayloadBytes = 32;
inline constexpr double kHidPositionUnitM = 1e-4;  // 0.1 mm
inline constexpr double kHidQuaternionScale = 16384.0;
inline constexpr double kHidQuaternionNormTolerance = 0.01;

struct HidReportFormat {
  bool numbered = true;  // byte 0 is the report id
  uint8_t report_id = 0x01;
};

struct HidSample {
  int station = 0;
  uint8_t tracking_status = 0;
  uint16_t counter = 0;
  uint32_t device_time_us = 0;
  Eigen::Vector3d position_tracker_m = Eigen::Vector3d::Zero();             // tracker frame, metres
  Eigen::Quaterniond orientation_tracker = Eigen::Quaterniond::Identity();  // normalised
  bool orientation_valid = true;
};

// Decodes one report as hid_read returned it. Errors say what is wrong at which byte: too short,
// an unexpected report id, a station outside 1–12, non-zero reserved bytes.
absl::StatusOr<HidSample> DecodeHidReport(std::span<const uint8_t> report,
                                          const HidReportFormat& format);

// The report for `sample` (positions rounded to 0.1 mm, quaternion to Q14; an invalid orientation
// as the zero quaternion), for simulators and tests. Returns the number of bytes written: 32, or
// 33 with the report id.
size_t EncodeHidReport(const HidSample& sample, const HidReportFormat& format,
                       std::span<uint8_t, kHidPayloadBytes + 1> out);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_HID_REPORT_H_
