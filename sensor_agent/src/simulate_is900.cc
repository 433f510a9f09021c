#include "posecast/agent/simulate_is900.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {
constexpr double kDefaultGarbageProbability = 0.05;
constexpr double kDefaultSplitProbability = 0.5;
constexpr double kFaultStartS = 2.0;
constexpr double kFaultDurationS = 3.0;
constexpr int kLostStation = 5;    // left ankle: the station farthest from the ceiling strips
constexpr int kSilentStation = 3;  // left hand
}  // namespace

absl::StatusOr<is900::FaultOptions> ParseFaultSpec(const std::string& spec) {
  is900::FaultOptions faults;
  for (absl::string_view raw : absl::StrSplit(spec, ',', absl::SkipEmpty())) {
    const std::string item(raw);
    const size_t eq = item.find('=');
    const std::string name = item.substr(0, eq);
    double p = 0.0;
    if (eq != std::string::npos) {
      if (!absl::SimpleAtod(item.substr(eq + 1), &p) || !(p >= 0.0 && p <= 1.0)) {
        return absl::InvalidArgumentError(StrCat("--faults: ", name,
                                                 ": expected a probability in [0, 1], got '",
                                                 item.substr(eq + 1), "'"));
      }
    }
    if (name == "garbage") {
      faults.garbage_probability = eq == std::string::npos ? kDefaultGarbageProbability : p;
    } else if (name == "split") {
      faults.split_probability = eq == std::string::npos ? kDefaultSplitProbability : p;
    } else if (item == "lost") {
      faults.station_faults.push_back(
          {is900::StationFault::Kind::kLost, kLostStation, kFaultStartS, kFaultDurationS});
    } else if (item == "silent") {
      faults.station_faults.push_back(
          {is900::StationFault::Kind::kSilent, kSilentStation, kFaultStartS, kFaultDurationS});
    } else if (item.find(':') != std::string::npos) {
      absl::StatusOr<is900::StationFault> fault = is900::ParseStationFault(item);
      if (!fault.ok()) return fault.status();
      faults.station_faults.push_back(*fault);
    } else {
      return absl::InvalidArgumentError(
          StrCat("--faults: unknown fault '", item,
                 "' (expected garbage[=P], split[=P], lost, silent, or "
                 "lost|silent:STATION:START_S:DURATION_S)"));
    }
  }
  return faults;
}

}  // namespace posecast::agent
