#include "posecast/core/procedural.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using ::testing::HasSubstr;

// Generation is deterministic but not cheap; the tests share one small set.
ProceduralOptions SmallOptions() {
  ProceduralOptions options;
  options.seconds_per_sequence = 6.0;
  options.variations_per_behaviour = 3;
  return options;
}

const std::vector<LabelledMotion>& SmallMotions() {
  static const auto* const kMotions =
      new std::vector<LabelledMotion>(GenerateDefaultMotions(SmallOptions()));
  return *kMotions;
}

std::vector<const LabelledMotion*> WithLabel(const std::string& label) {
  std::vector<const LabelledMotion*> out;
  for (const LabelledMotion& m : SmallMotions()) {
    if (m.label == label) out.push_back(&m);
  }
  return out;
}

constexpr double kLimitSlackRad = 1e-9;

// ---- invalid options first -------------------------------------------------------------------

TEST(DefaultDatabaseBuilderTest, RejectsNonPositiveFps) {
  ProceduralOptions options;
  options.fps = 0.0;
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  ASSERT_FALSE(builder.ok());
  EXPECT_THAT(builder.status().message(), HasSubstr("fps must be positive"));
  options.fps = std::nan("");
  EXPECT_FALSE(DefaultDatabaseBuilder(options).ok());
  EXPECT_TRUE(GenerateDefaultMotions(options).empty());
}

TEST(DefaultDatabaseBuilderTest, RejectsNonPositiveDuration) {
  ProceduralOptions options;
  options.seconds_per_sequence = -1.0;
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  ASSERT_FALSE(builder.ok());
  EXPECT_THAT(builder.status().message(), HasSubstr("seconds per sequence must be positive"));
}

TEST(DefaultDatabaseBuilderTest, RejectsZeroVariations) {
  ProceduralOptions options;
  options.variations_per_behaviour = 0;
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  ASSERT_FALSE(builder.ok());
  EXPECT_THAT(builder.status().message(), HasSubstr("variations per behaviour"));
  EXPECT_TRUE(GenerateDefaultMotions(options).empty());
}

TEST(GenerateDefaultMotionTest, OneBehaviourEqualsItsFirstVariationInTheFullSet) {
  const std::vector<std::string> labels = DefaultBehaviourLabels();
  ASSERT_EQ(labels.size(), 5u);
  for (const std::string& label : labels) {
    SCOPED_TRACE(label);
    const std::vector<const LabelledMotion*> all = WithLabel(label);
    ASSERT_FALSE(all.empty());
    const std::optional<Motion> one = GenerateDefaultMotion(label, SmallOptions());
    ASSERT_TRUE(one.has_value());
    EXPECT_EQ(one->poses, all.front()->motion.poses);
    EXPECT_EQ(one->fps, all.front()->motion.fps);
  }
  EXPECT_FALSE(GenerateDefaultMotion("dance").has_value());
  ProceduralOptions bad;
  bad.fps = 0.0;
  EXPECT_FALSE(GenerateDefaultMotion("walk", bad).has_value());
}

// ---- the skeleton ----------------------------------------------------------------------------

TEST(MakeDefaultSkeletonTest, HasCmuTopologyAndDofs) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  EXPECT_EQ(skeleton.name(), "posecast-default-adult");
  EXPECT_EQ(skeleton.num_joints(), 31);
  EXPECT_EQ(skeleton.num_dofs(), 62);
  EXPECT_EQ(skeleton.joint_name(0), "root");
  const std::vector<std::string> expected_first = {"root.tx", "root.ty", "root.tz",
                                                   "root.rx", "root.ry", "root.rz"};
  EXPECT_EQ(
      std::vector<std::string>(skeleton.dof_names().begin(), skeleton.dof_names().begin() + 6),
      expected_first);
  const std::map<std::string, std::string> dofs_per_bone = {
      {"lfemur", "rx ry rz"}, {"ltibia", "rx"},          {"lfoot", "rx rz"},
      {"ltoes", "rx"},        {"lowerback", "rx ry rz"}, {"head", "rx ry rz"},
      {"lclavicle", "ry rz"}, {"lhumerus", "rx ry rz"},  {"lradius", "rx"},
      {"lwrist", "ry"},       {"lhand", "rx rz"},        {"lfingers", "rx"},
      {"lthumb", "rx rz"},    {"rthumb", "rx rz"},       {"lhipjoint", ""}};
  for (const auto& [bone, dofs] : dofs_per_bone) {
    const std::optional<int> j = skeleton.FindJoint(bone);
    ASSERT_TRUE(j.has_value()) << bone;
    std::string names;
    for (int d = 0; d < skeleton.dof_count(*j); ++d) {
      if (!names.empty()) names += " ";
      names += DofTypeName(skeleton.joint(*j).dofs[d].type);
    }
    EXPECT_EQ(names, dofs) << bone;
  }
  EXPECT_EQ(skeleton.joint_name(skeleton.parent(*skeleton.FindJoint("lthumb"))), "lwrist");
  EXPECT_EQ(skeleton.joint_name(skeleton.parent(*skeleton.FindJoint("rclavicle"))), "thorax");
}

TEST(MakeDefaultSkeletonTest, LooksLikeAStandingAdult) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  EXPECT_DOUBLE_EQ(skeleton.units().length_to_m, 1.0);
  GlobalPose pose(skeleton);
  ASSERT_TRUE(ForwardKinematics(skeleton, skeleton.RestPose(), &pose));
  const double head_top = pose.end_sites_m[*skeleton.FindEndSite("head_end")].y();
  const double toe = pose.end_sites_m[*skeleton.FindEndSite("ltoes_end")].y();
  // The CMU rest pose splays the legs by 20°, which costs about 5 cm of height.
  EXPECT_GT(head_top - toe, 1.5);
  EXPECT_LT(head_top - toe, 1.8);
  const double span = pose.end_sites_m[*skeleton.FindEndSite("lfingers_end")].x() -
                      pose.end_sites_m[*skeleton.FindEndSite("rfingers_end")].x();
  EXPECT_GT(span, 1.5);
  EXPECT_LT(span, 1.9);
  // Faces +Z, left is +X.
  EXPECT_GT(pose.end_sites_m[*skeleton.FindEndSite("ltoes_end")].z(), 0.1);
  EXPECT_GT(pose.joints[*skeleton.FindJoint("lfemur")].translation_m.x(), 0.0);
}

TEST(MakeDefaultSkeletonTest, WritesBackAsAsf) {
  const Skeleton skeleton = MakeDefaultSkeleton();
  absl::StatusOr<std::string> asf = WriteAsf(skeleton);
  ASSERT_TRUE(asf.ok()) << asf.status();
  absl::StatusOr<Skeleton> again = ParseAsf(*asf, "default.asf");
  ASSERT_TRUE(again.ok()) << again.status();
  std::string difference;
  EXPECT_TRUE(skeleton.SameTopology(*again, &difference)) << difference;
}

TEST(MakeDefaultSkeletonTest, MatchesRealCmuSkeletonLayout) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  const std::string path = data + "/cmu/subjects/02/02.asf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " not found";
  absl::StatusOr<Skeleton> cmu = ReadAsf(path);
  ASSERT_TRUE(cmu.ok()) << cmu.status();
  const Skeleton skeleton = MakeDefaultSkeleton();
  EXPECT_EQ(skeleton.dof_names(), cmu->dof_names());
  std::string difference;
  EXPECT_TRUE(skeleton.SameTopology(*cmu, &difference)) << difference;
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    EXPECT_EQ(skeleton.dofs()[d].type, cmu->dofs()[d].type) << skeleton.dof_names()[d];
    for (auto [ours, theirs] :
         {std::pair{skeleton.dofs()[d].limit_min, cmu->dofs()[d].limit_min},
          std::pair{skeleton.dofs()[d].limit_max, cmu->dofs()[d].limit_max}}) {
      if (std::isinf(theirs)) {
        EXPECT_EQ(ours, theirs) << skeleton.dof_names()[d];
      } else {
        EXPECT_NEAR(ours, theirs, 1e-9) << skeleton.dof_names()[d];
      }
    }
  }
}

// ---- the motions -----------------------------------------------------------------------------

TEST(GenerateDefaultMotionsTest, IsBitIdenticalAcrossRuns) {
  const std::vector<LabelledMotion> again = GenerateDefaultMotions(SmallOptions());
  const std::vector<LabelledMotion>& first = SmallMotions();
  ASSERT_EQ(again.size(), first.size());
  for (size_t i = 0; i < first.size(); ++i) {
    EXPECT_EQ(again[i].motion.name, first[i].motion.name);
    EXPECT_EQ(again[i].label, first[i].label);
    ASSERT_EQ(again[i].motion.poses.size(), first[i].motion.poses.size());
    EXPECT_EQ(std::memcmp(again[i].motion.poses.data(), first[i].motion.poses.data(),
                          first[i].motion.poses.size() * sizeof(double)),
              0)
        << first[i].motion.name;
  }
}

TEST(GenerateDefaultMotionsTest, SeedChangesTheMotions) {
  ProceduralOptions options = SmallOptions();
  options.seed = 2;
  const std::vector<LabelledMotion> other = GenerateDefaultMotions(options);
  ASSERT_EQ(other.size(), SmallMotions().size());
  EXPECT_NE(other[0].motion.poses, SmallMotions()[0].motion.poses);
}

TEST(GenerateDefaultMotionsTest, HasEveryLabelNamesAndLengths) {
  const ProceduralOptions options = SmallOptions();
  ASSERT_EQ(SmallMotions().size(), 5u * options.variations_per_behaviour);
  std::set<std::string> names;
  for (const std::string label : {"walk", "run", "boxing", "golf", "basketball"}) {
    EXPECT_EQ(WithLabel(label).size(), 3u) << label;
  }
  for (const LabelledMotion& m : SmallMotions()) {
    EXPECT_EQ(m.motion.num_dofs(), 62);
    EXPECT_EQ(m.motion.fps, options.fps);
    EXPECT_EQ(m.motion.num_frames(), 240);
    EXPECT_EQ(m.motion.skeleton.name(), "posecast-default-adult");
    names.insert(m.motion.name);
  }
  EXPECT_EQ(names.size(), SmallMotions().size());
  EXPECT_TRUE(names.count("synthetic_walk_03"));
  EXPECT_TRUE(names.count("synthetic_basketball_01"));
}

TEST(GenerateDefaultMotionsTest, EveryValueIsFiniteAndWithinLimits) {
  int at_limit = 0;  // values the generator had to clamp: its curves should not need that
  for (const LabelledMotion& m : SmallMotions()) {
    const auto dofs = m.motion.skeleton.dofs();
    for (int f = 0; f < m.motion.num_frames(); ++f) {
      const auto pose = m.motion.frame(f);
      for (int d = 0; d < m.motion.num_dofs(); ++d) {
        ASSERT_TRUE(std::isfinite(pose[d])) << m.motion.name << " frame " << f;
        ASSERT_GE(pose[d], dofs[d].limit_min - kLimitSlackRad)
            << m.motion.name << " frame " << f << " " << m.motion.skeleton.dof_names()[d];
        ASSERT_LE(pose[d], dofs[d].limit_max + kLimitSlackRad)
            << m.motion.name << " frame " << f << " " << m.motion.skeleton.dof_names()[d];
        if (pose[d] == dofs[d].limit_min || pose[d] == dofs[d].limit_max) {
          ++at_limit;
          ADD_FAILURE() << m.motion.name << " frame " << f << " "
                        << m.motion.skeleton.dof_names()[d] << " sits at its limit";
          if (at_limit > 5) return;
        }
      }
    }
  }
}

// The joint DOFs (everything but the root's horizontal position and heading) of two frames.
double JointDistanceRad(const Motion& m, int f0, int f1) {
  double sum = 0.0;
  int n = 0;
  for (int d = 6; d < m.num_dofs(); ++d) {
    sum += std::abs(AngleDifference(m.frame(f0)[d], m.frame(f1)[d]));
    ++n;
  }
  return sum / n;
}

TEST(GenerateDefaultMotionsTest, WalkIsPeriodic) {
  for (const LabelledMotion* m : WithLabel("walk")) {
    const Motion& motion = m->motion;
    // The lag (0.6–1.6 s, one gait cycle) at which the pose repeats best must repeat it
    // closely, while half of it must not (a pose that never changes would pass the first test).
    int best_lag = 0;
    double best = 1e9;
    for (int lag = static_cast<int>(0.6 * motion.fps); lag <= static_cast<int>(1.6 * motion.fps);
         ++lag) {
      double total = 0.0;
      for (int f = 0; f + lag < motion.num_frames(); f += 5)
        total += JointDistanceRad(motion, f, f + lag);
      if (total < best) {
        best = total;
        best_lag = lag;
      }
    }
    ASSERT_GT(best_lag, 0);
    double at_period = 0.0, at_half = 0.0;
    int count = 0;
    for (int f = 0; f + best_lag < motion.num_frames(); f += 3, ++count) {
      at_period += JointDistanceRad(motion, f, f + best_lag);
      at_half += JointDistanceRad(motion, f, f + best_lag / 2);
    }
    EXPECT_LT(RadToDeg(at_period / count), 0.5) << motion.name;
    EXPECT_GT(RadToDeg(at_half / count), 2.0) << motion.name;
    const int ty = *motion.skeleton.FindDof("root.ty");
    EXPECT_NEAR(motion.frame(0)[ty], motion.frame(best_lag)[ty], 0.01) << motion.name;
  }
}

TEST(GenerateDefaultMotionsTest, FeetStayOnOrAboveTheFloor) {
  for (const LabelledMotion& m : SmallMotions()) {
    const Skeleton& skeleton = m.motion.skeleton;
    GlobalPose pose(skeleton);
    const std::vector<int> feet = {*skeleton.FindJoint("lfoot"), *skeleton.FindJoint("rfoot"),
                                   *skeleton.FindJoint("ltoes"), *skeleton.FindJoint("rtoes")};
    double lowest = 1e9;
    for (int f = 0; f < m.motion.num_frames(); ++f) {
      ASSERT_TRUE(ForwardKinematics(skeleton, m.motion.frame(f), &pose));
      double frame_lowest = 1e9;
      for (int j : feet) frame_lowest = std::min(frame_lowest, pose.joints[j].translation_m.y());
      for (const char* end : {"ltoes_end", "rtoes_end"}) {
        frame_lowest = std::min(frame_lowest, pose.end_sites_m[*skeleton.FindEndSite(end)].y());
      }
      EXPECT_GE(frame_lowest, -0.02) << m.motion.name << " frame " << f;
      lowest = std::min(lowest, frame_lowest);
      // Something touches (or nearly touches) the floor: no floating.
      if (m.label != "run") {
        EXPECT_LT(frame_lowest, 0.02) << m.motion.name << " frame " << f;
      }
    }
    EXPECT_LT(lowest, 0.01) << m.motion.name;
  }
}

TEST(GenerateDefaultMotionsTest, LocomotionMovesAlongDifferentHeadings) {
  std::vector<Eigen::Vector2d> directions;
  for (const LabelledMotion* m : WithLabel("walk")) {
    const Motion& motion = m->motion;
    const int tx = *motion.skeleton.FindDof("root.tx");
    const int tz = *motion.skeleton.FindDof("root.tz");
    const int last = motion.num_frames() - 1;
    const Eigen::Vector2d travel(motion.frame(last)[tx] - motion.frame(0)[tx],
                                 motion.frame(last)[tz] - motion.frame(0)[tz]);
    const double speed = travel.norm() / (last / motion.fps);
    EXPECT_GT(speed, 0.6) << motion.name;  // a walk, not a shuffle
    EXPECT_LT(speed, 2.2) << motion.name;
    directions.push_back(travel.normalized());
  }
  for (size_t i = 0; i < directions.size(); ++i) {
    for (size_t j = i + 1; j < directions.size(); ++j) {
      EXPECT_LT(directions[i].dot(directions[j]), std::cos(DegToRad(10.0)))
          << "walk variations " << i << " and " << j << " head the same way";
    }
  }
  const Motion& run = WithLabel("run")[0]->motion;
  const Motion& walk = WithLabel("walk")[0]->motion;
  auto speed = [](const Motion& m) {
    const int tx = *m.skeleton.FindDof("root.tx"), tz = *m.skeleton.FindDof("root.tz");
    const int last = m.num_frames() - 1;
    return std::hypot(m.frame(last)[tx] - m.frame(0)[tx], m.frame(last)[tz] - m.frame(0)[tz]) /
           (last / m.fps);
  };
  EXPECT_GT(speed(run), 1.3 * speed(walk));
}

TEST(GenerateDefaultMotionsTest, ArmsCounterSwingTheLegsWhenWalking) {
  const Motion& motion = WithLabel("walk")[0]->motion;
  const Skeleton& skeleton = motion.skeleton;
  GlobalPose pose(skeleton);
  const int hand = *skeleton.FindJoint("lhand");
  const int ankle = *skeleton.FindJoint("lfoot");
  const int root = 0;
  // Forward offsets (in the body's heading frame) of the left hand and left ankle over time.
  std::vector<double> hand_fwd, ankle_fwd;
  for (int f = 0; f < motion.num_frames(); ++f) {
    ASSERT_TRUE(ForwardKinematics(skeleton, motion.frame(f), &pose));
    const Eigen::Quaterniond heading = pose.joints[root].rotation;
    const Eigen::Vector3d forward = heading * Eigen::Vector3d::UnitZ();
    hand_fwd.push_back(
        (pose.joints[hand].translation_m - pose.joints[root].translation_m).dot(forward));
    ankle_fwd.push_back(
        (pose.joints[ankle].translation_m - pose.joints[root].translation_m).dot(forward));
  }
  double mh = 0, ma = 0;
  for (size_t i = 0; i < hand_fwd.size(); ++i) {
    mh += hand_fwd[i];
    ma += ankle_fwd[i];
  }
  mh /= hand_fwd.size();
  ma /= ankle_fwd.size();
  double cov = 0, vh = 0, va = 0;
  for (size_t i = 0; i < hand_fwd.size(); ++i) {
    cov += (hand_fwd[i] - mh) * (ankle_fwd[i] - ma);
    vh += (hand_fwd[i] - mh) * (hand_fwd[i] - mh);
    va += (ankle_fwd[i] - ma) * (ankle_fwd[i] - ma);
  }
  EXPECT_LT(cov / std::sqrt(vh * va), -0.5);  // left hand forward while the left foot is back
  EXPECT_GT(std::sqrt(vh / hand_fwd.size()), 0.05);  // and it really swings
}

TEST(BuildDefaultDatabaseTest, HoldsEveryMotionLabelledSynthetic) {
  ProceduralOptions options;
  options.seconds_per_sequence = 2.0;
  options.variations_per_behaviour = 2;
  absl::StatusOr<MotionDatabase> db = BuildDefaultDatabase(options);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ(db->num_sequences(), 10);
  EXPECT_EQ(db->num_dofs(), 62);
  EXPECT_EQ(db->num_frames(), 10 * 80);
  std::set<std::string> labels;
  for (const SequenceInfo& s : db->sequences()) {
    labels.insert(s.label);
    EXPECT_EQ(s.subject, kSyntheticSubject);
    EXPECT_EQ(s.source, "procedural");
    EXPECT_EQ(s.fps, 40.0);
  }
  EXPECT_EQ(labels, (std::set<std::string>{"walk", "run", "boxing", "golf", "basketball"}));
  // Every sequence shares one stored skeleton.
  EXPECT_EQ(db->num_skeletons(), 1);
}

}  // namespace
}  // namespace posecast
