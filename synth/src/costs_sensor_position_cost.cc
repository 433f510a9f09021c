#include <algorithm>
#include <span>

#include "posecast/synth/costs/sensor_position_cost.h"

namespace posecast::synth {

SensorEvaluationContext::SensorEvaluationContext(const Skeleton& canonical,
                                                 const SensorLayout& layout)
    : skeleton_(&canonical),
      layout_(&layout),
      workspace_(canonical),
      jacobians_(canonical.num_dofs()),
      canonical_pose_(canonical.num_dofs(), 0.0),
      cached_pose_(canonical.num_dofs(), 0.0) {}

void SensorEvaluationContext::SetReference(const HeadingFrame& reference) {
  reference_ = reference;
  translation_jacobian_ = TranslationJacobian(reference);
  cache_valid_ = false;
}

bool SensorEvaluationContext::Evaluate(const double* normalized_pose, bool with_jacobians) {
  const int n = num_dofs();
  if (cache_valid_ && (cache_has_jacobians_ || !with_jacobians) &&
      std::equal(normalized_pose, normalized_pose + n, cached_pose_.begin())) {
    return true;
  }
  Denormalize(std::span<const double>(normalized_pose, n), reference_, canonical_pose_);
  const bool ok = with_jacobians ? PredictSitesWithJacobians(*skeleton_, *layout_, canonical_pose_,
                                                             &workspace_, &predicted_, &jacobians_)
                                 : PredictSites(*skeleton_, *layout_, canonical_pose_, &workspace_,
                                                &predicted_);
  if (!ok) {
    cache_valid_ = false;
    return false;
  }
  std::copy(normalized_pose, normalized_pose + n, cached_pose_.begin());
  cache_valid_ = true;
  cache_has_jacobians_ = with_jacobians;
  return true;
}

SensorPositionCost::SensorPositionCost(SensorEvaluationContext* context, SensorSite site,
                                       const Eigen::Vector3d& target_m, double sigma_m)
    : context_(context), site_(site), target_m_(target_m), inv_sigma_(1.0 / sigma_m) {
  set_num_residuals(3);
  mutable_parameter_block_sizes()->push_back(context->num_dofs());
}

ceres::CostFunction* SensorPositionCost::Create(SensorEvaluationContext* context, SensorSite site,
                                                const Eigen::Vector3d& target_m, double sigma_m) {
  return new SensorPositionCost(context, site, target_m, sigma_m);
}

bool SensorPositionCost::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  const bool with_jacobians = jacobians != nullptr && jacobians[0] != nullptr;
  if (!context_->Evaluate(parameters[0], with_jacobians)) return false;
  Eigen::Map<Eigen::Vector3d> residual(residuals);
  residual = Residual(*context_, site_, target_m_, inv_sigma_);
  if (with_jacobians) {
    Jacobian(*context_, site_, inv_sigma_,
             Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>>(
                 jacobians[0], 3, context_->num_dofs()));
  }
  return true;
}

}  // namespace posecast::synth
