// Fuzzes the agent's station map parser (posecast::StationMap::Parse): errors name the
// file, and a map that parses writes back (ToText) to text that parses to the same map.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "posecast/core/station_map.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using posecast::kMaxStations;
  using posecast::StationMap;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<StationMap> map = StationMap::Parse(text, "fuzz.map");
  if (!map.ok()) {
    posecast::fuzz::CheckErrorNamesSource(map.status(), "fuzz.map");
    return 0;
  }
  const std::string written = map->ToText();
  absl::StatusOr<StationMap> again = StationMap::Parse(written, "written.map");
  if (!again.ok()) posecast::fuzz::Fail(std::string(again.status().message()).c_str(), written);
  for (int station = 0; station <= kMaxStations + 1; ++station) {
    if (map->SiteOf(station) != again->SiteOf(station))
      posecast::fuzz::Fail("station assignment changed in the round trip", written);
  }
  for (int s = 0; s < posecast::kNumSensorSites; ++s) {
    const auto site = static_cast<posecast::SensorSite>(s);
    const std::optional<int> station = map->StationOf(site);
    if (station && map->SiteOf(*station) != site)
      posecast::fuzz::Fail("StationOf and SiteOf disagree", written);
  }
  return 0;
}
