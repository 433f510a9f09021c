// The local model's Gaussian prior as a residual over the normalised pose n (local_model.h):
//   r = [inv_sigma ⊙ (n − mean); sqrt_info.topRows(sqrt_info_rows) · (n − mean)]
// (num_dofs + sqrt_info_rows values), linear in n, so J = [diag(inv_sigma); sqrt_info rows].
#ifndef POSECAST_SYNTH_COSTS_PRIOR_COST_H_
#define POSECAST_SYNTH_COSTS_PRIOR_COST_H_

#include "ceres/cost_function.h"
#include "posecast/synth/local_model.h"

namespace posecast::synth {

class PriorCost final : public ceres::CostFunction {
 public:
  // The prior must outlive the functor and be consistent (PriorIsValid()).
  explicit PriorCost(const Prior* prior);
  static ceres::CostFunction* Create(const Prior* prior);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const Prior* prior_;
};

// mean and inv_sigma have num_dofs finite entries, 0 ≤ sqrt_info_rows ≤ num_dofs (the capacity
// local_model.h promises) and sqrt_info has num_dofs columns and at least that many finite rows.
bool PriorIsValid(const Prior& prior, int num_dofs);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_COSTS_PRIOR_COST_H_
