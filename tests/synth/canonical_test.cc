#include "posecast/synth/canonical.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::AllocationScope;
using ::posecast::testing::kAngleTolRad;
using ::posecast::testing::kPositionTolM;
using ::posecast::testing::QuaternionNear;
using ::posecast::testing::RandomPose;
using ::posecast::testing::RandomSkeleton;
using ::posecast::testing::VectorNear;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kFkTol = 1e-9;

// The procedural CMU skeleton with its root given a non-identity pre-rotation, another Euler
// order and the DOFs listed in a scrambled order.
Skeleton TiltedRootSkeleton() {
  RawSkeleton raw = MakeDefaultSkeleton().raw();
  RawJoint& root = raw.joints[0];
  root.pre_rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()) *
                                         Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitZ()) *
                                         Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitY()));
  root.rotation_order = EulerOrder::kXZY;
  root.dofs = {{DofType::kRz}, {DofType::kTx}, {DofType::kRy},
               {DofType::kTz}, {DofType::kRx}, {DofType::kTy}};
  root.asf.reset();
  absl::StatusOr<Skeleton> skeleton = BuildSkeleton(std::move(raw));
  EXPECT_TRUE(skeleton.ok()) << skeleton.status();
  return *std::move(skeleton);
}

Skeleton RootWithDofs(std::vector<RawDof> dofs) {
  RawSkeleton raw;
  raw.name = "tiny";
  RawJoint root;
  root.name = "root";
  root.dofs = std::move(dofs);
  RawJoint child;
  child.name = "child";
  child.parent = 0;
  child.offset_m = Eigen::Vector3d(0, 0.5, 0);
  child.dofs = {{DofType::kRx}};
  raw.joints = {root, child};
  absl::StatusOr<Skeleton> skeleton = BuildSkeleton(std::move(raw));
  EXPECT_TRUE(skeleton.ok()) << skeleton.status();
  return *std::move(skeleton);
}

void ExpectSameFk(const Skeleton& a, std::span<const double> pose_a, const Skeleton& b,
                  std::span<const double> pose_b) {
  GlobalPose global_a(a);
  GlobalPose global_b(b);
  ASSERT_TRUE(ForwardKinematics(a, pose_a, &global_a));
  ASSERT_TRUE(ForwardKinematics(b, pose_b, &global_b));
  for (int j = 0; j < a.num_joints(); ++j) {
    EXPECT_THAT(global_b.joints[j].rotation, QuaternionNear(global_a.joints[j].rotation, kFkTol))
        << a.joint_name(j);
    EXPECT_THAT(global_b.joints[j].translation_m,
                VectorNear(global_a.joints[j].translation_m, kFkTol))
        << a.joint_name(j);
  }
  for (int e = 0; e < a.num_end_sites(); ++e) {
    EXPECT_THAT(global_b.end_sites_m[e], VectorNear(global_a.end_sites_m[e], kFkTol));
  }
}

TEST(PoseConverterTest, RefusesRootWithoutSixDofs) {
  const absl::StatusOr<PoseConverter> converter =
      PoseConverter::Create(RootWithDofs({{DofType::kRx}, {DofType::kRy}, {DofType::kRz}}));
  ASSERT_FALSE(converter.ok());
  EXPECT_EQ(converter.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(converter.status().message(), HasSubstr("skeleton 'tiny': root 'root'"));
  EXPECT_THAT(converter.status().message(),
              HasSubstr("must have exactly the six DOFs tx ty tz rx ry rz"));
}

TEST(PoseConverterTest, RefusesRootWithFewerDofs) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(RootWithDofs(
      {{DofType::kTx}, {DofType::kTy}, {DofType::kTz}, {DofType::kRy}, {DofType::kRx}}));
  ASSERT_FALSE(converter.ok());
  EXPECT_THAT(converter.status().message(), HasSubstr("has 5 DOFs"));
}

TEST(PoseConverterTest, CanonicalRootLayout) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(TiltedRootSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const Skeleton& canonical = converter->canonical();
  const Skeleton& source = converter->source();
  ASSERT_EQ(canonical.num_dofs(), source.num_dofs());
  ASSERT_EQ(canonical.num_joints(), source.num_joints());
  EXPECT_TRUE(canonical.joint(0).pre_rotation.isApprox(Eigen::Quaterniond::Identity(), 0.0));
  EXPECT_EQ(canonical.joint(0).rotation_order, EulerOrder::kYXZ);
  EXPECT_THAT(canonical.rotation_dofs(0), ElementsAre(kRootYaw, kRootPitch, kRootRoll));
  EXPECT_THAT(canonical.translation_dofs(0), ElementsAre(kRootTx, kRootTy, kRootTz));
  const std::string root = canonical.joint_name(0);
  EXPECT_THAT(std::vector<std::string>(canonical.dof_names().begin(),
                                       canonical.dof_names().begin() + kNumRootDofs),
              ElementsAre(root + ".tx", root + ".ty", root + ".tz", root + ".ry", root + ".rx",
                          root + ".rz"));
  for (int d = kNumRootDofs; d < source.num_dofs(); ++d) {
    EXPECT_EQ(canonical.dof_names()[d], source.dof_names()[d]);
  }
  for (int j = 1; j < source.num_joints(); ++j) {
    EXPECT_EQ(canonical.joint_name(j), source.joint_name(j));
    EXPECT_EQ(canonical.parent(j), source.parent(j));
    EXPECT_EQ(canonical.joint(j).offset_m, source.joint(j).offset_m);
    EXPECT_EQ(canonical.joint(j).rotation_order, source.joint(j).rotation_order);
    EXPECT_TRUE(canonical.joint(j).pre_rotation.isApprox(source.joint(j).pre_rotation, 0.0));
  }
  EXPECT_EQ(converter->num_dofs(), source.num_dofs());
}

class PoseConverterSkeletonTest : public ::testing::TestWithParam<int> {
 protected:
  Skeleton MakeSkeleton() const {
    switch (GetParam()) {
      case 0:
        return MakeDefaultSkeleton();
      case 1:
        return TiltedRootSkeleton();
      default:
        return RandomSkeleton(static_cast<uint32_t>(GetParam()), 12);
    }
  }
};

TEST_P(PoseConverterSkeletonTest, ForwardKinematicsAgree) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  std::vector<double> canonical(n);
  for (uint32_t seed = 1; seed <= 50; ++seed) {
    // Angles up to ±3 rad reach every root orientation, including pitch beyond ±pi/2.
    const std::vector<double> pose = RandomPose(converter->source(), seed, 3.0);
    converter->ToCanonical(pose, canonical);
    ExpectSameFk(converter->source(), pose, converter->canonical(), canonical);
    EXPECT_LE(std::abs(canonical[kRootYaw]), kPi + 1e-12);
    EXPECT_LE(std::abs(canonical[kRootPitch]), kPi / 2 + 1e-12);
  }
}

TEST_P(PoseConverterSkeletonTest, RoundTripReturnsTheSourcePose) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  std::vector<double> canonical(n);
  std::vector<double> back(n);
  for (uint32_t seed = 1; seed <= 50; ++seed) {
    // Within ±1.5 rad the source angles are on the principal Euler branch.
    const std::vector<double> pose = RandomPose(converter->source(), seed, 1.5);
    converter->ToCanonical(pose, canonical, 0.3 * seed);
    converter->FromCanonical(canonical, back);
    for (int d = 0; d < n; ++d) {
      EXPECT_NEAR(AngleDifference(back[d], pose[d]), 0.0, kAngleTolRad) << "dof " << d;
    }
    // With the source pose as reference the angles come back unwrapped, too.
    converter->FromCanonical(canonical, back, pose);
    for (int d = 0; d < n; ++d) EXPECT_NEAR(back[d], pose[d], kAngleTolRad) << "dof " << d;
  }
}

TEST_P(PoseConverterSkeletonTest, ReferenceKeepsBranchOfLargeAngles) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  std::vector<double> canonical(n);
  std::vector<double> back(n);
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    std::vector<double> pose = RandomPose(converter->source(), seed, 3.0);
    for (int slot = 0; slot < 3; ++slot)
      pose[converter->source().rotation_dofs(0)[slot]] += 4 * kPi;
    converter->ToCanonical(pose, canonical);
    converter->FromCanonical(canonical, back, pose);
    ExpectSameFk(converter->source(), pose, converter->source(), back);
    for (int slot = 0; slot < 3; ++slot) {
      const int d = converter->source().rotation_dofs(0)[slot];
      EXPECT_NEAR(back[d], pose[d], 1e-8) << "dof " << d;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Skeletons, PoseConverterSkeletonTest, ::testing::Values(0, 1, 7, 8));

TEST(PoseConverterTest, YawIsUnwrappedNearTheReference) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeDefaultSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  std::vector<double> canonical(n);
  for (const double reference : {-20.0, -3.1, 0.0, 3.1, 7.5, 100.0}) {
    for (uint32_t seed = 1; seed <= 10; ++seed) {
      const std::vector<double> pose = RandomPose(converter->source(), seed, 3.0);
      converter->ToCanonical(pose, canonical, reference);
      EXPECT_LE(std::abs(canonical[kRootYaw] - reference), kPi + 1e-9);
      ExpectSameFk(converter->source(), pose, converter->canonical(), canonical);
    }
  }
}

TEST(PoseConverterTest, YawFollowsAContinuousTurn) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeDefaultSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const Skeleton& source = converter->source();
  const int n = converter->num_dofs();
  std::vector<double> pose = source.RestPose();
  std::vector<double> canonical(n);
  // Three full turns about the vertical (the CMU root's ry is about Y, world Y-up).
  const int ry = *source.FindDof(source.joint_name(0) + ".ry");
  double yaw = 0.0;
  for (int step = 0; step <= 300; ++step) {
    pose[ry] = WrapAngle(step * 6 * kPi / 300);
    converter->ToCanonical(pose, canonical, yaw);
    if (step > 0) {
      EXPECT_NEAR(canonical[kRootYaw] - yaw, 6 * kPi / 300, 1e-9) << step;
    }
    yaw = canonical[kRootYaw];
  }
  EXPECT_NEAR(yaw, 6 * kPi, 1e-9);
}

TEST(PoseConverterTest, FloatOverloadMatchesDouble) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(TiltedRootSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  const std::vector<double> pose = RandomPose(converter->source(), 3, 2.0);
  std::vector<float> pose_f(pose.begin(), pose.end());
  const std::vector<double> widened(pose_f.begin(), pose_f.end());
  std::vector<double> from_float(n), from_double(n);
  converter->ToCanonical(std::span<const float>(pose_f), from_float, 1.0);
  converter->ToCanonical(widened, from_double, 1.0);
  EXPECT_EQ(from_float, from_double);
}

TEST(PoseConverterTest, ConversionsDoNotAllocate) {
  const absl::StatusOr<PoseConverter> converter = PoseConverter::Create(TiltedRootSkeleton());
  ASSERT_TRUE(converter.ok()) << converter.status();
  const int n = converter->num_dofs();
  const std::vector<double> pose = RandomPose(converter->source(), 5, 2.0);
  const std::vector<float> pose_f(pose.begin(), pose.end());
  std::vector<double> canonical(n), back(n);
  const AllocationScope scope;
  converter->ToCanonical(pose, canonical, 2.0);
  converter->ToCanonical(std::span<const float>(pose_f), canonical, 2.0);
  converter->FromCanonical(canonical, back);
  converter->FromCanonical(canonical, back, pose);
  EXPECT_EQ(scope.allocations(), 0u);
}

}  // namespace
}  // namespace posecast::synth
