#include "posecast/core/station_map.h"

#include <charconv>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

std::string SiteList() {
  std::string out;
  for (SensorSite s : kAllSensorSites) {
    if (!out.empty()) out += ", ";
    out += SensorSiteName(s);
  }
  return out;
}

}  // namespace

StationMap StationMap::Default() {
  StationMap map;
  for (int s = 0; s < kNumSensorSites; ++s) map.station_of_site_[s] = s + 1;
  return map;
}

absl::StatusOr<StationMap> StationMap::Parse(std::string_view text, std::string_view source) {
  StationMap map;
  std::array<int, kMaxStations + 1> line_of_station{};
  std::array<int, kNumSensorSites> line_of_site{};
  int line_number = 0;
  int assigned = 0;
  for (absl::string_view raw : absl::StrSplit(absl::string_view(text.data(), text.size()), '\n')) {
    ++line_number;
    absl::string_view line = raw.substr(0, raw.find('#'));
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const std::string where = StrCat(source, ":", line_number, ": ");
    if (fields.size() != 2) {
      return absl::InvalidArgumentError(StrCat(where, "expected '<station 1-", kMaxStations,
                                               "> <site>', got '", std::string(line), "'"));
    }
    int station = 0;
    const absl::string_view s = fields[0];
    auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), station);
    if (ec != std::errc() || end != s.data() + s.size() || station < 1 || station > kMaxStations) {
      return absl::InvalidArgumentError(StrCat(where, "station must be a number 1-", kMaxStations,
                                               ", got '", std::string(s), "'"));
    }
    const std::string site_name = absl::AsciiStrToLower(fields[1]);
    const std::optional<SensorSite> site = ParseSensorSite(site_name);
    if (!site) {
      return absl::InvalidArgumentError(StrCat(where, "unknown site '", std::string(fields[1]),
                                               "' (expected one of ", SiteList(), ")"));
    }
    const int si = static_cast<int>(*site);
    if (line_of_station[station] != 0) {
      return absl::InvalidArgumentError(StrCat(
          where, "station ", station, " already assigned on line ", line_of_station[station]));
    }
    if (line_of_site[si] != 0) {
      return absl::InvalidArgumentError(StrCat(
          where, "site ", site_name, " already has a station (line ", line_of_site[si], ")"));
    }
    line_of_station[station] = line_number;
    line_of_site[si] = line_number;
    map.station_of_site_[si] = station;
    ++assigned;
  }
  if (assigned == 0) {
    return absl::InvalidArgumentError(
        StrCat(source, ": no station assignment (expected lines like '1 head')"));
  }
  return map;
}

absl::StatusOr<StationMap> StationMap::Read(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  return Parse(*text, path);
}

std::optional<SensorSite> StationMap::SiteOf(int station) const {
  if (station < 1 || station > kMaxStations) return std::nullopt;
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (station_of_site_[s] == station) return static_cast<SensorSite>(s);
  }
  return std::nullopt;
}

std::optional<int> StationMap::StationOf(SensorSite site) const {
  const int station = station_of_site_[static_cast<int>(site)];
  if (station == 0) return std::nullopt;
  return station;
}

std::string StationMap::ToText() const {
  std::string out = "# station  site\n";
  for (SensorSite s : kAllSensorSites) {
    if (auto station = StationOf(s)) StrAppend(&out, *station, " ", SensorSiteName(s), "\n");
  }
  return out;
}

}  // namespace posecast
