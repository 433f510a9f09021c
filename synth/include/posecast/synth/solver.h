// The per-frame MAP solve (paper §6, docs/synthesis.md): minimise over the normalised pose n
//   ½ Σ_sites [ρ_p(‖r_p,s(n)‖²) + ρ_o(‖r_o,s(n)‖²)] + ½ ‖prior residual(n)‖²
// where r_p,s = (p_s − c_s)/σ_p and r_o,s = Log(c_s⁻¹ q_s)/σ_o (costs/*.h), and the Cauchy /
// Lorentzian loss ρ(s) = b·log(1 + s/b) with b = (loss scale)², in σ units. Costs reported are
// this quantity (Ceres's ½ convention). Backends: kDense — allocation-free Levenberg–Marquardt
// on dense normal equations (the real-time default); kCeres — Ceres Solver's LM over the same
// cost functors, the reference (builds a ceres::Problem per solve, so it allocates).
#ifndef POSECAST_SYNTH_SOLVER_H_
#define POSECAST_SYNTH_SOLVER_H_

#include <array>
#include <memory>
#include <optional>
#include <span>
#include <string_view>

#include "absl/status/status.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/features.h"
#include "posecast/synth/local_model.h"

namespace posecast::synth {

enum class ControlMode { kPositionOrientation, kOrientation, kPosition };
std::string_view ControlModeName(ControlMode mode);  // "pos+ori", "ori", "pos"
std::optional<ControlMode> ParseControlMode(std::string_view name);

enum class SolverBackend { kDense, kCeres };

struct SolverOptions {
  SolverBackend backend = SolverBackend::kDense;
  int max_iterations = 10;
  double position_sigma_m = 0.01;        // measurement σ: position residuals are divided by it
  double orientation_sigma_rad = 0.035;  // measurement σ for orientation residuals
  double position_loss_scale = 10.0;     // Cauchy scale, in σ units (outliers beyond this fade)
  double orientation_loss_scale = 10.0;
  double initial_lambda = 1e-3;
  double function_tolerance = 1e-7;  // relative cost decrease that ends the iteration
  double parameter_tolerance = 1e-8;
};

struct SolverStats {
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  double control_cost = 0.0;  // of the final cost
  double prior_cost = 0.0;
  int sites_used = 0;       // sites contributing at least one residual
  bool converged = false;   // a tolerance was met (not the iteration limit)
  bool valid_input = true;  // false: Validate() failed and the pose was left untouched
};

struct SolverInput {
  const SensorFrame* targets = nullptr;  // validity flags respected
  ControlMode mode = ControlMode::kPositionOrientation;
  const Prior* prior = nullptr;
  HeadingFrame reference;  // the heading frame the normalised pose is relative to
};

class PoseSolver {
 public:
  // `canonical` is PoseConverter::canonical(); the layout must be valid for it. Allocates all
  // scratch once.
  PoseSolver(const Skeleton& canonical, const SensorLayout& layout, const SolverOptions& options);
  ~PoseSolver();
  PoseSolver(PoseSolver&&) noexcept;
  PoseSolver& operator=(PoseSolver&&) noexcept;

  // Fails, saying what is wrong, when the options are out of range (σ, loss scales and
  // initial_lambda must be > 0, max_iterations ≥ 0), targets is null, the pose has the wrong
  // size or is not finite, the prior's sizes do not match (PriorIsValid in costs/prior_cost.h),
  // the reference is not finite, or a target the mode uses is not finite (or a zero quaternion).
  absl::Status Validate(const SolverInput& input, std::span<const double> normalized_pose) const;

  // normalized_pose: initial guess in, solution out. No allocation with kDense. On invalid
  // input (Validate) returns stats with valid_input == false and leaves the pose untouched.
  SolverStats Solve(const SolverInput& input, std::span<double> normalized_pose);

  // The total cost at a pose (same definition Solve minimises), for tests and diagnostics;
  // +infinity on invalid input.
  double Cost(const SolverInput& input, std::span<const double> normalized_pose);

  const SolverOptions& options() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_SOLVER_H_
