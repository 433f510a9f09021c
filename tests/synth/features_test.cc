#include "posecast/synth/features.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/synth/canonical.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::AllocationScope;
using ::posecast::testing::QuaternionNear;
using ::posecast::testing::VectorNear;

constexpr int kDofs = 62;
constexpr double kTol = 1e-9;

std::vector<double> RandomCanonicalPose(std::mt19937& rng, double yaw_center = 0.0) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<double> pose(kDofs);
  for (double& v : pose) v = 1.5 * unit(rng);
  pose[kRootTx] = 5.0 * unit(rng);
  pose[kRootTy] = 1.0 + 0.2 * unit(rng);
  pose[kRootTz] = 5.0 * unit(rng);
  pose[kRootYaw] = yaw_center + 3.0 * unit(rng);
  return pose;
}

HeadingFrame RandomHeading(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  return {10.0 * unit(rng), 5.0 * unit(rng), 5.0 * unit(rng)};
}

// Turns a canonical pose about the world vertical by `angle` and shifts it on the floor.
std::vector<double> TurnAndShift(std::span<const double> pose, double angle, double dx, double dz) {
  std::vector<double> out(pose.begin(), pose.end());
  const double c = std::cos(angle), s = std::sin(angle);
  out[kRootTx] = c * pose[kRootTx] + s * pose[kRootTz] + dx;
  out[kRootTz] = -s * pose[kRootTx] + c * pose[kRootTz] + dz;
  out[kRootYaw] = pose[kRootYaw] + angle;
  return out;
}

TEST(FeaturesTest, HeadingOfReadsYawAndFloorPosition) {
  std::vector<double> pose(kDofs, 0.0);
  pose[kRootTx] = 1.5;
  pose[kRootTy] = 0.9;
  pose[kRootTz] = -2.0;
  pose[kRootYaw] = 4.0;
  const HeadingFrame h = HeadingOf(pose);
  EXPECT_EQ(h.yaw_rad, 4.0);
  EXPECT_EQ(h.x_m, 1.5);
  EXPECT_EQ(h.z_m, -2.0);
}

TEST(FeaturesTest, PoseRelativeToItsOwnHeadingHasNoYawOrFloorOffset) {
  std::mt19937 rng(1);
  for (int i = 0; i < 20; ++i) {
    const std::vector<double> pose = RandomCanonicalPose(rng, 8.0);
    std::vector<double> n(kDofs);
    Normalize(pose, HeadingOf(pose), n);
    EXPECT_NEAR(n[kRootTx], 0.0, kTol);
    EXPECT_NEAR(n[kRootTz], 0.0, kTol);
    EXPECT_NEAR(n[kRootYaw], 0.0, kTol);
    EXPECT_EQ(n[kRootTy], pose[kRootTy]);
    for (int d = kRootPitch; d < kDofs; ++d) EXPECT_EQ(n[d], pose[d]);
  }
}

TEST(FeaturesTest, NormalizeRotatesFloorOffsetByMinusYaw) {
  std::vector<double> pose(kDofs, 0.0);
  pose[kRootTx] = 1.0;  // one metre along +x from the reference
  pose[kRootYaw] = 0.25;
  std::vector<double> n(kDofs);
  // Facing +x (yaw pi/2 turns +z onto +x): the offset lies straight ahead, along local +z.
  Normalize(pose, {kPi / 2, 0.0, 0.0}, n);
  EXPECT_NEAR(n[kRootTx], 0.0, kTol);
  EXPECT_NEAR(n[kRootTz], 1.0, kTol);
  EXPECT_NEAR(n[kRootYaw], 0.25 - kPi / 2, kTol);
}

TEST(FeaturesTest, NormalizeAndDenormalizeAreExactInverses) {
  std::mt19937 rng(2);
  std::vector<double> n(kDofs), back(kDofs);
  for (int i = 0; i < 200; ++i) {
    const HeadingFrame h = RandomHeading(rng);
    const std::vector<double> pose = RandomCanonicalPose(rng, h.yaw_rad);
    Normalize(pose, h, n);
    Denormalize(n, h, back);
    for (int d = 0; d < kDofs; ++d) EXPECT_NEAR(back[d], pose[d], 1e-12) << d;
    // And the other way round, for a normalised pose with its yaw in (−pi, pi].
    std::vector<double> normalized = RandomCanonicalPose(rng);
    normalized[kRootYaw] = WrapAngle(normalized[kRootYaw]);
    Denormalize(normalized, h, back);
    Normalize(back, h, n);
    for (int d = 0; d < kDofs; ++d) EXPECT_NEAR(n[d], normalized[d], 1e-12) << d;
  }
}

TEST(FeaturesTest, WindowIsInvariantToTurningAndShiftingOnTheFloor) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::vector<double>> window;
    for (int f = 0; f < 4; ++f) window.push_back(RandomCanonicalPose(rng, 0.5 * f));
    const double angle = 10.0 * unit(rng), dx = 20.0 * unit(rng), dz = 20.0 * unit(rng);
    std::vector<std::vector<double>> moved;
    for (const auto& pose : window) moved.push_back(TurnAndShift(pose, angle, dx, dz));
    const HeadingFrame h = HeadingOf(window[0]);
    const HeadingFrame h_moved = HeadingOf(moved[0]);
    std::vector<double> a(kDofs), b(kDofs);
    for (size_t f = 0; f < window.size(); ++f) {
      Normalize(window[f], h, a);
      Normalize(moved[f], h_moved, b);
      for (int d = 0; d < kDofs; ++d)
        EXPECT_NEAR(a[d], b[d], kTol) << "frame " << f << " dof " << d;
    }
  }
}

// TurnAndShift above is the motion of the whole body: check it against forward kinematics on
// the canonical skeleton, so the invariance test means what it says.
TEST(FeaturesTest, TurnAndShiftIsARigidMotionOfTheBody) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeDefaultSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const Skeleton& skeleton = converter->canonical();
  ASSERT_EQ(skeleton.num_dofs(), kDofs);
  std::mt19937 rng(4);
  const std::vector<double> pose = RandomCanonicalPose(rng);
  const double angle = 2.2, dx = 1.0, dz = -3.0;
  const std::vector<double> moved = TurnAndShift(pose, angle, dx, dz);
  GlobalPose before(skeleton), after(skeleton);
  ASSERT_TRUE(ForwardKinematics(skeleton, pose, &before));
  ASSERT_TRUE(ForwardKinematics(skeleton, moved, &after));
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()));
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    EXPECT_THAT(after.joints[j].translation_m,
                VectorNear(Eigen::Vector3d(turn * before.joints[j].translation_m +
                                           Eigen::Vector3d(dx, 0, dz)),
                           kTol));
    EXPECT_THAT(after.joints[j].rotation, QuaternionNear(turn * before.joints[j].rotation, kTol));
  }
}

TEST(FeaturesTest, YawWrapsAcrossPi) {
  std::vector<double> pose(kDofs, 0.0);
  std::vector<double> n(kDofs), back(kDofs);
  // Reference just below +pi, pose just past it (stored as −pi + 0.01).
  const HeadingFrame h{kPi - 0.01, 0.0, 0.0};
  pose[kRootYaw] = -kPi + 0.01;
  Normalize(pose, h, n);
  EXPECT_NEAR(n[kRootYaw], 0.02, kTol);
  Denormalize(n, h, back);
  EXPECT_NEAR(back[kRootYaw], kPi + 0.01, kTol);  // continuous with the reference
  // And the other way, several turns away.
  pose[kRootYaw] = kPi - 0.01 + 6 * kPi;
  Normalize(pose, {-kPi + 0.01, 0.0, 0.0}, n);
  EXPECT_NEAR(n[kRootYaw], -0.02, kTol);
  for (double yaw = -20.0; yaw < 20.0; yaw += 0.37) {
    pose[kRootYaw] = yaw;
    Normalize(pose, {1.3, 0.0, 0.0}, n);
    EXPECT_GT(n[kRootYaw], -kPi);
    EXPECT_LE(n[kRootYaw], kPi);
    EXPECT_NEAR(AngleDifference(n[kRootYaw], yaw - 1.3), 0.0, kTol);
  }
}

TEST(FeaturesTest, TranslationJacobianMatchesFiniteDifferences) {
  std::mt19937 rng(5);
  constexpr double kStep = 1e-6;
  for (int trial = 0; trial < 10; ++trial) {
    const HeadingFrame h = RandomHeading(rng);
    std::vector<double> n = RandomCanonicalPose(rng);
    n[kRootYaw] = WrapAngle(n[kRootYaw]);
    std::vector<double> plus(kDofs), minus(kDofs);
    Eigen::MatrixXd numeric(kDofs, kDofs);
    for (int d = 0; d < kDofs; ++d) {
      std::vector<double> np = n, nm = n;
      np[d] += kStep;
      nm[d] -= kStep;
      Denormalize(np, h, plus);
      Denormalize(nm, h, minus);
      for (int r = 0; r < kDofs; ++r) numeric(r, d) = (plus[r] - minus[r]) / (2 * kStep);
    }
    Eigen::MatrixXd expected = Eigen::MatrixXd::Identity(kDofs, kDofs);
    expected.topLeftCorner<3, 3>() = TranslationJacobian(h);
    EXPECT_LT((numeric - expected).cwiseAbs().maxCoeff(), 1e-7);
    // It is a rotation about Y.
    EXPECT_TRUE(TranslationJacobian(h).isApprox(
        Eigen::AngleAxisd(h.yaw_rad, Eigen::Vector3d::UnitY()).toRotationMatrix(), 1e-12));
  }
}

TEST(FeaturesTest, DoesNotAllocate) {
  std::mt19937 rng(6);
  const std::vector<double> pose = RandomCanonicalPose(rng);
  std::vector<double> n(kDofs), back(kDofs);
  const AllocationScope scope;
  const HeadingFrame h = HeadingOf(pose);
  Normalize(pose, h, n);
  Denormalize(n, h, back);
  const Eigen::Matrix3d j = TranslationJacobian(h);
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_GT(j.determinant(), 0.0);
}

}  // namespace
}  // namespace posecast::synth
