#include "posecast/is900/recording_decoder.h"

#include <array>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {

void ToSiteReading(const StationRecord& record, const TrackerFrame& frame, SiteReading* site,
                   TrackerStatus* status) {
  const Pose server = TrackerToServer({record.position_m, record.orientation}, frame);
  site->position_m = server.position_m;
  site->orientation = server.orientation;
  site->position_valid = record.position_valid;
  site->orientation_valid = record.orientation_valid;
  *status = record.has_tracking_status ? ClassifyTrackingStatus(record.tracking_status)
                                       : TrackerStatus::kOk;
  if (*status == TrackerStatus::kNotTracking) site->position_valid = false;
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

absl::StatusOr<RecordingDecoder> RecordingDecoder::Create(const RecordingHeader& header,
                                                          const std::string& map_path) {
  const auto source = header.metadata.find("source");
  if (header.kind != RecordingKind::kRawBytes || source == header.metadata.end() ||
      source->second != "is900") {
    return absl::InvalidArgumentError(
        "a raw recording must come from the IS-900 source (metadata source=is900)");
  }
  const auto& meta = header.metadata;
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
  absl::StatusOr<OutputList> output_list = OutputList::Parse(*list);
  if (!output_list.ok()) return output_list.status();
  std::vector<int> station_numbers;
  for (absl::string_view s : absl::StrSplit(*stations, ',', absl::SkipEmpty())) {
    int n = 0;
    if (!absl::SimpleAtoi(s, &n)) {
      return absl::InvalidArgumentError(StrCat("IS-900 recording: bad stations '", *stations, "'"));
    }
    station_numbers.push_back(n);
  }
  if (*format != "binary" && *format != "ascii") {
    return absl::InvalidArgumentError(StrCat("IS-900 recording: unknown format '", *format, "'"));
  }
  if (*units != "inches" && *units != "centimetres") {
    return absl::InvalidArgumentError(StrCat("IS-900 recording: unknown units '", *units, "'"));
  }
  absl::StatusOr<DecoderConfig> config = DecoderConfig::ForStations(
      station_numbers, *output_list, *format == "binary" ? Format::kBinary : Format::kAscii,
      *units == "inches" ? Units::kInches : Units::kCentimetres);
  if (!config.ok()) return config.status();
  if (auto it = meta.find("min_tracking_status"); it != meta.end()) {
    if (!absl::SimpleAtoi(it->second, &config->min_tracking_status)) {
      return absl::InvalidArgumentError("IS-900 recording: bad min_tracking_status");
    }
  }
  absl::StatusOr<Decoder> decoder = Decoder::Create(*config);
  if (!decoder.ok()) return decoder.status();
  absl::StatusOr<StationMap> map =
      map_path.empty()
          ? (meta.count("station_map") ? StationMapFromMetadata(meta.at("station_map"))
                                       : absl::StatusOr<StationMap>(StationMap::Default()))
          : StationMap::Read(map_path);
  if (!map.ok()) return map.status();
  TrackerFrame frame;
  if (auto it = meta.find("tracker_origin"); it != meta.end()) {
    std::vector<std::string> parts = absl::StrSplit(it->second, ',');
    if (parts.size() != 3 || !absl::SimpleAtod(parts[0], &frame.origin_server_m.x()) ||
        !absl::SimpleAtod(parts[1], &frame.origin_server_m.y()) ||
        !absl::SimpleAtod(parts[2], &frame.origin_server_m.z())) {
      return absl::InvalidArgumentError(
          StrCat("IS-900 recording: bad tracker_origin '", it->second, "'"));
    }
  }
  return RecordingDecoder(*std::move(decoder), *map, frame);
}

void RecordingDecoder::Feed(std::string_view bytes, int64_t arrival_unix_ns, Emit emit) {
  ++chunks_;
  decoder_.Feed(std::span(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()),
                [&](const StationRecord& record) {
                  StationSample sample;
                  sample.station = record.station;
                  sample.t_ns = arrival_unix_ns;
                  ToSiteReading(record, frame_, &sample.reading, &sample.status);
                  if (assembler_.Add(sample, &scratch_)) emit(scratch_);
                });
}

void RecordingDecoder::Finish(Emit emit) {
  if (assembler_.Flush(&scratch_)) emit(scratch_);
}

DecodeCounters RecordingDecoder::counters() const {
  const DecoderStats& d = decoder_.stats();
  return {{"chunks", chunks_},
          {"records", d.records},
          {"resyncs", d.resyncs},
          {"bytes_skipped", d.bytes_skipped},
          {"frames", assembler_.counters().frames},
          {"incomplete_frames", assembler_.counters().incomplete_frames}};
}

absl::StatusOr<DecodedRecording> DecodeRecording(const Recording& recording,
                                                 const std::string& map_path) {
  absl::StatusOr<RecordingDecoder> decoder = RecordingDecoder::Create(recording.header, map_path);
  if (!decoder.ok()) return decoder.status();
  DecodedRecording out;
  const int64_t start = recording.header.start_unix_ns;
  const auto keep = [&](const TrackedFrame& f) {
    out.frames.push_back({f.t_capture_ns - start, f});
  };
  for (const RecordedChunk& chunk : recording.chunks) {
    decoder->Feed(recording.chunk_bytes(chunk), start + chunk.t_ns, keep);
  }
  decoder->Finish(keep);
  out.counters = decoder->counters();
  return out;
}

}  // namespace posecast::is900
