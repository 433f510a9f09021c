// SO(3) helpers shared by the solver's and the calibration's orientation costs.
#ifndef POSECAST_SYNTH_SO3_H_
#define POSECAST_SYNTH_SO3_H_

#include <Eigen/Core>

namespace posecast::synth {

// Inverse of the left Jacobian of SO(3) at rotation vector φ (angle θ = ‖φ‖ < 2π):
//   J_l⁻¹(φ) = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ))[φ]×², by its Taylor series near θ = 0;
// d Log(Exp(v)·Exp(φ)) / dv at v = 0.
Eigen::Matrix3d InverseLeftJacobianSO3(const Eigen::Vector3d& rotation_vector);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_SO3_H_
