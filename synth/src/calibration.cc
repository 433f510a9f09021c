#include "posecast/synth/calibration.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/calibration_costs.h"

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

absl::Status Rejected(std::string_view why) {
  return absl::FailedPreconditionError(StrCat("calibration rejected: ", why));
}

// Yaw (about +Y) taking `from` to `to`, measured on the forward axis.
double YawBetween(const Eigen::Quaterniond& from, const Eigen::Quaterniond& to) {
  const Eigen::Vector3d f = (to * from.conjugate()) * Eigen::Vector3d::UnitZ();
  return std::atan2(f.x(), f.z());
}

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
      return Rejected(StrCat("no pose was held still for at least ", options.holds.min_hold_s,
                             " s anywhere in the recording; missing: ", list));
    }
    return Rejected(StrCat(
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
  if (!(options.position_sigma_m > 0) || !(options.orientation_sigma_deg > 0) ||
      !(options.pose_sigma_deg > 0) || !(options.prior_weight >= 0) ||
      !(options.robust_scale > 0) || options.max_iterations < 1 ||
      !(options.placement_sigma_m >= 0) || !(options.placement_sigma_deg >= 0)) {
    return absl::InvalidArgumentError(
        "calibration options: expected positive σs, robust scale and iterations, and α >= 0");
  }
  const Skeleton& skeleton = model.template_skeleton();
  absl::StatusOr<std::vector<CalibrationPose>> targets = CalibrationPoses(skeleton);
  if (!targets.ok()) return targets.status();
  absl::StatusOr<SensorLayout> nominal = SensorLayout::DefaultFor(skeleton);
  if (!nominal.ok()) return nominal.status();
  absl::StatusOr<BoneLengthKinematics> kinematics = BoneLengthKinematics::Create(skeleton);
  if (!kinematics.ok()) return kinematics.status();
  const int num_poses = static_cast<int>(targets->size());
  const int num_dofs = skeleton.num_dofs();
  const int num_bones = kinematics->num_bones();

  // Every pose at least once (repeats, e.g. from several rounds, each add their own deviation
  // unknowns and average the actor's imperfection down).
  std::vector<int> seen(num_poses, 0);
  for (const PoseObservation& o : observations) {
    if (o.pose < 0 || o.pose >= num_poses) {
      return absl::InvalidArgumentError(StrCat("observation of unknown pose ", o.pose));
    }
    ++seen[o.pose];
  }
  std::string missing;
  for (int p = 0; p < num_poses; ++p) {
    if (seen[p] == 0) StrAppend(&missing, missing.empty() ? "" : ", ", PoseLabel(p));
  }
  if (!missing.empty()) {
    return Rejected(StrCat("missing ", missing, "; all ", num_poses,
                           " poses are needed to determine every bone length and offset"));
  }
  CalibrationResult result;
  for (int s = 0; s < kNumSensorSites; ++s) {
    int pos = 0, ori = 0;
    for (const PoseObservation& o : observations) {
      pos += o.reading.sites[s].position_valid ? 1 : 0;
      ori += o.reading.sites[s].orientation_valid ? 1 : 0;
    }
    const std::string_view name = SensorSiteName(kAllSensorSites[s]);
    if (pos == 0 && ori == 0) {
      return Rejected(StrCat("sensor '", name, "' is never valid in any held pose"));
    }
    const int num_held = static_cast<int>(observations.size());
    if (std::min(pos, ori) < options.min_poses_per_sensor) {
      return Rejected(StrCat("sensor '", name, "' has a valid ",
                             pos < ori ? "position" : "orientation", " in only ",
                             std::min(pos, ori), " of ", num_held, " held poses (at least ",
                             options.min_poses_per_sensor, " needed)"));
    }
    if (std::min(pos, ori) < num_held) {
      result.warnings.push_back(StrCat("sensor '", name, "' was invalid in ",
                                       num_held - std::min(pos, ori), " held pose(s)"));
    }
    result.sensors[s].poses_used = std::min(pos, ori);
  }

  // Unknowns.
  std::vector<double> lengths = model.mean_lengths();
  const bool with_directions = options.calibrate_directions && model.has_direction_prior();
  std::vector<double> corrections(2 * num_bones, 0.0);  // w, 2 per bone
  std::array<Eigen::Vector3d, kNumSensorSites> translation;
  std::array<Eigen::Vector4d, kNumSensorSites> rotation;  // w x y z
  std::array<int, kNumSensorSites> site_joint;
  for (int s = 0; s < kNumSensorSites; ++s) {
    translation[s] = nominal->sites()[s].offset.translation_m;
    site_joint[s] = nominal->joint(kAllSensorSites[s]);
  }
  std::vector<std::vector<double>> q(observations.size());
  SensorModelWorkspace workspace(skeleton);
  const std::array<int, 3> root_t = skeleton.translation_dofs(0);
  const std::optional<int> heading_dof = skeleton.FindDof("root.ry");
  const int torso = static_cast<int>(SensorSite::kTorso);
  // Initial root heading and position from the torso sensor (offsets still nominal), then each
  // sensor's rotation as the mean of R_joint⁻¹ · R_measured over the poses.
  std::array<std::vector<Eigen::Quaterniond>, kNumSensorSites> rotation_samples;
  for (size_t i = 0; i < observations.size(); ++i) {
    const PoseObservation& o = observations[i];
    q[i] = (*targets)[o.pose].pose;
    SensorFrame predicted;
    const SiteReading& t = o.reading.sites[torso];
    if (heading_dof && t.orientation_valid) {
      PredictSites(skeleton, *nominal, q[i], &workspace, &predicted);
      q[i][*heading_dof] += YawBetween(predicted.sites[torso].orientation, t.orientation);
    }
    PredictSites(skeleton, *nominal, q[i], &workspace, &predicted);
    // Anchor on the torso, or on any valid site.
    for (int s0 = 0; s0 < kNumSensorSites; ++s0) {
      const int s = (torso + s0) % kNumSensorSites;
      if (!o.reading.sites[s].position_valid) continue;
      const Eigen::Vector3d shift = o.reading.sites[s].position_m - predicted.sites[s].position_m;
      for (int a = 0; a < 3; ++a) {
        if (root_t[a] >= 0) q[i][root_t[a]] += shift[a];
      }
      break;
    }
    PredictSites(skeleton, *nominal, q[i], &workspace, &predicted);
    for (int s = 0; s < kNumSensorSites; ++s) {
      if (!o.reading.sites[s].orientation_valid) continue;
      const Eigen::Quaterniond joint_rotation = workspace.global.joints[site_joint[s]].rotation;
      rotation_samples[s].push_back(joint_rotation.conjugate() * o.reading.sites[s].orientation);
    }
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const Eigen::Quaterniond r = MeanOrientation(rotation_samples[s]);
    rotation[s] = Eigen::Vector4d(r.w(), r.x(), r.y(), r.z());
  }

  ceres::Problem::Options problem_options;
  ceres::Problem problem(problem_options);
  const double sigma_o = DegToRad(options.orientation_sigma_deg);
  const double loss_scale = options.robust_scale;
  std::vector<int> deviation_dofs;
  for (int d = 0; d < num_dofs; ++d) {
    if (IsRotation(skeleton.dofs()[d].type) && (!heading_dof || d != *heading_dof)) {
      deviation_dofs.push_back(d);
    }
  }
  for (size_t i = 0; i < observations.size(); ++i) {
    const PoseObservation& o = observations[i];
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = o.reading.sites[s];
      if (r.position_valid) {
        ceres::CostFunction* cost = SensorPositionCalibrationCost::Create(
            &*kinematics, site_joint[s], r.position_m, options.position_sigma_m, with_directions);
        if (with_directions) {
          problem.AddResidualBlock(cost, new ceres::CauchyLoss(loss_scale), q[i].data(),
                                   lengths.data(), translation[s].data(), corrections.data());
        } else {
          problem.AddResidualBlock(cost, new ceres::CauchyLoss(loss_scale), q[i].data(),
                                   lengths.data(), translation[s].data());
        }
      }
      if (r.orientation_valid) {
        problem.AddResidualBlock(SensorOrientationCalibrationCost::Create(
                                     &*kinematics, site_joint[s], r.orientation, sigma_o),
                                 new ceres::CauchyLoss(loss_scale), q[i].data(),
                                 rotation[s].data());
      }
    }
    problem.AddResidualBlock(PoseDeviationCost::Create((*targets)[o.pose].pose, deviation_dofs,
                                                       DegToRad(options.pose_sigma_deg)),
                             nullptr, q[i].data());
  }
  problem.AddResidualBlock(
      LinearPriorCost::Create(model.prior_matrix(), model.prior_offset(), options.prior_weight),
      nullptr, lengths.data());
  if (with_directions) {
    const Eigen::MatrixXd& a = model.direction_prior_matrix();
    problem.AddResidualBlock(
        LinearPriorCost::Create(a, Eigen::VectorXd::Zero(a.rows()), options.prior_weight), nullptr,
        corrections.data());
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (options.placement_sigma_m > 0 && problem.HasParameterBlock(translation[s].data())) {
      problem.AddResidualBlock(LinearPriorCost::Create(Eigen::Matrix3d::Identity(),
                                                       -nominal->sites()[s].offset.translation_m,
                                                       1.0 / options.placement_sigma_m),
                               nullptr, translation[s].data());
    }
    if (options.placement_sigma_deg > 0 && problem.HasParameterBlock(rotation[s].data())) {
      problem.AddResidualBlock(RotationPriorCost::Create(nominal->sites()[s].offset.rotation,
                                                         DegToRad(options.placement_sigma_deg)),
                               nullptr, rotation[s].data());
    }
  }
  for (int b = 0; b < num_bones; ++b) {
    problem.SetParameterLowerBound(lengths.data(), b, 0.2 * model.mean_lengths()[b]);
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (problem.HasParameterBlock(rotation[s].data())) {
      problem.SetManifold(rotation[s].data(), new ceres::QuaternionManifold);
    }
  }

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-10;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.num_threads = 1;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (auto& pose : q) ordering->AddElementToGroup(pose.data(), 0);
  ordering->AddElementToGroup(lengths.data(), 1);
  if (with_directions) ordering->AddElementToGroup(corrections.data(), 1);
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (problem.HasParameterBlock(translation[s].data())) {
      ordering->AddElementToGroup(translation[s].data(), 1);
    }
    if (problem.HasParameterBlock(rotation[s].data())) {
      ordering->AddElementToGroup(rotation[s].data(), 1);
    }
  }
  solver_options.linear_solver_ordering = ordering;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.iterations = static_cast<int>(summary.iterations.size()) - 1;
  result.termination = summary.message;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  if (summary.termination_type == ceres::FAILURE || !std::isfinite(summary.final_cost)) {
    return absl::InternalError(StrCat("calibration solve failed: ", summary.message));
  }

  // Uncertainty: (JᵀJ)⁻¹ of the whitened, loss-corrected problem at the solution, in tangent
  // coordinates (a quaternion's tangent δ is a rotation by 2δ).
  result.bone_length_sd_m.assign(num_bones, 0.0);
  result.bone_direction_sd_deg.assign(num_bones, 0.0);
  if (options.compute_uncertainty) {
    std::vector<double*> blocks;
    for (auto& pose : q) blocks.push_back(pose.data());
    blocks.push_back(lengths.data());
    std::array<int, kNumSensorSites> t_col{}, r_col{};
    int col = num_dofs * static_cast<int>(q.size());
    const int lengths_col = col;
    col += num_bones;
    const int directions_col = col;
    if (with_directions) {
      blocks.push_back(corrections.data());
      col += 2 * num_bones;
    }
    for (int s = 0; s < kNumSensorSites; ++s) {
      t_col[s] = r_col[s] = -1;
      if (problem.HasParameterBlock(translation[s].data())) {
        blocks.push_back(translation[s].data());
        t_col[s] = col;
        col += 3;
      }
      if (problem.HasParameterBlock(rotation[s].data())) {
        blocks.push_back(rotation[s].data());
        r_col[s] = col;
        col += 3;
      }
    }
    ceres::Problem::EvaluateOptions eval;
    eval.parameter_blocks = blocks;
    ceres::CRSMatrix crs;
    double cost = 0.0;
    if (problem.Evaluate(eval, &cost, nullptr, nullptr, &crs) && crs.num_cols == col) {
      // JᵀJ is block-arrow shaped: every residual touches at most one pose block. The marginal
      // covariance of the shared unknowns is the inverse of the Schur complement
      // S = H_ss − Σ_p H_sp H_pp⁻¹ H_ps, which costs O(poses · dofs³) instead of inverting the
      // whole (poses · dofs + shared)² matrix.
      const int num_blocks = static_cast<int>(q.size());
      const int shared = col - lengths_col;
      std::vector<Eigen::MatrixXd> h_pp(num_blocks, Eigen::MatrixXd::Zero(num_dofs, num_dofs));
      std::vector<Eigen::MatrixXd> h_ps(num_blocks, Eigen::MatrixXd::Zero(num_dofs, shared));
      Eigen::MatrixXd schur = Eigen::MatrixXd::Zero(shared, shared);
      for (int row = 0; row < crs.num_rows; ++row) {
        for (int a = crs.rows[row]; a < crs.rows[row + 1]; ++a) {
          const int ca = crs.cols[a];
          for (int b = crs.rows[row]; b < crs.rows[row + 1]; ++b) {
            const int cb = crs.cols[b];
            const double v = crs.values[a] * crs.values[b];
            if (ca >= lengths_col && cb >= lengths_col) {
              schur(ca - lengths_col, cb - lengths_col) += v;
            } else if (ca < lengths_col && cb < lengths_col) {
              h_pp[ca / num_dofs](ca % num_dofs, cb % num_dofs) += v;
            } else if (ca < lengths_col) {
              h_ps[ca / num_dofs](ca % num_dofs, cb - lengths_col) += v;
            }
          }
        }
      }
      bool positive = true;
      for (int p = 0; p < num_blocks && positive; ++p) {
        Eigen::LDLT<Eigen::MatrixXd> pose_ldlt(h_pp[p]);
        positive = pose_ldlt.info() == Eigen::Success && pose_ldlt.isPositive();
        if (positive) schur.noalias() -= h_ps[p].transpose() * pose_ldlt.solve(h_ps[p]);
      }
      Eigen::LDLT<Eigen::MatrixXd> ldlt(schur);
      if (positive && ldlt.info() == Eigen::Success && ldlt.isPositive()) {
        const Eigen::MatrixXd shared_cov = ldlt.solve(Eigen::MatrixXd::Identity(shared, shared));
        auto cov = [&](int i, int j) { return shared_cov(i - lengths_col, j - lengths_col); };
        for (int b = 0; b < num_bones; ++b) {
          result.bone_length_sd_m[b] =
              std::sqrt(std::max(0.0, cov(lengths_col + b, lengths_col + b)));
          if (with_directions) {
            const int c = directions_col + 2 * b;
            // Gnomonic units are radians at w = 0 (the chart's scale shrinks as cos² away).
            result.bone_direction_sd_deg[b] =
                RadToDeg(std::sqrt(std::max(0.0, std::max(cov(c, c), cov(c + 1, c + 1)))));
          }
        }
        for (int s = 0; s < kNumSensorSites; ++s) {
          if (t_col[s] >= 0) {
            for (int a = 0; a < 3; ++a) {
              result.sensors[s].translation_sd_m[a] =
                  std::sqrt(std::max(0.0, cov(t_col[s] + a, t_col[s] + a)));
            }
          }
          if (r_col[s] >= 0) {
            double worst = 0.0;
            for (int a = 0; a < 3; ++a) worst = std::max(worst, cov(r_col[s] + a, r_col[s] + a));
            result.sensors[s].rotation_sd_deg = RadToDeg(2.0 * std::sqrt(std::max(0.0, worst)));
          }
        }
      } else {
        result.warnings.push_back("uncertainty not available: the information matrix is singular");
      }
    }
  }

  const std::vector<Eigen::Vector3d> mean_directions = *BoneDirections(skeleton);
  std::vector<Eigen::Vector3d> directions = mean_directions;
  result.bone_direction_change_deg.assign(num_bones, 0.0);
  if (with_directions) {
    for (int b = 0; b < num_bones; ++b) {
      directions[b] = CorrectedBoneDirection(
          mean_directions[b], Eigen::Vector2d(corrections[2 * b], corrections[2 * b + 1]));
      result.bone_direction_change_deg[b] = RadToDeg(
          std::acos(std::clamp(directions[b].dot(mean_directions[b].normalized()), -1.0, 1.0)));
    }
  }
  result.directions_calibrated = with_directions;
  absl::StatusOr<Skeleton> calibrated = with_directions
                                            ? WithBoneGeometry(skeleton, lengths, directions)
                                            : WithBoneLengths(skeleton, lengths);
  if (!calibrated.ok()) return calibrated.status();
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    sites[s].joint_name = nominal->sites()[s].joint_name;
    sites[s].offset.translation_m = translation[s];
    sites[s].offset.rotation =
        Eigen::Quaterniond(rotation[s][0], rotation[s][1], rotation[s][2], rotation[s][3])
            .normalized();
    result.sensors[s].site = kAllSensorSites[s];
    result.sensors[s].joint = sites[s].joint_name;
    result.sensors[s].offset = sites[s].offset;
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::Create(*calibrated, sites);
  if (!layout.ok()) return layout.status();

  // Misfits with the calibrated model.
  SensorModelWorkspace calibrated_workspace(*calibrated);
  double sum_p = 0.0, sum_o = 0.0;
  int n_p = 0, n_o = 0;
  for (size_t i = 0; i < observations.size(); ++i) {
    SensorFrame predicted;
    PredictSites(*calibrated, *layout, q[i], &calibrated_workspace, &predicted);
    std::array<double, kNumSensorSites> pos, ori;
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = observations[i].reading.sites[s];
      pos[s] = ori[s] = std::numeric_limits<double>::quiet_NaN();
      if (r.position_valid) {
        pos[s] = 1e3 * (predicted.sites[s].position_m - r.position_m).norm();
        sum_p += pos[s] * pos[s];
        ++n_p;
      }
      if (r.orientation_valid) {
        ori[s] = RadToDeg(GeodesicAngle(predicted.sites[s].orientation, r.orientation));
        sum_o += ori[s] * ori[s];
        ++n_o;
      }
    }
    result.position_residual_mm.push_back(pos);
    result.orientation_residual_deg.push_back(ori);
    const std::vector<double>& target = (*targets)[observations[i].pose].pose;
    for (int d : deviation_dofs) {
      result.max_pose_deviation_deg =
          std::max(result.max_pose_deviation_deg, RadToDeg(std::abs(q[i][d] - target[d])));
    }
  }
  result.rms_position_mm = n_p ? std::sqrt(sum_p / n_p) : 0.0;
  result.rms_orientation_deg = n_o ? std::sqrt(sum_o / n_o) : 0.0;

  result.bone_names = model.bone_names();
  result.bone_lengths_m = lengths;
  result.prior_lengths_m = model.mean_lengths();
  result.bone_directions = *BoneDirections(*calibrated);
  result.prior_directions = mean_directions;
  result.bone_observed.assign(num_bones, false);
  for (int s = 0; s < kNumSensorSites; ++s) {
    for (int j = skeleton.parent(site_joint[s]); j > 0; j = skeleton.parent(j)) {
      result.bone_observed[j - 1] = true;
    }
  }
  result.model_coefficients = model.Coefficients(lengths);
  result.observations.assign(observations.begin(), observations.end());
  result.solved_poses = std::move(q);
  result.skeleton = *std::move(calibrated);
  result.layout = *std::move(layout);
  result.solve_seconds = summary.total_time_in_seconds;
  result.total_seconds =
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
      return Rejected(StrCat("sensor '", SensorSiteName(kAllSensorSites[s]),
                             "' is never valid in the recording (", recording.frames.size(),
                             " frames)"));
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
