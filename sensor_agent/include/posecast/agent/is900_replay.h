// The agent's replay of a raw IS-900 recording: a FrameSource that feeds the recorded chunks to
// is900::RecordingDecoder (posecast/is900/recording_decoder.h) at the recorded pace with
// `realtime`, else as fast as they are read, and stamps the frames with replay-time clocks.
// gRPC-free, in posecast_agent_core.
#ifndef POSECAST_AGENT_IS900_REPLAY_H_
#define POSECAST_AGENT_IS900_REPLAY_H_

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"
#include "posecast/core/recording.h"
#include "posecast/is900/recording_decoder.h"

namespace posecast::agent {

// `map_path` empty: the map stored in the recording. Fails like RecordingDecoder::Create.
absl::StatusOr<std::unique_ptr<FrameSource>> MakeIs900ReplaySource(Recording recording,
                                                                   bool realtime,
                                                                   const std::string& map_path);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_IS900_REPLAY_H_
