// Which tracker station is strapped to which body site. IS-900 stations are numbered 1–12 (the
// station character '1'…'C' of a data record); HID trackers use the same numbers.
//
// The map file is plain text, one assignment per line, `#` starts a comment:
//
//   # station  site
//   1          head
//   2          torso
//   3          left_hand
//   4          right_hand
//   5          left_ankle
//   6          right_ankle
//
// Sites are SensorSiteName() names. A site left out has no station: it is sent invalid with
// status DISCONNECTED. Stations not listed are ignored (and counted by the sources). The default
// map is the one above.
#ifndef POSECAST_CORE_STATION_MAP_H_
#define POSECAST_CORE_STATION_MAP_H_

#include <array>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"

namespace posecast {

inline constexpr int kMaxStations = 12;

class StationMap {
 public:
  // Station 1 head, 2 torso, 3 left hand, 4 right hand, 5 left ankle, 6 right ankle.
  static StationMap Default();
  // Errors name `source`, the line and what was expected: a station outside 1–12, an unknown
  // site, a station or a site assigned twice, a line without exactly two fields, no assignment.
  static absl::StatusOr<StationMap> Parse(std::string_view text, std::string_view source);
  static absl::StatusOr<StationMap> Read(const std::string& path);

  std::optional<SensorSite> SiteOf(int station) const;
  std::optional<int> StationOf(SensorSite site) const;
  // The file format above; Parse(ToText()) gives the same map.
  std::string ToText() const;

 private:
  StationMap() = default;
  std::array<int, kNumSensorSites> station_of_site_{};  // 0: none
};

}  // namespace posecast

#endif  // POSECAST_CORE_STATION_MAP_H_
