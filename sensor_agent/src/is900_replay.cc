#include "posecast/agent/is900_replay.h"

#include <array>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/agent/replay.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {

void Is900SiteReading(const is900::StationRecord& record, const is900::TrackerFrame& frame,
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

absl::StatusOr<Is900RecordingDecoder> Is900RecordingDecoder::Create(const RecordingHeader& header,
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
  absl::StatusOr<is900::OutputList> output_list = is900::OutputList::Parse(*list);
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
  return Is900RecordingDecoder(*std::move(decoder), *map, frame);
}

void Is900RecordingDecoder::Feed(std::string_view bytes, int64_t arrival_unix_ns, Emit emit) {
  ++chunks_;
  decoder_.Feed(std::span(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()),
                [&](const is900::StationRecord& record) {
                  StationSample sample;
                  sample.station = record.station;
                  sample.t_ns = arrival_unix_ns;
                  Is900SiteReading(record, frame_, &sample.reading, &sample.status);
                  if (assembler_.Add(sample, &scratch_)) emit(scratch_);
                });
}

void Is900RecordingDecoder::Finish(Emit emit) {
  if (assembler_.Flush(&scratch_)) emit(scratch_);
}

SourceCounters Is900RecordingDecoder::counters() const {
  const is900::DecoderStats& d = decoder_.stats();
  return {{"chunks", chunks_},
          {"records", d.records},
          {"resyncs", d.resyncs},
          {"bytes_skipped", d.bytes_skipped},
          {"frames", assembler_.counters().frames},
          {"incomplete_frames", assembler_.counters().incomplete_frames}};
}

namespace {

class Is900ReplaySource : public FrameSource {
 public:
  Is900ReplaySource(Recording recording, bool realtime, Is900RecordingDecoder decoder)
      : recording_(std::move(recording)),
        chunks_(&recording_, realtime),
        realtime_(realtime),
        decoder_(std::move(decoder)) {}

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, AgentFrame* frame) override {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    const auto push = [this](const AgentFrame& f) { Push(f); };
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
        decoder_.Finish(push);
        continue;
      }
      decoder_.Feed(bytes, arrival_ns, push);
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
                  realtime_ ? " at the recorded pace" : " as fast as possible");
  }

  SourceCounters counters() const override { return decoder_.counters(); }

 private:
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
  bool realtime_;
  Is900RecordingDecoder decoder_;
  std::array<AgentFrame, 64> pending_{};
  size_t head_ = 0;
  size_t count_ = 0;
  bool ended_ = false;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FrameSource>> MakeIs900ReplaySource(Recording recording,
                                                                   bool realtime,
                                                                   const std::string& map_path) {
  absl::StatusOr<Is900RecordingDecoder> decoder =
      Is900RecordingDecoder::Create(recording.header, map_path);
  if (!decoder.ok()) return decoder.status();
  return std::unique_ptr<FrameSource>(
      new Is900ReplaySource(std::move(recording), realtime, *std::move(decoder)));
}

absl::StatusOr<DecodedRecording> DecodeIs900Recording(const Recording& recording,
                                                      const std::string& map_path) {
  absl::StatusOr<Is900RecordingDecoder> decoder =
      Is900RecordingDecoder::Create(recording.header, map_path);
  if (!decoder.ok()) return decoder.status();
  DecodedRecording out;
  const int64_t start = recording.header.start_unix_ns;
  const auto keep = [&](const AgentFrame& f) { out.frames.push_back({f.t_capture_ns - start, f}); };
  for (const RecordedChunk& chunk : recording.chunks) {
    decoder->Feed(recording.chunk_bytes(chunk), start + chunk.t_ns, keep);
  }
  decoder->Finish(keep);
  out.counters = decoder->counters();
  return out;
}

}  // namespace posecast::agent
