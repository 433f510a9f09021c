#include "posecast/core/rotation.h"

#include <cctype>
#include <cmath>
#include <limits>

namespace posecast {
namespace {

constexpr std::array<std::array<Axis, 3>, 6> kAxes = {{
    {Axis::kX, Axis::kY, Axis::kZ},
    {Axis::kX, Axis::kZ, Axis::kY},
    {Axis::kY, Axis::kX, Axis::kZ},
    {Axis::kY, Axis::kZ, Axis::kX},
    {Axis::kZ, Axis::kX, Axis::kY},
    {Axis::kZ, Axis::kY, Axis::kX},
}};

constexpr std::array<std::string_view, 6> kNames = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};

std::optional<Axis> AxisFromLetter(char c) {
  switch (std::toupper(static_cast<unsigned char>(c))) {
    case 'X':
      return Axis::kX;
    case 'Y':
      return Axis::kY;
    case 'Z':
      return Axis::kZ;
    default:
      return std::nullopt;
  }
}

// +1 when (i, j, k) is an even permutation of (0, 1, 2).
double Parity(int i, int j) { return ((j - i + 3) % 3 == 1) ? 1.0 : -1.0; }

}  // namespace

std::array<Axis, 3> EulerAxes(EulerOrder order) { return kAxes[static_cast<int>(order)]; }

std::optional<EulerOrder> EulerOrderFromAxes(Axis a0, Axis a1, Axis a2) {
  for (EulerOrder order : kAllEulerOrders) {
    const auto& axes = kAxes[static_cast<int>(order)];
    if (axes[0] == a0 && axes[1] == a1 && axes[2] == a2) return order;
  }
  return std::nullopt;
}

std::optional<EulerOrder> ParseEulerOrder(std::string_view letters) {
  if (letters.size() != 3) return std::nullopt;
  auto a0 = AxisFromLetter(letters[0]);
  auto a1 = AxisFromLetter(letters[1]);
  auto a2 = AxisFromLetter(letters[2]);
  if (!a0 || !a1 || !a2) return std::nullopt;
  return EulerOrderFromAxes(*a0, *a1, *a2);
}

std::optional<EulerOrder> EulerOrderFromApplicationOrder(std::string_view letters) {
  if (letters.size() != 3) return std::nullopt;
  const char reversed[3] = {letters[2], letters[1], letters[0]};
  return ParseEulerOrder(std::string_view(reversed, 3));
}

std::string_view EulerOrderName(EulerOrder order) { return kNames[static_cast<int>(order)]; }

Eigen::Quaterniond AxisRotation(Axis axis, double angle_rad) {
  const double h = 0.5 * angle_rad;
  const double s = std::sin(h);
  switch (axis) {
    case Axis::kX:
      return Eigen::Quaterniond(std::cos(h), s, 0, 0);
    case Axis::kY:
      return Eigen::Quaterniond(std::cos(h), 0, s, 0);
    case Axis::kZ:
      break;
  }
  return Eigen::Quaterniond(std::cos(h), 0, 0, s);
}

Eigen::Quaterniond EulerToQuaternion(EulerOrder order, const Eigen::Vector3d& angles_rad) {
  const auto& axes = kAxes[static_cast<int>(order)];
  return AxisRotation(axes[0], angles_rad[0]) * AxisRotation(axes[1], angles_rad[1]) *
         AxisRotation(axes[2], angles_rad[2]);
}

Eigen::Matrix3d EulerToMatrix(EulerOrder order, const Eigen::Vector3d& angles_rad) {
  return EulerToQuaternion(order, angles_rad).toRotationMatrix();
}

Eigen::Vector3d MatrixToEuler(EulerOrder order, const Eigen::Matrix3d& r) {
  // R = R_i(a) R_j(b) R_k(c) with (i, j, k) the order's axes and s its parity:
  //   sin b = s R(i,k),  a = atan2(-s R(j,k), R(k,k)),  c = atan2(-s R(i,j), R(i,i)).
  const auto& axes = kAxes[static_cast<int>(order)];
  const int i = static_cast<int>(axes[0]);
  const int j = static_cast<int>(axes[1]);
  const int k = static_cast<int>(axes[2]);
  const double s = Parity(i, j);
  const double cos_b = std::hypot(r(i, i), r(i, j));
  const double b = std::atan2(s * r(i, k), cos_b);
  double a;
  double c;
  if (cos_b > 1e-12) {
    a = std::atan2(-s * r(j, k), r(k, k));
    c = std::atan2(-s * r(i, j), r(i, i));
  } else {
    // Gimbal lock: only a ± c is determined; put it all in a.
    a = std::atan2(s * r(k, j), r(j, j));
    c = 0.0;
  }
  return Eigen::Vector3d(WrapAngle(a), b, WrapAngle(c));
}

Eigen::Vector3d QuaternionToEuler(EulerOrder order, const Eigen::Quaterniond& rotation) {
  return MatrixToEuler(order, rotation.normalized().toRotationMatrix());
}

Eigen::Vector3d QuaternionToEulerNear(EulerOrder order, const Eigen::Quaterniond& rotation,
                                      const Eigen::Vector3d& reference_rad) {
  const Eigen::Vector3d primary = QuaternionToEuler(order, rotation);
  // The other branch of a Tait–Bryan decomposition: (a + pi, pi - b, c + pi).
  const Eigen::Vector3d other(primary[0] + kPi, kPi - primary[1], primary[2] + kPi);
  Eigen::Vector3d best;
  double best_distance = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& candidate : {primary, other}) {
    Eigen::Vector3d unwrapped;
    for (int d = 0; d < 3; ++d) unwrapped[d] = UnwrapNear(candidate[d], reference_rad[d]);
    const double distance = (unwrapped - reference_rad).squaredNorm();
    if (distance < best_distance) {
      best_distance = distance;
      best = unwrapped;
    }
  }
  return best;
}

double WrapAngle(double angle_rad) {
  double r = std::remainder(angle_rad, 2.0 * kPi);
  if (r <= -kPi) r += 2.0 * kPi;
  return r;
}

double AngleDifference(double a_rad, double b_rad) { return WrapAngle(a_rad - b_rad); }

double UnwrapNear(double angle_rad, double reference_rad) {
  return reference_rad + AngleDifference(angle_rad, reference_rad);
}

double GeodesicAngle(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::Quaterniond d = a.conjugate() * b;
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
}

}  // namespace posecast
