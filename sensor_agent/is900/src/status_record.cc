#include "posecast/is900/status_record.h"

#include "absl/strings/escaping.h"
#include "absl/strings/str_format.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {
namespace {

constexpr int kFlagsOffset = 3;
constexpr int kBitOffset = 6;
constexpr int kVersionOffset = 15;
constexpr int kVersionChars = 6;
constexpr int kIdentificationOffset = 21;

bool ParseHex3(std::string_view s, uint16_t* value) {
  uint16_t v = 0;
  for (char c : s) {
    int d;
    if (c >= '0' && c <= '9') {
      d = c - '0';
    } else if (c >= 'A' && c <= 'F') {
      d = c - 'A' + 10;
    } else if (c >= 'a' && c <= 'f') {
      d = c - 'a' + 10;
    } else {
      return false;
    }
    v = uint16_t(v * 16 + d);
  }
  *value = v;
  return true;
}

absl::Status Bad(std::string_view text, int offset, std::string_view expected) {
  return absl::InvalidArgumentError(
      StrCat("status record \"", absl::CEscape(absl::string_view(text.data(), text.size())),
             "\": at offset ", offset, ": expected ", expected));
}

std::string Trim(std::string_view s) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return std::string(s);
}

}  // namespace

absl::StatusOr<StatusRecord> ParseStatusRecord(std::string_view text) {
  const int n = int(text.size());
  if (n != kStatusRecordLength && n != kStatusRecordLengthLater) {
    return absl::InvalidArgumentError(StrCat(
        "status record \"", absl::CEscape(absl::string_view(text.data(), text.size())),
        "\": length ", n, ", expected ", kStatusRecordLength, " or ", kStatusRecordLengthLater));
  }
  if (text[0] != '2') return Bad(text, 0, "'2'");
  if (text[1] != ' ' && !StationFromChar(text[1])) {
    return Bad(text, 1, "a station character 1..9, A..C or a space");
  }
  if (text[2] != 'S') return Bad(text, 2, "'S'");
  StatusRecord record;
  record.station_char = text[1];
  record.length = n;
  if (!ParseHex3(text.substr(kFlagsOffset, 3), &record.flags)) {
    return Bad(text, kFlagsOffset, "3 hex digits of system flags");
  }
  if (!ParseHex3(text.substr(kBitOffset, 3), &record.bit_error)) {
    return Bad(text, kBitOffset, "3 hex digits of built-in-test error");
  }
  if (text[n - 1] != '\n') return Bad(text, n - 1, "LF");
  const int terminator = text[n - 2] == '\r' ? 2 : 1;
  if (n == kStatusRecordLength && terminator != 2) return Bad(text, n - 2, "CR before LF");
  for (int i = 0; i < n - terminator; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c > 0x7E) return Bad(text, i, "a printable character");
  }
  record.firmware_version = Trim(text.substr(kVersionOffset, kVersionChars));
  record.identification =
      Trim(text.substr(kIdentificationOffset, size_t(n - terminator - kIdentificationOffset)));
  return record;
}

std::optional<StatusRecord> FindStatusRecord(std::string_view bytes, size_t* end) {
  for (size_t i = 0; i + kStatusRecordLengthLater <= bytes.size(); ++i) {
    if (bytes[i] != '2' || bytes[i + 2] != 'S') continue;
    for (int length : {kStatusRecordLengthLater, kStatusRecordLength}) {
      if (i + size_t(length) > bytes.size()) continue;
      absl::StatusOr<StatusRecord> record = ParseStatusRecord(bytes.substr(i, size_t(length)));
      if (record.ok()) {
        *end = i + size_t(length);
        return *std::move(record);
      }
    }
  }
  return std::nullopt;
}

std::string FormatStatusRecord(const StatusRecord& record, bool later_firmware) {
  std::string out = absl::StrFormat("2%cS%03X%03X      ", record.station_char, record.flags & 0xFFF,
                                    record.bit_error & 0xFFF);
  std::string version = record.firmware_version.substr(0, kVersionChars);
  version.resize(kVersionChars, ' ');
  std::string id = record.identification.substr(0, kStatusIdentificationChars);
  id.resize(kStatusIdentificationChars, ' ');
  StrAppend(&out, version, id, later_firmware ? "\n" : "\r\n");
  return out;
}

std::string FormatStationStates(const StationStates& enabled) {
  std::string out = "2 l";
  for (bool e : enabled) out.push_back(e ? '1' : '0');
  out += "\r\n";
  return out;
}

std::optional<StationStates> FindStationStates(std::string_view bytes, size_t* end) {
  for (size_t i = 0; i + kStationStatesLength <= bytes.size(); ++i) {
    if (bytes[i] != '2' || bytes[i + 2] != 'l') continue;
    if (bytes[i + 1] != ' ' && !StationFromChar(bytes[i + 1])) continue;
    StationStates states{};
    bool ok = bytes[i + 15] == '\r' && bytes[i + 16] == '\n';
    for (int s = 0; ok && s < kMaxStations; ++s) {
      const char c = bytes[i + 3 + size_t(s)];
      ok = c == '0' || c == '1';
      states[size_t(s)] = c == '1';
    }
    if (ok) {
      *end = i + kStationStatesLength;
      return states;
    }
  }
  return std::nullopt;
}

}  // namespace posecast::is900
