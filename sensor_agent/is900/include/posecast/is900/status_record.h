// The reply to the `S` command: the tracker's status record.
//
// IS900.md: it starts with '2', ends with LF, is 55 characters (54 on later firmware), and a hex
// flag character says binary/ASCII, cm/inch and continuous. The field layout below is modelled on
// the Polhemus-Fastrak status record the IS-900 inherits (an assumption; see
// docs/is900-driver.md):
//
//   offset  width  content
//   0       1      '2' (record type: status)
//   1       1      station character ('1'…'C') or a space
//   2       1      'S'
//   3       3      system flags, 3 hex digits; in the value: bit 0 binary output, bit 1
//                  centimetres, bit 3 continuous output (the low digit is the flag char)
//   6       3      built-in-test error code, 3 hex digits ("000" = none)
//   9       6      reserved (blanks)
//   15      6      firmware version, e.g. " 4.27 "
//   21      …      system identification, up to the terminator
//   end            CR LF (55 characters in all) — or a 54-character record: LF only after a
//                  32-character identification, or CR LF after a 31-character one
#ifndef POSECAST_IS900_STATUS_RECORD_H_
#define POSECAST_IS900_STATUS_RECORD_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/is900/protocol.h"

namespace posecast::is900 {

inline constexpr int kStatusRecordLength = 55;
inline constexpr int kStatusRecordLengthLater = 54;
inline constexpr int kStatusIdentificationChars = 32;

inline constexpr uint16_t kStatusFlagBinary = 1 << 0;
inline constexpr uint16_t kStatusFlagCentimetres = 1 << 1;
inline constexpr uint16_t kStatusFlagContinuous = 1 << 3;

struct StatusRecord {
  char station_char = '1';
  uint16_t flags = 0;
  uint16_t bit_error = 0;
  std::string firmware_version;  // trimmed
  std::string identification;    // trimmed
  int length = kStatusRecordLength;

  Format format() const { return (flags & kStatusFlagBinary) ? Format::kBinary : Format::kAscii; }
  Units units() const {
    return (flags & kStatusFlagCentimetres) ? Units::kCentimetres : Units::kInches;
  }
  bool continuous() const { return (flags & kStatusFlagContinuous) != 0; }
};

// Parses one complete status record (54 or 55 characters including the terminator). Fails naming
// the offset and what was expected.
absl::StatusOr<StatusRecord> ParseStatusRecord(std::string_view text);

// Finds the first status record in `bytes` (which may hold data records or noise around it).
// On success sets *end to the offset just past the record's LF.
std::optional<StatusRecord> FindStatusRecord(std::string_view bytes, size_t* end);

// Writes a status record: 55 characters (CR LF), or 54 when `later_firmware` (LF only). The
// identification and version are padded or cut to their widths.
std::string FormatStatusRecord(const StatusRecord& record, bool later_firmware);

// The reply to `l*` (modelled, see docs/is900-driver.md): '2', a space, 'l', one '1' (enabled)
// or '0' per station 1…12, CR LF — 17 characters.
inline constexpr int kStationStatesLength = 17;
using StationStates = std::array<bool, kMaxStations>;
std::string FormatStationStates(const StationStates& enabled);
// Finds the first station-state reply in `bytes`; sets *end past its LF.
std::optional<StationStates> FindStationStates(std::string_view bytes, size_t* end);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_STATUS_RECORD_H_
