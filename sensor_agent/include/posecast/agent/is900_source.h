// The IS-900 source: posecast::is900::Is900Device (setup sequence, streaming decoder, watchdog,
// tracker → host clock) over a serial port or a TCP byte stream, its per-cycle frames mapped to
// the six sites through the station map and converted from the tracker frame (X forward,
// Y right, Z down, metres after the decoder's inch/cm conversion) to the server frame (metres,
// Y up) with is900::TrackerToServer and the tracker origin.
//
// Per site, from its station's state in the cycle:
//   fresh record       → the decoder's validity (position gated by tracking status ≥ 1),
//                        status from the tracking status byte (ClassifyTrackingStatus)
//   no record, silent  → invalid, DISCONNECTED (the watchdog's silence timeout passed)
//   no record          → invalid, NOT_TRACKING (missed this cycle)
//   no station mapped  → invalid, DISCONNECTED
// Capture time: the device's TrackerClock mapping of the cycle's tracker time (host steady
// clock), shifted to the Unix epoch.
//
// Raw recordings (--record) hold the bytes read after setup, with the decoder configuration in
// the metadata (RecordingMetadata); is900_replay.h decodes them again.
#ifndef POSECAST_AGENT_IS900_SOURCE_H_
#define POSECAST_AGENT_IS900_SOURCE_H_

#include <array>
#include <atomic>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"
#include "posecast/core/recording.h"
#include "posecast/core/station_map.h"
#include "posecast/is900/device.h"
#include "posecast/is900/frame_transform.h"
#include "posecast/is900/recording_decoder.h"

namespace posecast::agent {

struct Is900SourceOptions {
  std::string device;  // serial device (or pty link) …
  int baud = 115200;   // … at this rate; 0: probe the usual rates
  std::string tcp;     // or HOST:PORT of a serial-to-Ethernet bridge
  StationMap map = StationMap::Default();
  is900::Units units = is900::Units::kCentimetres;
  is900::Format format = is900::Format::kBinary;
  is900::TrackerFrame frame;  // tracker origin in the server frame
  absl::Duration silence_timeout = absl::Milliseconds(250);
};

class Is900Source : public FrameSource {
 public:
  // Opens the link and runs the setup sequence for the map's stations. Errors name the link and
  // the setup step.
  static absl::StatusOr<std::unique_ptr<Is900Source>> Open(const Is900SourceOptions& options);
  ~Is900Source() override;  // sends `c` (stop continuous output)

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override;
  SourceCounters counters() const override;
  bool supports_raw_tap() const override { return true; }
  void SetRawTap(RawTap* tap) override;
  std::map<std::string, std::string> RecordingMetadata() const override;

  const is900::Is900Device& device() const { return *device_; }

 private:
  class TapLink;
  Is900Source(const Is900SourceOptions& options, std::unique_ptr<is900::Is900Device> device,
              TapLink* tap_link, std::string link_description);

  Is900SourceOptions options_;
  std::unique_ptr<is900::Is900Device> device_;
  TapLink* tap_link_;  // owned by the device
  std::string link_description_;
  is900::CycleFrame cycle_;
  int64_t steady_to_unix_ns_ = 0;
  uint64_t frames_ = 0;
  uint64_t frames_with_silent_ = 0;
  uint64_t lost_samples_ = 0;  // fresh records with tracking status 0
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_IS900_SOURCE_H_
