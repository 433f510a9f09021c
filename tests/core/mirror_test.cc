#include "posecast/core/mirror.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"

namespace posecast {
namespace {

using ::posecast::testing::RandomPose;
using ::posecast::testing::VectorNear;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

const Eigen::Matrix3d kReflectX = Eigen::Vector3d(-1, 1, 1).asDiagonal();

// M·R·M for the reflection x → −x.
Eigen::Quaterniond ReflectX(const Eigen::Quaterniond& q) {
  return Eigen::Quaterniond(q.w(), q.x(), -q.y(), -q.z());
}

struct Side {
  std::string prefix;
  std::string suffix;
};

RawJoint MakeJoint(std::string name, int parent, Eigen::Vector3d offset, Eigen::Quaterniond pre,
                   EulerOrder order, std::vector<DofType> dofs) {
  RawJoint joint;
  joint.name = std::move(name);
  joint.parent = parent;
  joint.offset_m = offset;
  joint.pre_rotation = pre;
  joint.rotation_order = order;
  for (const DofType type : dofs) joint.dofs.push_back({type});
  return joint;
}

// A body whose right side is the exact mirror image (x → −x) of its left: mirrored offsets and
// pre-rotations, the same DOFs. Side names are `<prefix>hip<suffix>` etc.
Skeleton SymmetricBody(const Side& left = {"l", ""}, const Side& right = {"r", ""}) {
  RawSkeleton raw;
  raw.name = "symmetric";
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  raw.joints.push_back(MakeJoint(
      "root", -1, {0, 1, 0}, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX())),
      EulerOrder::kZYX,
      {DofType::kTx, DofType::kTy, DofType::kTz, DofType::kRx, DofType::kRy, DofType::kRz}));
  raw.joints.push_back(MakeJoint("spine", 0, {0, 0.2, 0.01}, id, EulerOrder::kYXZ,
                                 {DofType::kRy, DofType::kRx, DofType::kRz}));
  const Eigen::Quaterniond hip_pre(
      Eigen::AngleAxisd(0.35, Eigen::Vector3d(0.2, 0.3, 1).normalized()));
  const Eigen::Quaterniond shoulder_pre(Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitZ()));
  for (const bool is_left : {true, false}) {
    const Side& side = is_left ? left : right;
    const Eigen::Matrix3d m = is_left ? Eigen::Matrix3d::Identity() : kReflectX;
    auto pre = [&](const Eigen::Quaterniond& q) { return is_left ? q : ReflectX(q); };
    auto name = [&](const char* base) { return side.prefix + base + side.suffix; };
    const int hip = static_cast<int>(raw.joints.size());
    raw.joints.push_back(MakeJoint(name("hip"), 0, m * Eigen::Vector3d(0.1, -0.05, 0.02),
                                   pre(hip_pre), EulerOrder::kZYX,
                                   {DofType::kRx, DofType::kRy, DofType::kRz}));
    raw.joints.push_back(MakeJoint(name("knee"), hip, m * Eigen::Vector3d(0.03, -0.4, 0.01), id,
                                   EulerOrder::kZYX, {DofType::kRx}));
    raw.joints.push_back(MakeJoint(name("foot"), hip + 1, m * Eigen::Vector3d(-0.02, -0.42, 0), id,
                                   EulerOrder::kXYZ, {DofType::kRz, DofType::kRx}));
    raw.joints.push_back(MakeJoint(name("shoulder"), 1, m * Eigen::Vector3d(0.18, 0.25, 0),
                                   pre(shoulder_pre), EulerOrder::kZXY,
                                   {DofType::kRz, DofType::kRx}));
    raw.end_sites.push_back({name("toe"), hip + 2, m * Eigen::Vector3d(0.01, -0.05, 0.15)});
    raw.end_sites.push_back({name("hand"), hip + 3, m * Eigen::Vector3d(0.5, 0.1, -0.05)});
  }
  raw.end_sites.push_back({"head", 1, {0, 0.4, 0.05}});
  absl::StatusOr<Skeleton> built = BuildSkeleton(raw);
  EXPECT_TRUE(built.ok()) << built.status();
  return *built;
}

TEST(MirrorNames, SwapsTheCommonSideMarkers) {
  auto first_is = [](std::string_view name, std::string_view expected) {
    const std::vector<std::string> candidates = MirrorNameCandidates(name);
    return !candidates.empty() && candidates.front() == expected;
  };
  EXPECT_TRUE(first_is("lfemur", "rfemur"));
  EXPECT_TRUE(first_is("rhumerus", "lhumerus"));
  EXPECT_TRUE(first_is("LeftUpLeg", "RightUpLeg"));
  EXPECT_TRUE(first_is("mixamorig:RightHand", "mixamorig:LeftHand"));
  EXPECT_TRUE(first_is("left_wrist", "right_wrist"));
  EXPECT_TRUE(first_is("UpperArm_L", "UpperArm_R"));
  EXPECT_TRUE(first_is("hand.r", "hand.l"));
  EXPECT_TRUE(first_is("L_Knee", "R_Knee"));
  EXPECT_TRUE(MirrorNameCandidates("Spine").empty());
  EXPECT_TRUE(MirrorNameCandidates("head").empty());
}

TEST(PoseMirror, PairsJointsAndFindsTheMirrorPlane) {
  const Skeleton skeleton = SymmetricBody();
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(skeleton);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  EXPECT_EQ(mirror->num_pairs(), 4);
  EXPECT_EQ(mirror->lateral_axis(), Axis::kX);
  const int lhip = *skeleton.FindJoint("lhip");
  const int rhip = *skeleton.FindJoint("rhip");
  EXPECT_EQ(mirror->partner(lhip), rhip);
  EXPECT_EQ(mirror->partner(rhip), lhip);
  EXPECT_EQ(mirror->partner(0), 0);
  EXPECT_EQ(mirror->partner(1), 1);
}

TEST(PoseMirror, MirroredPoseIsTheReflectedBody) {
  const Skeleton skeleton = SymmetricBody();
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(skeleton);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  GlobalPose original(skeleton);
  GlobalPose reflected(skeleton);
  std::vector<double> mirrored(skeleton.num_dofs());
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const std::vector<double> pose = RandomPose(skeleton, seed);
    mirror->Apply(pose, mirrored);
    ASSERT_TRUE(ForwardKinematics(skeleton, pose, &original));
    ASSERT_TRUE(ForwardKinematics(skeleton, mirrored, &reflected));
    for (int j = 0; j < skeleton.num_joints(); ++j) {
      const int p = mirror->partner(j);
      EXPECT_THAT(reflected.joints[p].translation_m,
                  VectorNear(kReflectX * original.joints[j].translation_m, 1e-9))
          << "seed " << seed << " joint " << skeleton.joint_name(j);
      // Every joint frame of this body mirrors by M on both sides (K_j = M), so R' = M·R·M.
      const Eigen::Matrix3d expected =
          kReflectX * original.joints[j].rotation.toRotationMatrix() * kReflectX;
      EXPECT_LT((reflected.joints[p].rotation.toRotationMatrix() - expected).norm(), 1e-9)
          << "seed " << seed << " joint " << skeleton.joint_name(j);
    }
    for (int e = 0; e < skeleton.num_end_sites(); ++e) {
      const std::vector<std::string> names = MirrorNameCandidates(skeleton.end_site(e).name);
      const int mate = names.empty() ? e : *skeleton.FindEndSite(names.front());
      EXPECT_THAT(reflected.end_sites_m[mate],
                  VectorNear(kReflectX * original.end_sites_m[e], 1e-9))
          << "seed " << seed << " end site " << skeleton.end_site(e).name;
    }
  }
}

TEST(PoseMirror, MirroringTwiceGivesThePoseBackExactly) {
  const Skeleton skeleton = SymmetricBody({"Left", ""}, {"Right", ""});
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(skeleton);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  const std::vector<double> pose = RandomPose(skeleton, 7);
  std::vector<double> once(pose.size()), twice(pose.size());
  mirror->Apply(pose, once);
  mirror->Apply(once, twice);
  EXPECT_EQ(twice, pose);
  EXPECT_NE(once, pose);
  std::vector<float> pose_f(pose.begin(), pose.end()), once_f(pose.size()), twice_f(pose.size());
  mirror->Apply(pose_f, once_f);
  mirror->Apply(once_f, twice_f);
  EXPECT_EQ(twice_f, pose_f);
  for (size_t d = 0; d < pose.size(); ++d) EXPECT_FLOAT_EQ(once_f[d], static_cast<float>(once[d]));
}

TEST(PoseMirror, MovesEachValueToItsPartnerWithTheReflectionsSign) {
  const Skeleton skeleton = SymmetricBody({"", "_L"}, {"", "_R"});
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(skeleton);
  ASSERT_TRUE(mirror.ok()) << mirror.status();
  auto dof = [&](const char* name) { return *skeleton.FindDof(name); };
  std::vector<double> pose(skeleton.num_dofs(), 0.0), out(skeleton.num_dofs());
  pose[dof("root.tx")] = 0.5;
  pose[dof("root.tz")] = 0.25;
  pose[dof("knee_L.rx")] = 0.75;
  pose[dof("hip_L.ry")] = 0.125;
  pose[dof("spine.rx")] = 0.0625;
  pose[dof("spine.ry")] = 0.03125;
  mirror->Apply(pose, out);
  // The root turns about x by 0.3 at rest, so its x axis stays lateral: tx flips, tz stays.
  EXPECT_DOUBLE_EQ(out[dof("root.tx")], -0.5);
  EXPECT_DOUBLE_EQ(out[dof("root.tz")], 0.25);
  EXPECT_DOUBLE_EQ(out[dof("knee_R.rx")], 0.75);  // about the lateral axis: kept
  EXPECT_DOUBLE_EQ(out[dof("knee_L.rx")], 0.0);
  EXPECT_DOUBLE_EQ(out[dof("spine.rx")], 0.0625);
  EXPECT_DOUBLE_EQ(out[dof("spine.ry")], -0.03125);  // in the mirror plane: negated
  // The hip's rest axes are tilted, so its y does not stay y; whatever the map, FK agrees
  // (MirroredPoseIsTheReflectedBody); here only that the value moved to the right side.
  double right_hip = 0.0;
  for (const char* name : {"hip_R.rx", "hip_R.ry", "hip_R.rz"})
    right_hip += std::abs(out[dof(name)]);
  EXPECT_DOUBLE_EQ(right_hip, 0.125);
}

// The refusal of the symmetric body with `edit` applied to its joint `joint`.
std::string RefusalAfterEditing(const std::string& joint,
                                const std::function<void(RawJoint*)>& edit) {
  RawSkeleton raw = SymmetricBody().raw();
  for (RawJoint& j : raw.joints) {
    if (j.name == joint) edit(&j);
  }
  absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(*BuildSkeleton(raw));
  EXPECT_FALSE(mirror.ok()) << "editing " << joint;
  return std::string(mirror.status().message());
}

TEST(PoseMirror, RefusesBodiesThatAreNotMirrorImages) {
  EXPECT_THAT(RefusalAfterEditing("rknee", [](RawJoint* j) { j->dofs.clear(); }),
              HasSubstr("joint 'lknee' and its partner 'rknee' have different numbers of "
                        "rotation DOFs"));
  EXPECT_THAT(RefusalAfterEditing("rshoulder",
                                  [](RawJoint* j) {
                                    j->pre_rotation = Eigen::Quaterniond(
                                        Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()));
                                  }),
              HasSubstr("the rest axes of joint 'lshoulder' are not the mirror image of "
                        "'rshoulder''s"));
  EXPECT_THAT(
      RefusalAfterEditing("rfoot", [](RawJoint* j) { j->rotation_order = EulerOrder::kZYX; }),
      HasSubstr("joint 'lfoot' and its partner 'rfoot' rotate in different orders"));
  EXPECT_THAT(RefusalAfterEditing("rshoulder", [](RawJoint* j) { j->parent = 0; }),
              HasSubstr("joint 'lshoulder' hangs from 'spine' but its partner 'rshoulder' "
                        "from 'root'"));
  absl::StatusOr<PoseMirror> unpaired = PoseMirror::Create(SymmetricBody({"a", ""}, {"b", ""}));
  ASSERT_FALSE(unpaired.ok());
  EXPECT_THAT(unpaired.status().message(), HasSubstr("has no left/right joint pairs"));
}

TEST(MirrorMotion, MirrorsEveryFrameAndNamesTheCopy) {
  Motion motion{"walk", SymmetricBody(), 40.0, {}};
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    const std::vector<double> pose = RandomPose(motion.skeleton, seed);
    motion.poses.insert(motion.poses.end(), pose.begin(), pose.end());
  }
  absl::StatusOr<Motion> mirrored = MirrorMotion(motion);
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  EXPECT_EQ(mirrored->name, "walk_mirror");
  EXPECT_EQ(mirrored->fps, 40.0);
  ASSERT_EQ(mirrored->num_frames(), 3);
  const PoseMirror mirror = *PoseMirror::Create(motion.skeleton);
  std::vector<double> expected(motion.num_dofs());
  for (int f = 0; f < 3; ++f) {
    mirror.Apply(motion.frame(f), expected);
    EXPECT_THAT(std::vector<double>(mirrored->frame(f).begin(), mirrored->frame(f).end()),
                ::testing::ContainerEq(expected));
  }
  Motion lopsided{"lopsided", *BuildSkeleton(SymmetricBody({"a", ""}, {"b", ""}).raw()), 40.0, {}};
  EXPECT_THAT(MirrorMotion(lopsided).status().message(),
              HasSubstr("motion 'lopsided': mirror: skeleton 'symmetric' has no left/right"));
}

// `skeleton` with its right side made the exact mirror image of its left (and the unpaired joints
// on the mirror plane), keeping topology, axes and DOFs: every right joint and end site is put
// where the reflection of its left partner sits at rest.
Skeleton Symmetrised(const Skeleton& skeleton, const PoseMirror& mirror) {
  const int lateral = static_cast<int>(mirror.lateral_axis());
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m(lateral, lateral) = -1.0;
  GlobalPose rest(skeleton);
  ForwardKinematics(skeleton, skeleton.RestPose(), &rest);
  std::vector<Eigen::Vector3d> target(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const int p = mirror.partner(j);
    target[j] = rest.joints[j].translation_m;
    if (p == j) {
      target[j][lateral] = 0.0;
    } else if (p < j) {
      target[j] = m * rest.joints[p].translation_m;
    }
  }
  RawSkeleton raw = skeleton.raw();
  for (int j = 1; j < skeleton.num_joints(); ++j) {
    const int parent = skeleton.parent(j);
    raw.joints[j].offset_m = rest.joints[parent].rotation.inverse() * (target[j] - target[parent]);
  }
  for (RawEndSite& site : raw.end_sites) {
    const int p = mirror.partner(site.parent);
    if (p >= site.parent) continue;
    const std::vector<std::string> names = MirrorNameCandidates(site.name);
    const RawEndSite& mate = skeleton.end_site(*skeleton.FindEndSite(names.front()));
    const Eigen::Vector3d where = m * (rest.joints[p] * mate.offset_m);
    site.offset_m = rest.joints[site.parent].rotation.inverse() * (where - target[site.parent]);
  }
  return *BuildSkeleton(raw);
}

// Every CMU subject mirrors (their left and right axes are mirror images), with the pairs and
// signs a mocap animator expects; on the subject's skeleton made symmetric, a real frame of
// theirs mirrors exactly onto the reflected body.
TEST(PoseMirrorData, MirrorsEveryCmuSubject) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  const std::filesystem::path subjects = std::filesystem::path(data) / "cmu" / "subjects";
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(subjects)) {
    const std::string id = entry.path().filename().string();
    absl::StatusOr<Skeleton> skeleton = ReadAsf((entry.path() / (id + ".asf")).string());
    ASSERT_TRUE(skeleton.ok()) << skeleton.status();
    absl::StatusOr<PoseMirror> mirror = PoseMirror::Create(*skeleton);
    ASSERT_TRUE(mirror.ok()) << id << ": " << mirror.status();
    EXPECT_EQ(mirror->num_pairs(), 12) << id;  // hipjoint … toes, clavicle … thumb
    EXPECT_EQ(mirror->lateral_axis(), Axis::kX) << id;
    EXPECT_EQ(skeleton->joint_name(mirror->partner(*skeleton->FindJoint("lfemur"))), "rfemur");
    EXPECT_EQ(mirror->partner(*skeleton->FindJoint("lowerback")),
              *skeleton->FindJoint("lowerback"));
    std::vector<double> pose(skeleton->num_dofs(), 0.0), out(skeleton->num_dofs());
    const std::vector<std::pair<std::string, double>> flips = {
        {"root.tx", -1},  {"root.ty", 1},    {"root.rx", 1},    {"root.ry", -1},
        {"lfemur.rx", 1}, {"lfemur.rz", -1}, {"lradius.rx", 1}, {"lhumerus.ry", -1}};
    for (const auto& [name, sign] : flips) {
      std::fill(pose.begin(), pose.end(), 0.0);
      pose[*skeleton->FindDof(name)] = 0.5;
      mirror->Apply(pose, out);
      const std::string mate = name[0] == 'l' ? "r" + name.substr(1) : name;
      EXPECT_DOUBLE_EQ(out[*skeleton->FindDof(mate)], 0.5 * sign) << id << " " << name;
    }
    const Skeleton symmetric = Symmetrised(*skeleton, *mirror);
    const PoseMirror symmetric_mirror = *PoseMirror::Create(symmetric);
    for (const auto& file : std::filesystem::directory_iterator(entry.path())) {
      if (file.path().extension() != ".gz") continue;
      absl::StatusOr<Motion> motion = ReadAmc(file.path().string(), *skeleton);
      ASSERT_TRUE(motion.ok()) << motion.status();
      const int frame = motion->num_frames() / 2;
      GlobalPose original(symmetric), reflected(symmetric);
      std::vector<double> mirrored(symmetric.num_dofs());
      symmetric_mirror.Apply(motion->frame(frame), mirrored);
      ASSERT_TRUE(ForwardKinematics(symmetric, motion->frame(frame), &original));
      ASSERT_TRUE(ForwardKinematics(symmetric, mirrored, &reflected));
      for (int j = 0; j < symmetric.num_joints(); ++j) {
        EXPECT_THAT(reflected.joints[symmetric_mirror.partner(j)].translation_m,
                    VectorNear(kReflectX * original.joints[j].translation_m, 1e-9))
            << id << " " << file.path().filename() << " joint " << symmetric.joint_name(j);
      }
      break;
    }
    ++checked;
  }
  EXPECT_EQ(checked, 21);
}

}  // namespace
}  // namespace posecast
