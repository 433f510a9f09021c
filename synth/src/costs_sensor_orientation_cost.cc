#include <cmath>

#include "posecast/synth/costs/sensor_orientation_cost.h"

namespace posecast::synth {

SensorOrientationCost::SensorOrientationCost(SensorEvaluationContext* context, SensorSite site,
                                             const Eigen::Quaterniond& target, double sigma_rad)
    : context_(context), site_(site), target_(target.normalized()), inv_sigma_(1.0 / sigma_rad) {
  set_num_residuals(3);
  mutable_parameter_block_sizes()->push_back(context->num_dofs());
}

ceres::CostFunction* SensorOrientationCost::Create(SensorEvaluationContext* context,
                                                   SensorSite site,
                                                   const Eigen::Quaterniond& target,
                                                   double sigma_rad) {
  return new SensorOrientationCost(context, site, target, sigma_rad);
}

bool SensorOrientationCost::Evaluate(double const* const* parameters, double* residuals,
                                     double** jacobians) const {
  const bool with_jacobians = jacobians != nullptr && jacobians[0] != nullptr;
  if (!context_->Evaluate(parameters[0], with_jacobians)) return false;
  Eigen::Map<Eigen::Vector3d> residual(residuals);
  residual = Residual(*context_, site_, target_, inv_sigma_);
  if (with_jacobians) {
    Jacobian(*context_, site_, target_, inv_sigma_,
             Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>>(
                 jacobians[0], 3, context_->num_dofs()));
  }
  return true;
}

}  // namespace posecast::synth
