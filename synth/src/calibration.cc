#include "posecast/synth/calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "calibration_problem.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

struct DofAngle {
  const char* dof;
  double degrees;
};

struct PoseSpec {
  const char* name;
  const char* purpose;
  std::vector<DofAngle> angles;
};

// CMU conventions (Y up, facing +Z, left = +X, rest = T-pose): femur rx < 0 flexes the hip (leg
// forward), tibia rx > 0 bends the knee, lowerback/upperback/thorax rx > 0 bend forward,
// humerus (rx, rz) = (−21°, ±41°) lowers the arm 45° in the frontal plane and (60°, ±90°)
// points it forward, radius rx > 0 bends the elbow, hand rx flexes the wrist.
const std::vector<PoseSpec>& PoseSpecs() {
  static const std::vector<PoseSpec>* const kSpecs = new std::vector<PoseSpec>{
      {"t_pose",
       "reference: arms straight out to the sides; fixes the total arm span (clavicle + humerus + "
       "radius + wrist) and every sensor's rotation against the rest frame",
       {}},
      {"a_pose",
       "arms lowered 45 degrees in the frontal plane, elbows straight: turning the upper arm about "
       "the shoulder separates the clavicle (shoulder position) from the arm length",
       {{"lhumerus.rx", -21},
        {"lhumerus.rz", 41},
        {"rhumerus.rx", -21},
        {"rhumerus.rz", -41},
        {"lhand.rz", 30},
        {"rhand.rz", -30}}},
      {"arms_forward",
       "arms straight forward at shoulder height: a second shoulder rotation, orthogonal to the "
       "A-pose's, pins the shoulder position in depth as well",
       {{"lhumerus.rx", 60}, {"lhumerus.rz", 90}, {"rhumerus.rx", 60}, {"rhumerus.rz", -90}}},
      {"elbows_bent",
       "T-pose upper arms with the elbows bent 90 degrees and the wrists flexed 60 degrees: "
       "separates humerus from forearm (radius) and the wrist bone from the hand sensor's offset",
       {{"lradius.rx", 90}, {"rradius.rx", 90}, {"lhand.rx", 60}, {"rhand.rx", 60}}},
      {"squat",
       "half squat, hips flexed 70 and knees bent 100 degrees, arms forward for balance: the knee "
       "rotation separates femur length from the ankle sensors' offsets, the hip flexion the hip "
       "joints from the spine",
       {{"lfemur.rx", -70},
        {"rfemur.rx", -70},
        {"ltibia.rx", 100},
        {"rtibia.rx", 100},
        {"root.rx", 15},
        {"lowerback.rx", 10},
        {"lhumerus.rx", 60},
        {"lhumerus.rz", 90},
        {"rhumerus.rx", 60},
        {"rhumerus.rz", -90}}},
      {"lunge",
       "left leg forward, right leg back, knees slightly bent, arms lowered: opposite hip "
       "rotations of the two legs separate left from right hip joint and femur",
       {{"lfemur.rx", -40},
        {"rfemur.rx", 20},
        {"ltibia.rx", 30},
        {"rtibia.rx", 10},
        {"lhumerus.rx", -21},
        {"lhumerus.rz", 41},
        {"rhumerus.rx", -21},
        {"rhumerus.rz", -41}}},
      {"bend_forward",
       "torso bent forward about 60 degrees, spread over lower back, upper back and thorax, arms "
       "hanging: rotating each spine joint separates the spine segment lengths and the torso "
       "sensor's offset",
       {{"lowerback.rx", 25},
        {"upperback.rx", 20},
        {"thorax.rx", 15},
        {"lhumerus.rx", -30},
        {"lhumerus.rz", 79},
        {"rhumerus.rx", -30},
        {"rhumerus.rz", -79}}},
      {"head_turn",
       "head turned 45 degrees and nodded, neck tilted, torso twisted and side-bent, elbows bent: "
       "rotating the two neck joints differently separates lower and upper neck lengths and the "
       "head sensor's offset; the twist and side bend observe the spine about its other axes",
       {{"upperneck.ry", 45},
        {"lowerneck.rx", 20},
        {"head.rz", 15},
        {"thorax.ry", 20},
        {"lowerback.rz", 15},
        {"lradius.rx", 45},
        {"rradius.rx", 45}}},
  };
  return *kSpecs;
}

// Lifts the root so the lowest end site touches y = 0.
void PlaceOnFloor(const Skeleton& skeleton, std::vector<double>* pose) {
  const std::array<int, 3>& t = skeleton.translation_dofs(0);
  if (t[1] < 0) return;
  GlobalPose global(skeleton);
  (*pose)[t[1]] = 0.0;
  if (!ForwardKinematics(skeleton, *pose, &global)) return;
  double lowest = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p : global.end_sites_m) lowest = std::min(lowest, p.y());
  for (const RigidTransform& f : global.joints) lowest = std::min(lowest, f.translation_m.y());
  if (std::isfinite(lowest)) (*pose)[t[1]] = -lowest;
}

// Heading-invariant description of a frame: inter-site distances, heights relative to the
// torso, and relative orientation angles (scaled to metres by kAngleScaleM per radian).
constexpr double kAngleScaleM = 0.1;
constexpr int kNumPairs = kNumSensorSites * (kNumSensorSites - 1) / 2;
constexpr int kSignatureSize = kNumPairs + 2 * (kNumSensorSites - 1);
using Signature = std::array<double, kSignatureSize>;
using SignatureMask = std::array<bool, kSignatureSize>;

void ComputeSignature(const SensorFrame& frame, Signature* sig, SignatureMask* mask) {
  int k = 0;
  const int torso = static_cast<int>(SensorSite::kTorso);
  for (int a = 0; a < kNumSensorSites; ++a) {
    for (int b = a + 1; b < kNumSensorSites; ++b, ++k) {
      const SiteReading& ra = frame.sites[a];
      const SiteReading& rb = frame.sites[b];
      (*mask)[k] = ra.position_valid && rb.position_valid;
      (*sig)[k] = (*mask)[k] ? (ra.position_m - rb.position_m).norm() : 0.0;
    }
  }
  const SiteReading& rt = frame.sites[torso];
  for (int a = 0; a < kNumSensorSites; ++a) {
    if (a == torso) continue;
    const SiteReading& ra = frame.sites[a];
    (*mask)[k] = ra.position_valid && rt.position_valid;
    (*sig)[k] = (*mask)[k] ? ra.position_m.y() - rt.position_m.y() : 0.0;
    ++k;
    (*mask)[k] = ra.orientation_valid && rt.orientation_valid;
    (*sig)[k] = (*mask)[k] ? kAngleScaleM * GeodesicAngle(ra.orientation, rt.orientation) : 0.0;
    ++k;
  }
}

double SignatureRms(const Signature& a, const SignatureMask& ma, const Signature& b) {
  double sum = 0.0;
  int n = 0;
  for (int k = 0; k < kSignatureSize; ++k) {
    if (!ma[k]) continue;
    sum += (a[k] - b[k]) * (a[k] - b[k]);
    ++n;
  }
  return n == 0 ? std::numeric_limits<double>::infinity() : std::sqrt(sum / n);
}

std::string PoseLabel(int p) { return StrCat("pose ", p + 1, " '", PoseSpecs()[p].name, "'"); }

}  // namespace

absl::StatusOr<std::vector<CalibrationPose>> CalibrationPoses(const Skeleton& skeleton) {
  std::vector<CalibrationPose> poses;
  for (const PoseSpec& spec : PoseSpecs()) {
    CalibrationPose pose{spec.name, spec.purpose, skeleton.RestPose()};
    for (const DofAngle& a : spec.angles) {
      const std::optional<int> dof = skeleton.FindDof(a.dof);
      if (!dof) {
        return absl::InvalidArgumentError(StrCat("calibration pose '", spec.name, "': skeleton '",
                                                 skeleton.name(), "' has no DOF '", a.dof,
                                                 "' (the poses need a CMU-topology skeleton)"));
      }
      pose.pose[*dof] = DegToRad(a.degrees);
    }
    const std::array<int, 3>& t = skeleton.translation_dofs(0);
    if (t[0] >= 0) pose.pose[t[0]] = 0.0;
    if (t[2] >= 0) pose.pose[t[2]] = 0.0;
    PlaceOnFloor(skeleton, &pose.pose);
    poses.push_back(std::move(pose));
  }
  return poses;
}

absl::StatusOr<Motion> CalibrationPoseMotion(const Skeleton& skeleton) {
  absl::StatusOr<std::vector<CalibrationPose>> poses = CalibrationPoses(skeleton);
  if (!poses.ok()) return poses.status();
  Motion motion{"calibration_poses", skeleton, 1.0, {}};
  for (const CalibrationPose& p : *poses) {
    motion.poses.insert(motion.poses.end(), p.pose.begin(), p.pose.end());
  }
  return motion;
}

absl::StatusOr<double> PoseSignatureRms(const SkeletonModel& model, int pose,
                                        const SensorFrame& reading) {
  const Skeleton& skeleton = model.template_skeleton();
  absl::StatusOr<std::vector<CalibrationPose>> poses = CalibrationPoses(skeleton);
  if (!poses.ok()) return poses.status();
  if (pose < 0 || pose >= static_cast<int>(poses->size())) {
    return absl::InvalidArgumentError(
        StrCat("calibration pose index ", pose, " is out of range [0, ", poses->size(), ")"));
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(skeleton);
  if (!layout.ok()) return layout.status();
  SensorModelWorkspace workspace(skeleton);
  SensorFrame frame;
  PredictSites(skeleton, *layout, (*poses)[pose].pose, &workspace, &frame);
  Signature expected, sig;
  SignatureMask all, mask;
  ComputeSignature(frame, &expected, &all);
  ComputeSignature(reading, &sig, &mask);
  return SignatureRms(sig, mask, expected);
}

absl::StatusOr<std::vector<PoseObservation>> MatchHolds(const SkeletonModel& model,
                                                        std::span<const HeldStretch> holds,
                                                        const CalibrationOptions& options) {
  const Skeleton& skeleton = model.template_skeleton();
  absl::StatusOr<std::vector<CalibrationPose>> poses = CalibrationPoses(skeleton);
  if (!poses.ok()) return poses.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(skeleton);
  if (!layout.ok()) return layout.status();
  SensorModelWorkspace workspace(skeleton);
  const int num_poses = static_cast<int>(poses->size());
  std::vector<Signature> expected(num_poses);
  for (int p = 0; p < num_poses; ++p) {
    SensorFrame frame;
    PredictSites(skeleton, *layout, (*poses)[p].pose, &workspace, &frame);
    SignatureMask all;
    ComputeSignature(frame, &expected[p], &all);
  }
  if (options.rounds < 1) {
    return absl::InvalidArgumentError(
        StrCat("calibration options: expected rounds >= 1, got ", options.rounds));
  }
  // The expected sequence: the eight poses in order, `rounds` times.
  const int num_targets = num_poses * options.rounds;
  auto target_label = [&](int k) {
    return options.rounds == 1 ? PoseLabel(k % num_poses)
                               : StrCat("round ", k / num_poses + 1, " ", PoseLabel(k % num_poses));
  };
  const int num_holds = static_cast<int>(holds.size());
  std::vector<std::vector<double>> cost(num_poses, std::vector<double>(num_holds));
  for (int h = 0; h < num_holds; ++h) {
    Signature sig;
    SignatureMask mask;
    ComputeSignature(holds[h].average, &sig, &mask);
    for (int p = 0; p < num_poses; ++p) cost[p][h] = SignatureRms(sig, mask, expected[p]);
  }
  // Ordered alignment: d[k][h] = best cost for the first k targets within the first h holds.
  // Skipping a target costs far more than any match, so as many targets as possible are matched.
  constexpr double kSkipPose = 1e6;
  const double skip_hold = options.max_signature_rms_m;
  enum Move : uint8_t { kMatch, kSkipHoldMove, kSkipPoseMove };
  std::vector<std::vector<double>> d(num_targets + 1, std::vector<double>(num_holds + 1, 0.0));
  std::vector<std::vector<Move>> move(num_targets + 1, std::vector<Move>(num_holds + 1, kMatch));
  for (int k = 0; k <= num_targets; ++k) {
    for (int h = 0; h <= num_holds; ++h) {
      if (k == 0 && h == 0) continue;
      double best = std::numeric_limits<double>::infinity();
      Move m = kMatch;
      if (k > 0 && h > 0) {
        const double c = cost[(k - 1) % num_poses][h - 1];
        if (c <= options.max_signature_rms_m) {
          best = d[k - 1][h - 1] + c;
          m = kMatch;
        }
      }
      if (h > 0 && d[k][h - 1] + skip_hold < best) {
        best = d[k][h - 1] + skip_hold;
        m = kSkipHoldMove;
      }
      if (k > 0 && d[k - 1][h] + kSkipPose < best) {
        best = d[k - 1][h] + kSkipPose;
        m = kSkipPoseMove;
      }
      d[k][h] = best;
      move[k][h] = m;
    }
  }
  std::vector<int> matched(num_targets, -1);
  for (int k = num_targets, h = num_holds; k > 0 || h > 0;) {
    switch (move[k][h]) {
      case kMatch:
        matched[k - 1] = h - 1;
        --k;
        --h;
        break;
      case kSkipHoldMove:
        --h;
        break;
      case kSkipPoseMove:
        --k;
        break;
    }
  }
  std::vector<std::string> missing;
  for (int k = 0; k < num_targets; ++k) {
    if (matched[k] < 0) missing.push_back(target_label(k));
  }
  if (!missing.empty()) {
    std::string list;
    for (size_t i = 0; i < missing.size(); ++i) StrAppend(&list, i ? ", " : "", missing[i]);
    if (num_holds == 0) {
      return CalibrationRejected(StrCat("no pose was held still for at least ",
                                        options.holds.min_hold_s,
                                        " s anywhere in the recording; missing: ", list));
    }
    return CalibrationRejected(StrCat(
        list, missing.size() == 1 ? " was" : " were", " not held: no still stretch (of ", num_holds,
        " found) matches it in order (signature RMS limit ", options.max_signature_rms_m, " m)"));
  }
  std::vector<PoseObservation> out;
  for (int k = 0; k < num_targets; ++k) {
    const int p = k % num_poses;
    const HeldStretch& h = holds[matched[k]];
    out.push_back({p, h.average, h.start_s, h.end_s, cost[p][matched[k]], k / num_poses});
  }
  return out;
}

absl::StatusOr<CalibrationResult> Calibrate(const SkeletonModel& model,
                                            std::span<const PoseObservation> observations,
                                            const CalibrationOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  CalibrationProblem problem(model, observations, options);
  if (absl::Status s = problem.Validate(); !s.ok()) return s;
  problem.Initialize();
  problem.Build();
  if (absl::Status s = problem.Solve(); !s.ok()) return s;
  absl::StatusOr<CalibrationResult> result = problem.Summarize();
  if (!result.ok()) return result.status();
  result->total_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

absl::StatusOr<CalibrationResult> CalibrateRecording(const SkeletonModel& model,
                                                     const CalibrationRecording& recording,
                                                     const CalibrationOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  for (int s = 0; s < kNumSensorSites; ++s) {
    bool any = false;
    for (const SensorFrame& f : recording.frames) {
      if (f.sites[s].position_valid || f.sites[s].orientation_valid) {
        any = true;
        break;
      }
    }
    if (!any) {
      return CalibrationRejected(StrCat("sensor '", SensorSiteName(kAllSensorSites[s]),
                                        "' is never valid in the recording (",
                                        recording.frames.size(), " frames)"));
    }
  }
  absl::StatusOr<std::vector<HeldStretch>> holds = DetectHolds(recording, options.holds);
  if (!holds.ok()) return holds.status();
  absl::StatusOr<std::vector<PoseObservation>> observations = MatchHolds(model, *holds, options);
  if (!observations.ok()) return observations.status();
  absl::StatusOr<CalibrationResult> result = Calibrate(model, *observations, options);
  if (!result.ok()) return result.status();
  result->total_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace posecast::synth
