// ParseCalibrationRecording on arbitrary bytes; whatever parses must write back to a recording
// that parses again to the same frames (count, rate, validity flags, values to the written
// precision), and hold detection must run on it without crashing.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "posecast/synth/calibration_recording.h"

namespace {

// WriteCalibrationRecording prints 9 significant digits.
constexpr double kRelativeTol = 1e-7;

bool Close(double a, double b) { return posecast::fuzz::RelativelyClose(a, b, kRelativeTol); }

using posecast::fuzz::Fail;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<posecast::synth::CalibrationRecording> recording =
      posecast::synth::ParseCalibrationRecording(text, "fuzz.rec");
  if (!recording.ok()) {
    posecast::fuzz::CheckErrorNamesSource(recording.status(), "fuzz.rec");
    return 0;
  }
  const std::string written = posecast::synth::WriteCalibrationRecording(*recording);
  absl::StatusOr<posecast::synth::CalibrationRecording> again =
      posecast::synth::ParseCalibrationRecording(written, "rewritten.rec");
  if (!again.ok()) Fail(std::string(again.status().message()).c_str(), written);
  if (again->frames.size() != recording->frames.size() || !Close(again->fps, recording->fps)) {
    Fail("frame count or rate changed", written);
  }
  for (size_t f = 0; f < recording->frames.size(); ++f) {
    const posecast::SensorFrame& a = recording->frames[f];
    const posecast::SensorFrame& b = again->frames[f];
    if (!Close(a.time_s, b.time_s)) Fail("time changed", written);
    for (int s = 0; s < posecast::kNumSensorSites; ++s) {
      const posecast::SiteReading& ra = a.sites[s];
      const posecast::SiteReading& rb = b.sites[s];
      if (ra.position_valid != rb.position_valid || ra.orientation_valid != rb.orientation_valid) {
        Fail("validity flags changed", written);
      }
      for (int k = 0; k < 3; ++k) {
        if (!Close(ra.position_m[k], rb.position_m[k])) Fail("position changed", written);
      }
      if (!Close(ra.orientation.w(), rb.orientation.w()) ||
          !Close(ra.orientation.x(), rb.orientation.x()) ||
          !Close(ra.orientation.y(), rb.orientation.y()) ||
          !Close(ra.orientation.z(), rb.orientation.z())) {
        Fail("orientation changed", written);
      }
    }
  }
  // Hold detection accepts every parsed recording (or fails cleanly on its options).
  absl::StatusOr<std::vector<posecast::synth::HeldStretch>> holds =
      posecast::synth::DetectHolds(*recording);
  if (holds.ok()) {
    for (const posecast::synth::HeldStretch& h : *holds) {
      if (h.first_frame < 0 || h.last_frame < h.first_frame ||
          h.last_frame >= static_cast<int>(recording->frames.size())) {
        Fail("hold outside the recording", written);
      }
    }
  }
  return 0;
}
