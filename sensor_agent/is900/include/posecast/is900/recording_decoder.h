// Decoding a raw IS-900 recording (--record of an IS-900 source: the bytes read after setup, one
// chunk per read with its arrival time, the decoder configuration in the metadata; the .pcrec
// format of posecast/core/recording.h) back into tracked frames. Each chunk is fed to Decoder as
// it arrived, records are grouped into frames by the station map (core's FrameAssembler,
// stamped with the chunk's arrival time) and converted from the tracker frame to the server
// frame like the live source's (ToSiteReading).
//
// Two users: the agent's replay (posecast-agent replay: a frame source paced like the original
// reads, stamped with replay-time clocks) and offline tools (DecodeRecording: every frame at
// once, stamped with the times it was recorded at, e.g. `posecast-db solve`). gRPC-free.
#ifndef POSECAST_IS900_RECORDING_DECODER_H_
#define POSECAST_IS900_RECORDING_DECODER_H_

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "posecast/core/frame_assembler.h"
#include "posecast/core/recording.h"
#include "posecast/core/station_map.h"
#include "posecast/core/tracked_frame.h"
#include "posecast/is900/decoder.h"
#include "posecast/is900/frame_transform.h"

namespace posecast::is900 {

// A decoded record → a site reading in the server frame and its status: the decoder's validity,
// the position invalid when the tracking status says the station is not tracking.
void ToSiteReading(const StationRecord& record, const TrackerFrame& frame, SiteReading* site,
                   TrackerStatus* status);

// "1:head,2:torso,…" — the station map in one metadata value, and back.
std::string StationMapToMetadata(const StationMap& map);
absl::StatusOr<StationMap> StationMapFromMetadata(const std::string& value);

// Named counts of what a decoding saw (snake_case names; the agent reports them as its source
// counters): chunks (fed), records, resyncs, bytes_skipped, frames, incomplete_frames.
using DecodeCounters = std::map<std::string, uint64_t>;

class RecordingDecoder {
 public:
  using Emit = absl::FunctionRef<void(const TrackedFrame& frame)>;

  // The decoder configuration, station map and tracker origin from a raw recording's metadata
  // (source=is900, format, units, output_list, stations, optional min_tracking_status,
  // station_map, tracker_origin); `map_path` non-empty overrides the recorded map. Fails naming
  // the missing or malformed key.
  static absl::StatusOr<RecordingDecoder> Create(const RecordingHeader& header,
                                                 const std::string& map_path);

  // One chunk as it arrived at `arrival_unix_ns`; emits every frame it completes.
  void Feed(std::string_view bytes, int64_t arrival_unix_ns, Emit emit);
  // The end of the recording: emits the frame collected so far, if any.
  void Finish(Emit emit);

  DecodeCounters counters() const;

 private:
  RecordingDecoder(Decoder decoder, const StationMap& map, const TrackerFrame& frame)
      : decoder_(std::move(decoder)), assembler_(map), frame_(frame) {}

  Decoder decoder_;
  FrameAssembler assembler_;
  TrackerFrame frame_;
  TrackedFrame scratch_;
  uint64_t chunks_ = 0;
};

struct DecodedRecording {
  // As a frame recording holds them: t_ns the read's time since the recording's start, the
  // frame's capture time the recording's start + that.
  std::vector<RecordedFrame> frames;
  DecodeCounters counters;  // the decoder's, as above
};

// Every frame of a raw IS-900 recording, stamped with the times the agent recorded (the frames a
// live agent would have assembled from those reads, up to the grouping at gaps: see
// docs/agent.md). Fails like RecordingDecoder::Create, or on a recording that is not raw
// IS-900 bytes.
absl::StatusOr<DecodedRecording> DecodeRecording(const Recording& recording,
                                                 const std::string& map_path);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_RECORDING_DECODER_H_
