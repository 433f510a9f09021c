#include "posecast/synth/motion_quality.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Nearest-rank percentile (p in [0, 100]) of `values`, which it reorders; NaN when empty.
double Percentile(std::vector<double>& values, double p) {
  if (values.empty()) return kNaN;
  const double rank = std::ceil(p / 100.0 * static_cast<double>(values.size()));
  const size_t index =
      static_cast<size_t>(std::clamp(rank - 1.0, 0.0, static_cast<double>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(index),
                   values.end());
  return values[index];
}

// The three foot points of foot `foot` in FootPointIndices order (toe tip may be -1).
std::array<int, 3> PointsOf(const FootPoints& feet, int foot) {
  const FootPointIndices& f = feet.feet[foot];
  return {f.ankle, f.toe_base, f.toe_tip};
}

double HorizontalSpeed(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double fps) {
  return std::hypot(a.x() - b.x(), a.z() - b.z()) * fps;
}

}  // namespace

absl::StatusOr<FootPoints> FindFootPoints(const Skeleton& skeleton, const SensorLayout& layout) {
  if (layout.num_joints() != skeleton.num_joints()) {
    return absl::InvalidArgumentError(
        StrCat("foot points: the sensor layout was made for another "
               "skeleton than '",
               skeleton.name(), "'"));
  }
  FootPoints points;
  const SensorSite sites[2] = {SensorSite::kLeftAnkle, SensorSite::kRightAnkle};
  for (int foot = 0; foot < 2; ++foot) {
    const int shin = layout.joint(sites[foot]);
    const std::span<const int> below = skeleton.children(shin);
    if (below.empty()) {
      return absl::InvalidArgumentError(StrCat("foot points: site '", SensorSiteName(sites[foot]),
                                               "': its bone '", skeleton.joint_name(shin),
                                               "' has no child joint (the foot)"));
    }
    const int ankle = below[0];
    const std::span<const int> toes = skeleton.children(ankle);
    if (toes.empty()) {
      return absl::InvalidArgumentError(StrCat("foot points: site '", SensorSiteName(sites[foot]),
                                               "': foot joint '", skeleton.joint_name(ankle),
                                               "' has no child joint (the toes)"));
    }
    FootPointIndices& f = points.feet[foot];
    f.ankle = ankle;
    f.toe_base = toes[0];
    for (int e = 0; e < skeleton.num_end_sites(); ++e) {
      if (skeleton.end_site(e).parent == toes[0]) {
        f.toe_tip = skeleton.num_joints() + e;
        break;
      }
    }
  }
  return points;
}

TruthContacts FindTruthContacts(const FootPoints& feet, int points, int frames, double fps,
                                std::span<const Eigen::Vector3d> truth,
                                const ContactOptions& options) {
  TruthContacts out;
  out.contact.assign(static_cast<size_t>(std::max(frames, 0)) * 2, 0);
  out.toe_contact = out.contact;
  out.ankle_contact = out.contact;
  out.floor_m.fill(kNaN);
  if (frames <= 0) return out;
  const auto at = [&](int f, int p) -> const Eigen::Vector3d& {
    return truth[static_cast<size_t>(f) * points + p];
  };
  std::vector<double> heights;
  const auto find_contacts = [&] {
    for (int f = 1; f < frames; ++f) {
      for (int foot = 0; foot < 2; ++foot) {
        const std::array<int, 3> p = PointsOf(feet, foot);
        const auto near_floor = [&](int slot) {
          const int point = p[slot];
          return at(f, point).y() - out.floor_m[foot * 3 + slot] < options.height_m &&
                 (at(f, point) - at(f - 1, point)).norm() * fps < options.speed_m_s;
        };
        const size_t i = static_cast<size_t>(f) * 2 + foot;
        out.ankle_contact[i] = near_floor(0) ? 1 : 0;
        out.toe_contact[i] = near_floor(1) ? 1 : 0;
        out.contact[i] = out.ankle_contact[i] || out.toe_contact[i] ? 1 : 0;
      }
    }
  };
  // Pass 1: floor levels over all frames; pass 2: over the frames the foot is in contact.
  for (int pass = 0; pass < 2; ++pass) {
    std::array<double, 6> floor = out.floor_m;
    for (int foot = 0; foot < 2; ++foot) {
      const std::array<int, 3> p = PointsOf(feet, foot);
      for (int slot = 0; slot < 3; ++slot) {
        if (p[slot] < 0) continue;
        heights.clear();
        for (int f = 0; f < frames; ++f) {
          if (pass == 1 && !out.contact[static_cast<size_t>(f) * 2 + foot]) continue;
          heights.push_back(at(f, p[slot]).y());
        }
        if (!heights.empty())
          floor[foot * 3 + slot] = Percentile(heights, options.floor_percentile);
      }
    }
    out.floor_m = floor;
    find_contacts();
  }
  return out;
}

QualitySums MeasureQuality(const FootPoints& feet, int points, int frames, double fps,
                           std::span<const Eigen::Vector3d> truth,
                           std::span<const Eigen::Vector3d> positions,
                           const ContactOptions& options) {
  QualitySums sums;
  if (frames <= 0 || points <= 0) return sums;
  const auto at = [points](std::span<const Eigen::Vector3d> motion, int f,
                           int p) -> const Eigen::Vector3d& {
    return motion[static_cast<size_t>(f) * points + p];
  };
  const bool have_feet = feet.feet[0].ankle >= 0 && feet.feet[0].toe_base >= 0 &&
                         feet.feet[1].ankle >= 0 && feet.feet[1].toe_base >= 0;
  const TruthContacts contacts =
      have_feet ? FindTruthContacts(feet, points, frames, fps, truth, options) : TruthContacts{};

  // Skating: horizontal speed of the truth's contact points.
  for (int f = 1; have_feet && f < frames; ++f) {
    for (int foot = 0; foot < 2; ++foot) {
      ++sums.foot_samples;
      const size_t i = static_cast<size_t>(f) * 2 + foot;
      if (!contacts.contact[i]) continue;
      const FootPointIndices& p = feet.feet[foot];
      double speed = 0.0;
      int used = 0;
      if (contacts.ankle_contact[i]) {
        speed += HorizontalSpeed(at(positions, f, p.ankle), at(positions, f - 1, p.ankle), fps);
        ++used;
      }
      if (contacts.toe_contact[i]) {
        speed +=
            HorizontalSpeed(at(positions, f, p.toe_base), at(positions, f - 1, p.toe_base), fps);
        ++used;
      }
      sums.skating_sum_m_s += speed / used;
      ++sums.contact_samples;
    }
  }

  // Penetration: the deepest foot point below its floor level, per frame.
  if (have_feet) sums.penetration_m.assign(static_cast<size_t>(frames), 0.0);
  for (int f = 0; have_feet && f < frames; ++f) {
    double depth = 0.0;
    for (int foot = 0; foot < 2; ++foot) {
      const std::array<int, 3> p = PointsOf(feet, foot);
      for (int slot = 0; slot < 3; ++slot) {
        const double floor = contacts.floor_m[foot * 3 + slot];
        if (p[slot] < 0 || !std::isfinite(floor)) continue;
        depth = std::max(depth, floor - at(positions, f, p[slot]).y());
      }
    }
    sums.penetration_m[f] = depth;
  }

  // Jerk.
  const double fps3 = fps * fps * fps;
  for (int f = 0; f + 3 < frames; ++f) {
    for (int p = 0; p < points; ++p) {
      sums.jerk_sum_m_s3 += (at(positions, f + 3, p) - 3.0 * at(positions, f + 2, p) +
                             3.0 * at(positions, f + 1, p) - at(positions, f, p))
                                .norm() *
                            fps3;
      ++sums.jerk_samples;
    }
  }

  // Acceleration spikes against each point's truth p99.
  if (frames >= 3) {
    const auto acceleration = [&](std::span<const Eigen::Vector3d> motion, int f, int p) {
      return (at(motion, f + 1, p) - 2.0 * at(motion, f, p) + at(motion, f - 1, p)).norm();
    };
    std::vector<double> values;
    for (int p = 0; p < points; ++p) {
      values.clear();
      for (int f = 1; f + 1 < frames; ++f) values.push_back(acceleration(truth, f, p));
      const double threshold = Percentile(values, 99.0);
      for (int f = 1; f + 1 < frames; ++f) {
        sums.spikes += acceleration(positions, f, p) > threshold ? 1 : 0;
        ++sums.acceleration_samples;
      }
    }
  }

  // Cross-correlation of the velocities at each shift.
  for (int s = 0; s <= 2 * kMaxLagFrames; ++s) {
    const int tau = s - kMaxLagFrames;
    double sum = 0.0;
    int64_t pairs = 0;
    for (int f = std::max(1, 1 + tau); f < frames && f - tau < frames; ++f) {
      for (int p = 0; p < points; ++p) {
        sum += (at(positions, f, p) - at(positions, f - 1, p))
                   .dot(at(truth, f - tau, p) - at(truth, f - tau - 1, p));
        ++pairs;
      }
    }
    sums.cross_correlation[s] = sum;
    sums.cross_pairs[s] = pairs;
  }
  return sums;
}

void QualitySums::Add(const QualitySums& other) {
  skating_sum_m_s += other.skating_sum_m_s;
  contact_samples += other.contact_samples;
  foot_samples += other.foot_samples;
  penetration_m.insert(penetration_m.end(), other.penetration_m.begin(), other.penetration_m.end());
  jerk_sum_m_s3 += other.jerk_sum_m_s3;
  jerk_samples += other.jerk_samples;
  spikes += other.spikes;
  acceleration_samples += other.acceleration_samples;
  for (size_t s = 0; s < cross_correlation.size(); ++s) {
    cross_correlation[s] += other.cross_correlation[s];
    cross_pairs[s] += other.cross_pairs[s];
  }
}

MotionQuality QualitySums::Summary() const {
  MotionQuality q;
  if (contact_samples > 0) q.skating_cm_s = 100.0 * skating_sum_m_s / contact_samples;
  if (foot_samples > 0) q.contact_share = static_cast<double>(contact_samples) / foot_samples;
  if (!penetration_m.empty()) {
    double sum = 0.0;
    for (const double d : penetration_m) sum += d;
    q.penetration_mean_cm = 100.0 * sum / static_cast<double>(penetration_m.size());
    std::vector<double> depths = penetration_m;
    q.penetration_p99_cm = 100.0 * Percentile(depths, 99.0);
  }
  if (jerk_samples > 0) q.jerk_m_s3 = jerk_sum_m_s3 / jerk_samples;
  if (acceleration_samples > 0) {
    q.spike_share = static_cast<double>(spikes) / static_cast<double>(acceleration_samples);
  }
  std::array<double, 2 * kMaxLagFrames + 1> c{};
  int best = -1;
  for (size_t s = 0; s < c.size(); ++s) {
    if (cross_pairs[s] == 0) continue;
    c[s] = cross_correlation[s] / static_cast<double>(cross_pairs[s]);
    if (best < 0 || c[s] > c[best]) best = static_cast<int>(s);
  }
  if (best >= 0) {
    double offset = 0.0;
    if (best > 0 && best < 2 * kMaxLagFrames && cross_pairs[best - 1] > 0 &&
        cross_pairs[best + 1] > 0) {
      const double curvature = c[best - 1] - 2.0 * c[best] + c[best + 1];
      if (curvature < 0.0) {
        offset = std::clamp(0.5 * (c[best - 1] - c[best + 1]) / curvature, -0.5, 0.5);
      }
    }
    q.lag_frames = best - kMaxLagFrames + offset;
  }
  return q;
}

}  // namespace posecast::synth
