#include "posecast/is900/protocol.h"

#include <cassert>
#include <charconv>

#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {
namespace {

std::string Escape(std::string_view s) {
  return absl::CEscape(absl::string_view(s.data(), s.size()));
}

bool ParseInt(std::string_view s, int* value) {
  return absl::SimpleAtoi(absl::string_view(s.data(), s.size()), value);
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

double MetresPerUnit(Units units) { return units == Units::kInches ? 0.0254 : 0.01; }

std::string_view FormatName(Format format) {
  return format == Format::kBinary ? "binary" : "ascii";
}

std::string_view UnitsName(Units units) {
  return units == Units::kInches ? "inches" : "centimetres";
}

std::optional<OutputItem> OutputItemFromCode(int code) {
  switch (code) {
    case 0:
      return OutputItem::kSpace;
    case 1:
      return OutputItem::kCrLf;
    case 2:
      return OutputItem::kPosition;
    case 4:
      return OutputItem::kEuler;
    case 11:
      return OutputItem::kQuaternion;
    case 21:
      return OutputItem::kTimestamp;
    case 22:
      return OutputItem::kButtons;
    case 40:
      return OutputItem::kTrackingStatus;
    default:
      return std::nullopt;
  }
}

std::string_view OutputItemName(OutputItem item) {
  switch (item) {
    case OutputItem::kSpace:
      return "space";
    case OutputItem::kCrLf:
      return "CR LF";
    case OutputItem::kPosition:
      return "position";
    case OutputItem::kEuler:
      return "Euler angles";
    case OutputItem::kQuaternion:
      return "quaternion";
    case OutputItem::kTimestamp:
      return "timestamp";
    case OutputItem::kButtons:
      return "buttons";
    case OutputItem::kTrackingStatus:
      return "tracking status";
  }
  return "?";
}

int OutputItemSize(OutputItem item, Format format) {
  const bool binary = format == Format::kBinary;
  switch (item) {
    case OutputItem::kSpace:
      return 1;
    case OutputItem::kCrLf:
      return 2;
    case OutputItem::kPosition:
    case OutputItem::kEuler:
      return binary ? 12 : 3 * kAsciiFloatChars;
    case OutputItem::kQuaternion:
      return binary ? 16 : 4 * kAsciiFloatChars;
    case OutputItem::kTimestamp:
      return binary ? 4 : kAsciiFloatChars;
    case OutputItem::kButtons:
    case OutputItem::kTrackingStatus:
      return binary ? 1 : kAsciiByteChars;
  }
  return 0;
}

std::optional<char> StationChar(int station) {
  if (station >= 1 && station <= 9) return static_cast<char>('0' + station);
  if (station >= 10 && station <= kMaxStations) return static_cast<char>('A' + station - 10);
  return std::nullopt;
}

std::optional<int> StationFromChar(char c) {
  if (c >= '1' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'C') return c - 'A' + 10;
  return std::nullopt;
}

absl::Status ValidateStation(int station) {
  if (station < 1 || station > kMaxStations) {
    return absl::InvalidArgumentError(
        StrCat("station ", station, " is out of range 1..", kMaxStations));
  }
  return absl::OkStatus();
}

absl::StatusOr<OutputList> OutputList::Create(std::span<const int> codes) {
  if (codes.empty()) return absl::InvalidArgumentError("output list is empty");
  if (codes.size() > size_t(kMaxOutputItems)) {
    return absl::InvalidArgumentError(
        StrCat("output list has ", codes.size(), " items; at most ", kMaxOutputItems));
  }
  OutputList list;
  for (size_t i = 0; i < codes.size(); ++i) {
    const std::optional<OutputItem> item = OutputItemFromCode(codes[i]);
    if (!item) {
      return absl::InvalidArgumentError(
          StrCat("output list entry ", i + 1, ": unknown item ", codes[i],
                 " (known: 0 space, 1 CR LF, 2 position, 4 Euler, 11 quaternion, 21 timestamp, "
                 "22 buttons, 40 tracking status)"));
    }
    if (*item != OutputItem::kSpace && *item != OutputItem::kCrLf && list.Contains(*item)) {
      return absl::InvalidArgumentError(StrCat("output list entry ", i + 1, ": item ", codes[i],
                                               " (", OutputItemName(*item), ") is listed twice"));
    }
    list.items_[list.size_++] = *item;
  }
  return list;
}

absl::StatusOr<OutputList> OutputList::Parse(std::string_view csv) {
  std::array<int, kMaxOutputItems + 1> codes{};
  int n = 0;
  size_t start = 0;
  while (start <= csv.size()) {
    size_t comma = csv.find(',', start);
    if (comma == std::string_view::npos) comma = csv.size();
    const std::string_view field = Trim(csv.substr(start, comma - start));
    start = comma + 1;
    int code = 0;
    if (field.empty() || !ParseInt(field, &code)) {
      return absl::InvalidArgumentError(StrCat("output list \"", csv, "\": entry ", n + 1, " \"",
                                               field, "\" is not an item number"));
    }
    if (n == kMaxOutputItems + 1) {
      return absl::InvalidArgumentError(
          StrCat("output list \"", csv, "\" has more than ", kMaxOutputItems, " items"));
    }
    codes[n++] = code;
  }
  absl::StatusOr<OutputList> list = Create(std::span<const int>(codes.data(), size_t(n)));
  if (!list.ok()) {
    return absl::InvalidArgumentError(
        StrCat("output list \"", csv, "\": ", list.status().message()));
  }
  return list;
}

OutputList OutputList::Default() {
  static constexpr int kCodes[] = {2, 4, 1};
  return *Create(kCodes);
}

OutputList OutputList::Recommended() {
  static constexpr int kCodes[] = {2, 11, 21, 40, 1};
  return *Create(kCodes);
}

bool OutputList::Contains(OutputItem item) const {
  for (int i = 0; i < size_; ++i) {
    if (items_[i] == item) return true;
  }
  return false;
}

int OutputList::RecordLength(Format format) const {
  if (size_ == 0) return 0;
  int length = kRecordHeaderBytes;
  for (int i = 0; i < size_; ++i) length += OutputItemSize(items_[i], format);
  return length;
}

std::string OutputList::ToString() const {
  std::string out;
  for (OutputItem item : items()) {
    if (!out.empty()) out.push_back(',');
    StrAppend(&out, OutputItemCode(item));
  }
  return out;
}

absl::StatusOr<OutputListCommand> ParseOutputListCommand(std::string_view command) {
  std::string_view rest = command;
  while (!rest.empty() && (rest.back() == '\n' || rest.back() == '\r')) rest.remove_suffix(1);
  if (rest.empty() || rest.front() != 'O') {
    return absl::InvalidArgumentError(
        StrCat("output list command \"", Escape(command), "\" does not start with O"));
  }
  rest.remove_prefix(1);
  const size_t comma = rest.find(',');
  if (comma == std::string_view::npos) {
    return absl::InvalidArgumentError(
        StrCat("output list command \"", Escape(command), "\": expected O<station>,<items…>"));
  }
  int station = 0;
  if (!ParseInt(rest.substr(0, comma), &station)) {
    return absl::InvalidArgumentError(StrCat("output list command \"", Escape(command),
                                             "\": station \"", rest.substr(0, comma),
                                             "\" is not a number"));
  }
  if (absl::Status s = ValidateStation(station); !s.ok()) {
    return absl::InvalidArgumentError(
        StrCat("output list command \"", Escape(command), "\": ", s.message()));
  }
  absl::StatusOr<OutputList> list = OutputList::Parse(rest.substr(comma + 1));
  if (!list.ok()) {
    return absl::InvalidArgumentError(
        StrCat("output list command \"", Escape(command), "\": ", list.status().message()));
  }
  return OutputListCommand{station, *std::move(list)};
}

std::string FormatOutputListCommand(int station, const OutputList& list) {
  assert(ValidateStation(station).ok());
  return StrCat("O", station, ",", list.ToString(), "\r\n");
}

}  // namespace posecast::is900
