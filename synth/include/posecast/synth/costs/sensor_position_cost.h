// Sensor position residual of the MAP solve (docs/synthesis.md), and the shared forward-kinematics
// context both sensor functors read. The parameter block is the normalised pose n (num_dofs
// values) relative to a reference heading frame H; the canonical pose is q = Denormalize(n, H),
// whose Jacobian dq/dn is identity except the root translation block (TranslationJacobian(H)).
//   r = (p_s(q) − c_s) / σ_p   (3 values, σ units; p_s, c_s in metres, world frame, Y-up)
//   J = Jp_s · dq/dn / σ_p
#ifndef POSECAST_SYNTH_COSTS_SENSOR_POSITION_COST_H_
#define POSECAST_SYNTH_COSTS_SENSOR_POSITION_COST_H_

#include <Eigen/Core>
#include <vector>

#include "ceres/cost_function.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"
#include "posecast/synth/features.h"

namespace posecast::synth {

// Mutable FK state shared by every sensor functor of one problem. Ceres evaluates each residual
// block separately at the same parameters, so the last evaluation is cached by value and the
// sites share one FK + Jacobian pass. Not thread-safe (Ceres is run single-threaded over it).
// The skeleton (canonical, see canonical.h) and layout must outlive the context.
class SensorEvaluationContext {
 public:
  SensorEvaluationContext(const Skeleton& canonical, const SensorLayout& layout);

  int num_dofs() const { return skeleton_->num_dofs(); }
  const Skeleton& skeleton() const { return *skeleton_; }
  const SensorLayout& layout() const { return *layout_; }

  // The heading frame the normalised parameters are relative to. Invalidates the cache.
  void SetReference(const HeadingFrame& reference);
  const HeadingFrame& reference() const { return reference_; }
  const Eigen::Matrix3d& translation_jacobian() const { return translation_jacobian_; }

  // Predicts every site at the normalised pose (num_dofs() values), with Jacobians when asked.
  // Returns false when the layout does not fit the skeleton. No allocation.
  bool Evaluate(const double* normalized_pose, bool with_jacobians);
  void Invalidate() { cache_valid_ = false; }

  // Valid after Evaluate(); jacobians() only after Evaluate(…, true). Jacobians are w.r.t. the
  // canonical pose q (apply translation_jacobian() to columns 0..2 for n).
  const SensorFrame& predicted() const { return predicted_; }
  const SiteJacobians& jacobians() const { return jacobians_; }

 private:
  const Skeleton* skeleton_;
  const SensorLayout* layout_;
  SensorModelWorkspace workspace_;
  SensorFrame predicted_;
  SiteJacobians jacobians_;
  std::vector<double> canonical_pose_;
  std::vector<double> cached_pose_;
  bool cache_valid_ = false;
  bool cache_has_jacobians_ = false;
  HeadingFrame reference_;
  Eigen::Matrix3d translation_jacobian_ = Eigen::Matrix3d::Identity();
};

class SensorPositionCost final : public ceres::CostFunction {
 public:
  // `context` is shared and must outlive the functor.
  SensorPositionCost(SensorEvaluationContext* context, SensorSite site,
                     const Eigen::Vector3d& target_m, double sigma_m);
  static ceres::CostFunction* Create(SensorEvaluationContext* context, SensorSite site,
                                     const Eigen::Vector3d& target_m, double sigma_m);

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

  // The residual and its Jacobian w.r.t. n from an already evaluated context; the dense solver
  // calls these directly so both back ends minimise the same thing. `jacobian` is any writable
  // 3 × num_dofs Eigen expression.
  static Eigen::Vector3d Residual(const SensorEvaluationContext& context, SensorSite site,
                                  const Eigen::Vector3d& target_m, double inv_sigma) {
    return (context.predicted().sites[static_cast<int>(site)].position_m - target_m) * inv_sigma;
  }
  template <typename Derived>
  static void Jacobian(const SensorEvaluationContext& context, SensorSite site, double inv_sigma,
                       const Eigen::MatrixBase<Derived>& jacobian_out) {
    Eigen::MatrixBase<Derived>& jacobian = const_cast<Eigen::MatrixBase<Derived>&>(jacobian_out);
    const Eigen::Matrix<double, 3, Eigen::Dynamic>& jp =
        context.jacobians().position[static_cast<int>(site)];
    jacobian = jp * inv_sigma;
    jacobian.template leftCols<3>().noalias() =
        (jp.template leftCols<3>() * context.translation_jacobian()) * inv_sigma;
  }

 private:
  SensorEvaluationContext* context_;
  SensorSite site_;
  Eigen::Vector3d target_m_;
  double inv_sigma_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_COSTS_SENSOR_POSITION_COST_H_
