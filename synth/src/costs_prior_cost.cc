#include <Eigen/Core>

#include "posecast/synth/costs/prior_cost.h"

namespace posecast::synth {

PriorCost::PriorCost(const Prior* prior) : prior_(prior) {
  set_num_residuals(static_cast<int>(prior->mean.size()) + prior->sqrt_info_rows);
  mutable_parameter_block_sizes()->push_back(static_cast<int>(prior->mean.size()));
}

ceres::CostFunction* PriorCost::Create(const Prior* prior) { return new PriorCost(prior); }

bool PriorCost::Evaluate(double const* const* parameters, double* residuals,
                         double** jacobians) const {
  const int n = static_cast<int>(prior_->mean.size());
  const int rows = prior_->sqrt_info_rows;
  const Eigen::Map<const Eigen::VectorXd> x(parameters[0], n);
  Eigen::Map<Eigen::VectorXd> r(residuals, n + rows);
  r.head(n) = prior_->inv_sigma.cwiseProduct(x - prior_->mean);
  if (rows > 0) r.tail(rows).noalias() = prior_->sqrt_info.topRows(rows) * (x - prior_->mean);
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> jacobian(
        jacobians[0], n + rows, n);
    jacobian.setZero();
    jacobian.topRows(n).diagonal() = prior_->inv_sigma;
    if (rows > 0) jacobian.bottomRows(rows) = prior_->sqrt_info.topRows(rows);
  }
  return true;
}

bool PriorIsValid(const Prior& prior, int num_dofs) {
  return prior.mean.size() == num_dofs && prior.inv_sigma.size() == num_dofs &&
         prior.mean.allFinite() && prior.inv_sigma.allFinite() && prior.sqrt_info_rows >= 0 &&
         prior.sqrt_info_rows <= num_dofs &&
         (prior.sqrt_info_rows == 0 ||
          (prior.sqrt_info.cols() == num_dofs && prior.sqrt_info.rows() >= prior.sqrt_info_rows &&
           prior.sqrt_info.topRows(prior.sqrt_info_rows).allFinite()));
}

}  // namespace posecast::synth
