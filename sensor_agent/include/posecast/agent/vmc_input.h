// VMC tracker input (the VMC protocol's "Virtual Motion Capture → tracker" messages that
// SteamVR/VMC tracker apps send over OSC/UDP): decoding, the serial → site map, and assembling
// six-site frames. gRPC-free and socket-free (the source in vmc_source.h owns the socket), so
// that the fuzzer (tests/fuzz/vmc_fuzzer.cc) reaches all of it.
//
// Messages read (every other address is counted and ignored):
//   /VMC/Ext/Hmd/Pos  s f f f f f f f   serial, position x y z (m), rotation x y z w
//   /VMC/Ext/Con/Pos  (the same)        controllers
//   /VMC/Ext/Tra/Pos  (the same)        trackers
// in OSC 1.0 messages or bundles (nested bundles too, up to kMaxVmcBundleDepth). Values are in
// Unity's axes (left-handed, Y up); posecast's (right-handed, Y up) are reached by negating X:
// positions (x, y, z) → (−x, y, z), quaternions (w, x, y, z) → (w, x, −y, −z). The conversion is
// sign flips only, so the float32 values arrive exactly.
//
// Frames: a bundle is one frame (the state after all its messages, stamped with its arrival
// time). Messages that arrive on their own update the state; a frame is made when a serial
// repeats since the previous frame (the sender started its next round), holding the state
// before that message. A site is valid when its tracker's latest sample is at most
// `stale_after` older than the frame; otherwise (or when no tracker is mapped to it, or none
// arrived yet) it is sent invalid with status DISCONNECTED. A tracker heard with neither a usable
// position nor a usable rotation (SiteReadingFromVmc) is NOT_TRACKING.
#ifndef POSECAST_AGENT_VMC_INPUT_H_
#define POSECAST_AGENT_VMC_INPUT_H_

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/tracked_frame.h"

namespace posecast::agent {

inline constexpr int kMaxVmcBundleDepth = 8;

enum class VmcDevice : uint8_t { kHmd, kController, kTracker };

// One tracker message as sent (Unity axes, float32). `serial` points into the datagram.
struct VmcTrackerPose {
  VmcDevice device = VmcDevice::kTracker;
  std::string_view serial;
  std::array<float, 3> position{};
  std::array<float, 4> rotation_xyzw{};
};

struct VmcDecodeCounts {
  uint64_t bundles = 0;
  uint64_t messages = 0;
  uint64_t tracker_messages = 0;
  uint64_t ignored_messages = 0;  // other addresses
};

// Decodes one datagram, calling `on_pose` for each tracker message in order. Fails (having
// reported the messages before the fault) naming the byte offset and what was expected: a
// truncated or unterminated string, a size that does not fit, an argument list other than
// "sfffffff" for a tracker address, bundles nested deeper than kMaxVmcBundleDepth.
absl::Status DecodeVmcDatagram(std::span<const uint8_t> datagram,
                               const std::function<void(const VmcTrackerPose&)>& on_pose,
                               VmcDecodeCounts* counts);

// posecast's reading of a VMC pose: position (−x, y, z), orientation (w, x, −y, −z). A
// non-finite position or a rotation that is not finite or has |q| < 0.5 is left invalid.
SiteReading SiteReadingFromVmc(const VmcTrackerPose& pose);

// Which tracker serial is strapped to which site. Text, one assignment per line, `#` starts a
// comment, a serial is one token (VMC serials such as "LHR-1A2B3C4D" have no blanks):
//
//   # serial        site
//   HMD             head
//   LHR-00000001    torso
//
// Errors name `source`, the line and what was expected (two fields, a known site, a serial or a
// site given twice, at least one assignment).
class VmcTrackerMap {
 public:
  static absl::StatusOr<VmcTrackerMap> Parse(std::string_view text, std::string_view source);
  static absl::StatusOr<VmcTrackerMap> Read(const std::string& path);
  std::optional<SensorSite> SiteOf(std::string_view serial) const;
  std::optional<std::string> SerialOf(SensorSite site) const;

 private:
  std::map<std::string, SensorSite, std::less<>> site_of_serial_;
};

struct VmcAssemblerCounts {
  VmcDecodeCounts decode;
  uint64_t datagrams = 0;
  uint64_t bad_datagrams = 0;
  uint64_t unknown_serials = 0;  // tracker messages whose serial the map does not name
  uint64_t frames = 0;
};

class VmcFrameAssembler {
 public:
  VmcFrameAssembler(VmcTrackerMap map, std::chrono::nanoseconds stale_after);
  // Feeds one datagram that arrived at `arrival_unix_ns`. True when a frame is ready in
  // *frame. A datagram that does not decode is counted (bad_datagrams) and its valid part kept;
  // the error is returned for the log.
  bool Feed(std::span<const uint8_t> datagram, int64_t arrival_unix_ns, TrackedFrame* frame,
            absl::Status* error = nullptr);
  const VmcAssemblerCounts& counts() const { return counts_; }
  const VmcTrackerMap& map() const { return map_; }

 private:
  struct SiteState {
    SiteReading reading;
    int64_t updated_unix_ns = 0;  // 0: never
    bool fresh = false;           // updated since the last frame
  };
  void MakeFrame(int64_t t_unix_ns, TrackedFrame* frame);

  VmcTrackerMap map_;
  int64_t stale_after_ns_;
  std::array<SiteState, kNumSensorSites> sites_{};
  VmcAssemblerCounts counts_;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_VMC_INPUT_H_
