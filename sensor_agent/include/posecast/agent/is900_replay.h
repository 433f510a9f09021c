// Decoding a raw IS-900 recording (--record of an IS-900 source: the bytes read after setup, one
// chunk per read with its arrival time, the decoder configuration in the metadata) back into
// frames. Each chunk is fed to is900::Decoder as it arrived, records are grouped into frames by
// the station map (FrameAssembler, stamped with the chunk's arrival time) and converted from the
// tracker frame to the server frame like the live source's (Is900SiteReading).
//
// Two users: the agent's replay (MakeIs900ReplaySource, a FrameSource paced like the original
// reads and stamped with replay-time clocks) and offline tools (DecodeIs900Recording: every
// frame at once, stamped with the times it was recorded at, e.g. `posecast-db solve`).
//
// gRPC-free, in posecast_agent_core.
#ifndef POSECAST_AGENT_IS900_REPLAY_H_
#define POSECAST_AGENT_IS900_REPLAY_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/statusor.h"
#include "posecast/agent/frame.h"
#include "posecast/agent/frame_assembler.h"
#include "posecast/agent/recording.h"
#include "posecast/agent/source.h"
#include "posecast/agent/station_map.h"
#include "posecast/is900/decoder.h"
#include "posecast/is900/frame_transform.h"

namespace posecast::agent {

// A decoded record → a site reading in the server frame and its status: the decoder's validity,
// the position invalid when the tracking status says the station is not tracking.
void Is900SiteReading(const is900::StationRecord& record, const is900::TrackerFrame& frame,
                      SiteReading* site, TrackerStatus* status);

// "1:head,2:torso,…" — the station map in one metadata value, and back.
std::string StationMapToMetadata(const StationMap& map);
absl::StatusOr<StationMap> StationMapFromMetadata(const std::string& value);

class Is900RecordingDecoder {
 public:
  using Emit = absl::FunctionRef<void(const AgentFrame& frame)>;

  // The decoder configuration, station map and tracker origin from a raw recording's metadata
  // (source=is900, format, units, output_list, stations, optional min_tracking_status,
  // station_map, tracker_origin); `map_path` non-empty overrides the recorded map. Fails naming
  // the missing or malformed key.
  static absl::StatusOr<Is900RecordingDecoder> Create(const RecordingHeader& header,
                                                      const std::string& map_path);

  // One chunk as it arrived at `arrival_unix_ns`; emits every frame it completes.
  void Feed(std::string_view bytes, int64_t arrival_unix_ns, Emit emit);
  // The end of the recording: emits the frame collected so far, if any.
  void Finish(Emit emit);

  // chunks (fed), records, resyncs, bytes_skipped, frames, incomplete_frames.
  SourceCounters counters() const;

 private:
  Is900RecordingDecoder(is900::Decoder decoder, const StationMap& map,
                        const is900::TrackerFrame& frame)
      : decoder_(std::move(decoder)), assembler_(map), frame_(frame) {}

  is900::Decoder decoder_;
  FrameAssembler assembler_;
  is900::TrackerFrame frame_;
  AgentFrame scratch_;
  uint64_t chunks_ = 0;
};

// A FrameSource decoding a raw IS-900 recording again, chunk by chunk (ReplayChunks: at the
// recorded pace with `realtime`, else as fast as it is read), with replay-time stamps.
// `map_path` empty: the map stored in the recording.
absl::StatusOr<std::unique_ptr<FrameSource>> MakeIs900ReplaySource(Recording recording,
                                                                   bool realtime,
                                                                   const std::string& map_path);

struct DecodedRecording {
  // As a frame recording holds them: t_ns the read's time since the recording's start, the
  // frame's capture time the recording's start + that.
  std::vector<RecordedFrame> frames;
  SourceCounters counters;  // the decoder's, as above
};

// Every frame of a raw IS-900 recording, stamped with the times the agent recorded (the frames a
// live agent would have assembled from those reads, up to the grouping at gaps: see
// docs/agent.md). Fails like Is900RecordingDecoder::Create, or on a recording that is not raw
// IS-900 bytes.
absl::StatusOr<DecodedRecording> DecodeIs900Recording(const Recording& recording,
                                                      const std::string& map_path);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_IS900_REPLAY_H_
