#include "posecast/is900/decoder.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>

#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {
namespace {

float ReadFloatLe(const uint8_t* p) {
  const uint32_t bits =
      uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
  return std::bit_cast<float>(bits);
}

bool AllFinite(const double* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

}  // namespace

bool ParseAsciiFloatField(std::string_view field, double* value) {
  size_t i = 0;
  while (i < field.size() && field[i] == ' ') ++i;
  if (i < field.size() && field[i] == '+') ++i;
  if (i == field.size()) return false;
  const char* first = field.data() + i;
  const char* last = field.data() + field.size();
  const std::from_chars_result r = std::from_chars(first, last, *value);
  return r.ec == std::errc() && r.ptr == last;
}

bool ParseAsciiByteField(std::string_view field, int* value) {
  size_t i = 0;
  while (i < field.size() && field[i] == ' ') ++i;
  if (i == field.size()) return false;
  int v = 0;
  for (; i < field.size(); ++i) {
    if (field[i] < '0' || field[i] > '9') return false;
    v = v * 10 + (field[i] - '0');
  }
  if (v > 255) return false;
  *value = v;
  return true;
}

absl::StatusOr<DecoderConfig> DecoderConfig::ForStations(std::span<const int> stations,
                                                         const OutputList& list, Format format,
                                                         Units units) {
  if (list.empty()) return absl::InvalidArgumentError("decoder config: the output list is empty");
  if (stations.empty()) return absl::InvalidArgumentError("decoder config: no stations");
  DecoderConfig config;
  config.format = format;
  config.units = units;
  for (int station : stations) {
    if (absl::Status s = ValidateStation(station); !s.ok()) {
      return absl::InvalidArgumentError(StrCat("decoder config: ", s.message()));
    }
    config.lists[station - 1] = list;
  }
  return config;
}

absl::StatusOr<Decoder> Decoder::Create(const DecoderConfig& config) {
  bool any = false;
  for (const OutputList& list : config.lists) any = any || !list.empty();
  if (!any) return absl::InvalidArgumentError("decoder config: no station has an output list");
  if (!(config.quaternion_norm_tolerance > 0.0 && config.quaternion_norm_tolerance < 1.0)) {
    return absl::InvalidArgumentError(StrCat("decoder config: quaternion_norm_tolerance ",
                                             config.quaternion_norm_tolerance,
                                             " is not in (0, 1)"));
  }
  if (!(config.timestamp_scale_s > 0.0) || !std::isfinite(config.timestamp_scale_s)) {
    return absl::InvalidArgumentError(
        StrCat("decoder config: timestamp_scale_s ", config.timestamp_scale_s, " is not positive"));
  }
  if (config.min_tracking_status < 0 || config.min_tracking_status > 255) {
    return absl::InvalidArgumentError(StrCat("decoder config: min_tracking_status ",
                                             config.min_tracking_status, " is not in 0..255"));
  }
  return Decoder(config);
}

Decoder::Decoder(const DecoderConfig& config)
    : config_(config), metres_per_unit_(MetresPerUnit(config.units)) {
  for (int s = 0; s < kMaxStations; ++s) {
    lengths_[s] = config_.lists[s].RecordLength(config_.format);
    max_record_length_ = std::max(max_record_length_, lengths_[s]);
  }
  // Room for a partial record plus a generous read; Feed() copies in chunks of what fits.
  buffer_.resize(size_t(max_record_length_) * 2 + 4096);
}

void Decoder::Reset() {
  stats_.bytes_skipped += size_;
  size_ = 0;
  skipping_ = false;
}

void Decoder::Feed(std::span<const uint8_t> bytes,
                   absl::FunctionRef<void(const StationRecord&)> on_record) {
  stats_.bytes_in += bytes.size();
  while (!bytes.empty()) {
    const size_t n = std::min(bytes.size(), buffer_.size() - size_);
    std::memcpy(buffer_.data() + size_, bytes.data(), n);
    size_ += n;
    bytes = bytes.subspan(n);
    ProcessBuffer(on_record);
  }
}

void Decoder::Skip(size_t* pos) {
  if (!skipping_) {
    skipping_ = true;
    ++stats_.resyncs;
  }
  ++stats_.bytes_skipped;
  ++*pos;
}

void Decoder::ProcessBuffer(absl::FunctionRef<void(const StationRecord&)> on_record) {
  uint8_t* const buf = buffer_.data();
  size_t pos = 0;
  while (size_ - pos >= size_t(kRecordHeaderBytes)) {
    const uint8_t* p = buf + pos;
    if (p[0] != '0') {
      // Jump to the next possible record start; every byte before it is skipped.
      const void* next = std::memchr(p + 1, '0', size_ - pos - 1);
      const size_t end = next ? size_t(static_cast<const uint8_t*>(next) - buf) : size_;
      const size_t n = end - pos;
      if (!skipping_) {
        skipping_ = true;
        ++stats_.resyncs;
      }
      stats_.bytes_skipped += n;
      stats_.bad_headers += n;
      pos = end;
      continue;
    }
    const std::optional<int> station = StationFromChar(char(p[1]));
    if (!station || lengths_[*station - 1] == 0 || p[2] != ' ') {
      ++stats_.bad_headers;
      Skip(&pos);
      continue;
    }
    const size_t length = size_t(lengths_[*station - 1]);
    if (size_ - pos < length) break;
    if (!DecodeRecord(p, *station, &scratch_)) {
      ++stats_.bad_records;
      Skip(&pos);
      continue;
    }
    pos += length;
    skipping_ = false;
    ++stats_.records;
    ++stats_.records_by_station[*station - 1];
    if (!scratch_.position_valid) ++stats_.invalid_positions;
    if (!scratch_.orientation_valid) ++stats_.invalid_orientations;
    on_record(scratch_);
  }
  if (pos > 0) {
    std::memmove(buf, buf + pos, size_ - pos);
    size_ -= pos;
  }
}

bool Decoder::DecodeRecord(const uint8_t* p, int station, StationRecord* out) {
  *out = StationRecord{};
  out->station = station;
  out->status_byte = char(p[2]);
  const bool binary = config_.format == Format::kBinary;
  const char* text = reinterpret_cast<const char*>(p);
  size_t at = kRecordHeaderBytes;
  double quat[4] = {1, 0, 0, 0};
  double position[3] = {0, 0, 0};
  double euler[3] = {0, 0, 0};

  auto read_floats = [&](double* dst, int n) {
    for (int i = 0; i < n; ++i) {
      if (binary) {
        dst[i] = ReadFloatLe(p + at);
        at += 4;
      } else {
        if (!ParseAsciiFloatField(std::string_view(text + at, kAsciiFloatChars), &dst[i])) {
          return false;
        }
        at += kAsciiFloatChars;
      }
    }
    return true;
  };
  auto read_byte = [&](int* dst) {
    if (binary) {
      *dst = p[at++];
      return true;
    }
    if (!ParseAsciiByteField(std::string_view(text + at, kAsciiByteChars), dst)) return false;
    at += kAsciiByteChars;
    return true;
  };

  for (OutputItem item : config_.lists[station - 1].items()) {
    switch (item) {
      case OutputItem::kSpace:
        if (p[at] != ' ') return false;
        at += 1;
        break;
      case OutputItem::kCrLf:
        if (p[at] != '\r' || p[at + 1] != '\n') return false;
        at += 2;
        break;
      case OutputItem::kPosition:
        if (!read_floats(position, 3)) return false;
        out->has_position = true;
        break;
      case OutputItem::kEuler:
        if (!read_floats(euler, 3)) return false;
        out->has_euler = true;
        break;
      case OutputItem::kQuaternion:
        if (!read_floats(quat, 4)) return false;
        out->has_quaternion = true;
        break;
      case OutputItem::kTimestamp: {
        double t = 0;
        if (!read_floats(&t, 1)) return false;
        out->has_timestamp = true;
        out->tracker_time_s = t * config_.timestamp_scale_s;
        out->timestamp_valid = std::isfinite(out->tracker_time_s);
        break;
      }
      case OutputItem::kButtons: {
        int b = 0;
        if (!read_byte(&b)) return false;
        out->has_buttons = true;
        out->buttons = uint8_t(b);
        break;
      }
      case OutputItem::kTrackingStatus: {
        int s = 0;
        if (!read_byte(&s)) return false;
        out->has_tracking_status = true;
        out->tracking_status = s;
        break;
      }
    }
  }

  if (out->has_position) {
    out->position_m = Eigen::Vector3d(position[0], position[1], position[2]) * metres_per_unit_;
    out->position_valid = AllFinite(position, 3) && out->position_m.allFinite();
    if (out->has_tracking_status && out->tracking_status < config_.min_tracking_status) {
      out->position_valid = false;
    }
  }
  if (out->has_euler) out->euler_deg = Eigen::Vector3d(euler[0], euler[1], euler[2]);
  if (out->has_quaternion) {
    Eigen::Quaterniond q(quat[0], quat[1], quat[2], quat[3]);
    const double norm = AllFinite(quat, 4) ? q.norm() : 0.0;
    if (std::isfinite(norm) && std::abs(norm - 1.0) <= config_.quaternion_norm_tolerance) {
      out->orientation_renormalised = std::abs(norm - 1.0) > 1e-6;
      q.coeffs() /= norm;
      out->orientation = q;
      out->orientation_valid = true;
    }
  } else if (out->has_euler && AllFinite(euler, 3)) {
    out->orientation = EulerToQuaternion(
        EulerOrder::kZYX,
        Eigen::Vector3d(DegToRad(euler[0]), DegToRad(euler[1]), DegToRad(euler[2])));
    out->orientation_valid = true;
  }
  return true;
}

}  // namespace posecast::is900
