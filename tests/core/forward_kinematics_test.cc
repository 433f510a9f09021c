#include "posecast/core/forward_kinematics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/alloc_counter.h"
#include "core/test_util.h"

namespace posecast {
namespace {

using ::posecast::testing::QuaternionNear;
using ::posecast::testing::VectorNear;

// root (tx ty tz rz) → upper (offset 1 along x, rz) → lower (offset 0.5 along x, rx), end site.
Skeleton ArmChain() {
  RawSkeleton raw;
  raw.name = "arm";
  RawJoint root;
  root.name = "root";
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz}, {DofType::kRz}};
  RawJoint upper;
  upper.name = "upper";
  upper.parent = 0;
  upper.offset_m = Eigen::Vector3d(1, 0, 0);
  upper.dofs = {{DofType::kRz}};
  RawJoint lower;
  lower.name = "lower";
  lower.parent = 1;
  lower.offset_m = Eigen::Vector3d(0.5, 0, 0);
  lower.dofs = {{DofType::kRx}};
  raw.joints = {root, upper, lower};
  raw.end_sites = {{"tip", 2, Eigen::Vector3d(0, 0.25, 0)}};
  return *BuildSkeleton(raw);
}

TEST(ForwardKinematicsTest, RejectsWrongSizes) {
  const Skeleton s = ArmChain();
  GlobalPose out(s);
  std::vector<double> short_pose(3, 0.0);
  EXPECT_FALSE(ForwardKinematics(s, short_pose, &out));
  GlobalPose wrong;
  std::vector<double> pose(s.num_dofs(), 0.0);
  EXPECT_FALSE(ForwardKinematics(s, pose, &wrong));
  EXPECT_FALSE(ForwardKinematics(s, pose, nullptr));
}

TEST(ForwardKinematicsTest, HandComputedChain) {
  const Skeleton s = ArmChain();
  GlobalPose out(s);
  // Root at (1,2,3) turned 90° about Z; upper turned another 90°; lower rolled 90° about X.
  const std::vector<double> pose = {1, 2, 3, kPi / 2, kPi / 2, kPi / 2};
  ASSERT_TRUE(ForwardKinematics(s, pose, &out));
  EXPECT_THAT(out.joints[0].translation_m, VectorNear(Eigen::Vector3d(1, 2, 3), 1e-12));
  // upper sits 1 m along the root's x axis, which now points along world +y.
  EXPECT_THAT(out.joints[1].translation_m, VectorNear(Eigen::Vector3d(1, 3, 3), 1e-12));
  // upper's x axis points along world -x after 180° total about Z.
  EXPECT_THAT(out.joints[2].translation_m, VectorNear(Eigen::Vector3d(0.5, 3, 3), 1e-12));
  // tip: 0.25 along lower's y axis. lower = Rz(180°)·Rx(90°): its y axis maps to world +z...
  // Rz(pi) * Rx(pi/2) * (0, .25, 0) = Rz(pi) * (0, 0, .25) = (0, 0, .25).
  EXPECT_THAT(out.end_sites_m[0], VectorNear(Eigen::Vector3d(0.5, 3, 3.25), 1e-12));
  EXPECT_THAT(out.joints[2].rotation,
              QuaternionNear(AxisRotation(Axis::kZ, kPi) * AxisRotation(Axis::kX, kPi / 2), 1e-12));
}

TEST(ForwardKinematicsTest, TranslationDofReplacesOffsetComponent) {
  RawSkeleton raw;
  raw.name = "slider";
  RawJoint root;
  root.name = "root";
  RawJoint slider;
  slider.name = "slider";
  slider.parent = 0;
  slider.offset_m = Eigen::Vector3d(1, 2, 3);
  slider.dofs = {{DofType::kTy}};
  raw.joints = {root, slider};
  const Skeleton s = *BuildSkeleton(raw);
  GlobalPose out(s);
  const std::vector<double> pose = {-5.0};
  ASSERT_TRUE(ForwardKinematics(s, pose, &out));
  EXPECT_THAT(out.joints[1].translation_m, VectorNear(Eigen::Vector3d(1, -5, 3), 1e-12));
  // The rest pose reproduces the offsets.
  ASSERT_TRUE(ForwardKinematics(s, s.RestPose(), &out));
  EXPECT_THAT(out.joints[1].translation_m, VectorNear(Eigen::Vector3d(1, 2, 3), 1e-12));
}

// Naive reference: 4x4 homogeneous matrices, one elementary rotation matrix per DOF.
std::vector<Eigen::Matrix4d> ReferenceFk(const Skeleton& s, const std::vector<double>& pose) {
  std::vector<Eigen::Matrix4d> global(s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) {
    const RawJoint& joint = s.joint(j);
    Eigen::Vector3d t = joint.offset_m;
    Eigen::Vector3d angles = Eigen::Vector3d::Zero();
    const auto axes = EulerAxes(joint.rotation_order);
    for (int k = 0; k < s.dof_count(j); ++k) {
      const int d = s.first_dof(j) + k;
      const DofType type = joint.dofs[k].type;
      if (!IsRotation(type)) {
        t[static_cast<int>(DofAxis(type))] = pose[d];
      } else {
        for (int slot = 0; slot < 3; ++slot) {
          if (axes[slot] == DofAxis(type)) angles[slot] = pose[d];
        }
      }
    }
    Eigen::Matrix3d r = joint.pre_rotation.toRotationMatrix();
    for (int slot = 0; slot < 3; ++slot) {
      Eigen::Vector3d axis = Eigen::Vector3d::Zero();
      axis[static_cast<int>(axes[slot])] = 1;
      r = r * Eigen::AngleAxisd(angles[slot], axis).toRotationMatrix();
    }
    Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
    local.topLeftCorner<3, 3>() = r;
    local.topRightCorner<3, 1>() = t;
    global[j] = joint.parent < 0 ? local : global[joint.parent] * local;
  }
  return global;
}

TEST(ForwardKinematicsTest, MatchesNaiveReferenceOnRandomSkeletons) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const Skeleton s = posecast::testing::RandomSkeleton(seed, 12);
    const std::vector<double> pose = posecast::testing::RandomPose(s, seed * 31);
    GlobalPose out(s);
    ASSERT_TRUE(ForwardKinematics(s, pose, &out));
    const auto reference = ReferenceFk(s, pose);
    for (int j = 0; j < s.num_joints(); ++j) {
      EXPECT_THAT(out.joints[j].translation_m,
                  VectorNear(Eigen::Vector3d(reference[j].topRightCorner<3, 1>()), 1e-12));
      EXPECT_TRUE(out.joints[j].rotation.toRotationMatrix().isApprox(
          reference[j].topLeftCorner<3, 3>(), 1e-12));
    }
    for (int e = 0; e < s.num_end_sites(); ++e) {
      const Eigen::Matrix4d& parent = reference[s.end_site(e).parent];
      const Eigen::Vector3d expected =
          parent.topLeftCorner<3, 3>() * s.end_site(e).offset_m + parent.topRightCorner<3, 1>();
      EXPECT_THAT(out.end_sites_m[e], VectorNear(expected, 1e-12));
    }
  }
}

TEST(ForwardKinematicsTest, FloatPoseMatchesDouble) {
  const Skeleton s = posecast::testing::RandomSkeleton(3, 10);
  const std::vector<double> pose = posecast::testing::RandomPose(s, 5);
  std::vector<float> pose_f(pose.begin(), pose.end());
  std::vector<double> pose_rounded(pose_f.begin(), pose_f.end());
  GlobalPose a(s), b(s);
  ASSERT_TRUE(ForwardKinematics(s, pose_rounded, &a));
  ASSERT_TRUE(ForwardKinematics(s, std::span<const float>(pose_f), &b));
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_THAT(b.joints[j].translation_m, VectorNear(a.joints[j].translation_m, 1e-15));
  }
}

TEST(ForwardKinematicsTest, AllocatesNothing) {
  const Skeleton s = posecast::testing::RandomSkeleton(9, 31);
  const std::vector<double> pose = posecast::testing::RandomPose(s, 2);
  GlobalPose out(s);
  posecast::testing::AllocationScope scope;
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(ForwardKinematics(s, pose, &out));
  EXPECT_EQ(scope.allocations(), 0u);
}

TEST(ForwardKinematicsTest, LocalJointTransformComposesToGlobal) {
  const Skeleton s = posecast::testing::RandomSkeleton(4, 8);
  const std::vector<double> pose = posecast::testing::RandomPose(s, 8);
  GlobalPose out(s);
  ASSERT_TRUE(ForwardKinematics(s, pose, &out));
  for (int j = 1; j < s.num_joints(); ++j) {
    const RigidTransform composed = out.joints[s.parent(j)] * LocalJointTransform(s, j, pose);
    EXPECT_THAT(composed.translation_m, VectorNear(out.joints[j].translation_m, 1e-12));
    EXPECT_THAT(composed.rotation, QuaternionNear(out.joints[j].rotation, 1e-12));
  }
}

}  // namespace
}  // namespace posecast
