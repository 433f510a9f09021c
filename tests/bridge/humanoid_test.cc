// The humanoid rig (posecast/bridge/humanoid.h) on CMU skeletons, in process: the T-pose is a
// T-pose with the actor's bone lengths; a humanoid rebuilt from the T-pose offsets and the
// solved local rotations puts every bone where posecast's forward kinematics puts its joint
// (real CMU motion and the procedural default); every unfolded bone's rotation follows its
// joint's frame exactly; Unity's axes and Euler order; bad skeletons and tables are refused.
#include "posecast/bridge/humanoid.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "posecast/bridge/vmc.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"

namespace posecast::bridge {
namespace {

using ::testing::HasSubstr;

// DESIGN.md §5: through an independent decoder the outputs reproduce the pose within 1 cm / 1°.
constexpr double kPositionTolM = 0.01;
constexpr double kRotationTolDeg = 1.0;
// Unfolded bones are exact up to rounding.
constexpr double kExactM = 1e-9;

struct Rebuilt {
  std::vector<Eigen::Vector3d> position;
  std::vector<Eigen::Quaterniond> rotation;
};

// A receiver's view: the T-pose offsets, the root at the Hips' position, the local rotations.
Rebuilt Rebuild(const HumanoidRig& rig, const HumanoidPose& pose) {
  Rebuilt r;
  for (int b = 0; b < rig.num_bones(); ++b) {
    const int p = rig.parent(b);
    if (p < 0) {
      r.position.push_back(pose.world_position_m[0]);
      r.rotation.push_back(pose.local_rotation[0]);
      continue;
    }
    r.position.push_back(r.position[p] + r.rotation[p] * rig.tpose_offset_m(b));
    r.rotation.push_back(r.rotation[p] * pose.local_rotation[b]);
  }
  return r;
}

struct Errors {
  double position_m = 0.0;
  double exact_position_m = 0.0;  // bones whose parent is not folded
  double rotation_deg = 0.0;      // unfolded bones: W⁻¹·G against the first frame's
};

// Runs every frame of `motion` through the rig and compares with forward kinematics.
Errors Check(const Motion& motion, int stride) {
  absl::StatusOr<HumanoidRig> rig = HumanoidRig::Create(motion.skeleton, CmuHumanoidMap());
  EXPECT_TRUE(rig.ok()) << rig.status();
  Errors e;
  if (!rig.ok()) return e;
  HumanoidPose pose = rig->MakePose();
  GlobalPose global(motion.skeleton);
  std::vector<Eigen::Quaterniond> reference(rig->num_bones());
  std::vector<bool> unfolded(rig->num_bones());
  std::vector<bool> exact(rig->num_bones());  // no folded bone above it
  for (int b = 0; b < rig->num_bones(); ++b) {
    for (const HumanoidBoneMapping& m : CmuHumanoidMap()) {
      if (m.bone == rig->bone_name(b)) unfolded[b] = m.joint == m.rotation_joint;
    }
    const int p = rig->parent(b);
    exact[b] = p < 0 || (exact[p] && unfolded[p]);
  }
  for (int f = 0; f < motion.num_frames(); f += stride) {
    EXPECT_TRUE(ForwardKinematics(motion.skeleton, motion.frame(f), &global));
    EXPECT_TRUE(rig->Solve(global.joints, &pose));
    const Rebuilt r = Rebuild(*rig, pose);
    for (int b = 0; b < rig->num_bones(); ++b) {
      const Eigen::Vector3d want = ToUnity(global.joints[rig->joint(b)].translation_m);
      EXPECT_THAT((pose.world_position_m[b] - want).norm(), ::testing::Le(kExactM));
      EXPECT_NEAR(r.rotation[b].angularDistance(pose.world_rotation[b]), 0.0, 1e-9);
      const double error = (r.position[b] - want).norm();
      e.position_m = std::max(e.position_m, error);
      if (exact[b]) e.exact_position_m = std::max(e.exact_position_m, error);
      if (!unfolded[b]) continue;
      // The bone turns with its joint: W⁻¹·G (both Unity axes) is the same in every frame.
      const Eigen::Quaterniond fixed =
          pose.world_rotation[b].conjugate() * ToUnity(global.joints[rig->joint(b)].rotation);
      if (f == 0) reference[b] = fixed;
      e.rotation_deg = std::max(e.rotation_deg, RadToDeg(reference[b].angularDistance(fixed)));
    }
  }
  return e;
}

TEST(HumanoidRig, TheTPoseHasStraightLegsHorizontalArmsAndTheActorsBoneLengths) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  absl::StatusOr<HumanoidRig> rig = HumanoidRig::Create(skeleton, CmuHumanoidMap());
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->num_bones(), 32);  // 22 body bones and 5 finger bones per hand
  GlobalPose rest(skeleton);
  ASSERT_TRUE(ForwardKinematics(skeleton, skeleton.RestPose(), &rest));
  for (int b = 1; b < rig->num_bones(); ++b) {
    const double length = (rest.joints[rig->joint(b)].translation_m -
                           rest.joints[rig->joint(rig->parent(b))].translation_m)
                              .norm();
    EXPECT_NEAR(rig->tpose_offset_m(b).norm(), length, 1e-12) << rig->bone_name(b);
  }
  auto direction = [&](const char* bone) {
    return rig->tpose_offset_m(rig->FindBone(bone)).normalized().eval();
  };
  // Unity axes: up +Y, the actor's left at −X.
  for (const char* down : {"LeftLowerLeg", "LeftFoot", "RightLowerLeg", "RightFoot"}) {
    EXPECT_LT((direction(down) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-9) << down;
  }
  for (const char* up : {"Chest", "UpperChest", "Neck", "Head"}) {
    EXPECT_LT((direction(up) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-9) << up;
  }
  for (const char* left : {"LeftUpperArm", "LeftLowerArm", "LeftHand"}) {
    EXPECT_LT((direction(left) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-9) << left;
  }
  for (const char* right : {"RightUpperArm", "RightLowerArm", "RightHand"}) {
    EXPECT_LT((direction(right) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-9) << right;
  }
  // The toes are in front of the ankle (Unity +Z), below it.
  EXPECT_GT(direction("LeftToes").z(), 0.5);
  EXPECT_LT(direction("LeftToes").y(), 0.0);
}

TEST(HumanoidRig, ReproducesForwardKinematicsOnTheProceduralMotions) {
  for (const std::string& label : DefaultBehaviourLabels()) {
    std::optional<Motion> motion = GenerateDefaultMotion(label);
    ASSERT_TRUE(motion.has_value());
    const Errors e = Check(*motion, 1);
    EXPECT_LE(e.exact_position_m, 1e-9) << label;
    EXPECT_LE(e.position_m, kPositionTolM) << label;
    EXPECT_LE(e.rotation_deg, 1e-6) << label;
  }
}

TEST(HumanoidRig, ReproducesForwardKinematicsOnRealCmuMotion) {
  const std::filesystem::path dir = std::filesystem::path(POSECAST_SHARED_DATA) / "cmu/subjects";
  if (!std::filesystem::exists(dir / "02/02.asf")) {
    GTEST_SKIP() << "real mocap corpus not found at " POSECAST_SHARED_DATA << "; skipping";
  }
  double worst_m = 0.0;
  for (const auto& [asf, amc] :
       {std::pair{"02/02.asf", "02/02_01.amc.gz"}, std::pair{"06/06.asf", "06/06_02.amc.gz"},
        std::pair{"13/13.asf", "13/13_17.amc.gz"}}) {
    if (!std::filesystem::exists(dir / amc)) continue;
    absl::StatusOr<Skeleton> skeleton = ReadAsf((dir / asf).string());
    ASSERT_TRUE(skeleton.ok()) << skeleton.status();
    absl::StatusOr<Motion> motion = ReadAmc((dir / amc).string(), *skeleton);
    ASSERT_TRUE(motion.ok()) << motion.status();
    const Errors e = Check(*motion, 3);
    EXPECT_LE(e.exact_position_m, 1e-9) << amc;
    EXPECT_LE(e.position_m, kPositionTolM) << amc;
    EXPECT_LE(e.rotation_deg, 1e-6) << amc;
    worst_m = std::max(worst_m, e.position_m);
  }
  std::cout << "[humanoid] real CMU: worst humanoid joint error " << worst_m * 1e3 << " mm\n";
}

TEST(HumanoidRig, UnityEulerAnglesRoundTripInUnitysOrder) {
  // Unity applies z, then x, then y: Euler(0, 90, 0) turns +Z to +X (a yaw), Euler(90, 0, 0)
  // turns +Z to −Y... in coordinates, both are plain rotation matrices.
  EXPECT_LT(
      (FromUnityEulerDegrees({0, 90, 0}) * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX())
          .norm(),
      1e-12);
  const Eigen::Quaterniond zxy = FromUnityEulerDegrees({30, 40, 50});
  const Eigen::Quaterniond by_hand = Eigen::AngleAxisd(DegToRad(40), Eigen::Vector3d::UnitY()) *
                                     Eigen::AngleAxisd(DegToRad(30), Eigen::Vector3d::UnitX()) *
                                     Eigen::AngleAxisd(DegToRad(50), Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(zxy.angularDistance(by_hand), 0.0, 1e-12);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    const Eigen::Vector3d e = UnityEulerDegrees(q);
    EXPECT_LE(std::abs(e.x()), 90.0 + 1e-9);
    EXPECT_NEAR(FromUnityEulerDegrees(e).angularDistance(q), 0.0, 1e-9);
  }
}

TEST(HumanoidRig, ToUnityNegatesXAndMirrorsRotations) {
  EXPECT_EQ(ToUnity(Eigen::Vector3d(1, 2, 3)), Eigen::Vector3d(-1, 2, 3));
  // A rotation and a point: converting both gives the converted rotated point.
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -3).normalized()));
  const Eigen::Vector3d p(0.3, -0.2, 0.9);
  EXPECT_LT((ToUnity(q) * ToUnity(p) - ToUnity(Eigen::Vector3d(q * p))).norm(), 1e-12);
}

TEST(HumanoidRig, RefusesSkeletonsWithoutTheMappedJointsAndBadTables) {
  RawSkeleton raw;
  raw.name = "stick";
  RawJoint root;
  root.name = "root";
  raw.joints.push_back(root);
  absl::StatusOr<Skeleton> stick = BuildSkeleton(raw);
  ASSERT_TRUE(stick.ok());
  absl::StatusOr<HumanoidRig> rig = HumanoidRig::Create(*stick, CmuHumanoidMap());
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(),
              HasSubstr("skeleton 'stick' has no joint 'lfemur' (humanoid bone LeftUpperLeg)"));
  const HumanoidBoneMapping orphan[] = {
      {"Hips", "", "root", "root", "", TPoseDirection::kActorRest, true, ""},
      {"Spine", "Chest", "root", "root", "", TPoseDirection::kUp, true, ""}};
  rig = HumanoidRig::Create(*stick, orphan);
  ASSERT_FALSE(rig.ok());
  EXPECT_THAT(rig.status().message(), HasSubstr("parent 'Chest' is not listed before it"));
  // Optional bones (fingers) are left out when the joint is missing.
  const HumanoidBoneMapping optional[] = {
      {"Hips", "", "root", "root", "", TPoseDirection::kActorRest, true, ""},
      {"LeftThumbProximal", "Hips", "lthumb", "lthumb", "", TPoseDirection::kKeepParent, false,
       ""}};
  rig = HumanoidRig::Create(*stick, optional);
  ASSERT_TRUE(rig.ok()) << rig.status();
  EXPECT_EQ(rig->num_bones(), 1);
}

}  // namespace
}  // namespace posecast::bridge
