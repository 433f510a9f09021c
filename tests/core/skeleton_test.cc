#include "posecast/core/skeleton.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/test_util.h"

namespace posecast {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

RawJoint Joint(std::string name, int parent, std::vector<DofType> dofs = {}) {
  RawJoint joint;
  joint.name = std::move(name);
  joint.parent = parent;
  for (DofType t : dofs) joint.dofs.push_back({t});
  return joint;
}

RawSkeleton Valid() {
  RawSkeleton raw;
  raw.name = "s";
  raw.joints.push_back(
      Joint("root", -1,
            {DofType::kTx, DofType::kTy, DofType::kTz, DofType::kRx, DofType::kRy, DofType::kRz}));
  raw.joints.push_back(Joint("a", 0, {DofType::kRx}));
  raw.joints.push_back(Joint("b", 1, {DofType::kRz, DofType::kRx}));
  return raw;
}

std::string ErrorOf(RawSkeleton raw) {
  auto s = BuildSkeleton(std::move(raw));
  return s.ok() ? std::string("OK") : std::string(s.status().message());
}

// Every invalid input first.
TEST(SkeletonTest, RejectsNoJoints) {
  RawSkeleton raw;
  raw.name = "empty";
  EXPECT_EQ(ErrorOf(raw), "skeleton 'empty' has no joints");
}

TEST(SkeletonTest, RejectsEmptyName) {
  RawSkeleton raw = Valid();
  raw.joints[1].name = "";
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1: has an empty name"));
}

TEST(SkeletonTest, RejectsRepeatedName) {
  RawSkeleton raw = Valid();
  raw.joints[2].name = "a";
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 2 'a': name is repeated"));
}

TEST(SkeletonTest, RejectsTwoRoots) {
  RawSkeleton raw = Valid();
  raw.joints[2].parent = -1;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 2 'b': is a second root (joint 0 'root'"));
}

TEST(SkeletonTest, RejectsNoRoot) {
  RawSkeleton raw = Valid();
  raw.joints[0].parent = 2;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("has no root"));
}

TEST(SkeletonTest, RejectsParentOutOfRange) {
  RawSkeleton raw = Valid();
  raw.joints[1].parent = 7;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1 'a': parent index 7 is out of range"));
  raw.joints[1].parent = 1;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1 'a': parent index 1 is out of range"));
  raw.joints[1].parent = -2;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("parent index -2 is out of range"));
}

TEST(SkeletonTest, RejectsCycle) {
  RawSkeleton raw = Valid();
  raw.joints.push_back(Joint("c", 3));
  raw.joints[3].parent = 2;
  raw.joints[2].parent = 3;  // b <-> c, unreachable from root
  EXPECT_THAT(ErrorOf(raw), HasSubstr("is not reachable from the root"));
}

TEST(SkeletonTest, RejectsRepeatedDof) {
  RawSkeleton raw = Valid();
  raw.joints[2].dofs.push_back({DofType::kRz});
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 2 'b': DOF rz appears twice"));
}

TEST(SkeletonTest, RejectsNonFiniteOffset) {
  RawSkeleton raw = Valid();
  raw.joints[1].offset_m.y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1 'a': offset is not finite"));
}

TEST(SkeletonTest, RejectsNonUnitQuaternion) {
  RawSkeleton raw = Valid();
  raw.joints[1].pre_rotation = Eigen::Quaterniond(2, 0, 0, 0);
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1 'a': pre_rotation is not a unit quaternion"));
}

TEST(SkeletonTest, RejectsBadLimits) {
  RawSkeleton raw = Valid();
  raw.joints[1].dofs[0].limit_min = 1.0;
  raw.joints[1].dofs[0].limit_max = -1.0;
  EXPECT_THAT(ErrorOf(raw), HasSubstr("joint 1 'a': DOF rx has limits min > max"));
}

TEST(SkeletonTest, RejectsBadEndSites) {
  RawSkeleton raw = Valid();
  raw.end_sites.push_back({"a", 1, Eigen::Vector3d::Zero()});
  EXPECT_THAT(ErrorOf(raw), HasSubstr("end site 0 'a' has an empty or repeated name"));
  raw.end_sites[0] = {"tip", 9, Eigen::Vector3d::Zero()};
  EXPECT_THAT(ErrorOf(raw), HasSubstr("end site 'tip' has parent index 9 out of range"));
  raw.end_sites[0] = {"tip", 2, Eigen::Vector3d(0, std::numeric_limits<double>::infinity(), 0)};
  EXPECT_THAT(ErrorOf(raw), HasSubstr("end site 'tip' offset is not finite"));
}

// Then the valid ones.
TEST(SkeletonTest, BuildsDepthFirstWithDofNames) {
  RawSkeleton raw;
  raw.name = "tree";
  // Raw order deliberately not depth-first: children listed before parents.
  raw.joints.push_back(Joint("lhand", 3, {DofType::kRy}));                // 0
  raw.joints.push_back(Joint("root", -1, {DofType::kTx, DofType::kRz}));  // 1
  raw.joints.push_back(Joint("rarm", 1, {DofType::kRx}));                 // 2
  raw.joints.push_back(Joint("larm", 1, {DofType::kRz, DofType::kRx}));   // 3
  raw.end_sites.push_back({"lhand_end", 0, Eigen::Vector3d(0.1, 0, 0)});
  auto built = BuildSkeleton(raw);
  ASSERT_TRUE(built.ok()) << built.status();
  const Skeleton& s = *built;
  ASSERT_EQ(s.num_joints(), 4);
  // Children of root in raw order: rarm (2) then larm (3); larm's subtree follows.
  EXPECT_EQ(s.joint_name(0), "root");
  EXPECT_EQ(s.joint_name(1), "rarm");
  EXPECT_EQ(s.joint_name(2), "larm");
  EXPECT_EQ(s.joint_name(3), "lhand");
  EXPECT_EQ(s.parent(3), 2);
  EXPECT_EQ(s.end_site(0).parent, 3);
  EXPECT_THAT(s.dof_names(),
              ElementsAre("root.tx", "root.rz", "rarm.rx", "larm.rz", "larm.rx", "lhand.ry"));
  EXPECT_EQ(s.first_dof(2), 3);
  EXPECT_EQ(s.dof_count(2), 2);
  EXPECT_THAT(s.children(0), ElementsAre(1, 2));
  EXPECT_THAT(s.children(2), ElementsAre(3));
  EXPECT_TRUE(s.children(3).empty());
  EXPECT_EQ(s.FindJoint("larm"), 2);
  EXPECT_EQ(s.FindJoint("nope"), std::nullopt);
  EXPECT_EQ(s.FindDof("larm.rx"), 4);
  EXPECT_EQ(s.FindEndSite("lhand_end"), 0);
  EXPECT_EQ(s.translation_dofs(0)[0], 0);
  EXPECT_EQ(s.translation_dofs(0)[1], -1);
}

TEST(SkeletonTest, RotationSlotsFollowTheOrder) {
  RawSkeleton raw = Valid();
  raw.joints[2].rotation_order = EulerOrder::kZYX;  // dofs listed rz, rx
  auto s = BuildSkeleton(raw);
  ASSERT_TRUE(s.ok());
  // Slot 0 is Z (pose index 7), slot 1 Y (absent), slot 2 X (pose index 8).
  EXPECT_THAT(s->rotation_dofs(2), ElementsAre(7, -1, 8));
}

TEST(SkeletonTest, RestPoseUsesOffsetsForTranslationDofs) {
  RawSkeleton raw = Valid();
  raw.joints[0].offset_m = Eigen::Vector3d(1, 2, 3);
  auto s = BuildSkeleton(raw);
  ASSERT_TRUE(s.ok());
  EXPECT_THAT(s->RestPose(), ElementsAre(1, 2, 3, 0, 0, 0, 0, 0, 0));
}

TEST(SkeletonTest, DofTypeNames) {
  EXPECT_EQ(DofTypeName(DofType::kTz), "tz");
  EXPECT_EQ(ParseDofType("RY"), DofType::kRy);
  EXPECT_EQ(ParseDofType("ry"), DofType::kRy);
  EXPECT_EQ(ParseDofType("rw"), std::nullopt);
  EXPECT_EQ(ParseDofType("r"), std::nullopt);
  EXPECT_TRUE(IsRotation(DofType::kRx));
  EXPECT_FALSE(IsRotation(DofType::kTz));
  EXPECT_EQ(DofAxis(DofType::kRz), Axis::kZ);
}

TEST(SkeletonTest, SameTopologyNamesTheDifferingJoint) {
  auto a = BuildSkeleton(Valid());
  ASSERT_TRUE(a.ok());
  RawSkeleton longer = Valid();
  longer.joints[1].offset_m = Eigen::Vector3d(0, 0.5, 0);  // bone lengths may differ
  auto b = BuildSkeleton(longer);
  std::string why;
  EXPECT_TRUE(a->SameTopology(*b, &why)) << why;

  RawSkeleton renamed = Valid();
  renamed.joints[2].name = "c";
  EXPECT_FALSE(a->SameTopology(*BuildSkeleton(renamed), &why));
  EXPECT_EQ(why, "joint 2 is 'b' here but 'c' in the other skeleton");

  RawSkeleton fewer_dofs = Valid();
  fewer_dofs.joints[2].dofs.pop_back();
  EXPECT_FALSE(a->SameTopology(*BuildSkeleton(fewer_dofs), &why));
  EXPECT_THAT(why, HasSubstr("joint 'b' has DOFs [rz rx ]"));

  RawSkeleton more = Valid();
  more.joints.push_back(Joint("extra", 2));
  EXPECT_FALSE(a->SameTopology(*BuildSkeleton(more), &why));
  EXPECT_EQ(why, "joint 'extra' exists only in the other skeleton (3 vs 4 joints)");

  RawSkeleton reparented = Valid();
  reparented.joints[2].parent = 0;
  EXPECT_FALSE(a->SameTopology(*BuildSkeleton(reparented), &why));
  EXPECT_EQ(why, "joint 'b' has parent 'a' here but 'root' in the other skeleton");
}

}  // namespace
}  // namespace posecast
