// The HID source: InterSense-style USB trackers through hidapi. A thin adapter (HidDevice:
// enumerate by VID/PID, hid_open_path, hid_read_timeout where 0 = timeout and −1 = error) feeds
// the report decoder (hid_report.h); samples go through the tracker → server transform and the
// station map into six-site frames (frame_assembler.h). Capture time = the report's device time
// (u32 µs, unwrapped) mapped to host time by is900::TrackerClock, or its arrival time
// (HidSourceOptions::device_time). A read error (device unplugged) is fatal for the source (the
// agent opens it again: reopening_source.h); gaps in a station's sample counter are counted as
// lost reports.
//
// hidapi is linked into posecast-agent, not into this library, so that tests can link a fake
// hidapi (tests/agent/fake_hidapi.cc) instead.
#ifndef POSECAST_AGENT_HID_SOURCE_H_
#define POSECAST_AGENT_HID_SOURCE_H_

#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/agent/hid_report.h"
#include "posecast/agent/source.h"
#include "posecast/core/frame_assembler.h"
#include "posecast/is900/clock.h"

struct hid_device_;

namespace posecast::agent {

struct HidDeviceInfo {
  std::string path;
  uint16_t vendor_id = 0;
  uint16_t product_id = 0;
  std::string serial;
  std::string product;
};

// The thin hidapi adapter.
class HidDevice {
 public:
  // Devices matching vid/pid (0 = any), in hidapi's order. Fails when hid_init fails.
  static absl::StatusOr<std::vector<HidDeviceInfo>> Enumerate(uint16_t vendor_id,
                                                              uint16_t product_id);
  static absl::StatusOr<std::unique_ptr<HidDevice>> Open(const std::string& path);
  ~HidDevice();

  // Bytes read into `buffer`; 0 on timeout. Errors carry hid_error's text and the path.
  absl::StatusOr<size_t> Read(std::span<uint8_t> buffer, int timeout_ms);
  const std::string& path() const { return path_; }

 private:
  HidDevice(hid_device_* device, std::string path) : device_(device), path_(std::move(path)) {}
  hid_device_* device_;
  std::string path_;
};

// Tracker frame (metres) → server frame, in place. The agent uses the is900 library's transform.
using TrackerToServerFn = std::function<void(Eigen::Vector3d* position_m, Eigen::Quaterniond* q)>;

struct HidSourceOptions {
  uint16_t vendor_id = 0;
  uint16_t product_id = 0;
  std::string path;  // empty: the first device matching vid/pid
  HidReportFormat format;
  StationMap map = StationMap::Default();
  TrackerToServerFn to_server;  // required
  // Capture time: the report's device time mapped to host time (is900::TrackerClock: offset and
  // drift fitted against arrival times, so USB polling jitter and late reads drop out), or, with
  // false, the report's arrival time (for devices whose report time is not a running clock).
  bool device_time = true;
  // Host steady clock in nanoseconds (tests inject one); null: std::chrono::steady_clock.
  std::function<int64_t()> steady_now_ns;
};

class HidSource : public FrameSource {
 public:
  // Enumerates, picks the device (by path, or the first match) and opens it. Fails naming the
  // VID:PID when nothing matches, or the path when it cannot be opened.
  static absl::StatusOr<std::unique_ptr<HidSource>> Open(const HidSourceOptions& options);

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override;
  SourceCounters counters() const override;

 private:
  HidSource(const HidSourceOptions& options, std::unique_ptr<HidDevice> device);
  // The capture time of a report that arrived at `arrival_steady_ns` (see device_time).
  int64_t CaptureNs(uint32_t device_time_us, int64_t arrival_steady_ns);

  HidSourceOptions options_;
  std::unique_ptr<HidDevice> device_;
  FrameAssembler assembler_;
  std::array<uint8_t, 64> buffer_{};
  std::array<int, kMaxStations + 1> last_counter_{};  // per station; -1: none yet
  uint64_t reports_ = 0;
  uint64_t bad_reports_ = 0;
  uint64_t lost_reports_ = 0;
  is900::TrackerClock clock_;
  bool have_device_time_ = false;
  uint32_t last_device_time_us_ = 0;
  int64_t device_time_us_ = 0;  // unwrapped (the u32 wraps every 71.6 min)
  int64_t steady_to_unix_ns_ = 0;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_HID_SOURCE_H_
