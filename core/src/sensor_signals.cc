#include "posecast/core/sensor_signals.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "absl/status/status.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast {
namespace {

uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// xoshiro256** (Blackman & Vigna), seeded through splitmix64. Our own generator and
// distributions, because std::normal_distribution & co. differ between standard libraries and
// evaluation runs must see the same noise everywhere.
class Rng {
 public:
  explicit Rng(uint64_t seed) {
    uint64_t sm = seed;
    for (uint64_t& word : s_) word = SplitMix64(&sm);
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1), 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

  // Standard normal by Box–Muller, caching the second value of each pair.
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - Uniform();  // (0, 1]: log stays finite
    const double u2 = Uniform();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * kPi * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

  Eigen::Vector3d Normal3() {
    const double x = Normal();
    const double y = Normal();
    const double z = Normal();
    return {x, y, z};
  }

  // Uniform on the unit sphere (Archimedes: z uniform in [-1, 1], azimuth uniform).
  Eigen::Vector3d UnitVector() {
    const double z = 2.0 * Uniform() - 1.0;
    const double phi = 2.0 * kPi * Uniform();
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// Exp map: rotation vector (radians) → unit quaternion.
Eigen::Quaterniond ExpRotationVector(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle < 1e-12) return Eigen::Quaterniond(1.0, 0.5 * v.x(), 0.5 * v.y(), 0.5 * v.z());
  const Eigen::Vector3d axis = v / angle;
  const double s = std::sin(0.5 * angle);
  return Eigen::Quaterniond(std::cos(0.5 * angle), s * axis.x(), s * axis.y(), s * axis.z());
}

absl::Status OptionError(std::string_view field, std::string_view requirement, double value) {
  return absl::InvalidArgumentError(
      StrCat("SignalOptions.", field, " must be ", requirement, " (got ", value, ")"));
}

absl::Status ValidateOptions(const SignalOptions& o) {
  if (!std::isfinite(o.position_noise_m) || o.position_noise_m < 0) {
    return OptionError("position_noise_m", "finite and >= 0", o.position_noise_m);
  }
  if (!std::isfinite(o.orientation_noise_deg) || o.orientation_noise_deg < 0) {
    return OptionError("orientation_noise_deg", "finite and >= 0", o.orientation_noise_deg);
  }
  if (!(o.outlier_fraction >= 0 && o.outlier_fraction <= 1)) {
    return OptionError("outlier_fraction", "in [0, 1]", o.outlier_fraction);
  }
  if (!std::isfinite(o.outlier_min_m) || o.outlier_min_m < 0) {
    return OptionError("outlier_min_m", "finite and >= 0", o.outlier_min_m);
  }
  if (!std::isfinite(o.outlier_max_m) || o.outlier_max_m < o.outlier_min_m) {
    return absl::InvalidArgumentError(
        StrCat("SignalOptions.outlier_max_m must be finite and >= outlier_min_m (got ",
               o.outlier_max_m, " < ", o.outlier_min_m, ")"));
  }
  if (!(o.dropout_fraction >= 0 && o.dropout_fraction <= 1)) {
    return OptionError("dropout_fraction", "in [0, 1]", o.dropout_fraction);
  }
  if (o.dropout_mean_frames < 1) {
    return OptionError("dropout_mean_frames", ">= 1", o.dropout_mean_frames);
  }
  return absl::OkStatus();
}

// Dropouts as a two-state Markov chain per site: a burst starts with probability `start` on a
// valid frame and ends with probability `end` on an invalid one, so burst lengths are geometric
// with mean 1/end and the stationary invalid fraction is start / (start + end). The first frame
// is drawn from that stationary distribution, so the fraction holds from frame 0 on.
struct DropoutChain {
  double start = 0.0;
  double end = 1.0;
};

DropoutChain MakeDropoutChain(double fraction, int mean_frames) {
  DropoutChain chain;
  if (fraction <= 0.0) return chain;
  if (fraction >= 1.0) return {1.0, 0.0};
  chain.end = 1.0 / mean_frames;
  chain.start = fraction * chain.end / (1.0 - fraction);
  if (chain.start > 1.0) {
    // Bursts this short cannot cover that fraction (every burst needs a valid frame after it):
    // keep the fraction and let the bursts grow to fraction / (1 - fraction) frames on average.
    chain.start = 1.0;
    chain.end = (1.0 - fraction) / fraction;
  }
  return chain;
}

// Independent streams per effect, so that e.g. switching outliers on leaves the Gaussian noise
// of a run unchanged ("same noise for every method" also across option sweeps).
constexpr uint64_t kNoiseStream = 0x6e6f697365000001ULL;
constexpr uint64_t kOutlierStream = 0x6f75746c69657202ULL;
constexpr uint64_t kDropoutStream = 0x64726f706f757403ULL;

}  // namespace

absl::StatusOr<std::vector<SensorFrame>> SynthesizeSignals(const Motion& motion,
                                                           const SensorLayout& layout,
                                                           const SignalOptions& options) {
  if (absl::Status status = ValidateOptions(options); !status.ok()) return status;
  const Skeleton& skeleton = motion.skeleton;
  const int num_dofs = skeleton.num_dofs();
  if (layout.num_dofs() != num_dofs || layout.num_joints() != skeleton.num_joints()) {
    return absl::InvalidArgumentError(StrCat(
        "sensor layout was made for a skeleton with ", layout.num_joints(), " joints and ",
        layout.num_dofs(), " DOFs, but motion '", motion.name, "' has skeleton '", skeleton.name(),
        "' with ", skeleton.num_joints(), " joints and ", num_dofs, " DOFs"));
  }
  if (!std::isfinite(motion.fps) || motion.fps <= 0) {
    return absl::InvalidArgumentError(
        StrCat("motion '", motion.name, "': fps must be finite and > 0 (got ", motion.fps, ")"));
  }
  if (num_dofs == 0 || motion.poses.size() % num_dofs != 0) {
    return absl::InvalidArgumentError(StrCat("motion '", motion.name, "': ", motion.poses.size(),
                                             " pose values are not a whole number of ", num_dofs,
                                             "-DOF frames"));
  }
  const int num_frames = motion.num_frames();
  for (int f = 0; f < num_frames; ++f) {
    const std::span<const double> pose = motion.frame(f);
    for (int d = 0; d < num_dofs; ++d) {
      if (!std::isfinite(pose[d])) {
        return absl::InvalidArgumentError(StrCat("motion '", motion.name, "': frame ", f, " DOF '",
                                                 skeleton.dof_names()[d], "' is not finite"));
      }
    }
  }

  const double sigma_p = options.position_noise_m;
  const double sigma_o = DegToRad(options.orientation_noise_deg);
  const DropoutChain chain =
      MakeDropoutChain(options.dropout_fraction, options.dropout_mean_frames);
  Rng noise_rng(options.seed ^ kNoiseStream);
  Rng outlier_rng(options.seed ^ kOutlierStream);
  Rng dropout_rng(options.seed ^ kDropoutStream);
  std::array<bool, kNumSensorSites> dropped{};

  SensorModelWorkspace workspace(skeleton);
  std::vector<SensorFrame> frames(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    SensorFrame& frame = frames[f];
    if (!PredictSites(skeleton, layout, motion.frame(f), &workspace, &frame)) {
      return absl::InternalError("PredictSites rejected a validated motion frame");
    }
    frame.time_s = f / motion.fps;
    for (int s = 0; s < kNumSensorSites; ++s) {
      SiteReading& reading = frame.sites[s];
      // Every draw is made whatever the options, so each stream stays aligned frame by frame.
      const Eigen::Vector3d position_noise = sigma_p * noise_rng.Normal3();
      const Eigen::Vector3d orientation_noise = sigma_o * noise_rng.Normal3();
      // Skipped at σ = 0 so that noise-free signals equal PredictSites() bit for bit
      // (renormalising would move the last bit).
      if (sigma_p > 0) reading.position_m += position_noise;
      if (sigma_o > 0) {
        reading.orientation =
            (reading.orientation * ExpRotationVector(orientation_noise)).normalized();
      }

      const bool outlier = outlier_rng.Uniform() < options.outlier_fraction;
      const Eigen::Vector3d direction = outlier_rng.UnitVector();
      const double magnitude =
          options.outlier_min_m +
          (options.outlier_max_m - options.outlier_min_m) * outlier_rng.Uniform();
      if (outlier) reading.position_m += magnitude * direction;

      const double u = dropout_rng.Uniform();
      if (f == 0) {
        dropped[s] = u < options.dropout_fraction;
      } else {
        dropped[s] = dropped[s] ? !(u < chain.end) : u < chain.start;
      }
      // An invalid reading keeps its (noisy) values; consumers must honour the flags.
      reading.position_valid = !dropped[s];
      reading.orientation_valid = !dropped[s];
    }
  }
  return frames;
}

}  // namespace posecast
