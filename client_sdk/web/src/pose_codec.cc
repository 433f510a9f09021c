#include "pose_codec.h"

#include <cstring>

namespace posecast::client::web {
namespace {

class Writer {
 public:
  explicit Writer(std::string* out) : out_(out) {}
  template <typename T>
  void Put(T value) {  // little-endian hosts only (x86-64, arm64): the bytes as they are
    static_assert(std::is_trivially_copyable_v<T>);
    char bytes[sizeof(T)];
    std::memcpy(bytes, &value, sizeof(T));
    out_->append(bytes, sizeof(T));
  }
  void F(double v) { Put(static_cast<float>(v)); }

 private:
  std::string* out_;
};

}  // namespace

static_assert(std::endian::native == std::endian::little, "the layout is little-endian");

size_t EncodedPoseBytes(size_t joints, size_t sensors) {
  return kPoseHeaderBytes + 4 * (kJointFloats * joints + kSensorFloats * sensors);
}

std::string EncodePose(const Pose& pose, int64_t gateway_received_ns) {
  std::string out;
  out.reserve(EncodedPoseBytes(pose.global_joints.size(), pose.sensors.size()));
  Writer w(&out);
  w.Put<uint32_t>(kPoseLayoutVersion);
  w.Put<uint16_t>(static_cast<uint16_t>(pose.global_joints.size()));
  w.Put<uint16_t>(static_cast<uint16_t>(pose.sensors.size()));
  w.Put<uint64_t>(pose.sequence);
  w.Put<int64_t>(pose.times.capture_ns != 0 ? pose.times.capture_ns : pose.times.received_ns);
  w.Put<int64_t>(pose.times.solved_ns);
  w.Put<int64_t>(gateway_received_ns);
  uint32_t flags = 0;
  if (pose.status.prior_only) flags |= kFlagPriorOnly;
  if (pose.status.cold_start) flags |= kFlagColdStart;
  if (pose.status.restarted) flags |= kFlagRestarted;
  if (pose.status.solver_converged) flags |= kFlagSolverConverged;
  w.Put<uint32_t>(flags);
  uint32_t missing = 0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (pose.status.site_missing[s]) missing |= 1u << s;
  }
  w.Put<uint32_t>(missing);
  w.F(pose.status.position_error_m);
  w.F(pose.status.synth_total_s);
  w.Put<uint32_t>(static_cast<uint32_t>(pose.status.solver_iterations));
  w.Put<uint32_t>(static_cast<uint32_t>(pose.missed));
  for (const RigidTransform& t : pose.global_joints) {
    w.F(t.translation_m.x());
    w.F(t.translation_m.y());
    w.F(t.translation_m.z());
    w.F(t.rotation.w());
    w.F(t.rotation.x());
    w.F(t.rotation.y());
    w.F(t.rotation.z());
  }
  for (const SiteReading& r : pose.sensors) {
    w.F(r.position_m.x());
    w.F(r.position_m.y());
    w.F(r.position_m.z());
    w.F(r.orientation.w());
    w.F(r.orientation.x());
    w.F(r.orientation.y());
    w.F(r.orientation.z());
    w.F((r.position_valid ? 1 : 0) + (r.orientation_valid ? 2 : 0));
  }
  return out;
}

std::string Base64(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(bytes[i]) << 16) |
                       (static_cast<uint8_t>(bytes[i + 1]) << 8) |
                       static_cast<uint8_t>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

}  // namespace posecast::client::web
