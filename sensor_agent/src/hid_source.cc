#include "posecast/agent/hid_source.h"

#include <hidapi/hidapi.h>

#include <chrono>
#include <cmath>
#include <cwchar>

#include "posecast/agent/runner.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

std::string Narrow(const wchar_t* w) {
  std::string out;
  if (w == nullptr) return out;
  for (; *w != 0; ++w) out.push_back(*w < 0x80 ? static_cast<char>(*w) : '?');
  return out;
}

// Device times are exact microsecond counts, not float32 seconds: never treat them as quantised.
is900::TrackerClockOptions DeviceClockOptions() {
  is900::TrackerClockOptions o;
  o.timestamp_resolution_s = 1e9;
  return o;
}

std::string VidPid(uint16_t vid, uint16_t pid) {
  return StrCat(absl::Hex(vid, absl::kZeroPad4), ":", absl::Hex(pid, absl::kZeroPad4));
}

}  // namespace

absl::StatusOr<std::vector<HidDeviceInfo>> HidDevice::Enumerate(uint16_t vendor_id,
                                                                uint16_t product_id) {
  if (hid_init() != 0) return absl::UnavailableError("hidapi: hid_init failed");
  std::vector<HidDeviceInfo> out;
  hid_device_info* list = hid_enumerate(vendor_id, product_id);
  for (hid_device_info* d = list; d != nullptr; d = d->next) {
    HidDeviceInfo info;
    info.path = d->path != nullptr ? d->path : "";
    info.vendor_id = d->vendor_id;
    info.product_id = d->product_id;
    info.serial = Narrow(d->serial_number);
    info.product = Narrow(d->product_string);
    out.push_back(std::move(info));
  }
  hid_free_enumeration(list);
  return out;
}

absl::StatusOr<std::unique_ptr<HidDevice>> HidDevice::Open(const std::string& path) {
  if (hid_init() != 0) return absl::UnavailableError("hidapi: hid_init failed");
  hid_device* device = hid_open_path(path.c_str());
  if (device == nullptr) {
    return absl::UnavailableError(StrCat(path,
                                         ": hid_open_path failed: ", Narrow(hid_error(nullptr)),
                                         " (permissions? see docs/agent.md)"));
  }
  return std::unique_ptr<HidDevice>(new HidDevice(device, path));
}

HidDevice::~HidDevice() {
  if (device_ != nullptr) hid_close(device_);
}

absl::StatusOr<size_t> HidDevice::Read(std::span<uint8_t> buffer, int timeout_ms) {
  const int n = hid_read_timeout(device_, buffer.data(), buffer.size(), timeout_ms);
  if (n < 0) {
    return absl::UnavailableError(
        StrCat(path_, ": hid_read_timeout failed: ", Narrow(hid_error(device_))));
  }
  return static_cast<size_t>(n);
}

HidSource::HidSource(const HidSourceOptions& options, std::unique_ptr<HidDevice> device)
    : options_(options),
      device_(std::move(device)),
      assembler_(options.map),
      clock_(DeviceClockOptions()),
      steady_to_unix_ns_(UnixNowNs() - SteadyNowNs()) {
  if (!options_.steady_now_ns) options_.steady_now_ns = SteadyNowNs;
}

int64_t HidSource::CaptureNs(uint32_t device_time_us, int64_t arrival_steady_ns) {
  if (!options_.device_time) return arrival_steady_ns + steady_to_unix_ns_;
  // One clock for all stations; a signed difference unwraps the u32 and keeps a report stamped
  // a little before the previous one (another station) in place.
  if (have_device_time_) {
    device_time_us_ += static_cast<int32_t>(device_time_us - last_device_time_us_);
  } else {
    device_time_us_ = device_time_us;
    have_device_time_ = true;
  }
  last_device_time_us_ = device_time_us;
  const double host_s = clock_.Update(device_time_us_ * 1e-6, arrival_steady_ns * 1e-9);
  return std::llround(host_s * 1e9) + steady_to_unix_ns_;
}

absl::StatusOr<std::unique_ptr<HidSource>> HidSource::Open(const HidSourceOptions& options) {
  if (!options.to_server) return absl::InvalidArgumentError("HID source: no frame transform");
  absl::StatusOr<std::vector<HidDeviceInfo>> devices =
      HidDevice::Enumerate(options.vendor_id, options.product_id);
  if (!devices.ok()) return devices.status();
  const HidDeviceInfo* chosen = nullptr;
  for (const HidDeviceInfo& d : *devices) {
    if (options.path.empty() || d.path == options.path) {
      chosen = &d;
      break;
    }
  }
  if (chosen == nullptr) {
    return absl::NotFoundError(
        StrCat("no HID device ", VidPid(options.vendor_id, options.product_id),
               options.path.empty() ? std::string() : StrCat(" at ", options.path), " (",
               devices->size(), " matching VID:PID)"));
  }
  absl::StatusOr<std::unique_ptr<HidDevice>> device = HidDevice::Open(chosen->path);
  if (!device.ok()) return device.status();
  auto source = std::unique_ptr<HidSource>(new HidSource(options, *std::move(device)));
  source->last_counter_.fill(-1);
  return source;
}

absl::StatusOr<ReadResult> HidSource::Next(std::chrono::milliseconds timeout, TrackedFrame* frame) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    absl::StatusOr<size_t> n =
        device_->Read(buffer_, static_cast<int>(std::max<int64_t>(0, left.count())));
    if (!n.ok()) return n.status();
    if (*n == 0) {
      // Silence: deliver what the last cycle collected rather than holding it back.
      return assembler_.Flush(frame) ? ReadResult::kFrame : ReadResult::kTimeout;
    }
    ++reports_;
    absl::StatusOr<HidSample> sample =
        DecodeHidReport(std::span<const uint8_t>(buffer_.data(), *n), options_.format);
    if (!sample.ok()) {
      ++bad_reports_;  // a glitch on the wire: skip the report, keep reading
      continue;
    }
    int& last = last_counter_[sample->station];
    if (last >= 0) lost_reports_ += static_cast<uint16_t>(sample->counter - last - 1);
    last = sample->counter;
    StationSample s;
    s.station = sample->station;
    s.t_ns = CaptureNs(sample->device_time_us, options_.steady_now_ns());
    s.reading.position_m = sample->position_tracker_m;
    s.reading.orientation = sample->orientation_tracker;
    options_.to_server(&s.reading.position_m, &s.reading.orientation);
    s.reading.position_valid = true;
    s.reading.orientation_valid = sample->orientation_valid;
    ApplyTrackingStatus(sample->tracking_status, &s);
    if (assembler_.Add(s, frame)) return ReadResult::kFrame;
    if (std::chrono::steady_clock::now() >= deadline) return ReadResult::kTimeout;
  }
}

std::string HidSource::Describe() const {
  return StrCat("HID tracker ", VidPid(options_.vendor_id, options_.product_id), " at ",
                device_->path(), options_.device_time ? " (device clock)" : " (arrival times)");
}

SourceCounters HidSource::counters() const {
  const AssemblerCounters& a = assembler_.counters();
  return {{"reports", reports_},
          {"bad_reports", bad_reports_},
          {"lost_reports", lost_reports_},
          {"unmapped_samples", a.unmapped_samples},
          {"incomplete_frames", a.incomplete_frames},
          {"clock_outliers", clock_.outliers()},
          {"clock_resets", clock_.resets()}};
}

}  // namespace posecast::agent
