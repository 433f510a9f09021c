#include "posecast/agent/is900_source.h"

#include <algorithm>
#include <charconv>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/agent/runner.h"
#include "posecast/core/frame_assembler.h"
#include "posecast/core/str_cat.h"
#include "posecast/is900/decoder.h"
#include "posecast/is900/recording_decoder.h"

namespace posecast::agent {
namespace {

std::vector<int> MappedStations(const StationMap& map) {
  std::vector<int> stations;
  for (SensorSite s : kAllSensorSites) {
    if (auto station = map.StationOf(s)) stations.push_back(*station);
  }
  std::sort(stations.begin(), stations.end());
  return stations;
}

std::string JoinInts(const std::vector<int>& v) {
  std::string out;
  for (int x : v) StrAppend(&out, out.empty() ? "" : ",", x);
  return out;
}

}  // namespace

// Forwards to the real link and hands every read to the tap (once set).
class Is900Source::TapLink : public is900::Link {
 public:
  explicit TapLink(std::unique_ptr<is900::Link> inner) : inner_(std::move(inner)) {}
  absl::Status Write(std::span<const uint8_t> bytes) override { return inner_->Write(bytes); }
  absl::StatusOr<size_t> Read(std::span<uint8_t> buffer, absl::Duration timeout) override {
    absl::StatusOr<size_t> n = inner_->Read(buffer, timeout);
    if (n.ok() && *n > 0) {
      if (RawTap* tap = tap_.load()) tap->OnBytes(UnixNowNs(), buffer.first(*n));
    }
    return n;
  }
  std::string Describe() const override { return inner_->Describe(); }
  void set_tap(RawTap* tap) { tap_.store(tap); }

 private:
  std::unique_ptr<is900::Link> inner_;
  std::atomic<RawTap*> tap_{nullptr};
};

Is900Source::Is900Source(const Is900SourceOptions& options,
                         std::unique_ptr<is900::Is900Device> device, TapLink* tap_link,
                         std::string link_description)
    : options_(options),
      device_(std::move(device)),
      tap_link_(tap_link),
      link_description_(std::move(link_description)),
      steady_to_unix_ns_(UnixNowNs() - SteadyNowNs()) {}

Is900Source::~Is900Source() {
  if (device_ != nullptr) device_->Stop().IgnoreError();
}

absl::StatusOr<std::unique_ptr<Is900Source>> Is900Source::Open(const Is900SourceOptions& options) {
  const std::vector<int> stations = MappedStations(options.map);
  if (stations.empty()) return absl::InvalidArgumentError("IS-900: the station map is empty");
  if (options.device.empty() == options.tcp.empty()) {
    return absl::InvalidArgumentError("IS-900: give exactly one of --device and --tcp");
  }
  absl::StatusOr<std::unique_ptr<is900::Link>> link;
  if (!options.tcp.empty()) {
    const size_t colon = options.tcp.rfind(':');
    int port = 0;
    if (colon == std::string::npos || colon == 0 ||
        !absl::SimpleAtoi(options.tcp.substr(colon + 1), &port) || port <= 0 || port > 65535) {
      return absl::InvalidArgumentError(
          StrCat("--tcp: expected HOST:PORT, got '", options.tcp, "'"));
    }
    link = is900::ConnectTcpLink(options.tcp.substr(0, colon), port);
  } else {
    int baud = options.baud;
    if (baud == 0) {
      absl::StatusOr<int> probed = is900::ProbeSerialBaud(options.device);
      if (!probed.ok()) return probed.status();
      baud = *probed;
    }
    link = is900::OpenSerialLink(options.device, baud);
  }
  if (!link.ok()) return link.status();
  const std::string description = (*link)->Describe();
  auto tap_link = std::make_unique<TapLink>(*std::move(link));
  TapLink* tap = tap_link.get();
  is900::DeviceOptions device_options;
  device_options.stations = stations;
  device_options.units = options.units;
  device_options.format = options.format;
  device_options.silence_timeout = options.silence_timeout;
  absl::StatusOr<std::unique_ptr<is900::Is900Device>> device =
      is900::Is900Device::Open(std::move(tap_link), device_options);
  if (!device.ok()) return device.status();
  return std::unique_ptr<Is900Source>(
      new Is900Source(options, *std::move(device), tap, description));
}

void Is900Source::SetRawTap(RawTap* tap) { tap_link_->set_tap(tap); }

absl::StatusOr<ReadResult> Is900Source::Next(std::chrono::milliseconds timeout,
                                             TrackedFrame* frame) {
  absl::Status status = device_->ReadCycle(absl::FromChrono(timeout), &cycle_);
  if (absl::IsDeadlineExceeded(status)) return ReadResult::kTimeout;
  if (!status.ok()) return status;
  frame->t_capture_ns = cycle_.capture_ns + steady_to_unix_ns_;
  for (SensorSite site : kAllSensorSites) {
    const int s = static_cast<int>(site);
    SiteReading& reading = frame->sites[s];
    const std::optional<int> station = options_.map.StationOf(site);
    const is900::StationState* state =
        station ? &cycle_.stations[static_cast<size_t>(*station - 1)] : nullptr;
    if (state == nullptr || !state->fresh) {
      reading = SiteReading{};
      reading.position_valid = reading.orientation_valid = false;
      frame->status[s] = (state == nullptr || state->silent) ? TrackerStatus::kDisconnected
                                                             : TrackerStatus::kNotTracking;
      continue;
    }
    is900::ToSiteReading(state->record, options_.frame, &reading, &frame->status[s]);
    if (state->record.has_tracking_status && state->record.tracking_status == 0) ++lost_samples_;
  }
  ++frames_;
  if (cycle_.silent_stations > 0) ++frames_with_silent_;
  return ReadResult::kFrame;
}

std::string Is900Source::Describe() const {
  return StrCat("IS-900 on ", link_description_, " (stations ",
                JoinInts(device_->options().stations), ", ", is900::FormatName(options_.format),
                ", ", is900::UnitsName(options_.units), ")");
}

SourceCounters Is900Source::counters() const {
  const is900::DecoderStats& d = device_->decoder_stats();
  return {{"cycles", frames_},
          {"records", d.records},
          {"resyncs", d.resyncs},
          {"bytes_skipped", d.bytes_skipped},
          {"bad_records", d.bad_records},
          {"invalid_positions", d.invalid_positions},
          {"lost_samples", lost_samples_},
          {"frames_with_silent_station", frames_with_silent_},
          {"device_frames_dropped", device_->stats().frames_dropped}};
}

std::map<std::string, std::string> Is900Source::RecordingMetadata() const {
  const is900::DeviceOptions& o = device_->options();
  const Eigen::Vector3d& origin = options_.frame.origin_server_m;
  return {{"source", "is900"},
          {"link", link_description_},
          {"format", std::string(is900::FormatName(o.format))},
          {"units", std::string(is900::UnitsName(o.units))},
          {"output_list", o.output_list.ToString()},
          {"stations", JoinInts(o.stations)},
          {"min_tracking_status", StrCat(o.min_tracking_status)},
          {"station_map", is900::StationMapToMetadata(options_.map)},
          {"tracker_origin", StrCat(origin.x(), ",", origin.y(), ",", origin.z())}};
}

}  // namespace posecast::agent
