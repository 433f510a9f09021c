#include "posecast/agent/is900_source.h"

#include <algorithm>
#include <charconv>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/agent/frame_assembler.h"
#include "posecast/agent/replay.h"
#include "posecast/agent/runner.h"
#include "posecast/core/str_cat.h"
#include "posecast/is900/decoder.h"

namespace posecast::agent {
namespace {

// A decoded record → a site reading in the server frame and its status.
void SiteFromRecord(const is900::StationRecord& record, const is900::TrackerFrame& frame,
                    SiteReading* site, TrackerStatus* status) {
  const is900::Pose server = is900::TrackerToServer({record.position_m, record.orientation}, frame);
  site->position_m = server.position_m;
  site->orientation = server.orientation;
  site->position_valid = record.position_valid;
  site->orientation_valid = record.orientation_valid;
  *status = record.has_tracking_status ? ClassifyTrackingStatus(record.tracking_status)
                                       : TrackerStatus::kOk;
  if (*status == TrackerStatus::kNotTracking) site->position_valid = false;
}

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

absl::StatusOr<ReadResult> Is900Source::Next(std::chrono::milliseconds timeout, AgentFrame* frame) {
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
    SiteFromRecord(state->record, options_.frame, &reading, &frame->status[s]);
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
          {"station_map", StationMapToMetadata(options_.map)},
          {"tracker_origin", StrCat(origin.x(), ",", origin.y(), ",", origin.z())}};
}

std::string StationMapToMetadata(const StationMap& map) {
  std::string out;
  for (SensorSite s : kAllSensorSites) {
    if (auto station = map.StationOf(s)) {
      StrAppend(&out, out.empty() ? "" : ",", *station, ":", SensorSiteName(s));
    }
  }
  return out;
}

absl::StatusOr<StationMap> StationMapFromMetadata(const std::string& value) {
  std::string text;
  for (absl::string_view item : absl::StrSplit(value, ',', absl::SkipEmpty())) {
    const size_t colon = item.find(':');
    if (colon == absl::string_view::npos) {
      return absl::InvalidArgumentError(StrCat("recording metadata station_map: expected ",
                                               "STATION:SITE, got '", std::string(item), "'"));
    }
    StrAppend(&text, std::string(item.substr(0, colon)), " ", std::string(item.substr(colon + 1)),
              "\n");
  }
  return StationMap::Parse(text, "recording metadata station_map");
}

namespace {

class Is900ReplaySource : public FrameSource {
 public:
  static absl::StatusOr<std::unique_ptr<FrameSource>> Create(Recording recording, bool realtime,
                                                             const std::string& map_path) {
    const auto& meta = recording.header.metadata;
    const auto get = [&](const std::string& key) -> absl::StatusOr<std::string> {
      const auto it = meta.find(key);
      if (it == meta.end()) {
        return absl::InvalidArgumentError(StrCat("IS-900 recording: metadata has no '", key, "'"));
      }
      return it->second;
    };
    absl::StatusOr<std::string> format = get("format"), units = get("units"),
                                list = get("output_list"), stations = get("stations");
    for (const auto* s : {&format, &units, &list, &stations}) {
      if (!s->ok()) return s->status();
    }
    absl::StatusOr<is900::OutputList> output_list = is900::OutputList::Parse(*list);
    if (!output_list.ok()) return output_list.status();
    std::vector<int> station_numbers;
    for (absl::string_view s : absl::StrSplit(*stations, ',', absl::SkipEmpty())) {
      int n = 0;
      if (!absl::SimpleAtoi(s, &n)) {
        return absl::InvalidArgumentError(
            StrCat("IS-900 recording: bad stations '", *stations, "'"));
      }
      station_numbers.push_back(n);
    }
    if (*format != "binary" && *format != "ascii") {
      return absl::InvalidArgumentError(StrCat("IS-900 recording: unknown format '", *format, "'"));
    }
    if (*units != "inches" && *units != "centimetres") {
      return absl::InvalidArgumentError(StrCat("IS-900 recording: unknown units '", *units, "'"));
    }
    absl::StatusOr<is900::DecoderConfig> config = is900::DecoderConfig::ForStations(
        station_numbers, *output_list,
        *format == "binary" ? is900::Format::kBinary : is900::Format::kAscii,
        *units == "inches" ? is900::Units::kInches : is900::Units::kCentimetres);
    if (!config.ok()) return config.status();
    if (auto it = meta.find("min_tracking_status"); it != meta.end()) {
      if (!absl::SimpleAtoi(it->second, &config->min_tracking_status)) {
        return absl::InvalidArgumentError("IS-900 recording: bad min_tracking_status");
      }
    }
    absl::StatusOr<is900::Decoder> decoder = is900::Decoder::Create(*config);
    if (!decoder.ok()) return decoder.status();
    absl::StatusOr<StationMap> map =
        map_path.empty()
            ? (meta.count("station_map") ? StationMapFromMetadata(meta.at("station_map"))
                                         : absl::StatusOr<StationMap>(StationMap::Default()))
            : StationMap::Read(map_path);
    if (!map.ok()) return map.status();
    is900::TrackerFrame frame;
    if (auto it = meta.find("tracker_origin"); it != meta.end()) {
      std::vector<std::string> parts = absl::StrSplit(it->second, ',');
      if (parts.size() != 3 || !absl::SimpleAtod(parts[0], &frame.origin_server_m.x()) ||
          !absl::SimpleAtod(parts[1], &frame.origin_server_m.y()) ||
          !absl::SimpleAtod(parts[2], &frame.origin_server_m.z())) {
        return absl::InvalidArgumentError(
            StrCat("IS-900 recording: bad tracker_origin '", it->second, "'"));
      }
    }
    return std::unique_ptr<FrameSource>(
        new Is900ReplaySource(std::move(recording), realtime, *std::move(decoder), *map, frame));
  }

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, AgentFrame* frame) override {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (count_ == 0) {
      if (ended_) return ReadResult::kEnd;
      const auto left = std::max(std::chrono::milliseconds(0),
                                 std::chrono::duration_cast<std::chrono::milliseconds>(
                                     deadline - std::chrono::steady_clock::now()));
      std::string_view bytes;
      int64_t arrival_ns = 0;
      const ReadResult r = chunks_.Next(left, &bytes, &arrival_ns);
      if (r == ReadResult::kTimeout) return ReadResult::kTimeout;
      if (r == ReadResult::kEnd) {
        ended_ = true;
        if (assembler_.Flush(&scratch_)) Push(scratch_);
        continue;
      }
      decoder_.Feed(std::span(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()),
                    [&](const is900::StationRecord& record) {
                      StationSample sample;
                      sample.station = record.station;
                      sample.t_ns = arrival_ns;
                      SiteFromRecord(record, frame_, &sample.reading, &sample.status);
                      if (assembler_.Add(sample, &scratch_)) Push(scratch_);
                    });
      if (count_ == 0 && std::chrono::steady_clock::now() >= deadline) return ReadResult::kTimeout;
    }
    *frame = pending_[head_];
    head_ = (head_ + 1) % pending_.size();
    --count_;
    return ReadResult::kFrame;
  }

  std::string Describe() const override {
    return StrCat("replay of ", recording_.chunks.size(), " raw IS-900 chunks (",
                  recording_.bytes.size(), " bytes)",
                  chunks_realtime_ ? " at the recorded pace" : " as fast as possible");
  }

  SourceCounters counters() const override {
    const is900::DecoderStats& d = decoder_.stats();
    return {{"chunks", chunks_.delivered()},
            {"records", d.records},
            {"resyncs", d.resyncs},
            {"bytes_skipped", d.bytes_skipped},
            {"frames", assembler_.counters().frames},
            {"incomplete_frames", assembler_.counters().incomplete_frames}};
  }

 private:
  Is900ReplaySource(Recording recording, bool realtime, is900::Decoder decoder,
                    const StationMap& map, const is900::TrackerFrame& frame)
      : recording_(std::move(recording)),
        chunks_(&recording_, realtime),
        chunks_realtime_(realtime),
        decoder_(std::move(decoder)),
        assembler_(map),
        frame_(frame) {}

  void Push(const AgentFrame& f) {
    if (count_ == pending_.size()) {  // cannot happen for sane chunk sizes; keep the newest
      head_ = (head_ + 1) % pending_.size();
      --count_;
    }
    pending_[(head_ + count_) % pending_.size()] = f;
    ++count_;
  }

  Recording recording_;
  ReplayChunks chunks_;
  bool chunks_realtime_;
  is900::Decoder decoder_;
  FrameAssembler assembler_;
  is900::TrackerFrame frame_;
  std::array<AgentFrame, 64> pending_{};
  size_t head_ = 0;
  size_t count_ = 0;
  bool ended_ = false;
  AgentFrame scratch_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> MakeIs900ReplaySource(Recording recording,
                                                                   bool realtime,
                                                                   const std::string& map_path) {
  const auto it = recording.header.metadata.find("source");
  if (recording.header.kind != RecordingKind::kRawBytes || it == recording.header.metadata.end() ||
      it->second != "is900") {
    return absl::InvalidArgumentError(
        "replay: a raw recording must come from the IS-900 source (metadata source=is900)");
  }
  return Is900ReplaySource::Create(std::move(recording), realtime, map_path);
}

}  // namespace posecast::agent
