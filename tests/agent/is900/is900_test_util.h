// Helpers shared by the IS-900 tests: seeded random station samples, record streams, and
// tolerances for comparing decoded values with what was encoded.
#ifndef POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_
#define POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "posecast/is900/encoder.h"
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

}  // namespace posecast::is900::testing

#endif  // POSECAST_TESTS_AGENT_IS900_IS900_TEST_UTIL_H_
