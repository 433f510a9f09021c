#include <cmath>

#include "posecast/synth/costs/sensor_orientation_cost.h"

namespace posecast::synth {

Eigen::Matrix3d InverseLeftJacobianSO3(const Eigen::Vector3d& rotation_vector) {
  const double theta2 = rotation_vector.squaredNorm();
  const double theta = std::sqrt(theta2);
  // 1/θ² − (1 + cos θ)/(2θ sin θ) = (1 − (θ/2)·cot(θ/2))/θ²; the cot form stays exact up to π
  // (where sin θ → 0), and the series avoids the cancellation near 0 (truncation < θ⁶/10⁶).
  double coefficient;
  if (theta < 1e-2) {
    coefficient = 1.0 / 12.0 + theta2 * (1.0 / 720.0 + theta2 * (1.0 / 30240.0));
  } else {
    const double half = 0.5 * theta;
    coefficient = (1.0 - half * std::cos(half) / std::sin(half)) / theta2;
  }
  Eigen::Matrix3d skew;
  skew << 0.0, -rotation_vector.z(), rotation_vector.y(),  //
      rotation_vector.z(), 0.0, -rotation_vector.x(),      //
      -rotation_vector.y(), rotation_vector.x(), 0.0;
  return Eigen::Matrix3d::Identity() - 0.5 * skew + coefficient * (skew * skew);
}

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
