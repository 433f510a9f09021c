#include "calibration_problem.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "posecast/core/rotation.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

// Yaw (about +Y) taking `from` to `to`, measured on the forward axis.
double YawBetween(const Eigen::Quaterniond& from, const Eigen::Quaterniond& to) {
  const Eigen::Vector3d f = (to * from.conjugate()) * Eigen::Vector3d::UnitZ();
  return std::atan2(f.x(), f.z());
}

}  // namespace

absl::Status CalibrationRejected(std::string_view why) {
  return absl::FailedPreconditionError(StrCat("calibration rejected: ", why));
}

CalibrationProblem::CalibrationProblem(const SkeletonModel& model,
                                       std::span<const PoseObservation> observations,
                                       const CalibrationOptions& options)
    : model_(model),
      skeleton_(model.template_skeleton()),
      observations_(observations),
      options_(options) {}

absl::Status CalibrationProblem::Validate() {
  const CalibrationOptions& o = options_;
  if (!(o.position_sigma_m > 0) || !(o.orientation_sigma_deg > 0) || !(o.pose_sigma_deg > 0) ||
      !(o.prior_weight >= 0) || !(o.robust_scale > 0) || o.max_iterations < 1 ||
      !(o.placement_sigma_m >= 0) || !(o.placement_sigma_deg >= 0)) {
    return absl::InvalidArgumentError(
        "calibration options: expected positive σs, robust scale and iterations, and α >= 0");
  }
  absl::StatusOr<std::vector<CalibrationPose>> targets = CalibrationPoses(skeleton_);
  if (!targets.ok()) return targets.status();
  targets_ = *std::move(targets);
  absl::StatusOr<SensorLayout> nominal = SensorLayout::DefaultFor(skeleton_);
  if (!nominal.ok()) return nominal.status();
  nominal_ = *std::move(nominal);
  absl::StatusOr<BoneLengthKinematics> kinematics = BoneLengthKinematics::Create(skeleton_);
  if (!kinematics.ok()) return kinematics.status();
  kinematics_ = *std::move(kinematics);
  num_dofs_ = skeleton_.num_dofs();
  num_bones_ = kinematics_->num_bones();

  // Every pose at least once (repeats, e.g. from several rounds, each add their own deviation
  // unknowns and average the actor's imperfection down).
  const int num_poses = static_cast<int>(targets_.size());
  std::vector<int> seen(num_poses, 0);
  for (const PoseObservation& obs : observations_) {
    if (obs.pose < 0 || obs.pose >= num_poses) {
      return absl::InvalidArgumentError(StrCat("observation of unknown pose ", obs.pose));
    }
    ++seen[obs.pose];
  }
  std::string missing;
  for (int p = 0; p < num_poses; ++p) {
    if (seen[p] > 0) continue;
    StrAppend(&missing, missing.empty() ? "" : ", ", "pose ", p + 1, " '", targets_[p].name, "'");
  }
  if (!missing.empty()) {
    return CalibrationRejected(StrCat("missing ", missing, "; all ", num_poses,
                                      " poses are needed to determine every bone length and "
                                      "offset"));
  }
  // Every sensor valid, position and orientation, in enough holds.
  const int num_held = static_cast<int>(observations_.size());
  for (int s = 0; s < kNumSensorSites; ++s) {
    int pos = 0, ori = 0;
    for (const PoseObservation& obs : observations_) {
      pos += obs.reading.sites[s].position_valid ? 1 : 0;
      ori += obs.reading.sites[s].orientation_valid ? 1 : 0;
    }
    const std::string_view name = SensorSiteName(kAllSensorSites[s]);
    if (pos == 0 && ori == 0) {
      return CalibrationRejected(StrCat("sensor '", name, "' is never valid in any held pose"));
    }
    if (std::min(pos, ori) < o.min_poses_per_sensor) {
      return CalibrationRejected(
          StrCat("sensor '", name, "' has a valid ", pos < ori ? "position" : "orientation",
                 " in only ", std::min(pos, ori), " of ", num_held, " held poses (at least ",
                 o.min_poses_per_sensor, " needed)"));
    }
    if (std::min(pos, ori) < num_held) {
      result_.warnings.push_back(StrCat("sensor '", name, "' was invalid in ",
                                        num_held - std::min(pos, ori), " held pose(s)"));
    }
    result_.sensors[s].poses_used = std::min(pos, ori);
  }
  return absl::OkStatus();
}

void CalibrationProblem::Initialize() {
  lengths_ = model_.mean_lengths();
  with_directions_ = options_.calibrate_directions && model_.has_direction_prior();
  corrections_.assign(2 * num_bones_, 0.0);
  for (int s = 0; s < kNumSensorSites; ++s) {
    translation_[s] = nominal_->sites()[s].offset.translation_m;
    site_joint_[s] = nominal_->joint(kAllSensorSites[s]);
  }
  heading_dof_ = skeleton_.FindDof("root.ry");
  // Each hold's root heading and position from the torso sensor (offsets still nominal), then
  // each sensor's rotation as the mean of R_joint⁻¹ · R_measured over the holds.
  q_.assign(observations_.size(), {});
  SensorModelWorkspace workspace(skeleton_);
  const std::array<int, 3> root_t = skeleton_.translation_dofs(0);
  const int torso = static_cast<int>(SensorSite::kTorso);
  std::array<std::vector<Eigen::Quaterniond>, kNumSensorSites> rotation_samples;
  for (size_t i = 0; i < observations_.size(); ++i) {
    const PoseObservation& obs = observations_[i];
    std::vector<double>& q = q_[i];
    q = targets_[obs.pose].pose;
    SensorFrame predicted;
    const SiteReading& t = obs.reading.sites[torso];
    if (heading_dof_ && t.orientation_valid) {
      PredictSites(skeleton_, *nominal_, q, &workspace, &predicted);
      q[*heading_dof_] += YawBetween(predicted.sites[torso].orientation, t.orientation);
    }
    PredictSites(skeleton_, *nominal_, q, &workspace, &predicted);
    // Anchor on the torso, or on any valid site.
    for (int s0 = 0; s0 < kNumSensorSites; ++s0) {
      const int s = (torso + s0) % kNumSensorSites;
      if (!obs.reading.sites[s].position_valid) continue;
      const Eigen::Vector3d shift = obs.reading.sites[s].position_m - predicted.sites[s].position_m;
      for (int a = 0; a < 3; ++a) {
        if (root_t[a] >= 0) q[root_t[a]] += shift[a];
      }
      break;
    }
    PredictSites(skeleton_, *nominal_, q, &workspace, &predicted);
    for (int s = 0; s < kNumSensorSites; ++s) {
      if (!obs.reading.sites[s].orientation_valid) continue;
      const Eigen::Quaterniond joint_rotation = workspace.global.joints[site_joint_[s]].rotation;
      rotation_samples[s].push_back(joint_rotation.conjugate() * obs.reading.sites[s].orientation);
    }
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const Eigen::Quaterniond r = MeanOrientation(rotation_samples[s]);
    rotation_[s] = Eigen::Vector4d(r.w(), r.x(), r.y(), r.z());
  }
}

void CalibrationProblem::Build() {
  problem_ = std::make_unique<ceres::Problem>(ceres::Problem::Options());
  ceres::Problem& problem = *problem_;
  const double sigma_o = DegToRad(options_.orientation_sigma_deg);
  const double loss_scale = options_.robust_scale;
  for (int d = 0; d < num_dofs_; ++d) {
    if (IsRotation(skeleton_.dofs()[d].type) && (!heading_dof_ || d != *heading_dof_)) {
      deviation_dofs_.push_back(d);
    }
  }
  // The readings and each hold's deviation from its target.
  for (size_t i = 0; i < observations_.size(); ++i) {
    const PoseObservation& obs = observations_[i];
    double* q = q_[i].data();
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = obs.reading.sites[s];
      if (r.position_valid) {
        ceres::CostFunction* cost =
            SensorPositionCalibrationCost::Create(&*kinematics_, site_joint_[s], r.position_m,
                                                  options_.position_sigma_m, with_directions_);
        if (with_directions_) {
          problem.AddResidualBlock(cost, new ceres::CauchyLoss(loss_scale), q, lengths_.data(),
                                   translation_[s].data(), corrections_.data());
        } else {
          problem.AddResidualBlock(cost, new ceres::CauchyLoss(loss_scale), q, lengths_.data(),
                                   translation_[s].data());
        }
      }
      if (r.orientation_valid) {
        problem.AddResidualBlock(SensorOrientationCalibrationCost::Create(
                                     &*kinematics_, site_joint_[s], r.orientation, sigma_o),
                                 new ceres::CauchyLoss(loss_scale), q, rotation_[s].data());
      }
    }
    problem.AddResidualBlock(PoseDeviationCost::Create(targets_[obs.pose].pose, deviation_dofs_,
                                                       DegToRad(options_.pose_sigma_deg)),
                             nullptr, q);
  }
  // The skeleton's priors.
  problem.AddResidualBlock(
      LinearPriorCost::Create(model_.prior_matrix(), model_.prior_offset(), options_.prior_weight),
      nullptr, lengths_.data());
  if (with_directions_) {
    const Eigen::MatrixXd& a = model_.direction_prior_matrix();
    problem.AddResidualBlock(
        LinearPriorCost::Create(a, Eigen::VectorXd::Zero(a.rows()), options_.prior_weight), nullptr,
        corrections_.data());
  }
  // The placement priors, on the offsets some reading observes.
  for (int s = 0; s < kNumSensorSites; ++s) {
    const RigidTransform& nominal = nominal_->sites()[s].offset;
    if (options_.placement_sigma_m > 0 && problem.HasParameterBlock(translation_[s].data())) {
      problem.AddResidualBlock(
          LinearPriorCost::Create(Eigen::Matrix3d::Identity(), -nominal.translation_m,
                                  1.0 / options_.placement_sigma_m),
          nullptr, translation_[s].data());
    }
    if (options_.placement_sigma_deg > 0 && problem.HasParameterBlock(rotation_[s].data())) {
      problem.AddResidualBlock(
          RotationPriorCost::Create(nominal.rotation, DegToRad(options_.placement_sigma_deg)),
          nullptr, rotation_[s].data());
    }
  }
  for (int b = 0; b < num_bones_; ++b) {
    problem.SetParameterLowerBound(lengths_.data(), b, 0.2 * model_.mean_lengths()[b]);
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (problem.HasParameterBlock(rotation_[s].data())) {
      problem.SetManifold(rotation_[s].data(), new ceres::QuaternionManifold);
    }
  }
}

absl::Status CalibrationProblem::Solve() {
  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = options_.max_iterations;
  solver_options.function_tolerance = 1e-10;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.num_threads = 1;
  // The holds are eliminated first: no residual couples two of them. Ceres orders the blocks of
  // a group by address, so the elimination order — and the last bits of the solution — follow
  // where the allocator put the holds' poses: Initialize allocates them as the single function
  // this class replaced did, which keeps the results byte for byte.
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (std::vector<double>& q : q_) ordering->AddElementToGroup(q.data(), 0);
  ordering->AddElementToGroup(lengths_.data(), 1);
  if (with_directions_) ordering->AddElementToGroup(corrections_.data(), 1);
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (problem_->HasParameterBlock(translation_[s].data())) {
      ordering->AddElementToGroup(translation_[s].data(), 1);
    }
    if (problem_->HasParameterBlock(rotation_[s].data())) {
      ordering->AddElementToGroup(rotation_[s].data(), 1);
    }
  }
  solver_options.linear_solver_ordering = ordering;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, problem_.get(), &summary);
  result_.converged = summary.termination_type == ceres::CONVERGENCE;
  result_.iterations = static_cast<int>(summary.iterations.size()) - 1;
  result_.termination = summary.message;
  result_.initial_cost = summary.initial_cost;
  result_.final_cost = summary.final_cost;
  result_.solve_seconds = summary.total_time_in_seconds;
  if (summary.termination_type == ceres::FAILURE || !std::isfinite(summary.final_cost)) {
    return absl::InternalError(StrCat("calibration solve failed: ", summary.message));
  }
  return absl::OkStatus();
}

absl::StatusOr<CalibrationResult> CalibrationProblem::Summarize() {
  EstimateUncertainty();
  Skeleton calibrated;
  SensorLayout layout;
  if (absl::Status s = CalibratedBody(&calibrated, &layout); !s.ok()) return s;
  Misfits(calibrated, layout);
  result_.bone_names = model_.bone_names();
  result_.bone_lengths_m = lengths_;
  result_.prior_lengths_m = model_.mean_lengths();
  result_.bone_directions = *BoneDirections(calibrated);
  result_.bone_observed.assign(num_bones_, false);
  for (int s = 0; s < kNumSensorSites; ++s) {
    for (int j = skeleton_.parent(site_joint_[s]); j > 0; j = skeleton_.parent(j)) {
      result_.bone_observed[j - 1] = true;
    }
  }
  result_.model_coefficients = model_.Coefficients(lengths_);
  result_.observations.assign(observations_.begin(), observations_.end());
  result_.solved_poses = std::move(q_);
  result_.skeleton = std::move(calibrated);
  result_.layout = std::move(layout);
  return std::move(result_);
}

CalibrationProblem::JacobianColumns CalibrationProblem::Columns() {
  JacobianColumns c;
  for (std::vector<double>& q : q_) c.blocks.push_back(q.data());
  c.blocks.push_back(lengths_.data());
  int col = num_dofs_ * static_cast<int>(q_.size());
  c.lengths = col;
  col += num_bones_;
  c.directions = col;
  if (with_directions_) {
    c.blocks.push_back(corrections_.data());
    col += 2 * num_bones_;
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    c.translation[s] = c.rotation[s] = -1;
    if (problem_->HasParameterBlock(translation_[s].data())) {
      c.blocks.push_back(translation_[s].data());
      c.translation[s] = col;
      col += 3;
    }
    if (problem_->HasParameterBlock(rotation_[s].data())) {
      c.blocks.push_back(rotation_[s].data());
      c.rotation[s] = col;
      col += 3;
    }
  }
  c.total = col;
  return c;
}

std::optional<Eigen::MatrixXd> CalibrationProblem::SharedCovariance(const JacobianColumns& c,
                                                                    const ceres::CRSMatrix& crs) {
  // JᵀJ is block-arrow shaped: every residual touches at most one pose block. The marginal
  // covariance of the shared unknowns is the inverse of the Schur complement
  // S = H_ss − Σ_p H_sp H_pp⁻¹ H_ps, which costs O(poses · dofs³) instead of inverting the
  // whole (poses · dofs + shared)² matrix.
  const int num_blocks = static_cast<int>(q_.size());
  const int shared = c.total - c.lengths;
  std::vector<Eigen::MatrixXd> h_pp(num_blocks, Eigen::MatrixXd::Zero(num_dofs_, num_dofs_));
  std::vector<Eigen::MatrixXd> h_ps(num_blocks, Eigen::MatrixXd::Zero(num_dofs_, shared));
  Eigen::MatrixXd schur = Eigen::MatrixXd::Zero(shared, shared);
  for (int row = 0; row < crs.num_rows; ++row) {
    for (int a = crs.rows[row]; a < crs.rows[row + 1]; ++a) {
      const int ca = crs.cols[a];
      for (int b = crs.rows[row]; b < crs.rows[row + 1]; ++b) {
        const int cb = crs.cols[b];
        const double v = crs.values[a] * crs.values[b];
        if (ca >= c.lengths && cb >= c.lengths) {
          schur(ca - c.lengths, cb - c.lengths) += v;
        } else if (ca < c.lengths && cb < c.lengths) {
          h_pp[ca / num_dofs_](ca % num_dofs_, cb % num_dofs_) += v;
        } else if (ca < c.lengths) {
          h_ps[ca / num_dofs_](ca % num_dofs_, cb - c.lengths) += v;
        }
      }
    }
  }
  for (int p = 0; p < num_blocks; ++p) {
    Eigen::LDLT<Eigen::MatrixXd> pose_ldlt(h_pp[p]);
    if (pose_ldlt.info() != Eigen::Success || !pose_ldlt.isPositive()) return std::nullopt;
    schur.noalias() -= h_ps[p].transpose() * pose_ldlt.solve(h_ps[p]);
  }
  Eigen::LDLT<Eigen::MatrixXd> ldlt(schur);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return std::nullopt;
  return Eigen::MatrixXd(ldlt.solve(Eigen::MatrixXd::Identity(shared, shared)));
}

// Uncertainty: (JᵀJ)⁻¹ of the whitened, loss-corrected problem at the solution, in tangent
// coordinates (a quaternion's tangent δ is a rotation by 2δ).
void CalibrationProblem::EstimateUncertainty() {
  result_.bone_length_sd_m.assign(num_bones_, 0.0);
  result_.bone_direction_sd_deg.assign(num_bones_, 0.0);
  if (!options_.compute_uncertainty) return;
  const JacobianColumns c = Columns();
  ceres::Problem::EvaluateOptions eval;
  eval.parameter_blocks = c.blocks;
  ceres::CRSMatrix crs;
  double cost = 0.0;
  if (!problem_->Evaluate(eval, &cost, nullptr, nullptr, &crs) || crs.num_cols != c.total) return;
  const std::optional<Eigen::MatrixXd> shared_cov = SharedCovariance(c, crs);
  if (!shared_cov) {
    result_.warnings.push_back("uncertainty not available: the information matrix is singular");
    return;
  }
  auto cov = [&](int i, int j) { return (*shared_cov)(i - c.lengths, j - c.lengths); };
  for (int b = 0; b < num_bones_; ++b) {
    result_.bone_length_sd_m[b] = std::sqrt(std::max(0.0, cov(c.lengths + b, c.lengths + b)));
    if (with_directions_) {
      const int d = c.directions + 2 * b;
      // Gnomonic units are radians at w = 0 (the chart's scale shrinks as cos² away).
      result_.bone_direction_sd_deg[b] =
          RadToDeg(std::sqrt(std::max(0.0, std::max(cov(d, d), cov(d + 1, d + 1)))));
    }
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (c.translation[s] >= 0) {
      for (int a = 0; a < 3; ++a) {
        const int t = c.translation[s] + a;
        result_.sensors[s].translation_sd_m[a] = std::sqrt(std::max(0.0, cov(t, t)));
      }
    }
    if (c.rotation[s] >= 0) {
      double worst = 0.0;
      for (int a = 0; a < 3; ++a) {
        worst = std::max(worst, cov(c.rotation[s] + a, c.rotation[s] + a));
      }
      result_.sensors[s].rotation_sd_deg = RadToDeg(2.0 * std::sqrt(std::max(0.0, worst)));
    }
  }
}

absl::Status CalibrationProblem::CalibratedBody(Skeleton* skeleton, SensorLayout* layout) {
  const std::vector<Eigen::Vector3d> mean_directions = *BoneDirections(skeleton_);
  std::vector<Eigen::Vector3d> directions = mean_directions;
  result_.bone_direction_change_deg.assign(num_bones_, 0.0);
  if (with_directions_) {
    for (int b = 0; b < num_bones_; ++b) {
      directions[b] = CorrectedBoneDirection(
          mean_directions[b], Eigen::Vector2d(corrections_[2 * b], corrections_[2 * b + 1]));
      result_.bone_direction_change_deg[b] = RadToDeg(
          std::acos(std::clamp(directions[b].dot(mean_directions[b].normalized()), -1.0, 1.0)));
    }
  }
  result_.directions_calibrated = with_directions_;
  result_.prior_directions = mean_directions;
  absl::StatusOr<Skeleton> calibrated = with_directions_
                                            ? WithBoneGeometry(skeleton_, lengths_, directions)
                                            : WithBoneLengths(skeleton_, lengths_);
  if (!calibrated.ok()) return calibrated.status();
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    sites[s].joint_name = nominal_->sites()[s].joint_name;
    sites[s].offset.translation_m = translation_[s];
    sites[s].offset.rotation =
        Eigen::Quaterniond(rotation_[s][0], rotation_[s][1], rotation_[s][2], rotation_[s][3])
            .normalized();
    result_.sensors[s].site = kAllSensorSites[s];
    result_.sensors[s].joint = sites[s].joint_name;
    result_.sensors[s].offset = sites[s].offset;
  }
  absl::StatusOr<SensorLayout> calibrated_layout = SensorLayout::Create(*calibrated, sites);
  if (!calibrated_layout.ok()) return calibrated_layout.status();
  *skeleton = *std::move(calibrated);
  *layout = *std::move(calibrated_layout);
  return absl::OkStatus();
}

void CalibrationProblem::Misfits(const Skeleton& skeleton, const SensorLayout& layout) {
  SensorModelWorkspace workspace(skeleton);
  double sum_p = 0.0, sum_o = 0.0;
  int n_p = 0, n_o = 0;
  for (size_t i = 0; i < observations_.size(); ++i) {
    SensorFrame predicted;
    PredictSites(skeleton, layout, q_[i], &workspace, &predicted);
    std::array<double, kNumSensorSites> pos, ori;
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = observations_[i].reading.sites[s];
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
    result_.position_residual_mm.push_back(pos);
    result_.orientation_residual_deg.push_back(ori);
    const std::vector<double>& target = targets_[observations_[i].pose].pose;
    for (int d : deviation_dofs_) {
      result_.max_pose_deviation_deg =
          std::max(result_.max_pose_deviation_deg, RadToDeg(std::abs(q_[i][d] - target[d])));
    }
  }
  result_.rms_position_mm = n_p ? std::sqrt(sum_p / n_p) : 0.0;
  result_.rms_orientation_deg = n_o ? std::sqrt(sum_o / n_o) : 0.0;
}

}  // namespace posecast::synth
