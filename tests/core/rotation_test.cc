#include "posecast/core/rotation.h"

#include <gtest/gtest.h>

#include <random>

#include "core/test_util.h"

namespace posecast {
namespace {

using ::posecast::testing::QuaternionNear;

Eigen::Matrix3d AxisMatrix(Axis axis, double angle) {
  const Eigen::Vector3d unit = axis == Axis::kX   ? Eigen::Vector3d::UnitX()
                               : axis == Axis::kY ? Eigen::Vector3d::UnitY()
                                                  : Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(angle, unit).toRotationMatrix();
}

TEST(RotationTest, ParseOrdersRejectsInvalid) {
  EXPECT_FALSE(ParseEulerOrder("").has_value());
  EXPECT_FALSE(ParseEulerOrder("XY").has_value());
  EXPECT_FALSE(ParseEulerOrder("XXZ").has_value());
  EXPECT_FALSE(ParseEulerOrder("XYW").has_value());
  EXPECT_FALSE(ParseEulerOrder("XYZW").has_value());
  EXPECT_FALSE(EulerOrderFromApplicationOrder("XYY").has_value());
  EXPECT_FALSE(EulerOrderFromAxes(Axis::kX, Axis::kX, Axis::kY).has_value());
}

TEST(RotationTest, ParseOrders) {
  EXPECT_EQ(ParseEulerOrder("zxy"), EulerOrder::kZXY);
  EXPECT_EQ(ParseEulerOrder("XYZ"), EulerOrder::kXYZ);
  // ASF "XYZ" applies X first: R = Rz Ry Rx.
  EXPECT_EQ(EulerOrderFromApplicationOrder("XYZ"), EulerOrder::kZYX);
  EXPECT_EQ(EulerOrderFromApplicationOrder("ZXY"), EulerOrder::kYXZ);
  for (EulerOrder order : kAllEulerOrders) {
    EXPECT_EQ(ParseEulerOrder(EulerOrderName(order)), order);
    const auto axes = EulerAxes(order);
    EXPECT_EQ(EulerOrderFromAxes(axes[0], axes[1], axes[2]), order);
  }
}

TEST(RotationTest, EulerMatchesMatrixProductForEveryOrder) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  for (EulerOrder order : kAllEulerOrders) {
    const auto axes = EulerAxes(order);
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::Vector3d a(angle(rng), angle(rng), angle(rng));
      const Eigen::Matrix3d expected =
          AxisMatrix(axes[0], a[0]) * AxisMatrix(axes[1], a[1]) * AxisMatrix(axes[2], a[2]);
      EXPECT_TRUE(EulerToMatrix(order, a).isApprox(expected, 1e-12)) << EulerOrderName(order);
    }
  }
}

TEST(RotationTest, RoundTripEveryOrderSeeded) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> outer(-kPi, kPi);
  std::uniform_real_distribution<double> middle(-kPi / 2 + 1e-3, kPi / 2 - 1e-3);
  for (EulerOrder order : kAllEulerOrders) {
    for (int trial = 0; trial < 200; ++trial) {
      const Eigen::Vector3d a(outer(rng), middle(rng), outer(rng));
      const Eigen::Quaterniond q = EulerToQuaternion(order, a);
      const Eigen::Vector3d back = QuaternionToEuler(order, q);
      for (int d = 0; d < 3; ++d) {
        EXPECT_NEAR(AngleDifference(back[d], a[d]), 0.0, 1e-9) << EulerOrderName(order);
      }
      EXPECT_THAT(EulerToQuaternion(order, back), QuaternionNear(q, 1e-12));
    }
  }
}

TEST(RotationTest, NearAndAtGimbalLockStillReproducesRotation) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> outer(-kPi, kPi);
  for (EulerOrder order : kAllEulerOrders) {
    for (double middle : {kPi / 2, -kPi / 2, kPi / 2 - 1e-7, -kPi / 2 + 1e-9, kPi / 2 - 1e-13}) {
      const Eigen::Vector3d a(outer(rng), middle, outer(rng));
      const Eigen::Quaterniond q = EulerToQuaternion(order, a);
      const Eigen::Vector3d back = QuaternionToEuler(order, q);
      EXPECT_THAT(EulerToQuaternion(order, back), QuaternionNear(q, 1e-10))
          << EulerOrderName(order) << " middle=" << middle;
      EXPECT_LE(std::abs(back[1]), kPi / 2 + 1e-12);
    }
  }
}

TEST(RotationTest, SmallAnglesAndIdentity) {
  for (EulerOrder order : kAllEulerOrders) {
    const Eigen::Vector3d zero = QuaternionToEuler(order, Eigen::Quaterniond::Identity());
    EXPECT_NEAR(zero.norm(), 0.0, 1e-15);
    const Eigen::Vector3d tiny(1e-10, -2e-10, 3e-10);
    const Eigen::Vector3d back = QuaternionToEuler(order, EulerToQuaternion(order, tiny));
    EXPECT_NEAR((back - tiny).norm(), 0.0, 1e-15);
  }
}

TEST(RotationTest, NearestSolutionIsContinuous) {
  // A rotation about X sweeping through 180 degrees stays continuous instead of jumping.
  const EulerOrder order = EulerOrder::kZYX;
  Eigen::Vector3d previous(0.2, 0.3, 0.0);
  for (int k = 0; k <= 400; ++k) {
    const double angle = k * 0.01;  // up to 4 rad > pi
    const Eigen::Quaterniond q = EulerToQuaternion(order, Eigen::Vector3d(0.2, 0.3, angle));
    const Eigen::Vector3d e = QuaternionToEulerNear(order, q, previous);
    EXPECT_LT((e - previous).norm(), 0.05) << "step " << k;
    EXPECT_THAT(EulerToQuaternion(order, e), QuaternionNear(q, 1e-12));
    previous = e;
  }
  EXPECT_NEAR(previous[2], 4.0, 1e-9);
  // The other Euler branch is chosen when it is nearer to the reference.
  const Eigen::Vector3d far(0.5 + kPi, kPi - 0.4, 0.1 + kPi);
  const Eigen::Quaterniond q = EulerToQuaternion(order, far);
  EXPECT_NEAR((QuaternionToEulerNear(order, q, far) - far).norm(), 0.0, 1e-9);
}

TEST(RotationTest, WrapAndDifferences) {
  EXPECT_DOUBLE_EQ(WrapAngle(0.0), 0.0);
  EXPECT_NEAR(WrapAngle(kPi), kPi, 1e-15);
  EXPECT_NEAR(WrapAngle(-kPi), kPi, 1e-15);  // (-pi, pi]
  EXPECT_NEAR(WrapAngle(3 * kPi / 2), -kPi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(-7.0), -7.0 + 2 * kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(1e6), std::remainder(1e6, 2 * kPi), 1e-9);
  EXPECT_NEAR(AngleDifference(DegToRad(179), DegToRad(-179)), DegToRad(-2), 1e-12);
  EXPECT_NEAR(UnwrapNear(DegToRad(-179), DegToRad(179)), DegToRad(181), 1e-12);
  EXPECT_NEAR(RadToDeg(DegToRad(37.5)), 37.5, 1e-12);
}

TEST(RotationTest, GeodesicAngle) {
  const Eigen::Quaterniond a = EulerToQuaternion(EulerOrder::kXYZ, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_NEAR(GeodesicAngle(a, a), 0.0, 1e-12);
  const Eigen::Quaterniond b = a * AxisRotation(Axis::kY, 0.25);
  EXPECT_NEAR(GeodesicAngle(a, b), 0.25, 1e-12);
  Eigen::Quaterniond minus_b(-b.w(), -b.x(), -b.y(), -b.z());
  EXPECT_NEAR(GeodesicAngle(a, minus_b), 0.25, 1e-12);  // q and -q are one rotation
  EXPECT_NEAR(GeodesicAngle(Eigen::Quaterniond::Identity(), AxisRotation(Axis::kZ, kPi)), kPi,
              1e-12);
}

}  // namespace
}  // namespace posecast
