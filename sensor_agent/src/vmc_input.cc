#include "posecast/agent/vmc_input.h"

#include <bit>
#include <cmath>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_split.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

// A bounds-checked reader of one OSC packet: every field 4-byte aligned, big-endian.
class OscReader {
 public:
  OscReader(std::span<const uint8_t> bytes, size_t base) : bytes_(bytes), base_(base) {}
  size_t offset() const { return base_ + pos_; }
  bool done() const { return pos_ == bytes_.size(); }

  absl::Status String(std::string_view* out, std::string_view what) {
    size_t end = pos_;
    while (end < bytes_.size() && bytes_[end] != 0) ++end;
    if (end == bytes_.size()) {
      return Error(StrCat("expected ", what, " (a NUL-terminated OSC string)"));
    }
    *out = std::string_view(reinterpret_cast<const char*>(bytes_.data()) + pos_, end - pos_);
    const size_t next = (end / 4 + 1) * 4;  // the NUL and the padding
    if (next > bytes_.size()) return Error(StrCat("expected the padding of ", what));
    pos_ = next;
    return absl::OkStatus();
  }
  absl::Status U32(uint32_t* out, std::string_view what) {
    if (bytes_.size() - pos_ < 4) return Error(StrCat("expected ", what, " (4 bytes)"));
    *out = uint32_t{bytes_[pos_]} << 24 | uint32_t{bytes_[pos_ + 1]} << 16 |
           uint32_t{bytes_[pos_ + 2]} << 8 | uint32_t{bytes_[pos_ + 3]};
    pos_ += 4;
    return absl::OkStatus();
  }
  absl::Status Skip(size_t n, std::string_view what) {
    if (bytes_.size() - pos_ < n) return Error(StrCat("expected ", what));
    pos_ += n;
    return absl::OkStatus();
  }
  std::span<const uint8_t> Take(size_t n) {
    const std::span<const uint8_t> out = bytes_.subspan(pos_, n);
    pos_ += n;
    return out;
  }
  size_t remaining() const { return bytes_.size() - pos_; }
  absl::Status Error(std::string_view what) const {
    return absl::InvalidArgumentError(StrCat("VMC datagram byte ", offset(), ": ", what));
  }

 private:
  std::span<const uint8_t> bytes_;
  size_t base_;
  size_t pos_ = 0;
};

std::optional<VmcDevice> DeviceOf(std::string_view address) {
  if (address == "/VMC/Ext/Tra/Pos") return VmcDevice::kTracker;
  if (address == "/VMC/Ext/Hmd/Pos") return VmcDevice::kHmd;
  if (address == "/VMC/Ext/Con/Pos") return VmcDevice::kController;
  return std::nullopt;
}

// Skips one argument of type `tag`; false for a tag this decoder does not know the size of.
absl::Status SkipArgument(char tag, OscReader* r) {
  uint32_t n = 0;
  std::string_view s;
  switch (tag) {
    case 'i':
    case 'f':
    case 'c':
    case 'r':
    case 'm':
      return r->Skip(4, StrCat("a 4-byte '", std::string(1, tag), "' argument"));
    case 'h':
    case 't':
    case 'd':
      return r->Skip(8, StrCat("an 8-byte '", std::string(1, tag), "' argument"));
    case 's':
    case 'S':
      return r->String(&s, "a string argument");
    case 'b':
      if (absl::Status st = r->U32(&n, "a blob size"); !st.ok()) return st;
      if (n > r->remaining() || (n + 3) / 4 * 4 > r->remaining()) {
        return r->Error(StrCat("a blob of ", n, " bytes does not fit"));
      }
      return r->Skip((n + 3) / 4 * 4, "a blob");
    case 'T':
    case 'F':
    case 'N':
    case 'I':
    case '[':
    case ']':
      return absl::OkStatus();
    default:
      return r->Error(StrCat("unknown OSC type tag '", std::string(1, tag), "'"));
  }
}

absl::Status DecodeMessage(std::span<const uint8_t> bytes, size_t base,
                           const std::function<void(const VmcTrackerPose&)>& on_pose,
                           VmcDecodeCounts* counts) {
  OscReader r(bytes, base);
  std::string_view address, tags;
  if (absl::Status s = r.String(&address, "an OSC address"); !s.ok()) return s;
  if (address.empty() || address[0] != '/') {
    return absl::InvalidArgumentError(
        StrCat("VMC datagram byte ", base, ": expected an OSC address starting with '/'"));
  }
  ++counts->messages;
  const std::optional<VmcDevice> device = DeviceOf(address);
  if (r.done()) {
    // OSC 1.0 allows a message without a type tag string (older senders).
    if (device) {
      return r.Error(StrCat(address, ": expected the type tags \",sfffffff\""));
    }
    ++counts->ignored_messages;
    return absl::OkStatus();
  }
  if (absl::Status s = r.String(&tags, "the type tag string"); !s.ok()) return s;
  if (tags.empty() || tags[0] != ',') return r.Error("expected type tags starting with ','");
  if (!device) {
    ++counts->ignored_messages;
    for (char tag : tags.substr(1)) {
      if (absl::Status s = SkipArgument(tag, &r); !s.ok()) return s;
    }
    return absl::OkStatus();
  }
  if (tags != ",sfffffff") {
    return r.Error(StrCat(address,
                          ": expected the type tags \",sfffffff\" (serial, position, "
                          "rotation x y z w), got \"",
                          tags, "\""));
  }
  VmcTrackerPose pose;
  pose.device = *device;
  if (absl::Status s = r.String(&pose.serial, "the serial"); !s.ok()) return s;
  float values[7];
  for (float& v : values) {
    uint32_t bits = 0;
    if (absl::Status s = r.U32(&bits, "a float argument"); !s.ok()) return s;
    v = std::bit_cast<float>(bits);
  }
  pose.position = {values[0], values[1], values[2]};
  pose.rotation_xyzw = {values[3], values[4], values[5], values[6]};
  ++counts->tracker_messages;
  on_pose(pose);
  return absl::OkStatus();
}

absl::Status DecodePacket(std::span<const uint8_t> bytes, size_t base, int depth,
                          const std::function<void(const VmcTrackerPose&)>& on_pose,
                          VmcDecodeCounts* counts) {
  if (bytes.empty()) {
    return absl::InvalidArgumentError(StrCat("VMC datagram byte ", base, ": empty OSC packet"));
  }
  if (bytes[0] != '#') return DecodeMessage(bytes, base, on_pose, counts);
  OscReader r(bytes, base);
  std::string_view tag;
  if (absl::Status s = r.String(&tag, "\"#bundle\""); !s.ok()) return s;
  if (tag != "#bundle") return r.Error("expected \"#bundle\" or an OSC address");
  if (depth >= kMaxVmcBundleDepth) {
    return r.Error(StrCat("bundles nested deeper than ", kMaxVmcBundleDepth));
  }
  if (absl::Status s = r.Skip(8, "the bundle's timetag (8 bytes)"); !s.ok()) return s;
  ++counts->bundles;
  while (!r.done()) {
    uint32_t size = 0;
    if (absl::Status s = r.U32(&size, "a bundle element's size"); !s.ok()) return s;
    if (size > r.remaining() || size % 4 != 0) {
      return r.Error(StrCat("a bundle element of ", size, " bytes (",
                            size % 4 != 0 ? "not a multiple of 4" : "does not fit", ")"));
    }
    const size_t at = r.offset();
    if (absl::Status s = DecodePacket(r.Take(size), at, depth + 1, on_pose, counts); !s.ok()) {
      return s;
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status DecodeVmcDatagram(std::span<const uint8_t> datagram,
                               const std::function<void(const VmcTrackerPose&)>& on_pose,
                               VmcDecodeCounts* counts) {
  if (datagram.size() % 4 != 0) {
    return absl::InvalidArgumentError(
        StrCat("VMC datagram of ", datagram.size(), " bytes: OSC packets are multiples of 4"));
  }
  return DecodePacket(datagram, 0, 0, on_pose, counts);
}

SiteReading SiteReadingFromVmc(const VmcTrackerPose& pose) {
  SiteReading out;
  const auto& p = pose.position;
  out.position_m = Eigen::Vector3d(-double{p[0]}, double{p[1]}, double{p[2]});
  out.position_valid = out.position_m.allFinite();
  const auto& q = pose.rotation_xyzw;
  out.orientation = Eigen::Quaterniond(double{q[3]}, double{q[0]}, -double{q[1]}, -double{q[2]});
  out.orientation_valid = out.orientation.coeffs().allFinite() && out.orientation.norm() >= 0.5;
  if (!out.position_valid) out.position_m.setZero();
  if (!out.orientation_valid) out.orientation = Eigen::Quaterniond::Identity();
  return out;
}

absl::StatusOr<VmcTrackerMap> VmcTrackerMap::Parse(std::string_view text, std::string_view source) {
  VmcTrackerMap map;
  std::array<int, kNumSensorSites> line_of_site{};
  std::map<std::string, int, std::less<>> line_of_serial;
  int line_number = 0;
  for (absl::string_view raw : absl::StrSplit(absl::string_view(text.data(), text.size()), '\n')) {
    ++line_number;
    absl::string_view line = absl::StripAsciiWhitespace(raw.substr(0, raw.find('#')));
    if (line.empty()) continue;
    const std::vector<absl::string_view> fields =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    const std::string where = StrCat(source, ":", line_number, ": ");
    if (fields.size() != 2) {
      return absl::InvalidArgumentError(
          StrCat(where, "expected '<serial> <site>', got '", std::string(line), "'"));
    }
    const std::string serial(fields[0]);
    const std::optional<SensorSite> site = ParseSensorSite(absl::AsciiStrToLower(fields[1]));
    if (!site) {
      std::string sites;
      for (SensorSite s : kAllSensorSites)
        sites += StrCat(sites.empty() ? "" : ", ", SensorSiteName(s));
      return absl::InvalidArgumentError(StrCat(where, "unknown site '", std::string(fields[1]),
                                               "' (expected one of ", sites, ")"));
    }
    if (auto it = line_of_serial.find(serial); it != line_of_serial.end()) {
      return absl::InvalidArgumentError(
          StrCat(where, "serial '", serial, "' is already mapped on line ", it->second));
    }
    int& site_line = line_of_site[static_cast<int>(*site)];
    if (site_line != 0) {
      return absl::InvalidArgumentError(
          StrCat(where, "site ", SensorSiteName(*site), " is already mapped on line ", site_line));
    }
    site_line = line_number;
    line_of_serial[serial] = line_number;
    map.site_of_serial_[serial] = *site;
  }
  if (map.site_of_serial_.empty()) {
    return absl::InvalidArgumentError(
        StrCat(source, ": no assignment; expected lines '<serial> <site>'"));
  }
  return map;
}

absl::StatusOr<VmcTrackerMap> VmcTrackerMap::Read(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  return Parse(*text, path);
}

std::optional<SensorSite> VmcTrackerMap::SiteOf(std::string_view serial) const {
  const auto it = site_of_serial_.find(serial);
  if (it == site_of_serial_.end()) return std::nullopt;
  return it->second;
}

std::optional<std::string> VmcTrackerMap::SerialOf(SensorSite site) const {
  for (const auto& [serial, s] : site_of_serial_) {
    if (s == site) return serial;
  }
  return std::nullopt;
}

VmcFrameAssembler::VmcFrameAssembler(VmcTrackerMap map, std::chrono::nanoseconds stale_after)
    : map_(std::move(map)), stale_after_ns_(stale_after.count()) {}

void VmcFrameAssembler::MakeFrame(int64_t t_unix_ns, TrackedFrame* frame) {
  frame->t_capture_ns = t_unix_ns;
  for (int s = 0; s < kNumSensorSites; ++s) {
    SiteState& state = sites_[s];
    const bool live =
        state.updated_unix_ns != 0 && t_unix_ns - state.updated_unix_ns <= stale_after_ns_;
    if (live) {
      frame->sites[s] = state.reading;
      // Heard, but neither its position nor its rotation is usable (NaN, a zero quaternion).
      const bool usable = state.reading.position_valid || state.reading.orientation_valid;
      frame->status[s] = usable ? TrackerStatus::kOk : TrackerStatus::kNotTracking;
    } else {
      frame->sites[s] = SiteReading{};
      frame->sites[s].position_valid = false;
      frame->sites[s].orientation_valid = false;
      frame->status[s] = TrackerStatus::kDisconnected;
    }
    state.fresh = false;
  }
  ++counts_.frames;
}

bool VmcFrameAssembler::Feed(std::span<const uint8_t> datagram, int64_t arrival_unix_ns,
                             TrackedFrame* frame, absl::Status* error) {
  ++counts_.datagrams;
  const bool bundle = !datagram.empty() && datagram[0] == '#';
  bool ready = false;
  bool mapped = false;
  const absl::Status status = DecodeVmcDatagram(
      datagram,
      [&](const VmcTrackerPose& pose) {
        const std::optional<SensorSite> site = map_.SiteOf(pose.serial);
        if (!site) {
          ++counts_.unknown_serials;
          return;
        }
        SiteState& state = sites_[static_cast<int>(*site)];
        if (!bundle && state.fresh && !ready) {
          // The sender's next round began: the frame is the state before this message.
          MakeFrame(arrival_unix_ns, frame);
          ready = true;
        }
        state.reading = SiteReadingFromVmc(pose);
        state.updated_unix_ns = arrival_unix_ns;
        state.fresh = true;
        mapped = true;
      },
      &counts_.decode);
  if (!status.ok()) {
    ++counts_.bad_datagrams;
    if (error != nullptr) *error = status;
  }
  if (bundle && mapped) {
    MakeFrame(arrival_unix_ns, frame);
    ready = true;
  }
  return ready;
}

}  // namespace posecast::agent
