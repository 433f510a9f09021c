// The IS-900 serial protocol model: output-list items, their sizes in binary and ASCII mode,
// output lists (`O<n>,<items…>`), record lengths, station characters and position units.
//
// A data record is '0', the station character ('1'…'9', 'A'…'C' for stations 1…12), a status
// byte (a space), then the station's output-list items in order. Record length = 3 + the sum of
// the item sizes. Binary floats are little-endian IEEE float32. ASCII floats are 7 characters
// each; the two one-byte items (buttons 22, tracking status 40) are 3 decimal characters each in
// ASCII (0…255, right-aligned), space (0) is 1 and CR LF (1) is 2 in both modes.
// See docs/is900-driver.md.
#ifndef POSECAST_IS900_PROTOCOL_H_
#define POSECAST_IS900_PROTOCOL_H_

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace posecast::is900 {

inline constexpr int kMaxStations = 12;
inline constexpr int kRecordHeaderBytes = 3;  // '0', station char, status byte
inline constexpr int kAsciiFloatChars = 7;
inline constexpr int kAsciiByteChars = 3;  // buttons / tracking status in ASCII mode
// A list longer than this is refused (every data item may appear at most once, so real lists are
// far shorter; separators may repeat).
inline constexpr int kMaxOutputItems = 24;

enum class OutputItem : uint8_t {
  kSpace = 0,
  kCrLf = 1,
  kPosition = 2,         // x y z, tracker units (inch or cm), tracker frame
  kEuler = 4,            // yaw pitch roll, degrees: R = Rz(yaw)·Ry(pitch)·Rx(roll)
  kQuaternion = 11,      // w x y z, station → tracker frame
  kTimestamp = 21,       // tracker clock, seconds (float32)
  kButtons = 22,         // button bit mask
  kTrackingStatus = 40,  // 0…255, 0 = lost
};

enum class Format : uint8_t { kBinary, kAscii };
enum class Units : uint8_t { kInches, kCentimetres };

// Metres per tracker position unit: 0.0254 (inches) or 0.01 (centimetres).
double MetresPerUnit(Units units);
std::string_view FormatName(Format format);  // "binary" / "ascii"
std::string_view UnitsName(Units units);     // "inches" / "centimetres"

// The item with protocol code `code`, or nullopt for codes this driver does not model.
std::optional<OutputItem> OutputItemFromCode(int code);
inline int OutputItemCode(OutputItem item) { return static_cast<int>(item); }
std::string_view OutputItemName(OutputItem item);
// Bytes (binary) or characters (ASCII) the item occupies in a record.
int OutputItemSize(OutputItem item, Format format);

// Station n ↔ its record character: 1…9 → '1'…'9', 10…12 → 'A'…'C'. nullopt when invalid.
std::optional<char> StationChar(int station);
std::optional<int> StationFromChar(char c);
// OK for 1…12, otherwise InvalidArgument naming the station.
absl::Status ValidateStation(int station);

// An ordered, validated output list (value type, no heap).
class OutputList {
 public:
  // Empty list: the station is not configured.
  OutputList() = default;
  // Fails naming the offending entry: unknown item code, a data item listed twice, an empty list
  // or more than kMaxOutputItems entries.
  static absl::StatusOr<OutputList> Create(std::span<const int> codes);
  // "2,11,21,40,1" (spaces around commas allowed).
  static absl::StatusOr<OutputList> Parse(std::string_view csv);
  // The tracker's power-on list 2,4,1.
  static OutputList Default();
  // The list the driver configures: 2,11,21,40,1 (38 bytes a station in binary).
  static OutputList Recommended();

  std::span<const OutputItem> items() const { return {items_.data(), size_t(size_)}; }
  bool empty() const { return size_ == 0; }
  bool Contains(OutputItem item) const;
  // 3 + the sum of the item sizes; 0 for an empty list.
  int RecordLength(Format format) const;
  // "2,11,21,40,1".
  std::string ToString() const;

  friend bool operator==(const OutputList& a, const OutputList& b) {
    if (a.size_ != b.size_) return false;
    for (int i = 0; i < a.size_; ++i) {
      if (a.items_[i] != b.items_[i]) return false;
    }
    return true;
  }

 private:
  std::array<OutputItem, kMaxOutputItems> items_{};
  int size_ = 0;
};

struct OutputListCommand {
  int station = 0;
  OutputList list;
};
// Parses "O<n>,<items…>" (a trailing CR LF is allowed). Fails naming the problem: missing 'O',
// station out of 1…12, unknown item, …
absl::StatusOr<OutputListCommand> ParseOutputListCommand(std::string_view command);
// "O<n>,<items…>\r\n". The station must be valid (asserted).
std::string FormatOutputListCommand(int station, const OutputList& list);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_PROTOCOL_H_
