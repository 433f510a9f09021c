// Fuzzes the VMC tracker input (posecast/agent/vmc_input.h), the UDP datagrams anyone on the
// network can send to `posecast-agent vmc`: the OSC decoder and the frame assembler. Byte 0 of
// the input picks the tracker map's serials; the rest is one datagram. An error must name the
// byte offset; a decoded pose's serial lies inside the datagram; decoding is deterministic (the
// same poses twice); a frame's valid sites are finite, its orientations away from zero, OK; its
// invalid sites are DISCONNECTED (not heard) or NOT_TRACKING (heard with unusable values).
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fuzz_check.h"
#include "posecast/agent/vmc_input.h"

namespace {

using posecast::TrackedFrame;
using posecast::TrackerStatus;
using posecast::agent::DecodeVmcDatagram;
using posecast::agent::VmcDecodeCounts;
using posecast::agent::VmcFrameAssembler;
using posecast::agent::VmcTrackerMap;
using posecast::agent::VmcTrackerPose;
using posecast::fuzz::Fail;

struct Seen {
  std::string serial;
  std::array<float, 7> values;
};

std::vector<Seen> Decode(std::span<const uint8_t> d, absl::Status* status) {
  std::vector<Seen> out;
  VmcDecodeCounts counts;
  *status = DecodeVmcDatagram(
      d,
      [&](const VmcTrackerPose& p) {
        const auto* begin = reinterpret_cast<const char*>(d.data());
        if (p.serial.data() < begin || p.serial.data() + p.serial.size() > begin + d.size()) {
          Fail("serial outside the datagram", std::string(begin, d.size()));
        }
        out.push_back({std::string(p.serial),
                       {p.position[0], p.position[1], p.position[2], p.rotation_xyzw[0],
                        p.rotation_xyzw[1], p.rotation_xyzw[2], p.rotation_xyzw[3]}});
      },
      &counts);
  if (counts.tracker_messages != out.size()) {
    Fail("tracker_messages does not count the poses", std::string());
  }
  return out;
}

bool SameBits(const std::vector<Seen>& a, const std::vector<Seen>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].serial != b[i].serial) return false;
    for (int k = 0; k < 7; ++k) {
      if (std::bit_cast<uint32_t>(a[i].values[k]) != std::bit_cast<uint32_t>(b[i].values[k])) {
        return false;
      }
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::span<const uint8_t> datagram(data + 1, size - 1);
  const std::string input(reinterpret_cast<const char*>(datagram.data()), datagram.size());
  absl::Status first, second;
  const std::vector<Seen> a = Decode(datagram, &first);
  const std::vector<Seen> b = Decode(datagram, &second);
  if (first != second || !SameBits(a, b)) Fail("decoding is not deterministic", input);
  if (!first.ok() && std::string(first.message()).find("VMC datagram") == std::string::npos) {
    Fail("error does not say where", std::string(first.message()));
  }

  const std::string map_text = (data[0] & 1) != 0
                                   ? "HMD head\nT1 torso\nL left_hand\nR right_hand\n"
                                     "LA left_ankle\nRA right_ankle\n"
                                   : "# serials the seeds use\nLHR-1 torso\nHMD head\n";
  absl::StatusOr<VmcTrackerMap> map = VmcTrackerMap::Parse(map_text, "fuzz.map");
  if (!map.ok()) Fail("the fuzzer's map does not parse", std::string(map.status().message()));
  VmcFrameAssembler assembler(*map, std::chrono::milliseconds(250));
  TrackedFrame frame;
  // The same datagram twice, 100 ms apart: the second frame keeps every site live.
  for (int64_t t : {int64_t{1'000'000'000}, int64_t{1'100'000'000}}) {
    if (!assembler.Feed(datagram, t, &frame)) continue;
    if (frame.t_capture_ns != t) Fail("frame not stamped with the arrival", input);
    for (int s = 0; s < posecast::kNumSensorSites; ++s) {
      const posecast::SiteReading& r = frame.sites[s];
      if (r.position_valid && !r.position_m.allFinite()) Fail("valid position not finite", input);
      if (r.orientation_valid &&
          (!r.orientation.coeffs().allFinite() || r.orientation.norm() < 0.5)) {
        Fail("valid orientation not finite or near zero", input);
      }
      const bool any = r.position_valid || r.orientation_valid;
      const TrackerStatus status = frame.status[s];
      if (!any && status != TrackerStatus::kDisconnected && status != TrackerStatus::kNotTracking) {
        Fail("invalid site neither DISCONNECTED nor NOT_TRACKING", input);
      }
      if (any && status != TrackerStatus::kOk) Fail("valid site not OK", input);
    }
  }
  const auto& c = assembler.counts();
  if (c.datagrams != 2 || c.frames > 2) Fail("counts wrong", input);
  return 0;
}
