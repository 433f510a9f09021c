// Fuzzes the HID report decoder (posecast::agent::DecodeHidReport), the bytes a USB tracker (or
// anything pretending to be one) hands to posecast-agent. Byte 0 of the input picks the report
// format (numbered or not, and the expected report id); the rest is the report. A decoded report
// must hold a station 1–12, finite positions within the i32 range, a unit orientation when valid,
// and re-encode to a report that decodes to the same sample.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "fuzz_check.h"
#include "posecast/agent/hid_report.h"

namespace {

using posecast::agent::DecodeHidReport;
using posecast::agent::EncodeHidReport;
using posecast::agent::HidReportFormat;
using posecast::agent::HidSample;
using posecast::agent::kHidPayloadBytes;
using posecast::agent::kHidPositionUnitM;
using posecast::fuzz::Fail;

bool SameSample(const HidSample& a, const HidSample& b) {
  if (a.station != b.station || a.tracking_status != b.tracking_status || a.counter != b.counter ||
      a.device_time_us != b.device_time_us || a.orientation_valid != b.orientation_valid) {
    return false;
  }
  if ((a.position_tracker_m - b.position_tracker_m).cwiseAbs().maxCoeff() > 0.5 * kHidPositionUnitM)
    return false;
  // Q14 rounding of an already-Q14 quaternion after normalisation: within a few units.
  return !a.orientation_valid ||
         a.orientation_tracker.angularDistance(b.orientation_tracker) < 1e-3;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const HidReportFormat format{.numbered = (data[0] & 1) != 0,
                               .report_id = static_cast<uint8_t>(data[0] >> 1)};
  const std::span<const uint8_t> report(data + 1, size - 1);
  absl::StatusOr<HidSample> sample = DecodeHidReport(report, format);
  const std::string input(reinterpret_cast<const char*>(report.data()), report.size());
  if (!sample.ok()) {
    if (sample.status().message().empty()) Fail("error without a message", input);
    return 0;
  }
  if (sample->station < 1 || sample->station > 12) Fail("station outside 1-12", input);
  if (!sample->position_tracker_m.allFinite() ||
      sample->position_tracker_m.cwiseAbs().maxCoeff() > 2147483648.0 * kHidPositionUnitM) {
    Fail("position not finite or beyond the i32 range", input);
  }
  if (sample->orientation_valid && std::abs(sample->orientation_tracker.norm() - 1.0) > 1e-9)
    Fail("valid orientation not normalised", input);

  uint8_t buffer[kHidPayloadBytes + 1];
  const size_t written =
      EncodeHidReport(*sample, format, std::span<uint8_t, kHidPayloadBytes + 1>(buffer));
  absl::StatusOr<HidSample> again =
      DecodeHidReport(std::span<const uint8_t>(buffer, written), format);
  if (!again.ok()) Fail(std::string(again.status().message()).c_str(), input);
  if (!SameSample(*sample, *again)) Fail("re-encoded report decodes to another sample", input);
  return 0;
}
