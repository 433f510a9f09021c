#include "posecast/synth/so3.h"

#include <cmath>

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

}  // namespace posecast::synth
