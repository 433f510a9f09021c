#include "posecast/core/sensor_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"
#include "posecast/core/skeleton.h"

namespace posecast {
namespace {

using ::posecast::testing::QuaternionNear;
using ::posecast::testing::VectorNear;
using ::testing::HasSubstr;

constexpr double kFdStep = 1e-6;
// Central differences with h = 1e-6 on metre/radian scales: truncation ~1e-12, rounding ~1e-10.
constexpr double kFdTol = 1e-6;
constexpr double kExactTol = 1e-12;

Eigen::Quaterniond Exp(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle == 0.0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle));
}

Eigen::Quaterniond Rot(double angle_rad, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle_rad, axis.normalized()));
}

// A 31-joint, 62-DOF skeleton with the CMU ASF topology, joint names and DOF layout, with
// roughly human bone vectors and some non-trivial pre-rotations (as the ASF axis gives).
Skeleton CmuLikeSkeleton(const std::string& name = "cmu_like") {
  struct J {
    const char* name;
    const char* parent;
    Eigen::Vector3d offset;
    std::vector<DofType> dofs;
  };
  using enum DofType;
  const std::vector<DofType> xyz = {kRx, kRy, kRz};
  const std::vector<J> joints = {
      {"root", "", {0, 0, 0}, {kTx, kTy, kTz, kRx, kRy, kRz}},
      {"lhipjoint", "root", {0, 0, 0}, {}},
      {"lfemur", "lhipjoint", {0.09, -0.08, 0.03}, xyz},
      {"ltibia", "lfemur", {0.0, -0.42, 0.0}, {kRx}},
      {"lfoot", "ltibia", {0.0, -0.41, 0.0}, {kRx, kRz}},
      {"ltoes", "lfoot", {0.0, -0.03, 0.13}, {kRx}},
      {"rhipjoint", "root", {0, 0, 0}, {}},
      {"rfemur", "rhipjoint", {-0.09, -0.08, 0.03}, xyz},
      {"rtibia", "rfemur", {0.0, -0.42, 0.0}, {kRx}},
      {"rfoot", "rtibia", {0.0, -0.41, 0.0}, {kRx, kRz}},
      {"rtoes", "rfoot", {0.0, -0.03, 0.13}, {kRx}},
      {"lowerback", "root", {0, 0, 0}, xyz},
      {"upperback", "lowerback", {0.0, 0.11, -0.01}, xyz},
      {"thorax", "upperback", {0.0, 0.11, 0.0}, xyz},
      {"lowerneck", "thorax", {0.0, 0.12, 0.0}, xyz},
      {"upperneck", "lowerneck", {0.0, 0.08, 0.02}, xyz},
      {"head", "upperneck", {0.0, 0.08, 0.0}, xyz},
      {"lclavicle", "thorax", {0.0, 0.12, 0.0}, {kRy, kRz}},
      {"lhumerus", "lclavicle", {0.17, 0.03, 0.0}, xyz},
      {"lradius", "lhumerus", {0.28, 0.0, 0.0}, {kRx}},
      {"lwrist", "lradius", {0.2, 0.0, 0.0}, {kRy}},
      {"lhand", "lwrist", {0.01, 0.0, 0.0}, {kRx, kRz}},
      {"lfingers", "lhand", {0.08, 0.0, 0.01}, {kRx}},
      {"lthumb", "lhand", {0.08, 0.0, 0.01}, {kRx, kRz}},
      {"rclavicle", "thorax", {0.0, 0.12, 0.0}, {kRy, kRz}},
      {"rhumerus", "rclavicle", {-0.17, 0.03, 0.0}, xyz},
      {"rradius", "rhumerus", {-0.28, 0.0, 0.0}, {kRx}},
      {"rwrist", "rradius", {-0.2, 0.0, 0.0}, {kRy}},
      {"rhand", "rwrist", {-0.01, 0.0, 0.0}, {kRx, kRz}},
      {"rfingers", "rhand", {-0.08, 0.0, 0.01}, {kRx}},
      {"rthumb", "rhand", {-0.08, 0.0, 0.01}, {kRx, kRz}},
  };
  RawSkeleton raw;
  raw.name = name;
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> unit(-0.3, 0.3);
  for (const J& j : joints) {
    RawJoint joint;
    joint.name = j.name;
    for (int p = 0; p < static_cast<int>(raw.joints.size()); ++p) {
      if (raw.joints[p].name == j.parent) joint.parent = p;
    }
    joint.offset_m = j.offset;
    joint.pre_rotation = Eigen::Quaterniond(1.0, unit(rng), unit(rng), unit(rng)).normalized();
    joint.rotation_order = EulerOrder::kZYX;
    for (DofType t : j.dofs) joint.dofs.push_back({t});
    raw.joints.push_back(std::move(joint));
  }
  const auto joint_index = [&](const char* n) {
    for (int p = 0; p < static_cast<int>(raw.joints.size()); ++p) {
      if (raw.joints[p].name == n) return p;
    }
    return -1;
  };
  raw.end_sites = {
      {"head_end", joint_index("head"), {0.0, 0.17, 0.02}},
      {"ltoes_end", joint_index("ltoes"), {0.0, 0.0, 0.05}},
      {"rtoes_end", joint_index("rtoes"), {0.0, 0.0, 0.05}},
      {"lfingers_end", joint_index("lfingers"), {0.04, 0.0, 0.0}},
      {"lthumb_end", joint_index("lthumb"), {0.03, 0.0, 0.02}},
      {"rfingers_end", joint_index("rfingers"), {-0.04, 0.0, 0.0}},
      {"rthumb_end", joint_index("rthumb"), {-0.03, 0.0, 0.02}},
  };
  auto built = BuildSkeleton(std::move(raw));
  EXPECT_TRUE(built.ok()) << built.status();
  return *std::move(built);
}

std::array<SiteAttachment, kNumSensorSites> AttachAll(const std::string& joint) {
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (SiteAttachment& site : sites) site.joint_name = joint;
  return sites;
}

// Sites on assorted joints of any skeleton, with random offsets.
SensorLayout RandomLayout(const Skeleton& skeleton, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (int s = 0; s < kNumSensorSites; ++s) {
    sites[s].joint_name =
        skeleton.joint_name((s * 7 + 3 + static_cast<int>(seed)) % skeleton.num_joints());
    sites[s].offset.translation_m = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.2;
    sites[s].offset.rotation =
        Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
  }
  auto layout = SensorLayout::Create(skeleton, sites);
  EXPECT_TRUE(layout.ok()) << layout.status();
  return *std::move(layout);
}

// ---------------------------------------------------------------------------------------------
// Site names.

TEST(SensorSiteTest, NamesRoundTrip) {
  const std::vector<std::string> expected = {"head",       "torso",      "left_hand",
                                             "right_hand", "left_ankle", "right_ankle"};
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_EQ(SensorSiteName(kAllSensorSites[s]), expected[s]);
    EXPECT_EQ(ParseSensorSite(expected[s]), kAllSensorSites[s]);
  }
  EXPECT_EQ(ParseSensorSite("left hand"), std::nullopt);
  EXPECT_EQ(ParseSensorSite(""), std::nullopt);
  EXPECT_EQ(ParseSensorSite("hip"), std::nullopt);
}

// ---------------------------------------------------------------------------------------------
// Layout: invalid inputs first.

TEST(SensorLayoutTest, RejectsUnknownJoint) {
  const Skeleton skeleton = CmuLikeSkeleton("x");
  auto sites = AttachAll("head");
  sites[static_cast<int>(SensorSite::kLeftHand)].joint_name = "lhandx";
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(layout.status().message(),
            "sensor site 'left_hand': joint 'lhandx' is not in skeleton 'x'");
}

TEST(SensorLayoutTest, RejectsEmptyJointName) {
  const Skeleton skeleton = CmuLikeSkeleton("x");
  auto sites = AttachAll("head");
  sites[0].joint_name = "";
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().message(), "sensor site 'head': joint '' is not in skeleton 'x'");
}

TEST(SensorLayoutTest, RejectsNonFiniteOffsetTranslation) {
  const Skeleton skeleton = CmuLikeSkeleton();
  auto sites = AttachAll("head");
  sites[1].offset.translation_m.y() = std::nan("");
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().message(), "sensor site 'torso': offset is not finite");
}

TEST(SensorLayoutTest, RejectsNonFiniteOffsetRotation) {
  const Skeleton skeleton = CmuLikeSkeleton();
  auto sites = AttachAll("head");
  sites[5].offset.rotation.w() = std::numeric_limits<double>::infinity();
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().message(), "sensor site 'right_ankle': offset is not finite");
}

TEST(SensorLayoutTest, RejectsNonUnitOffsetRotation) {
  const Skeleton skeleton = CmuLikeSkeleton();
  auto sites = AttachAll("head");
  sites[3].offset.rotation = Eigen::Quaterniond(0.5, 0.0, 0.0, 0.0);
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_FALSE(layout.ok());
  EXPECT_THAT(layout.status().message(),
              HasSubstr("sensor site 'right_hand': offset rotation is not a unit quaternion"));
}

TEST(SensorLayoutTest, DefaultForRejectsMissingJoint) {
  RawSkeleton raw = CmuLikeSkeleton("noarms").raw();
  for (RawJoint& joint : raw.joints) {
    if (joint.name == "rhand") joint.name = "right_palm";
  }
  const Skeleton skeleton = *BuildSkeleton(raw);
  const auto layout = SensorLayout::DefaultFor(skeleton);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().message(),
            "sensor site 'right_hand': skeleton 'noarms' has no joint 'rhand' (the default layout "
            "needs CMU joint names)");
}

TEST(SensorLayoutTest, DefaultForRejectsBonelessJoint) {
  RawSkeleton raw = CmuLikeSkeleton("nohead").raw();
  std::erase_if(raw.end_sites, [](const RawEndSite& e) { return e.name == "head_end"; });
  const Skeleton skeleton = *BuildSkeleton(raw);
  const auto layout = SensorLayout::DefaultFor(skeleton);
  ASSERT_FALSE(layout.ok());
  EXPECT_EQ(layout.status().message(),
            "sensor site 'head': joint 'head' in skeleton 'nohead' has no child joint or end site "
            "giving its bone");
}

// Valid layouts.

TEST(SensorLayoutTest, CreateKeepsSitesAndJoints) {
  const Skeleton skeleton = CmuLikeSkeleton();
  auto sites = AttachAll("thorax");
  sites[2].joint_name = "lhand";
  sites[2].offset.translation_m = {0.1, 0.2, 0.3};
  sites[2].offset.rotation = Rot(0.4, {1, 2, 3});
  const auto layout = SensorLayout::Create(skeleton, sites);
  ASSERT_TRUE(layout.ok()) << layout.status();
  EXPECT_EQ(layout->joint(SensorSite::kLeftHand), *skeleton.FindJoint("lhand"));
  EXPECT_EQ(layout->joint(SensorSite::kHead), *skeleton.FindJoint("thorax"));
  EXPECT_EQ(layout->site(SensorSite::kLeftHand).joint_name, "lhand");
  EXPECT_THAT(layout->site(SensorSite::kLeftHand).offset.translation_m,
              VectorNear(Eigen::Vector3d(0.1, 0.2, 0.3), 0.0));
  EXPECT_THAT(layout->site(SensorSite::kLeftHand).offset.rotation,
              QuaternionNear(Rot(0.4, {1, 2, 3}), kExactTol));
  EXPECT_EQ(layout->num_joints(), skeleton.num_joints());
  EXPECT_EQ(layout->num_dofs(), skeleton.num_dofs());
}

TEST(SensorLayoutTest, DefaultForCmuLikeSkeleton) {
  const Skeleton skeleton = CmuLikeSkeleton();
  const auto layout = SensorLayout::DefaultFor(skeleton);
  ASSERT_TRUE(layout.ok()) << layout.status();
  const auto expect_site = [&](SensorSite site, const char* joint, const Eigen::Vector3d& at) {
    SCOPED_TRACE(SensorSiteName(site));
    EXPECT_EQ(layout->site(site).joint_name, joint);
    EXPECT_EQ(layout->joint(site), *skeleton.FindJoint(joint));
    EXPECT_THAT(layout->site(site).offset.translation_m, VectorNear(at, kExactTol));
    EXPECT_THAT(layout->site(site).offset.rotation,
                QuaternionNear(Eigen::Quaterniond::Identity(), kExactTol));
  };
  expect_site(SensorSite::kHead, "head", Eigen::Vector3d(0.0, 0.085, 0.01));   // ½ head_end
  expect_site(SensorSite::kTorso, "thorax", Eigen::Vector3d(0.0, 0.06, 0.0));  // ½ lowerneck
  expect_site(SensorSite::kLeftHand, "lhand", Eigen::Vector3d(0.04, 0.0, 0.005));
  expect_site(SensorSite::kRightHand, "rhand", Eigen::Vector3d(-0.04, 0.0, 0.005));
  expect_site(SensorSite::kLeftAnkle, "ltibia", Eigen::Vector3d(0.0, -0.41, 0.0));  // lfoot
  expect_site(SensorSite::kRightAnkle, "rtibia", Eigen::Vector3d(0.0, -0.41, 0.0));
}

TEST(SensorLayoutTest, DefaultForRealCmuSkeleton) {
  POSECAST_REQUIRE_SHARED_DATA(dir);
  const auto skeleton = ReadAsf(dir + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  const auto layout = SensorLayout::DefaultFor(*skeleton);
  ASSERT_TRUE(layout.ok()) << layout.status();
  GlobalPose rest(*skeleton);
  ASSERT_TRUE(ForwardKinematics(*skeleton, skeleton->RestPose(), &rest));
  SensorModelWorkspace workspace(*skeleton);
  SensorFrame frame;
  ASSERT_TRUE(PredictSites(*skeleton, *layout, skeleton->RestPose(), &workspace, &frame));
  const auto joint_at = [&](const char* name) {
    return rest.joints[*skeleton->FindJoint(name)].translation_m;
  };
  // The ankle sensors sit exactly at the ankle joints (lfoot/rfoot origins); the hand sensors
  // between the hand joint and its fingers; the head sensor above the neck.
  EXPECT_THAT(frame.sites[4].position_m, VectorNear(joint_at("lfoot"), 1e-9));
  EXPECT_THAT(frame.sites[5].position_m, VectorNear(joint_at("rfoot"), 1e-9));
  EXPECT_THAT(frame.sites[2].position_m,
              VectorNear(0.5 * (joint_at("lhand") + joint_at("lfingers")), 1e-9));
  EXPECT_THAT(frame.sites[3].position_m,
              VectorNear(0.5 * (joint_at("rhand") + joint_at("rfingers")), 1e-9));
  EXPECT_GT(frame.sites[0].position_m.y(), joint_at("head").y());
  EXPECT_GT(frame.sites[1].position_m.y(), joint_at("thorax").y());
  EXPECT_LT(frame.sites[1].position_m.y(), joint_at("lowerneck").y());
}

// ---------------------------------------------------------------------------------------------
// PredictSites: invalid calls first.

TEST(PredictSitesTest, RejectsMismatchedSizes) {
  const Skeleton skeleton = CmuLikeSkeleton();
  const Skeleton other = posecast::testing::RandomSkeleton(3, 8);
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  const SensorLayout other_layout = RandomLayout(other, 1);
  SensorModelWorkspace workspace(skeleton);
  SensorModelWorkspace other_workspace(other);
  SiteJacobians jacobians(skeleton.num_dofs());
  SiteJacobians other_jacobians(other.num_dofs());
  const std::vector<double> pose = skeleton.RestPose();
  std::vector<double> short_pose = pose;
  short_pose.pop_back();
  SensorFrame frame;

  EXPECT_TRUE(PredictSites(skeleton, layout, pose, &workspace, &frame));
  EXPECT_FALSE(PredictSites(skeleton, layout, short_pose, &workspace, &frame));
  EXPECT_FALSE(PredictSites(skeleton, other_layout, pose, &workspace, &frame));
  EXPECT_FALSE(PredictSites(skeleton, layout, pose, &other_workspace, &frame));
  EXPECT_FALSE(PredictSites(skeleton, layout, pose, nullptr, &frame));
  EXPECT_FALSE(PredictSites(skeleton, layout, pose, &workspace, nullptr));
  EXPECT_FALSE(PredictSites(skeleton, SensorLayout(), pose, &workspace, &frame));

  EXPECT_TRUE(PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, &jacobians));
  EXPECT_FALSE(
      PredictSitesWithJacobians(skeleton, layout, short_pose, &workspace, &frame, &jacobians));
  EXPECT_FALSE(
      PredictSitesWithJacobians(skeleton, other_layout, pose, &workspace, &frame, &jacobians));
  EXPECT_FALSE(
      PredictSitesWithJacobians(skeleton, layout, pose, &other_workspace, &frame, &jacobians));
  EXPECT_FALSE(
      PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, &other_jacobians));
  EXPECT_FALSE(PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, nullptr));
  SiteJacobians unsized;
  EXPECT_FALSE(PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, &unsized));
  SensorModelWorkspace fk_only;
  fk_only.global = GlobalPose(skeleton);  // no DOF axes
  EXPECT_TRUE(PredictSites(skeleton, layout, pose, &fk_only, &frame));
  EXPECT_FALSE(PredictSitesWithJacobians(skeleton, layout, pose, &fk_only, &frame, &jacobians));
}

// root: tx ty tz rz at the origin; "a": offset (1,0,0), pre-rotation 90° about x, DOF ry;
// "b": offset (0,2,0) in a, no DOFs.
Skeleton HandChain() {
  RawSkeleton raw;
  raw.name = "chain";
  RawJoint root;
  root.name = "root";
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz}, {DofType::kRz}};
  RawJoint a;
  a.name = "a";
  a.parent = 0;
  a.offset_m = {1, 0, 0};
  a.pre_rotation = Rot(kPi / 2, {1, 0, 0});
  a.dofs = {{DofType::kRy}};
  RawJoint b;
  b.name = "b";
  b.parent = 1;
  b.offset_m = {0, 2, 0};
  raw.joints = {root, a, b};
  return *BuildSkeleton(raw);
}

TEST(PredictSitesTest, HandComputedChain) {
  const Skeleton skeleton = HandChain();
  std::array<SiteAttachment, kNumSensorSites> sites = AttachAll("a");
  sites[0].joint_name = "b";
  sites[0].offset.translation_m = {1, 0, 0};
  sites[1].joint_name = "root";
  sites[1].offset.translation_m = {0, 0, 1};
  sites[1].offset.rotation = Rot(kPi / 2, {1, 0, 0});
  const SensorLayout layout = *SensorLayout::Create(skeleton, sites);
  // Pose: root at (1,2,3) turned 90° about z; a's ry = 90°.
  const std::vector<double> pose = {1, 2, 3, kPi / 2, kPi / 2};
  SensorModelWorkspace workspace(skeleton);
  SensorFrame frame;
  frame.sites[3].position_valid = false;
  ASSERT_TRUE(PredictSites(skeleton, layout, pose, &workspace, &frame));

  // a's origin: Rz90·(1,0,0) + (1,2,3) = (1,3,3); b: + Rz90·Rx90·Ry90·(0,2,0) = (1,3,5);
  // head site: + R_b·(1,0,0) = (−1,0,0) → (0,3,5).
  Eigen::Matrix3d r_b;
  r_b.col(0) = Eigen::Vector3d(-1, 0, 0);
  r_b.col(1) = Eigen::Vector3d(0, 0, 1);
  r_b.col(2) = Eigen::Vector3d(0, 1, 0);
  EXPECT_THAT(frame.sites[0].position_m, VectorNear(Eigen::Vector3d(0, 3, 5), kExactTol));
  EXPECT_THAT(frame.sites[0].orientation, QuaternionNear(Eigen::Quaterniond(r_b), kExactTol));
  // Torso on the root at (0,0,1) turned 90° about x: (1,2,4), R = Rz90·Rx90.
  Eigen::Matrix3d r_torso;
  r_torso.col(0) = Eigen::Vector3d(0, 1, 0);
  r_torso.col(1) = Eigen::Vector3d(0, 0, 1);
  r_torso.col(2) = Eigen::Vector3d(1, 0, 0);
  EXPECT_THAT(frame.sites[1].position_m, VectorNear(Eigen::Vector3d(1, 2, 4), kExactTol));
  EXPECT_THAT(frame.sites[1].orientation, QuaternionNear(Eigen::Quaterniond(r_torso), kExactTol));
  for (int s = 2; s < kNumSensorSites; ++s) {
    EXPECT_THAT(frame.sites[s].position_m, VectorNear(Eigen::Vector3d(1, 3, 3), kExactTol));
    EXPECT_TRUE(frame.sites[s].position_valid);
    EXPECT_TRUE(frame.sites[s].orientation_valid);
  }

  SiteJacobians jacobians(skeleton.num_dofs());
  SensorFrame with_jacobians;
  ASSERT_TRUE(
      PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &with_jacobians, &jacobians));
  EXPECT_THAT(with_jacobians.sites[0].position_m, VectorNear(Eigen::Vector3d(0, 3, 5), kExactTol));
  const auto& jp = jacobians.position[0];
  const auto& ja = jacobians.angular[0];
  // Translations move the site along world axes and do not turn it.
  for (int d = 0; d < 3; ++d) {
    EXPECT_THAT(Eigen::Vector3d(jp.col(d)), VectorNear(Eigen::Vector3d::Unit(d), kExactTol));
    EXPECT_THAT(Eigen::Vector3d(ja.col(d)), VectorNear(Eigen::Vector3d::Zero(), 0.0));
  }
  // root.rz: z × ((0,3,5) − (1,2,3)) = (−1,−1,0).
  EXPECT_THAT(Eigen::Vector3d(jp.col(3)), VectorNear(Eigen::Vector3d(-1, -1, 0), kExactTol));
  EXPECT_THAT(Eigen::Vector3d(ja.col(3)), VectorNear(Eigen::Vector3d(0, 0, 1), kExactTol));
  // a.ry: axis Rz90·Rx90·y = z about (1,3,3): z × (−1,0,2) = (0,−1,0).
  EXPECT_THAT(Eigen::Vector3d(jp.col(4)), VectorNear(Eigen::Vector3d(0, -1, 0), kExactTol));
  EXPECT_THAT(Eigen::Vector3d(ja.col(4)), VectorNear(Eigen::Vector3d(0, 0, 1), kExactTol));
  // The torso site is on the root: a.ry does not move it.
  EXPECT_THAT(Eigen::Vector3d(jacobians.position[1].col(4)),
              VectorNear(Eigen::Vector3d::Zero(), 0.0));
  EXPECT_THAT(Eigen::Vector3d(jacobians.angular[1].col(4)),
              VectorNear(Eigen::Vector3d::Zero(), 0.0));
}

// Jacobians against central finite differences. Angular: ω_world ≈ R(x)·Log(q(x)⁻¹q(x+h))/h.
void ExpectJacobiansMatchFiniteDifferences(const Skeleton& skeleton, const SensorLayout& layout,
                                           std::vector<double> pose) {
  SensorModelWorkspace workspace(skeleton);
  SiteJacobians jacobians(skeleton.num_dofs());
  SensorFrame center;
  ASSERT_TRUE(PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &center, &jacobians));

  // The Jacobian path's FK agrees with PredictSites and ForwardKinematics.
  SensorFrame plain;
  SensorModelWorkspace plain_workspace(skeleton);
  ASSERT_TRUE(PredictSites(skeleton, layout, pose, &plain_workspace, &plain));
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_THAT(center.sites[s].position_m, VectorNear(plain.sites[s].position_m, kExactTol));
    EXPECT_THAT(center.sites[s].orientation, QuaternionNear(plain.sites[s].orientation, 1e-14));
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    EXPECT_THAT(workspace.global.joints[j].translation_m,
                VectorNear(plain_workspace.global.joints[j].translation_m, kExactTol));
  }

  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    SensorFrame plus, minus;
    const double x = pose[d];
    pose[d] = x + kFdStep;
    ASSERT_TRUE(PredictSites(skeleton, layout, pose, &plain_workspace, &plus));
    pose[d] = x - kFdStep;
    ASSERT_TRUE(PredictSites(skeleton, layout, pose, &plain_workspace, &minus));
    pose[d] = x;
    for (int s = 0; s < kNumSensorSites; ++s) {
      SCOPED_TRACE(::testing::Message() << "site " << SensorSiteName(kAllSensorSites[s]) << ", DOF "
                                        << skeleton.dof_names()[d]);
      const Eigen::Vector3d fd_position =
          (plus.sites[s].position_m - minus.sites[s].position_m) / (2 * kFdStep);
      const Eigen::Quaterniond& q = center.sites[s].orientation;
      const Eigen::Vector3d fd_angular = q * ((OrientationResidual(q, plus.sites[s].orientation) -
                                               OrientationResidual(q, minus.sites[s].orientation)) /
                                              (2 * kFdStep));
      EXPECT_THAT(Eigen::Vector3d(jacobians.position[s].col(d)), VectorNear(fd_position, kFdTol));
      EXPECT_THAT(Eigen::Vector3d(jacobians.angular[s].col(d)), VectorNear(fd_angular, kFdTol));
    }
  }
}

TEST(SensorJacobianTest, MatchesFiniteDifferencesOnRandomSkeletons) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    const Skeleton skeleton = posecast::testing::RandomSkeleton(seed, 4 + seed % 12);
    const SensorLayout layout = RandomLayout(skeleton, seed);
    ExpectJacobiansMatchFiniteDifferences(skeleton, layout,
                                          posecast::testing::RandomPose(skeleton, seed + 100));
  }
}

TEST(SensorJacobianTest, MatchesFiniteDifferencesOnCmuLikeSkeleton) {
  const Skeleton skeleton = CmuLikeSkeleton();
  ASSERT_EQ(skeleton.num_dofs(), 62);
  ASSERT_EQ(skeleton.num_joints(), 31);
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    ExpectJacobiansMatchFiniteDifferences(skeleton, layout,
                                          posecast::testing::RandomPose(skeleton, seed, 1.0));
  }
  // At rest many DOF axes are parallel; the Jacobian must still match.
  ExpectJacobiansMatchFiniteDifferences(skeleton, layout, skeleton.RestPose());
}

TEST(SensorJacobianTest, MatchesFiniteDifferencesOnRealCmuSkeleton) {
  POSECAST_REQUIRE_SHARED_DATA(dir);
  const auto skeleton = ReadAsf(dir + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  ASSERT_EQ(skeleton->num_dofs(), 62);
  const SensorLayout layout = *SensorLayout::DefaultFor(*skeleton);
  ExpectJacobiansMatchFiniteDifferences(*skeleton, layout,
                                        posecast::testing::RandomPose(*skeleton, 9, 0.8));
}

TEST(SensorJacobianTest, ColumnsOfNonAncestorsAreZero) {
  const Skeleton skeleton = CmuLikeSkeleton();
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  SensorModelWorkspace workspace(skeleton);
  SiteJacobians jacobians(skeleton.num_dofs());
  // Dirty the output: every column must be rewritten.
  for (int s = 0; s < kNumSensorSites; ++s) {
    jacobians.position[s].setConstant(7.0);
    jacobians.angular[s].setConstant(7.0);
  }
  SensorFrame frame;
  ASSERT_TRUE(PredictSitesWithJacobians(skeleton, layout,
                                        posecast::testing::RandomPose(skeleton, 5, 1.0), &workspace,
                                        &frame, &jacobians));
  const int left_hand = static_cast<int>(SensorSite::kLeftHand);
  for (const char* name : {"rfemur.rx", "rhumerus.rz", "head.ry", "lfingers.rx", "ltibia.rx"}) {
    const int d = *skeleton.FindDof(name);
    EXPECT_EQ(jacobians.position[left_hand].col(d).norm(), 0.0) << name;
    EXPECT_EQ(jacobians.angular[left_hand].col(d).norm(), 0.0) << name;
  }
  for (const char* name : {"root.tx", "root.rx", "lowerback.rz", "lclavicle.ry", "lhand.rz"}) {
    EXPECT_GT(jacobians.position[left_hand].col(*skeleton.FindDof(name)).norm(), 0.0) << name;
  }
}

TEST(SensorModelTest, NoAllocationOnHotPath) {
  const Skeleton skeleton = CmuLikeSkeleton();
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  SensorModelWorkspace workspace(skeleton);
  SiteJacobians jacobians(skeleton.num_dofs());
  SensorFrame frame;
  std::vector<double> pose = posecast::testing::RandomPose(skeleton, 2, 1.0);
  posecast::testing::AllocationScope scope;
  for (int i = 0; i < 10; ++i) {
    pose[5] += 0.01;
    ASSERT_TRUE(PredictSites(skeleton, layout, pose, &workspace, &frame));
    ASSERT_TRUE(PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, &jacobians));
    (void)OrientationResidual(frame.sites[0].orientation, frame.sites[1].orientation);
  }
  EXPECT_EQ(scope.allocations(), 0u);
}

// ---------------------------------------------------------------------------------------------
// OrientationResidual.

TEST(OrientationResidualTest, ZeroForEqualRotations) {
  const Eigen::Quaterniond q = Rot(1.2, {0.3, -1, 2});
  EXPECT_THAT(OrientationResidual(q, q), VectorNear(Eigen::Vector3d::Zero(), 1e-15));
  EXPECT_EQ(OrientationResidual(Eigen::Quaterniond::Identity(), Eigen::Quaterniond::Identity()),
            Eigen::Vector3d::Zero());
}

TEST(OrientationResidualTest, RecoversRotationVectorInMeasuredFrame) {
  const Eigen::Quaterniond measured = Rot(0.7, {1, 1, 0});
  for (const Eigen::Vector3d& v : {Eigen::Vector3d(0.3, -0.2, 0.5), Eigen::Vector3d(1e-5, 0, -2e-5),
                                   Eigen::Vector3d(-2.0, 1.0, 1.5)}) {
    EXPECT_THAT(OrientationResidual(measured, measured * Exp(v)), VectorNear(v, 1e-12));
  }
}

TEST(OrientationResidualTest, TinyAnglesKeepRelativePrecision) {
  const Eigen::Quaterniond measured = Rot(0.1, {0, 0, 1});
  const Eigen::Vector3d v(1e-10, -3e-10, 2e-10);
  const Eigen::Vector3d r = OrientationResidual(measured, measured * Exp(v));
  EXPECT_LT((r - v).norm() / v.norm(), 1e-5);
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  const Eigen::Vector3d w(1e-12, 0, 0);
  EXPECT_THAT(OrientationResidual(id, Exp(w)), VectorNear(w, 1e-20));
}

TEST(OrientationResidualTest, FrameConvention) {
  // measured⁻¹·predicted: a perturbation applied on the body side appears as is, one applied on
  // the world side is seen through the measured rotation.
  const Eigen::Quaterniond rz90 = Rot(kPi / 2, {0, 0, 1});
  const Eigen::Quaterniond rx = Rot(0.1, {1, 0, 0});
  EXPECT_THAT(OrientationResidual(rz90, rz90 * rx), VectorNear(Eigen::Vector3d(0.1, 0, 0), 1e-12));
  EXPECT_THAT(OrientationResidual(rz90, rx * rz90), VectorNear(Eigen::Vector3d(0, -0.1, 0), 1e-12));
}

TEST(OrientationResidualTest, NearAndAtPi) {
  const Eigen::Quaterniond measured = Rot(-0.4, {2, 0, 1});
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  for (double eps : {1e-3, 1e-7, 1e-10}) {
    const Eigen::Vector3d v = (kPi - eps) * axis;
    EXPECT_THAT(OrientationResidual(measured, measured * Exp(v)), VectorNear(v, 1e-9))
        << "eps " << eps;
  }
  const Eigen::Vector3d at_pi = OrientationResidual(measured, measured * Exp(kPi * axis));
  EXPECT_NEAR(at_pi.norm(), kPi, 1e-9);
  EXPECT_NEAR(std::abs(at_pi.normalized().dot(axis)), 1.0, 1e-9);
  // Past π the shorter way round is the other direction.
  EXPECT_THAT(OrientationResidual(measured, measured * Exp((kPi + 0.1) * axis)),
              VectorNear(-(kPi - 0.1) * axis, 1e-9));
}

TEST(OrientationResidualTest, SignOfQuaternionDoesNotMatter) {
  const Eigen::Quaterniond measured = Rot(2.5, {0, 1, 1});
  const Eigen::Vector3d v(0.2, 0.1, -0.3);
  const Eigen::Quaterniond predicted = measured * Exp(v);
  Eigen::Quaterniond flipped = predicted;
  flipped.coeffs() = -flipped.coeffs();
  Eigen::Quaterniond measured_flipped = measured;
  measured_flipped.coeffs() = -measured_flipped.coeffs();
  EXPECT_THAT(OrientationResidual(measured, flipped), VectorNear(v, 1e-12));
  EXPECT_THAT(OrientationResidual(measured_flipped, predicted), VectorNear(v, 1e-12));
  EXPECT_THAT(OrientationResidual(measured_flipped, flipped), VectorNear(v, 1e-12));
}

TEST(OrientationResidualTest, NormIsGeodesicAngle) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Quaterniond a =
        Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
    const Eigen::Quaterniond b =
        Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
    const Eigen::Vector3d r = OrientationResidual(a, b);
    EXPECT_NEAR(r.norm(), GeodesicAngle(a, b), 1e-9);
    EXPECT_LE(r.norm(), kPi + 1e-12);
    EXPECT_THAT(a * Exp(r), QuaternionNear(b, 1e-12));
  }
}

}  // namespace
}  // namespace posecast
