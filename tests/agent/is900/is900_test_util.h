// Helpers shared by the IS-900 tests: seeded random station samples, record streams, and
// tolerances for comparing decoded values with what was encoded.
#ifndef POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_
#define POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <thread>
#include <vector>

#include "posecast/is900/emulator.h"
#include "posecast/is900/encoder.h"
#include "posecast/is900/link.h"
#include "posecast/is900/protocol.h"

namespace posecast::is900::testing {

// Binary: float32 round trip of a value a few metres in size.
inline constexpr double kBinaryPositionTolM = 1e-6;
inline constexpr double kBinaryQuatAngleTol = 1e-6;
// ASCII: 2 decimals of the unit (0.01 in = 0.254 mm; half of it from rounding).
inline constexpr double kAsciiPositionTolM = 0.0254 * 0.005 + 1e-9;
inline constexpr double kAsciiQuatAngleTol = 4e-4;  // 4 decimals, then renormalised
inline constexpr double kAsciiTimeTolS = 0.0005 + 1e-9;

inline StationSample RandomSample(std::mt19937_64& rng, int station, double time_s) {
  std::uniform_real_distribution<double> pos(-3.0, 3.0);
  std::normal_distribution<double> n(0.0, 1.0);
  StationSample s;
  s.station = station;
  s.position_m = Eigen::Vector3d(pos(rng), pos(rng), pos(rng));
  s.orientation = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
  s.tracker_time_s = time_s;
  s.buttons = uint8_t(rng() & 0xFF);
  s.tracking_status = uint8_t(1 + rng() % 255);
  return s;
}

inline std::vector<uint8_t> Encode(const StationSample& s, const OutputList& list, Format format,
                                   Units units) {
  std::vector<uint8_t> out(size_t(list.RecordLength(format)));
  const size_t n = EncodeRecord(s, list, format, units, out);
  out.resize(n);
  return out;
}

inline void Append(std::vector<uint8_t>* out, const std::vector<uint8_t>& bytes) {
  out->insert(out->end(), bytes.begin(), bytes.end());
}

// Angle (radians) between two rotations; q and −q are the same rotation.
inline double QuatAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const double d = std::min(1.0, std::abs(a.normalized().dot(b.normalized())));
  return 2.0 * std::acos(d);
}

// A PoseSource for the emulator that makes a deterministic, smoothly moving pose per station and
// remembers what it sent by tracker time (milliseconds), so decoded frames can be checked.
class RecordingPoseSource {
 public:
  explicit RecordingPoseSource(int num_stations = 6) : num_stations_(num_stations) {}
  // Records what `inner` generates instead of the built-in poses.
  explicit RecordingPoseSource(PoseSource inner) : num_stations_(0), inner_(std::move(inner)) {}

  static StationPose PoseFor(int station, uint64_t cycle) {
    const double a = 0.05 * double(cycle) + station;
    StationPose p;
    p.present = true;
    p.position_m = Eigen::Vector3d(0.3 * station + 0.2 * std::sin(a), -0.5 + 0.1 * std::cos(a),
                                   1.0 + 0.05 * station);
    p.orientation =
        Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d(0.3, 0.5, 0.8).normalized()));
    p.tracking_status = uint8_t(100 + station);
    p.buttons = uint8_t(cycle & 0xFF);
    return p;
  }

  PoseSource AsSource() {
    return [this](const CycleInfo& info, StationPoses* poses) {
      if (inner_ && !inner_(info, poses)) return false;
      for (int s = 1; s <= num_stations_; ++s) (*poses)[size_t(s - 1)] = PoseFor(s, info.cycle);
      std::lock_guard<std::mutex> lock(mu_);
      by_time_ms_[std::llround(info.tracker_time_s * 1000.0)] = *poses;
      ++cycles_;
      return max_cycles_ == 0 || cycles_ < max_cycles_;
    };
  }
  void set_max_cycles(uint64_t n) { max_cycles_ = n; }

  std::optional<StationPoses> Lookup(double tracker_time_s) const {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = by_time_ms_.find(std::llround(tracker_time_s * 1000.0));
    if (it == by_time_ms_.end()) return std::nullopt;
    return it->second;
  }

 private:
  int num_stations_;
  PoseSource inner_;
  mutable std::mutex mu_;
  std::map<int64_t, StationPoses> by_time_ms_;
  uint64_t cycles_ = 0;
  uint64_t max_cycles_ = 0;
};

// Runs an emulator on a link in a thread; stops and joins on destruction.
class EmulatorThread {
 public:
  EmulatorThread(const EmulatorOptions& options, PoseSource source, std::unique_ptr<Link> link)
      : emulator_(options, std::move(source)), link_(std::move(link)) {
    thread_ = std::thread([this] { status_ = emulator_.Run(link_.get(), &stop_); });
  }
  ~EmulatorThread() { Stop().IgnoreError(); }  // a test that cares calls Stop() itself
  absl::Status Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    return status_;
  }
  const Is900Emulator& emulator() const { return emulator_; }

 private:
  Is900Emulator emulator_;
  std::unique_ptr<Link> link_;
  std::atomic<bool> stop_{false};
  absl::Status status_;
  std::thread thread_;
};

}  // namespace posecast::is900::testing

#endif  // POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_
