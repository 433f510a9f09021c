#include "posecast/core/compare.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/test_util.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using ::testing::DoubleNear;
using ::testing::Each;
using ::testing::ElementsAre;

// Status messages are absl::string_view (not std::string_view with Debian's abseil); the
// matchers below accept both.
auto AsString() {
  return [](absl::string_view v) { return std::string(v); };
}
auto HasSubstr(const std::string& s) {
  return ::testing::ResultOf(AsString(), ::testing::HasSubstr(s));
}

constexpr double kTol = 1e-9;

Motion RandomMotion(const Skeleton& skeleton, double fps, int frames, uint32_t seed) {
  Motion m;
  m.name = "m" + std::to_string(seed);
  m.skeleton = skeleton;
  m.fps = fps;
  for (int f = 0; f < frames; ++f) {
    const std::vector<double> pose = testing::RandomPose(skeleton, seed + f, 1.0);
    m.poses.insert(m.poses.end(), pose.begin(), pose.end());
  }
  return m;
}

Skeleton Renamed(const Skeleton& skeleton, const std::string& prefix) {
  RawSkeleton raw = skeleton.raw();
  for (RawJoint& j : raw.joints) j.name = prefix + j.name;
  for (RawEndSite& e : raw.end_sites) e.name = prefix + e.name;
  return *BuildSkeleton(raw);
}

TEST(CompareMotionsTest, RejectsEmptyMotions) {
  const Skeleton s = testing::RandomSkeleton(1, 6);
  Motion a = RandomMotion(s, 30, 3, 1);
  Motion empty = a;
  empty.name = "empty";
  empty.poses.clear();
  EXPECT_THAT(CompareMotions(a, empty).status().message(), HasSubstr("'empty' has no frames"));
  EXPECT_THAT(CompareMotions(empty, a).status().message(), HasSubstr("'empty' has no frames"));
}

TEST(CompareMotionsTest, RejectsMotionsWithoutACommonJoint) {
  const Skeleton s = testing::RandomSkeleton(1, 6);
  const Motion a = RandomMotion(s, 30, 3, 1);
  Motion b = RandomMotion(Renamed(s, "x_"), 30, 3, 1);
  b.name = "other";
  EXPECT_THAT(CompareMotions(a, b).status().message(),
              HasSubstr("compare 'm1' with 'other': the skeletons share no joint name"));
}

TEST(CompareMotionsTest, RejectsBadFrameRateWhenResampling) {
  const Skeleton s = testing::RandomSkeleton(1, 6);
  const Motion a = RandomMotion(s, 30, 3, 1);
  Motion b = RandomMotion(s, 0.0, 3, 1);
  EXPECT_THAT(CompareMotions(a, b).status().message(), HasSubstr("is not positive and finite"));
}

TEST(CompareMotionsTest, IdenticalMotionsHaveNoError) {
  const Skeleton s = testing::RandomSkeleton(5, 10);
  const Motion a = RandomMotion(s, 40, 12, 3);
  absl::StatusOr<MotionComparison> c = CompareMotions(a, a);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->frames_compared, 12);
  EXPECT_EQ(c->matched_points.size(), static_cast<size_t>(s.num_joints() + s.num_end_sites()));
  EXPECT_EQ(c->mean_position_mm, 0.0);
  EXPECT_EQ(c->max_position_mm, 0.0);
  EXPECT_EQ(c->mean_angle_deg, 0.0);
  int rotations = 0;
  for (const Dof& d : s.dofs()) rotations += IsRotation(d.type) ? 1 : 0;
  EXPECT_EQ(c->dof_errors.size(), static_cast<size_t>(rotations));
}

TEST(CompareMotionsTest, OneCentimetreShiftIsTenMillimetresEverywhere) {
  const Skeleton s = testing::RandomSkeleton(5, 10);
  const Motion a = RandomMotion(s, 40, 12, 3);
  Motion b = a;
  const int tx = *s.FindDof("root.tx");
  for (int f = 0; f < b.num_frames(); ++f) b.mutable_frame(f)[tx] += 0.01;
  absl::StatusOr<MotionComparison> c = CompareMotions(a, b);
  ASSERT_TRUE(c.ok());
  EXPECT_THAT(c->per_frame_position_mm, Each(DoubleNear(10.0, kTol)));
  EXPECT_NEAR(c->mean_position_mm, 10.0, kTol);
  EXPECT_NEAR(c->max_position_mm, 10.0, kTol);
  EXPECT_NEAR(c->mean_angle_deg, 0.0, kTol);  // translations are not angle errors
}

TEST(CompareMotionsTest, TwoDegreesOnOneDofShowsOnThatDofOnly) {
  const Skeleton s = testing::RandomSkeleton(5, 10);
  const Motion a = RandomMotion(s, 40, 12, 3);
  // The first non-root rotation DOF of a joint with children, so that positions move too.
  int target = -1;
  for (int d = 0; d < s.num_dofs(); ++d) {
    const int j = s.dofs()[d].joint;
    if (IsRotation(s.dofs()[d].type) && j != 0 && !s.children(j).empty()) {
      target = d;
      break;
    }
  }
  ASSERT_GE(target, 0);
  Motion b = a;
  for (int f = 0; f < b.num_frames(); ++f) b.mutable_frame(f)[target] += DegToRad(2.0);
  absl::StatusOr<MotionComparison> c = CompareMotions(a, b);
  ASSERT_TRUE(c.ok());
  for (const DofError& e : c->dof_errors) {
    if (e.name == s.dof_names()[target]) {
      EXPECT_NEAR(e.mean_abs_deg, 2.0, kTol);
      EXPECT_NEAR(e.max_abs_deg, 2.0, kTol);
    } else {
      EXPECT_NEAR(e.mean_abs_deg, 0.0, kTol) << e.name;
    }
  }
  EXPECT_NEAR(c->mean_angle_deg, 2.0 / c->dof_errors.size(), kTol);
  EXPECT_GT(c->mean_position_mm, 0.0);  // the joint's descendants or end sites moved
}

TEST(CompareMotionsTest, AngleErrorsAreWrapped) {
  const Skeleton s = testing::RandomSkeleton(5, 4);
  Motion a = RandomMotion(s, 40, 2, 3);
  const int rz = *s.FindDof("root.rz");
  Motion b = a;
  a.mutable_frame(0)[rz] = DegToRad(179.0);
  b.mutable_frame(0)[rz] = DegToRad(-179.0);
  a.mutable_frame(1)[rz] = DegToRad(10.0);
  b.mutable_frame(1)[rz] = DegToRad(10.0 + 360.0 - 4.0);
  absl::StatusOr<MotionComparison> c = CompareMotions(a, b);
  ASSERT_TRUE(c.ok());
  for (const DofError& e : c->dof_errors) {
    if (e.name != "root.rz") continue;
    EXPECT_NEAR(e.mean_abs_deg, 3.0, 1e-9);
    EXPECT_NEAR(e.max_abs_deg, 4.0, 1e-9);
  }
}

TEST(CompareMotionsTest, MatchesByNameAndSkipsWhatOnlyOneHas) {
  const Skeleton s = testing::RandomSkeleton(8, 7);
  RawSkeleton raw = s.raw();
  raw.joints[6].name = "only_in_b";
  raw.end_sites.pop_back();
  const Skeleton t = *BuildSkeleton(raw);
  Motion a = RandomMotion(s, 40, 5, 1);
  Motion b = a;
  b.skeleton = t;
  absl::StatusOr<MotionComparison> c = CompareMotions(a, b);
  ASSERT_TRUE(c.ok());
  std::vector<std::string> expected;
  for (int j = 0; j < 6; ++j) expected.push_back(s.joint_name(j));
  for (int e = 0; e + 1 < s.num_end_sites(); ++e) expected.push_back(s.end_site(e).name);
  EXPECT_EQ(c->matched_points, expected);
  for (const DofError& e : c->dof_errors) {
    EXPECT_EQ(e.name.rfind(s.joint_name(6) + ".", 0), std::string::npos) << e.name;
  }
  EXPECT_NEAR(c->mean_position_mm, 0.0, kTol);
}

TEST(CompareMotionsTest, OnlyCommonFramesAreCompared) {
  const Skeleton s = testing::RandomSkeleton(5, 5);
  const Motion a = RandomMotion(s, 40, 12, 3);
  Motion b = a;
  b.poses.resize(7 * s.num_dofs());
  absl::StatusOr<MotionComparison> c = CompareMotions(a, b);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->frames_compared, 7);
  EXPECT_EQ(c->per_frame_position_mm.size(), 7u);
  EXPECT_EQ(CompareMotions(b, a)->frames_compared, 7);
}

TEST(CompareMotionsTest, ResamplesTheSecondMotionToTheFirstsRate) {
  // A root moving at constant velocity, at 40 fps and at 120 fps: after decimation the same.
  RawSkeleton raw;
  raw.name = "mover";
  RawJoint root;
  root.name = "root";
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz}, {DofType::kRy}};
  RawJoint tip;
  tip.name = "tip";
  tip.parent = 0;
  tip.offset_m = {0, 0, 0.5};
  raw.joints = {root, tip};
  const Skeleton s = *BuildSkeleton(raw);
  auto make = [&](double fps, int frames, double shift_m) {
    Motion m;
    m.name = "mover";
    m.skeleton = s;
    m.fps = fps;
    for (int f = 0; f < frames; ++f) {
      const double t = f / fps;
      m.poses.insert(m.poses.end(), {0.3 * t + shift_m, 0.0, -0.2 * t, 0.5 * t});
    }
    return m;
  };
  absl::StatusOr<MotionComparison> c = CompareMotions(make(40, 41, 0), make(120, 121, 0.002));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->frames_compared, 41);
  EXPECT_THAT(c->per_frame_position_mm, Each(DoubleNear(2.0, 1e-9)));
  ASSERT_EQ(c->dof_errors.size(), 1u);
  EXPECT_EQ(c->dof_errors[0].name, "root.ry");
  EXPECT_NEAR(c->dof_errors[0].max_abs_deg, 0.0, 1e-9);
  EXPECT_THAT(c->matched_points, ElementsAre("root", "tip"));
  // 30 fps against 40: interpolation, still exact for constant velocity.
  c = CompareMotions(make(30, 31, 0), make(40, 41, 0));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->frames_compared, 31);
  EXPECT_NEAR(c->max_position_mm, 0.0, 1e-9);
}

}  // namespace
}  // namespace posecast
