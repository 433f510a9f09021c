#include "posecast/agent/hid_report.h"

#include <cmath>
#include <limits>

#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

constexpr size_t kMinPayloadBytes = 28;
constexpr size_t kReservedOffset = 28;

int32_t GetI32(const uint8_t* p) {
  return static_cast<int32_t>(static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
                              (static_cast<uint32_t>(p[2]) << 16) |
                              (static_cast<uint32_t>(p[3]) << 24));
}
int16_t GetI16(const uint8_t* p) { return static_cast<int16_t>(p[0] | (p[1] << 8)); }

void PutU32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = (v >> (8 * i)) & 0xff;
}
void PutU16(uint8_t* p, uint16_t v) {
  p[0] = v & 0xff;
  p[1] = v >> 8;
}

template <typename T>
T Saturate(double v) {
  const double lo = std::numeric_limits<T>::min();
  const double hi = std::numeric_limits<T>::max();
  if (!(v >= lo)) return std::numeric_limits<T>::min();  // also NaN
  if (v > hi) return std::numeric_limits<T>::max();
  return static_cast<T>(std::lround(v));
}

}  // namespace

absl::StatusOr<HidSample> DecodeHidReport(std::span<const uint8_t> report,
                                          const HidReportFormat& format) {
  size_t offset = 0;
  if (format.numbered) {
    if (report.empty()) return absl::InvalidArgumentError("HID report: empty");
    if (report[0] != format.report_id) {
      return absl::InvalidArgumentError(StrCat("HID report: byte 0: report id ",
                                               static_cast<int>(report[0]), ", expected ",
                                               static_cast<int>(format.report_id)));
    }
    offset = 1;
  }
  const std::span<const uint8_t> p = report.subspan(offset);
  if (p.size() < kMinPayloadBytes) {
    return absl::InvalidArgumentError(StrCat(
        "HID report: ", report.size(), " bytes, expected at least ", kMinPayloadBytes + offset));
  }
  HidSample s;
  s.station = p[0];
  if (s.station < 1 || s.station > 12) {
    return absl::InvalidArgumentError(
        StrCat("HID report: byte ", offset, ": station ", s.station, " outside 1-12"));
  }
  for (size_t i = kReservedOffset; i < std::min(p.size(), kHidPayloadBytes); ++i) {
    if (p[i] != 0) {
      return absl::InvalidArgumentError(StrCat("HID report: byte ", offset + i,
                                               ": reserved byte is ", static_cast<int>(p[i]),
                                               ", expected 0"));
    }
  }
  s.tracking_status = p[1];
  s.counter = static_cast<uint16_t>(p[2] | (p[3] << 8));
  s.device_time_us = static_cast<uint32_t>(GetI32(&p[4]));
  for (int i = 0; i < 3; ++i) s.position_tracker_m[i] = GetI32(&p[8 + 4 * i]) * kHidPositionUnitM;
  const Eigen::Quaterniond q(
      GetI16(&p[20]) / kHidQuaternionScale, GetI16(&p[22]) / kHidQuaternionScale,
      GetI16(&p[24]) / kHidQuaternionScale, GetI16(&p[26]) / kHidQuaternionScale);
  const double norm = q.norm();
  s.orientation_valid = std::abs(norm - 1.0) <= kHidQuaternionNormTolerance;
  s.orientation_tracker = s.orientation_valid ? q.normalized() : Eigen::Quaterniond::Identity();
  return s;
}

size_t EncodeHidReport(const HidSample& sample, const HidReportFormat& format,
                       std::span<uint8_t, kHidPayloadBytes + 1> out) {
  std::fill(out.begin(), out.end(), 0);
  size_t offset = 0;
  if (format.numbered) {
    out[0] = format.report_id;
    offset = 1;
  }
  uint8_t* p = out.data() + offset;
  p[0] = static_cast<uint8_t>(sample.station);
  p[1] = sample.tracking_status;
  PutU16(&p[2], sample.counter);
  PutU32(&p[4], sample.device_time_us);
  for (int i = 0; i < 3; ++i) {
    PutU32(&p[8 + 4 * i], static_cast<uint32_t>(
                              Saturate<int32_t>(sample.position_tracker_m[i] / kHidPositionUnitM)));
  }
  // An invalid orientation is sent as the zero quaternion, which decodes as invalid again.
  if (!sample.orientation_valid) return kHidPayloadBytes + offset;
  const Eigen::Quaterniond& q = sample.orientation_tracker;
  const double c[4] = {q.w(), q.x(), q.y(), q.z()};
  for (int i = 0; i < 4; ++i) {
    PutU16(&p[20 + 2 * i], static_cast<uint16_t>(Saturate<int16_t>(c[i] * kHidQuaternionScale)));
  }
  return kHidPayloadBytes + offset;
}

}  // namespace posecast::agent
