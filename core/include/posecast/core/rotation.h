// Rotations: Euler angles in every order ASF and BVH use, quaternions, and angle wrap.
//
// Convention. An `EulerOrder` names the axes in *matrix product* order: kZYX means
// R = Rz(a0) * Ry(a1) * Rx(a2), so a column vector is rotated about X first, then Y, then Z
// (all about fixed parent axes). Angles are in radians and are given in the same order as the
// axes of the name (a0 belongs to the first letter). Rotations are right-handed.
//
// BVH lists its rotation channels in matrix product order ("Zrotation Xrotation Yrotation" is
// kZXY). ASF lists `dof rx ry rz` and `axis XYZ` in application order, which is the reverse
// (ASF "XYZ" is kZYX here); see EulerOrderFromApplicationOrder().
#ifndef POSECAST_CORE_ROTATION_H_
#define POSECAST_CORE_ROTATION_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace posecast {

enum class Axis : uint8_t { kX = 0, kY = 1, kZ = 2 };

enum class EulerOrder : uint8_t { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

inline constexpr std::array<EulerOrder, 6> kAllEulerOrders = {EulerOrder::kXYZ, EulerOrder::kXZY,
                                                              EulerOrder::kYXZ, EulerOrder::kYZX,
                                                              EulerOrder::kZXY, EulerOrder::kZYX};

// The three axes of `order` in matrix product order.
std::array<Axis, 3> EulerAxes(EulerOrder order);

// The order whose matrix product order is (a0, a1, a2); nullopt when two axes repeat.
std::optional<EulerOrder> EulerOrderFromAxes(Axis a0, Axis a1, Axis a2);

// "XYZ" / "zyx" (matrix product order) → order; nullopt for anything else.
std::optional<EulerOrder> ParseEulerOrder(std::string_view letters);
// ASF-style application order ("XYZ": X applied first) → matrix product order (kZYX).
std::optional<EulerOrder> EulerOrderFromApplicationOrder(std::string_view letters);

// Matrix product order letters, e.g. "ZXY".
std::string_view EulerOrderName(EulerOrder order);

// Rotation by `angle_rad` about one principal axis.
Eigen::Quaterniond AxisRotation(Axis axis, double angle_rad);

// Euler angles (radians, in the order's axis order) → unit quaternion / rotation matrix.
Eigen::Quaterniond EulerToQuaternion(EulerOrder order, const Eigen::Vector3d& angles_rad);
Eigen::Matrix3d EulerToMatrix(EulerOrder order, const Eigen::Vector3d& angles_rad);

// Rotation matrix → Euler angles in `order`. The middle angle lies in [-pi/2, pi/2]; the others
// in (-pi, pi]. At gimbal lock the first angle absorbs the whole free rotation and the last is 0.
Eigen::Vector3d MatrixToEuler(EulerOrder order, const Eigen::Matrix3d& rotation);
Eigen::Vector3d QuaternionToEuler(EulerOrder order, const Eigen::Quaterniond& rotation);

// Like QuaternionToEuler, but picks among the equivalent solutions (the two Euler branches and
// 2*pi shifts) the one nearest to `reference_rad`, so that angle curves stay continuous.
Eigen::Vector3d QuaternionToEulerNear(EulerOrder order, const Eigen::Quaterniond& rotation,
                                      const Eigen::Vector3d& reference_rad);

// Wraps an angle to (-pi, pi].
double WrapAngle(double angle_rad);
// The signed shortest difference a - b, wrapped to (-pi, pi].
double AngleDifference(double a_rad, double b_rad);
// Returns `angle_rad` shifted by a multiple of 2*pi to lie within pi of `reference_rad`.
double UnwrapNear(double angle_rad, double reference_rad);

// Geodesic angle between two rotations, in [0, pi].
double GeodesicAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double DegToRad(double deg) { return deg * (kPi / 180.0); }
inline constexpr double RadToDeg(double rad) { return rad * (180.0 / kPi); }

}  // namespace posecast

#endif  // POSECAST_CORE_ROTATION_H_
