#include "posecast/synth/solver.h"

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "ceres/loss_function.h"
#include "ceres/problem.h"
#include "ceres/solver.h"
#include "posecast/core/str_cat.h"
#include "posecast/synth/costs/prior_cost.h"
#include "posecast/synth/costs/sensor_orientation_cost.h"
#include "posecast/synth/costs/sensor_position_cost.h"

namespace posecast::synth {
namespace {

constexpr std::array<std::string_view, 3> kControlModeNames = {"pos+ori", "ori", "pos"};

// Two 3-row residual blocks per site.
constexpr int kMaxControlRows = 6 * kNumSensorSites;

// Ceres's Levenberg–Marquardt constants (TrustRegionMinimizer / LevenbergMarquardtStrategy
// defaults), so both back ends accept, reject and stop alike.
constexpr double kMinDiagonal = 1e-6;
constexpr double kMaxDiagonal = 1e32;
constexpr double kMinRelativeDecrease = 1e-3;
constexpr double kGradientTolerance = 1e-10;
constexpr double kMinLambda = 1e-16;  // 1 / max_trust_region_radius
constexpr double kMaxLambda = 1e32;   // 1 / min_trust_region_radius

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Cauchy loss ρ(s) = b·log(1 + s/b) and ρ'(s), as ceres::CauchyLoss(√b).
struct CauchyValue {
  double rho;
  double rho1;
};
CauchyValue Cauchy(double b, double s) {
  const double sum = 1.0 + s / b;
  return {b * std::log(sum), 1.0 / sum};
}

// In-place LDLᵀ (no pivoting: the damped normal matrix is positive definite) of the lower
// triangle of `a`, left-looking so every update is one matrix–vector product. L (unit diagonal)
// overwrites the strict lower triangle, D goes to `d`; `w` is scratch of the same size. Returns
// false when a pivot is not safely positive (the step is then rejected and λ raised).
bool FactorLdlt(Eigen::Ref<Eigen::MatrixXd> a, Eigen::Ref<Eigen::VectorXd> d,
                Eigen::Ref<Eigen::VectorXd> w) {
  const Eigen::Index m = a.rows();
  const double tiny = 1e-14 * a.diagonal().cwiseAbs().maxCoeff();
  for (Eigen::Index j = 0; j < m; ++j) {
    if (j > 0) {
      w.head(j) = a.row(j).head(j).transpose().cwiseProduct(d.head(j));
      a.col(j).tail(m - j).noalias() -= a.block(j, 0, m - j, j) * w.head(j);
    }
    const double pivot = a(j, j);
    if (!(pivot > tiny) || !std::isfinite(pivot)) return false;
    d[j] = pivot;
    a.col(j).tail(m - j - 1) /= pivot;
  }
  return true;
}

// Solves L·D·Lᵀ·x = b in place (factors from FactorLdlt).
void SolveLdlt(const Eigen::Ref<const Eigen::MatrixXd>& l,
               const Eigen::Ref<const Eigen::VectorXd>& d, Eigen::Ref<Eigen::VectorXd> x) {
  l.triangularView<Eigen::UnitLower>().solveInPlace(x);
  x.array() /= d.array();
  l.triangularView<Eigen::UnitLower>().transpose().solveInPlace(x);
}

bool UsesPosition(ControlMode mode) { return mode != ControlMode::kOrientation; }
bool UsesOrientation(ControlMode mode) { return mode != ControlMode::kPosition; }

}  // namespace

std::string_view ControlModeName(ControlMode mode) {
  return kControlModeNames[static_cast<int>(mode)];
}

std::optional<ControlMode> ParseControlMode(std::string_view name) {
  for (int m = 0; m < static_cast<int>(kControlModeNames.size()); ++m) {
    if (kControlModeNames[m] == name) return static_cast<ControlMode>(m);
  }
  return std::nullopt;
}

struct PoseSolver::Impl {
  // One site's residual blocks for the current solve.
  struct SiteTerm {
    SensorSite site = SensorSite::kHead;
    bool position = false;
    bool orientation = false;
    Eigen::Vector3d target_m = Eigen::Vector3d::Zero();
    Eigen::Quaterniond target = Eigen::Quaterniond::Identity();
  };

  Impl(const Skeleton& canonical, const SensorLayout& sensor_layout,
       const SolverOptions& solver_options)
      : skeleton(canonical),
        layout(sensor_layout),
        options(solver_options),
        context(skeleton, layout),
        n(canonical.num_dofs()),
        x(n),
        x_trial(n),
        delta(n),
        gradient(n),
        hessian_delta(n),
        prior_diff(n),
        prior_rows(n),
        jc(kMaxControlRows, n),
        jc_trial(kMaxControlRows, n),
        fc(kMaxControlRows),
        fc_trial(kMaxControlRows),
        h_prior(n, n),
        h(n, n),
        a(n, n),
        ja(kMaxControlRows, n),
        ga(n),
        da(n),
        pivots(n),
        scratch(n),
        hda(n),
        active(n),
        is_active(n) {}

  absl::Status Validate(const SolverInput& input, std::span<const double> pose) const;
  // Fills terms/prior/reference from a validated input.
  void Setup(const SolverInput& input);

  // Control residuals at `pose` (n values): robust cost, and with `jacobian_out` the robustified
  // rows (Ceres's corrector) in jacobian_out / residual_out, `rows_out` of them.
  bool EvaluateControl(const double* pose, double* cost, Eigen::MatrixXd* jacobian_out,
                       Eigen::VectorXd* residual_out, int* rows_out);
  double PriorCostAt(const Eigen::VectorXd& pose);
  void PreparePrior();
  // Which DOFs the system must couple (see the member comment).
  void FindActiveDofs();
  void BuildNormalEquations(const Eigen::VectorXd& pose);
  // Solves the damped system for `delta`; false when it is not positive definite.
  bool SolveDampedStep(double lambda);

  SolverStats SolveDense(std::span<double> pose);
  SolverStats SolveCeres(std::span<double> pose);

  Skeleton skeleton;
  SensorLayout layout;
  SolverOptions options;
  SensorEvaluationContext context;  // points at skeleton/layout above; Impl never moves
  int n;

  std::array<SiteTerm, kNumSensorSites> terms;
  int sites_used = 0;
  const Prior* prior = nullptr;

  // Dense LM state, all sized at construction.
  Eigen::VectorXd x, x_trial, delta, gradient, hessian_delta, prior_diff, prior_rows;
  Eigen::MatrixXd jc, jc_trial;  // robustified control Jacobian rows (≤ 36)
  Eigen::VectorXd fc, fc_trial;  // robustified control residuals
  int rows = 0;
  int rows_trial = 0;
  Eigen::MatrixXd h_prior;  // lower triangle of the prior's (constant) Gauss–Newton Hessian
  // Structure: a DOF that moves no used site is coupled to nothing unless the prior has a dense
  // block, so its normal equation is a scalar one. Only the `num_active` active DOFs (the used
  // sites' ancestors, ≈ 50 of the CMU skeleton's 62) enter the dense system, whose leading
  // blocks of these n × n buffers hold it.
  Eigen::MatrixXd h;   // lower triangle of JᵀJ over the active DOFs
  Eigen::MatrixXd a;   // damped system, then its LDLᵀ factors
  Eigen::MatrixXd ja;  // control Jacobian rows restricted to the active DOFs
  Eigen::VectorXd ga, da, pivots, scratch, hda;  // active-DOF gradient, step, D, work, H·step
  std::vector<int> active;
  std::vector<char> is_active;
  int num_active = 0;
};

absl::Status PoseSolver::Impl::Validate(const SolverInput& input,
                                        std::span<const double> pose) const {
  const SolverOptions& o = options;
  if (!(o.position_sigma_m > 0.0) || !(o.orientation_sigma_rad > 0.0) ||
      !(o.position_loss_scale > 0.0) || !(o.orientation_loss_scale > 0.0) ||
      !(o.initial_lambda > 0.0) || o.max_iterations < 0 || !std::isfinite(o.position_sigma_m) ||
      !std::isfinite(o.orientation_sigma_rad) || !std::isfinite(o.position_loss_scale) ||
      !std::isfinite(o.orientation_loss_scale) || !std::isfinite(o.initial_lambda)) {
    return absl::InvalidArgumentError(
        "solver options: sigmas, loss scales and initial_lambda must be finite and > 0, "
        "max_iterations >= 0");
  }
  if (layout.num_dofs() != n || layout.num_joints() != skeleton.num_joints()) {
    return absl::InvalidArgumentError(
        StrCat("solver: sensor layout was made for another skeleton than '", skeleton.name(), "'"));
  }
  if (input.targets == nullptr) return absl::InvalidArgumentError("solver: targets is null");
  if (static_cast<int>(pose.size()) != n) {
    return absl::InvalidArgumentError(
        StrCat("solver: pose has ", pose.size(), " values, expected ", n));
  }
  for (const double v : pose) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError("solver: pose is not finite");
  }
  if (input.prior != nullptr && !PriorIsValid(*input.prior, n)) {
    return absl::InvalidArgumentError(StrCat("solver: prior does not match ", n,
                                             " DOFs (mean, inv_sigma sizes, sqrt_info shape) or "
                                             "is not finite"));
  }
  const HeadingFrame& ref = input.reference;
  if (!std::isfinite(ref.yaw_rad) || !std::isfinite(ref.x_m) || !std::isfinite(ref.z_m)) {
    return absl::InvalidArgumentError("solver: reference heading frame is not finite");
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& reading = input.targets->sites[s];
    if (UsesPosition(input.mode) && reading.position_valid && !reading.position_m.allFinite()) {
      return absl::InvalidArgumentError(StrCat("solver: site '", SensorSiteName(kAllSensorSites[s]),
                                               "': target position is not finite"));
    }
    if (UsesOrientation(input.mode) && reading.orientation_valid &&
        (!reading.orientation.coeffs().allFinite() ||
         !(reading.orientation.squaredNorm() > 1e-12))) {
      return absl::InvalidArgumentError(StrCat("solver: site '", SensorSiteName(kAllSensorSites[s]),
                                               "': target orientation is not a finite rotation"));
    }
  }
  return absl::OkStatus();
}

void PoseSolver::Impl::Setup(const SolverInput& input) {
  sites_used = 0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    const SiteReading& reading = input.targets->sites[s];
    SiteTerm& term = terms[s];
    term.site = kAllSensorSites[s];
    term.position = UsesPosition(input.mode) && reading.position_valid;
    term.orientation = UsesOrientation(input.mode) && reading.orientation_valid;
    term.target_m = reading.position_m;
    term.target = reading.orientation.normalized();
    if (term.position || term.orientation) ++sites_used;
  }
  prior = input.prior;
  context.SetReference(input.reference);
}

bool PoseSolver::Impl::EvaluateControl(const double* pose, double* cost,
                                       Eigen::MatrixXd* jacobian_out, Eigen::VectorXd* residual_out,
                                       int* rows_out) {
  const bool with_jacobians = jacobian_out != nullptr;
  if (!context.Evaluate(pose, with_jacobians)) return false;
  const double inv_sigma_p = 1.0 / options.position_sigma_m;
  const double inv_sigma_o = 1.0 / options.orientation_sigma_rad;
  const double b_p = options.position_loss_scale * options.position_loss_scale;
  const double b_o = options.orientation_loss_scale * options.orientation_loss_scale;
  double total = 0.0;
  int row = 0;
  // Ceres's robust corrector: with ρ'' ≤ 0 (always so for Cauchy) it scales the block's
  // residual and Jacobian by √ρ'(s) — the Gauss–Newton model of ρ that Ceres also uses.
  const auto add_block = [&](const Eigen::Vector3d& r, double b, const auto& fill_jacobian) {
    const CauchyValue loss = Cauchy(b, r.squaredNorm());
    total += 0.5 * loss.rho;
    if (!with_jacobians) return;
    const double scale = std::sqrt(loss.rho1);
    auto block = jacobian_out->block(row, 0, 3, n);
    fill_jacobian(block);
    block *= scale;
    residual_out->segment<3>(row) = r * scale;
    row += 3;
  };
  for (const SiteTerm& term : terms) {
    if (term.position) {
      add_block(SensorPositionCost::Residual(context, term.site, term.target_m, inv_sigma_p), b_p,
                [&](auto& block) {
                  SensorPositionCost::Jacobian(context, term.site, inv_sigma_p, block);
                });
    }
    if (term.orientation) {
      add_block(SensorOrientationCost::Residual(context, term.site, term.target, inv_sigma_o), b_o,
                [&](auto& block) {
                  SensorOrientationCost::Jacobian(context, term.site, term.target, inv_sigma_o,
                                                  block);
                });
    }
  }
  *cost = total;
  if (rows_out != nullptr) *rows_out = row;
  return std::isfinite(total);
}

double PoseSolver::Impl::PriorCostAt(const Eigen::VectorXd& pose) {
  if (prior == nullptr) return 0.0;
  prior_diff = pose - prior->mean;
  double sum = prior->inv_sigma.cwiseProduct(prior_diff).squaredNorm();
  const int p = prior->sqrt_info_rows;
  if (p > 0) {
    prior_rows.head(p).noalias() = prior->sqrt_info.topRows(p) * prior_diff;
    sum += prior_rows.head(p).squaredNorm();
  }
  return 0.5 * sum;
}

// The prior is linear in n, so its share of JᵀJ is the same at every iterate.
void PoseSolver::Impl::PreparePrior() {
  h_prior.setZero();
  if (prior == nullptr) return;
  h_prior.diagonal() = prior->inv_sigma.cwiseAbs2();
  const int p = prior->sqrt_info_rows;
  if (p > 0) {
    h_prior.selfadjointView<Eigen::Lower>().rankUpdate(prior->sqrt_info.topRows(p).transpose());
  }
}

void PoseSolver::Impl::FindActiveDofs() {
  std::fill(is_active.begin(), is_active.end(), 0);
  const bool dense_prior = prior != nullptr && prior->sqrt_info_rows > 0;
  if (dense_prior) std::fill(is_active.begin(), is_active.end(), 1);
  for (const SiteTerm& term : terms) {
    if (dense_prior || !(term.position || term.orientation)) continue;
    for (int j = layout.joint(term.site); j >= 0; j = skeleton.parent(j)) {
      const int begin = skeleton.first_dof(j);
      std::fill(is_active.begin() + begin, is_active.begin() + begin + skeleton.dof_count(j), 1);
    }
  }
  num_active = 0;
  for (int d = 0; d < n; ++d) {
    if (is_active[d]) active[num_active++] = d;
  }
}

void PoseSolver::Impl::BuildNormalEquations(const Eigen::VectorXd& pose) {
  const int m = num_active;
  auto hm = h.topLeftCorner(m, m);
  if (m == n) {
    hm = h_prior;
  } else {  // the prior is diagonal here
    hm.setZero();
    for (int k = 0; k < m; ++k) hm(k, k) = h_prior(active[k], active[k]);
  }
  if (rows > 0) {
    for (int k = 0; k < m; ++k) ja.col(k).head(rows) = jc.col(active[k]).head(rows);
    hm.selfadjointView<Eigen::Lower>().rankUpdate(ja.topLeftCorner(rows, m).transpose());
    gradient.noalias() = jc.topRows(rows).transpose() * fc.head(rows);
  } else {
    gradient.setZero();
  }
  if (prior != nullptr) {
    prior_diff = pose - prior->mean;
    gradient += prior->inv_sigma.cwiseAbs2().cwiseProduct(prior_diff);
    const int p = prior->sqrt_info_rows;
    if (p > 0) {
      prior_rows.head(p).noalias() = prior->sqrt_info.topRows(p) * prior_diff;
      gradient.noalias() += prior->sqrt_info.topRows(p).transpose() * prior_rows.head(p);
    }
  }
  for (int k = 0; k < m; ++k) ga[k] = gradient[active[k]];
}

bool PoseSolver::Impl::SolveDampedStep(double lambda) {
  // Marquardt's scaling: damp each DOF by its own curvature (clamped, as Ceres does), so DOFs in
  // metres and radians are damped alike.
  const auto damped = [lambda](double curvature) {
    return curvature + lambda * std::clamp(curvature, kMinDiagonal, kMaxDiagonal);
  };
  const int m = num_active;
  auto am = a.topLeftCorner(m, m);
  am.triangularView<Eigen::Lower>() = h.topLeftCorner(m, m);
  for (int k = 0; k < m; ++k) am(k, k) = damped(am(k, k));
  if (m > 0) {
    if (!FactorLdlt(am, pivots.head(m), scratch.head(m))) return false;
    da.head(m) = -ga.head(m);
    SolveLdlt(am, pivots.head(m), da.head(m));
  }
  for (int d = 0; d < n; ++d) {
    if (!is_active[d]) delta[d] = -gradient[d] / damped(h_prior(d, d));
  }
  for (int k = 0; k < m; ++k) delta[active[k]] = da[k];
  return delta.allFinite();
}

SolverStats PoseSolver::Impl::SolveDense(std::span<double> pose) {
  SolverStats stats;
  stats.sites_used = sites_used;
  x = Eigen::Map<const Eigen::VectorXd>(pose.data(), n);
  PreparePrior();
  FindActiveDofs();

  double control_cost = 0.0;
  if (!EvaluateControl(x.data(), &control_cost, &jc, &fc, &rows)) {
    stats.valid_input = false;
    return stats;
  }
  double prior_cost = PriorCostAt(x);
  double cost = control_cost + prior_cost;
  stats.initial_cost = cost;
  BuildNormalEquations(x);

  double lambda = options.initial_lambda;
  double decrease_factor = 2.0;
  bool converged = gradient.lpNorm<Eigen::Infinity>() <= kGradientTolerance;
  int iterations = 0;
  while (!converged && iterations < options.max_iterations) {
    ++iterations;
    bool step_ok = SolveDampedStep(lambda);
    if (step_ok) {
      if (delta.norm() <= options.parameter_tolerance * (x.norm() + options.parameter_tolerance)) {
        converged = true;
        break;
      }
      // Model decrease −(gᵀδ + ½δᵀHδ); inactive DOFs only see their prior curvature.
      const int m = num_active;
      hda.head(m).noalias() = h.topLeftCorner(m, m).selfadjointView<Eigen::Lower>() * da.head(m);
      double curvature = da.head(m).dot(hda.head(m));
      for (int d = 0; d < n; ++d) {
        if (!is_active[d]) curvature += h_prior(d, d) * delta[d] * delta[d];
      }
      const double model_decrease = -(gradient.dot(delta) + 0.5 * curvature);
      x_trial = x + delta;
      double trial_control = 0.0;
      double trial_cost = kInfinity;
      double trial_prior = 0.0;
      if (EvaluateControl(x_trial.data(), &trial_control, &jc_trial, &fc_trial, &rows_trial)) {
        trial_prior = PriorCostAt(x_trial);
        trial_cost = trial_control + trial_prior;
      }
      const double step_quality = (cost - trial_cost) / model_decrease;
      step_ok =
          std::isfinite(trial_cost) && model_decrease > 0.0 && step_quality > kMinRelativeDecrease;
      if (step_ok) {
        x.swap(x_trial);
        jc.swap(jc_trial);
        fc.swap(fc_trial);
        rows = rows_trial;
        const double cost_change = cost - trial_cost;
        const double previous_cost = cost;
        cost = trial_cost;
        control_cost = trial_control;
        prior_cost = trial_prior;
        const double t = 2.0 * step_quality - 1.0;
        lambda = std::max(kMinLambda, lambda * std::max(1.0 / 3.0, 1.0 - t * t * t));
        decrease_factor = 2.0;
        BuildNormalEquations(x);
        converged = cost_change <= options.function_tolerance * previous_cost ||
                    gradient.lpNorm<Eigen::Infinity>() <= kGradientTolerance;
        continue;
      }
    }
    lambda *= decrease_factor;
    decrease_factor *= 2.0;
    if (lambda > kMaxLambda) {
      converged = true;  // Ceres: minimum trust region radius reached (no better step exists)
      break;
    }
  }
  std::copy(x.data(), x.data() + n, pose.begin());
  stats.iterations = iterations;
  stats.final_cost = cost;
  stats.control_cost = control_cost;
  stats.prior_cost = prior_cost;
  stats.converged = converged;
  return stats;
}

SolverStats PoseSolver::Impl::SolveCeres(std::span<double> pose) {
  SolverStats stats;
  stats.sites_used = sites_used;
  x = Eigen::Map<const Eigen::VectorXd>(pose.data(), n);
  ceres::Problem problem;
  int blocks = 0;
  for (const SiteTerm& term : terms) {
    if (term.position) {
      problem.AddResidualBlock(
          SensorPositionCost::Create(&context, term.site, term.target_m, options.position_sigma_m),
          new ceres::CauchyLoss(options.position_loss_scale), x.data());
      ++blocks;
    }
    if (term.orientation) {
      problem.AddResidualBlock(SensorOrientationCost::Create(&context, term.site, term.target,
                                                             options.orientation_sigma_rad),
                               new ceres::CauchyLoss(options.orientation_loss_scale), x.data());
      ++blocks;
    }
  }
  if (prior != nullptr) {
    problem.AddResidualBlock(PriorCost::Create(prior), nullptr, x.data());
    ++blocks;
  }
  if (blocks == 0) {  // nothing constrains the pose: it stays where it is
    stats.converged = true;
    return stats;
  }
  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = kGradientTolerance;
  solver_options.initial_trust_region_radius = 1.0 / options.initial_lambda;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  if (summary.termination_type == ceres::FAILURE) {
    stats.valid_input = false;
    return stats;
  }
  std::copy(x.data(), x.data() + n, pose.begin());
  stats.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  stats.initial_cost = summary.initial_cost;
  stats.final_cost = summary.final_cost;
  stats.converged = summary.termination_type == ceres::CONVERGENCE;
  double control_cost = 0.0;
  EvaluateControl(x.data(), &control_cost, nullptr, nullptr, nullptr);
  stats.control_cost = control_cost;
  stats.prior_cost = PriorCostAt(x);
  return stats;
}

PoseSolver::PoseSolver(const Skeleton& canonical, const SensorLayout& layout,
                       const SolverOptions& options)
    : impl_(std::make_unique<Impl>(canonical, layout, options)) {}
PoseSolver::~PoseSolver() = default;
PoseSolver::PoseSolver(PoseSolver&&) noexcept = default;
PoseSolver& PoseSolver::operator=(PoseSolver&&) noexcept = default;

const SolverOptions& PoseSolver::options() const { return impl_->options; }

absl::Status PoseSolver::Validate(const SolverInput& input,
                                  std::span<const double> normalized_pose) const {
  return impl_->Validate(input, normalized_pose);
}

SolverStats PoseSolver::Solve(const SolverInput& input, std::span<double> normalized_pose) {
  if (!impl_->Validate(input, normalized_pose).ok()) {
    SolverStats stats;
    stats.valid_input = false;
    return stats;
  }
  impl_->Setup(input);
  return impl_->options.backend == SolverBackend::kCeres ? impl_->SolveCeres(normalized_pose)
                                                         : impl_->SolveDense(normalized_pose);
}

double PoseSolver::Cost(const SolverInput& input, std::span<const double> normalized_pose) {
  if (!impl_->Validate(input, normalized_pose).ok()) return kInfinity;
  impl_->Setup(input);
  double control_cost = 0.0;
  if (!impl_->EvaluateControl(normalized_pose.data(), &control_cost, nullptr, nullptr, nullptr)) {
    return kInfinity;
  }
  impl_->x = Eigen::Map<const Eigen::VectorXd>(normalized_pose.data(), impl_->n);
  return control_cost + impl_->PriorCostAt(impl_->x);
}

}  // namespace posecast::synth
