#include "posecast/is900/encoder.h"

#include <bit>
#include <cstdio>
#include <cstring>

#include "posecast/core/rotation.h"

namespace posecast::is900 {
namespace {

void WriteFloatLe(float v, uint8_t* p) {
  const uint32_t bits = std::bit_cast<uint32_t>(v);
  p[0] = uint8_t(bits);
  p[1] = uint8_t(bits >> 8);
  p[2] = uint8_t(bits >> 16);
  p[3] = uint8_t(bits >> 24);
}

// Right-aligned in exactly kAsciiFloatChars; false when it cannot fit.
bool WriteAsciiFloat(double v, int decimals, uint8_t* p) {
  char text[64];
  for (int d = decimals; d >= 0; --d) {
    const int n = std::snprintf(text, sizeof(text), "%*.*f", kAsciiFloatChars, d, v);
    if (n == kAsciiFloatChars) {
      std::memcpy(p, text, kAsciiFloatChars);
      return true;
    }
  }
  return false;
}

void WriteAsciiByte(int v, uint8_t* p) {
  char text[8];
  std::snprintf(text, sizeof(text), "%3d", v & 0xFF);
  std::memcpy(p, text, kAsciiByteChars);
}

}  // namespace

size_t EncodeRecord(const StationSample& sample, const OutputList& list, Format format, Units units,
                    std::span<uint8_t> out) {
  const std::optional<char> station_char = StationChar(sample.station);
  const int length = list.RecordLength(format);
  if (!station_char || length == 0 || out.size() < size_t(length)) return 0;
  const bool binary = format == Format::kBinary;
  uint8_t* p = out.data();
  p[0] = '0';
  p[1] = uint8_t(*station_char);
  p[2] = ' ';
  size_t at = kRecordHeaderBytes;
  const double per_unit = 1.0 / MetresPerUnit(units);

  auto floats = [&](const double* v, int n, int decimals) {
    for (int i = 0; i < n; ++i) {
      if (binary) {
        WriteFloatLe(float(v[i]), p + at);
        at += 4;
      } else {
        if (!WriteAsciiFloat(v[i], decimals, p + at)) return false;
        at += kAsciiFloatChars;
      }
    }
    return true;
  };
  auto byte = [&](int v) {
    if (binary) {
      p[at++] = uint8_t(v);
    } else {
      WriteAsciiByte(v, p + at);
      at += kAsciiByteChars;
    }
  };

  for (OutputItem item : list.items()) {
    switch (item) {
      case OutputItem::kSpace:
        p[at++] = ' ';
        break;
      case OutputItem::kCrLf:
        p[at++] = '\r';
        p[at++] = '\n';
        break;
      case OutputItem::kPosition: {
        const Eigen::Vector3d u = sample.position_m * per_unit;
        const double v[3] = {u.x(), u.y(), u.z()};
        if (!floats(v, 3, 2)) return 0;
        break;
      }
      case OutputItem::kEuler: {
        const Eigen::Vector3d e = QuaternionToEuler(EulerOrder::kZYX, sample.orientation);
        const double v[3] = {RadToDeg(e[0]), RadToDeg(e[1]), RadToDeg(e[2])};
        if (!floats(v, 3, 2)) return 0;
        break;
      }
      case OutputItem::kQuaternion: {
        const Eigen::Quaterniond& q = sample.orientation;
        const double v[4] = {q.w(), q.x(), q.y(), q.z()};
        if (!floats(v, 4, 4)) return 0;
        break;
      }
      case OutputItem::kTimestamp:
        if (!floats(&sample.tracker_time_s, 1, 3)) return 0;
        break;
      case OutputItem::kButtons:
        byte(sample.buttons);
        break;
      case OutputItem::kTrackingStatus:
        byte(sample.tracking_status);
        break;
    }
  }
  return at;
}

}  // namespace posecast::is900
