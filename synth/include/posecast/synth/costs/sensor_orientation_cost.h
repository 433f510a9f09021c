// Sensor orientation residual of the MAP solve (docs/synthesis.md), over the normalised pose n
// (see sensor_position_cost.h for the parameterisation and the shared FK context):
//   r = Log(c_s⁻¹ · q_s(q)) / σ_o   (rotation vector in the measured sensor frame, σ units)
//   J = J_l⁻¹(r_raw) · R(c_s)ᵀ · Jw_s · dq/dn / σ_o
// where Jw_s is the world angular Jacobian: a world rotation ω of the predicted sensor is a left
// perturbation R(c_s)ᵀω of c_s⁻¹·q_s, and d Log(Exp(ε)·X)/dε = J_l⁻¹(Log X).
#ifndef POSECAST_SYNTH_COSTS_SENSOR_ORIENTATION_COST_H_
#define POSECAST_SYNTH_COSTS_SENSOR_ORIENTATION_COST_H_

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "ceres/cost_function.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/costs/sensor_position_cost.h"
#include "posecast/synth/so3.h"

namespace posecast::synth {

class SensorOrientationCost final : public ceres::CostFunction {
 public:
  // `context` is shared and must outlive the functor; `target` is normalised here.
  SensorOrientationCost(SensorEvaluationContext* context, SensorSite site,
                        const Eigen::Quaterniond& target, double sigma_rad);
  static ceres::CostFunction* Create(SensorEvaluationContext* context, SensorSite site,
                                     const Eigen::Quaterniond& target, double sigma_rad);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

  // As SensorPositionCost::Residual/Jacobian: from an evaluated context, `target` unit.
  static Eigen::Vector3d Residual(const SensorEvaluationContext& context, SensorSite site,
                                  const Eigen::Quaterniond& target, double inv_sigma) {
    return OrientationResidual(target,
                               context.predicted().sites[static_cast<int>(site)].orientation) *
           inv_sigma;
  }
  template <typename Derived>
  static void Jacobian(const SensorEvaluationContext& context, SensorSite site,
                       const Eigen::Quaterniond& target, double inv_sigma,
                       const Eigen::MatrixBase<Derived>& jacobian_out) {
    Eigen::MatrixBase<Derived>& jacobian = const_cast<Eigen::MatrixBase<Derived>&>(jacobian_out);
    const int s = static_cast<int>(site);
    const Eigen::Vector3d raw =
        OrientationResidual(target, context.predicted().sites[s].orientation);
    const Eigen::Matrix3d m =
        (InverseLeftJacobianSO3(raw) * target.toRotationMatrix().transpose()) * inv_sigma;
    const Eigen::Matrix<double, 3, Eigen::Dynamic>& jw = context.jacobians().angular[s];
    jacobian.noalias() = m * jw;
    // Translation DOFs do not rotate anything, but keep the chain rule general.
    jacobian.template leftCols<3>().noalias() =
        m * (jw.template leftCols<3>() * context.translation_jacobian());
  }

 private:
  SensorEvaluationContext* context_;
  SensorSite site_;
  Eigen::Quaterniond target_;
  double inv_sigma_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_COSTS_SENSOR_ORIENTATION_COST_H_
