#include "posecast/synth/calibration_simulation.h"

#include <Eigen/Geometry>
#include <cmath>
#include <utility>
#include <vector>

#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/calibration.h"

namespace posecast::synth {
namespace {

// SplitMix64: tiny, fast and identical everywhere.
class Random {
 public:
  explicit Random(uint64_t seed) : state_(seed ^ 0x5ca1ab1ec0ffeeULL) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double Symmetric(double a) { return a * (2.0 * Uniform() - 1.0); }
  Eigen::Vector3d UnitVector() {
    while (true) {
      const Eigen::Vector3d v(Symmetric(1), Symmetric(1), Symmetric(1));
      const double n = v.norm();
      if (n > 1e-3 && n <= 1.0) return v / n;
    }
  }

 private:
  uint64_t state_;
};

double Ease(double x) { return 0.5 - 0.5 * std::cos(kPi * x); }

}  // namespace

absl::StatusOr<SimulatedCalibration> SimulateCalibrationSession(
    const Skeleton& truth, const CalibrationSimulationOptions& options) {
  if (!(options.fps > 0) || !(options.hold_s > 0) || !(options.transition_s >= 0) ||
      !(options.max_offset_translation_m >= 0) || !(options.max_offset_rotation_deg >= 0) ||
      !(options.max_pose_error_deg >= 0) || !(options.sway_deg >= 0) || options.rounds < 1) {
    return absl::InvalidArgumentError(
        "calibration simulation: expected positive fps, hold time and rounds and non-negative "
        "transition, offsets, pose error and sway");
  }
  absl::StatusOr<std::vector<CalibrationPose>> targets = CalibrationPoses(truth);
  if (!targets.ok()) return targets.status();
  absl::StatusOr<SensorLayout> nominal = SensorLayout::DefaultFor(truth);
  if (!nominal.ok()) return nominal.status();
  Random random(options.seed);

  std::array<SiteAttachment, kNumSensorSites> sites = nominal->sites();
  for (SiteAttachment& site : sites) {
    site.offset.translation_m +=
        random.UnitVector() * options.max_offset_translation_m * random.Uniform();
    const Eigen::Vector3d axis = random.UnitVector();
    const double angle = DegToRad(random.Symmetric(options.max_offset_rotation_deg));
    site.offset.rotation =
        (site.offset.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis))).normalized();
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::Create(truth, sites);
  if (!layout.ok()) return layout.status();

  SimulatedCalibration sim;
  const int n = truth.num_dofs();
  const std::optional<int> heading = truth.FindDof("root.ry");
  const std::array<int, 3> root_t = truth.translation_dofs(0);
  const double heading_rad = DegToRad(random.Symmetric(180.0));
  const double x0 = random.Symmetric(1.0), z0 = random.Symmetric(1.0);
  for (int k = 0; k < options.rounds * static_cast<int>(targets->size()); ++k) {
    std::vector<double> q = (*targets)[k % targets->size()].pose;
    for (int d = 0; d < n; ++d) {
      if (IsRotation(truth.dofs()[d].type))
        q[d] += DegToRad(random.Symmetric(options.max_pose_error_deg));
    }
    if (heading) q[*heading] += heading_rad;
    if (root_t[0] >= 0) q[root_t[0]] = x0 + random.Symmetric(0.05);
    if (root_t[2] >= 0) q[root_t[2]] = z0 + random.Symmetric(0.05);
    sim.held_poses.push_back(std::move(q));
  }

  std::vector<double> sway_phase(n), sway_rate(n);
  for (int d = 0; d < n; ++d) {
    sway_phase[d] = random.Symmetric(kPi);
    sway_rate[d] = 2 * kPi * (0.1 + 0.3 * random.Uniform());
  }
  Motion motion{"calibration_session", truth, options.fps, {}};
  const int hold_frames = std::max(1, static_cast<int>(std::lround(options.hold_s * options.fps)));
  const int transition_frames = static_cast<int>(std::lround(options.transition_s * options.fps));
  int frame = 0;
  std::vector<double> q(n);
  const double sway = DegToRad(options.sway_deg);
  for (size_t p = 0; p < sim.held_poses.size(); ++p) {
    const std::vector<double>& held = sim.held_poses[p];
    for (int f = 0; f < hold_frames; ++f, ++frame) {
      const double t = frame / options.fps;
      for (int d = 0; d < n; ++d) {
        q[d] = held[d];
        if (IsRotation(truth.dofs()[d].type))
          q[d] += sway * std::sin(sway_rate[d] * t + sway_phase[d]);
      }
      motion.poses.insert(motion.poses.end(), q.begin(), q.end());
    }
    if (p + 1 == sim.held_poses.size()) break;
    const std::vector<double>& next = sim.held_poses[p + 1];
    for (int f = 1; f <= transition_frames; ++f, ++frame) {
      const double t = frame / options.fps;
      const double w = Ease(static_cast<double>(f) / (transition_frames + 1));
      for (int d = 0; d < n; ++d) {
        q[d] = held[d] + w * (next[d] - held[d]);
        if (IsRotation(truth.dofs()[d].type))
          q[d] += sway * std::sin(sway_rate[d] * t + sway_phase[d]);
      }
      motion.poses.insert(motion.poses.end(), q.begin(), q.end());
    }
  }
  SignalOptions signals = options.signals;
  signals.seed = options.seed * 7919 + 17;
  absl::StatusOr<std::vector<SensorFrame>> frames = SynthesizeSignals(motion, *layout, signals);
  if (!frames.ok()) return frames.status();
  sim.recording.fps = options.fps;
  sim.recording.frames = *std::move(frames);
  sim.layout = *std::move(layout);
  sim.motion = std::move(motion);
  return sim;
}

}  // namespace posecast::synth
