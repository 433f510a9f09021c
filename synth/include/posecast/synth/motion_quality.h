// Motion-quality metrics of a reconstruction against its ground truth (docs/evaluation.md,
// "Motion quality"): what a viewer sees and the joint-angle metric misses — sliding feet, feet in
// the floor, buzzing joints — and whether smoothing made the motion late.
//
// Everything works on joint and end-site positions (metres, world frame, Y up; frame-major:
// point p of frame f at [f · points + p], points = the skeleton's joints then its end sites, the
// order evaluation.cc's forward kinematics writes), at `fps` frames per second. Derivatives are
// finite differences of consecutive frames.
//
//  * Contact (from the truth only): a foot is in contact in frame f ≥ 1 when its toe base or its
//    ankle (the heel's stand-in: CMU skeletons have no heel) is within `height_m` of that
//    point's floor level and moves slower than `speed_m_s` (3-D, backward difference). The
//    skeletons have no soles and each subject's feet and toes are fitted with angles of their own
//    (a CMU golfer's toe tips rest 8 cm below the height his toe bases rest at), so the floor is
//    taken per foot point: the `floor_percentile` of that point's truth heights over the frames
//    its foot is in contact (two passes: contacts first found against the percentile over all
//    frames).
//  * Foot skating: mean horizontal speed (cm/s) of the truth's contact points (toe base, ankle,
//    or the mean of both when both are) over the foot-frames in contact.
//  * Ground penetration: per frame, the largest depth of any foot point (ankle, toe base, toe
//    tip) below its floor level, 0 when none is below; mean and 99th percentile over frames (cm).
//  * Jerk: mean |third difference| · fps³ over every point and frame (m/s³).
//  * Acceleration spikes: the share of (point, frame) samples whose acceleration
//    |second difference| · fps² exceeds the truth's 99th percentile for that point in that
//    sequence (the truth's own share is ≈ 1 % by construction). Needs no knowledge of latency.
//  * Lag: the shift τ (frames, positive = the reconstruction is late) that maximises the
//    cross-correlation Σ_{p,f} v(f, p) · v_truth(f − τ, p) of the point velocities, τ in
//    [−kMaxLagFrames, kMaxLagFrames], refined by a parabola through the best three.
//
// `QualitySums` keeps the sums, counts and samples the figures come from, so that sequences pool
// exactly (a behaviour's p99 is over all its frames, its lag from the summed correlation).
#ifndef POSECAST_SYNTH_MOTION_QUALITY_H_
#define POSECAST_SYNTH_MOTION_QUALITY_H_

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"

namespace posecast::synth {

// Point indices (joints, then num_joints + end site) of one foot.
struct FootPointIndices {
  int ankle = -1;     // origin of the joint below the ankle sensor's bone (CMU: lfoot)
  int toe_base = -1;  // origin of that joint's child (CMU: ltoes)
  int toe_tip = -1;   // the child's end site (CMU: ltoes' end), or -1 when it has none
};
struct FootPoints {
  std::array<FootPointIndices, 2> feet;  // left (the left-ankle site's foot), right
};

// The feet below the layout's ankle sensors: fails naming the site when its bone has no child
// joint or that joint has no child.
absl::StatusOr<FootPoints> FindFootPoints(const Skeleton& skeleton, const SensorLayout& layout);

struct ContactOptions {
  double height_m = 0.04;   // above the point's floor level
  double speed_m_s = 0.30;  // 3-D speed
  double floor_percentile = 1.0;
};

inline constexpr int kMaxLagFrames = 5;

struct MotionQuality {
  double skating_cm_s = 0.0;
  double contact_share = 0.0;  // of foot-frames, by the truth (the same for every method)
  double penetration_mean_cm = 0.0;
  double penetration_p99_cm = 0.0;
  double jerk_m_s3 = 0.0;
  double spike_share = 0.0;
  double lag_frames = 0.0;
};

struct QualitySums {
  double skating_sum_m_s = 0.0;
  int64_t contact_samples = 0;
  int64_t foot_samples = 0;
  std::vector<double> penetration_m;  // per frame
  double jerk_sum_m_s3 = 0.0;
  int64_t jerk_samples = 0;
  int64_t spikes = 0;
  int64_t acceleration_samples = 0;
  // Σ v · v_truth at shifts −kMaxLagFrames … kMaxLagFrames, and the pairs summed at each.
  std::array<double, 2 * kMaxLagFrames + 1> cross_correlation{};
  std::array<int64_t, 2 * kMaxLagFrames + 1> cross_pairs{};

  void Add(const QualitySums& other);
  MotionQuality Summary() const;
};

// The sums of `positions` judged against `truth_positions` (both `frames` × points, the layout
// above); passing the truth twice gives the truth's own reference figures (lag 0, spikes ≈ 1 %).
// Sequences shorter than 4 frames contribute only what their length allows; without feet (a
// default FootPoints) only jerk, spikes and lag are measured.
QualitySums MeasureQuality(const FootPoints& feet, int points, int frames, double fps,
                           std::span<const Eigen::Vector3d> truth_positions,
                           std::span<const Eigen::Vector3d> positions,
                           const ContactOptions& options = {});

// The truth's contacts, frame-major per foot ([f · 2 + foot]; frame 0 is never in contact) and
// each foot point's floor level (metres; [foot · 3 + {ankle, toe base, toe tip}], NaN for a
// missing toe tip). What MeasureQuality uses; public for tests and plots.
struct TruthContacts {
  std::vector<char> contact;
  std::vector<char> toe_contact;
  std::vector<char> ankle_contact;
  std::array<double, 6> floor_m{};
};
TruthContacts FindTruthContacts(const FootPoints& feet, int points, int frames, double fps,
                                std::span<const Eigen::Vector3d> truth_positions,
                                const ContactOptions& options = {});

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_MOTION_QUALITY_H_
