#include "posecast/core/bvh.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "core/test_util.h"
#include "posecast/core/file_io.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using ::posecast::testing::QuaternionNear;
using ::posecast::testing::VectorNear;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kRoundTripPositionTolM = 1e-6;
constexpr double kRelativeTol = 1e-9;

// A one-joint file with `channels` and one frame of `values`.
std::string OneJoint(const std::string& channels, const std::string& values) {
  return "HIERARCHY\nROOT a\n{\n  OFFSET 1 2 3\n  CHANNELS " + channels +
         "\n  End Site\n  {\n    OFFSET 0 10 0\n  }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n" +
         values + "\n";
}

// Two joints, 3 + 1 channels; line 12 is MOTION, so a frame header starts on line 13.
std::string TwoJoints(const std::string& motion) {
  return "HIERARCHY\n"                                   // 1
         "ROOT a\n"                                      // 2
         "{\n"                                           // 3
         "  OFFSET 0 0 0\n"                              // 4
         "  CHANNELS 3 Xposition Yposition Zposition\n"  // 5
         "  JOINT b\n"                                   // 6
         "  {\n"                                         // 7
         "    OFFSET 0 1 0\n"                            // 8
         "    CHANNELS 1 Zrotation\n"                    // 9
         "  }\n"                                         // 10
         "}\n"                                           // 11
         "MOTION\n" +                                    // 12
         motion;
}

std::string ErrorOf(const std::string& text) {
  absl::StatusOr<Motion> motion = ParseBvh(text, "t.bvh");
  if (motion.ok()) return "parsed OK";
  EXPECT_EQ(motion.status().code(), absl::StatusCode::kInvalidArgument);
  return std::string(motion.status().message());
}

Motion ParseOrDie(const std::string& text, double length_to_m = kBvhDefaultLengthToM) {
  absl::StatusOr<Motion> motion = ParseBvh(text, "t.bvh", length_to_m);
  EXPECT_TRUE(motion.ok()) << motion.status();
  if (!motion.ok()) std::abort();
  return *std::move(motion);
}

// Global positions of every joint and end site of frame f, by name.
std::map<std::string, Eigen::Vector3d> Positions(const Motion& motion, int f) {
  GlobalPose global(motion.skeleton);
  EXPECT_TRUE(ForwardKinematics(motion.skeleton, motion.frame(f), &global));
  std::map<std::string, Eigen::Vector3d> out;
  for (int j = 0; j < motion.skeleton.num_joints(); ++j) {
    out[motion.skeleton.joint_name(j)] = global.joints[j].translation_m;
  }
  for (int e = 0; e < motion.skeleton.num_end_sites(); ++e) {
    out[motion.skeleton.end_site(e).name] = global.end_sites_m[e];
  }
  return out;
}

// End sites by "<parent joint>#<k-th end site of that parent>", since BVH does not name them.
std::map<std::string, Eigen::Vector3d> EndSitesByParent(const Motion& motion, int f) {
  GlobalPose global(motion.skeleton);
  EXPECT_TRUE(ForwardKinematics(motion.skeleton, motion.frame(f), &global));
  std::map<std::string, Eigen::Vector3d> out;
  std::map<int, int> count;
  for (int e = 0; e < motion.skeleton.num_end_sites(); ++e) {
    const int p = motion.skeleton.end_site(e).parent;
    out[motion.skeleton.joint_name(p) + "#" + std::to_string(count[p]++)] = global.end_sites_m[e];
  }
  return out;
}

std::string ReadFixture(const std::string& name) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(testing::TestDataDir() + "/bvh/" + name);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  return bytes.ok() ? *bytes : std::string();
}

// A gzip file with one stored (uncompressed) deflate block per 65535 bytes.
std::string GzipStored(const std::string& data) {
  uint32_t table[256];
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[i] = c;
  }
  uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char ch : data) crc = table[(crc ^ ch) & 0xFF] ^ (crc >> 8);
  crc ^= 0xFFFFFFFFu;
  std::string out = {'\x1f', '\x8b', 8, 0, 0, 0, 0, 0, 0, '\xff'};
  size_t pos = 0;
  do {
    const size_t n = std::min<size_t>(65535, data.size() - pos);
    out.push_back(pos + n == data.size() ? 1 : 0);
    out.push_back(static_cast<char>(n & 0xFF));
    out.push_back(static_cast<char>(n >> 8));
    out.push_back(static_cast<char>(~n & 0xFF));
    out.push_back(static_cast<char>((~n >> 8) & 0xFF));
    out.append(data, pos, n);
    pos += n;
  } while (pos < data.size());
  for (uint32_t v : {crc, static_cast<uint32_t>(data.size())}) {
    for (int k = 0; k < 4; ++k) out.push_back(static_cast<char>((v >> (8 * k)) & 0xFF));
  }
  return out;
}

// ---- Invalid input: every case, with its message ----

TEST(ParseBvhErrors, MissingHierarchy) {
  EXPECT_THAT(ErrorOf(""), HasSubstr("t.bvh:0: expected HIERARCHY, found end of file"));
  EXPECT_THAT(ErrorOf("\n\nROOT a\n"), HasSubstr("t.bvh:3: expected HIERARCHY, found 'ROOT'"));
}

TEST(ParseBvhErrors, MissingRoot) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nMOTION\n"), HasSubstr("t.bvh:2: expected ROOT, found 'MOTION'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\n"), HasSubstr("t.bvh:1: expected ROOT, found end of file"));
}

TEST(ParseBvhErrors, MissingMotion) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\n"),
              HasSubstr("t.bvh:5: expected MOTION after the hierarchy, found end of file"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\nFrames: 1\n"),
              HasSubstr("t.bvh:6: expected MOTION after the hierarchy, found 'Frames:'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\nMOTION 3\n"),
              HasSubstr("t.bvh:6: expected nothing after MOTION, found '3'"));
}

TEST(ParseBvhErrors, UnbalancedBraces) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nJOINT b\n{\nOFFSET 0 0 0\n}\n"),
              HasSubstr("t.bvh:8: expected '}' closing joint 'a' (opened at line 2), found end "
                        "of file (unbalanced braces)"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\n}\nMOTION\n"),
              HasSubstr("t.bvh:6: expected MOTION, found '}' without a matching '{' "
                        "(unbalanced braces)"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n{\n}\n"),
              HasSubstr("t.bvh:5: expected JOINT, End Site, OFFSET, CHANNELS or '}' in joint "
                        "'a', found '{' (unbalanced braces)"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nMOTION\n"),
              HasSubstr("t.bvh:5: expected '}' closing joint 'a' (opened at line 2) before "
                        "MOTION (unbalanced braces)"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\nOFFSET 0 0 0\n"),
              HasSubstr("t.bvh:3: expected '{' after the joint name, found 'OFFSET'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\nOFFSET 0 0 0\n"),
              HasSubstr("t.bvh:6: expected '{' after End Site, found 'OFFSET'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n"),
              HasSubstr("t.bvh:2: expected '{', found end of file"));
}

TEST(ParseBvhErrors, UnknownKeyword) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nBONE b\n}\n"),
              HasSubstr("t.bvh:5: expected JOINT, End Site, OFFSET, CHANNELS or '}' in joint "
                        "'a', found 'BONE'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nJOINT a\n"), HasSubstr("t.bvh:2: expected ROOT, found 'JOINT'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nROOT b\n}\n"),
              HasSubstr("t.bvh:5: expected JOINT, End Site, OFFSET, CHANNELS or '}' in joint "
                        "'a', found 'ROOT'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Point\n"),
              HasSubstr("t.bvh:5: expected 'End Site'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\n{\nCHANNELS 0\n}\n}\n"),
              HasSubstr("t.bvh:7: expected OFFSET or '}' in End Site of 'a', found 'CHANNELS'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\n{\nJOINT b\n}\n}\n"),
              HasSubstr("t.bvh:7: expected OFFSET or '}' in End Site of 'a', found 'JOINT'"));
}

TEST(ParseBvhErrors, SeveralRoots) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\nROOT b\n{\nOFFSET 0 0 0\n}\n"
                      "MOTION\nFrames: 0\nFrame Time: 0.1\n"),
              HasSubstr("t.bvh:6: expected MOTION after the hierarchy, found a second ROOT (only "
                        "one skeleton per file is supported)"));
}

TEST(ParseBvhErrors, JointWithoutName) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT\n{\n"),
              HasSubstr("t.bvh:2: expected a joint name after ROOT"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nJOINT {\n"),
              HasSubstr("t.bvh:5: expected a joint name after JOINT"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nJOINT\n{\n"),
              HasSubstr("t.bvh:5: expected a joint name after JOINT"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a b\n{\n"),
              HasSubstr("t.bvh:2: expected '{' after the joint name, found 'b'"));
}

TEST(ParseBvhErrors, DuplicateJointNames) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nJOINT b\n{\nOFFSET 0 0 0\n}\n"
                      "JOINT b\n{\nOFFSET 0 0 0\n}\n}\n"),
              HasSubstr("t.bvh:9: expected unique joint names, 'b' repeats (first at line 5)"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nJOINT a\n"),
              HasSubstr("t.bvh:5: expected unique joint names, 'a' repeats (first at line 2)"));
}

TEST(ParseBvhErrors, Offset) {
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0\n}\n"),
              HasSubstr("t.bvh:4: expected OFFSET followed by 3 numbers, found 2 values"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0 0\n}\n"),
              HasSubstr("t.bvh:4: expected OFFSET followed by 3 numbers, found 4 values"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 x 0\n}\n"),
              HasSubstr("t.bvh:4: expected a number, found 'x'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 nan 0\n}\n"),
              HasSubstr("t.bvh:4: expected a number, found 'nan'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 1e300 0\n}\n"),
              HasSubstr("t.bvh:4: expected a number of magnitude at most 1e15, found '1e300'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nOFFSET 0 0 0\n}\n"),
              HasSubstr("t.bvh:5: expected one OFFSET in joint 'a'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nCHANNELS 0\n}\n"),
              HasSubstr("t.bvh:5: expected OFFSET in joint 'a' (opened at line 2) before '}'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\n{\n}\n}\n"),
              HasSubstr("t.bvh:7: expected OFFSET in End Site of 'a' (opened at line 5)"));
}

TEST(ParseBvhErrors, Channels) {
  EXPECT_THAT(ErrorOf(OneJoint("3 Xrotation Wrotation Zrotation", "0 0 0")),
              HasSubstr("t.bvh:5: expected a channel name (Xposition, Yposition, Zposition, "
                        "Xrotation, Yrotation or Zrotation), found 'Wrotation'"));
  EXPECT_THAT(ErrorOf(OneJoint("3 Xrotation Yrotation Xrotation", "0 0 0")),
              HasSubstr("t.bvh:5: expected each channel at most once per joint, Xrotation "
                        "repeats"));
  EXPECT_THAT(ErrorOf(OneJoint("3 Xrotation Yrotation", "0 0")),
              HasSubstr("t.bvh:5: expected 3 channel names after CHANNELS 3, found 2"));
  EXPECT_THAT(ErrorOf(OneJoint("1 Xrotation Yrotation", "0 0")),
              HasSubstr("t.bvh:5: expected 1 channel names after CHANNELS 1, found 2"));
  EXPECT_THAT(ErrorOf(OneJoint("7 Xrotation", "0")),
              HasSubstr("t.bvh:5: expected CHANNELS followed by a channel count from 0 to 6, "
                        "found '7'"));
  EXPECT_THAT(ErrorOf(OneJoint("-1", "0")),
              HasSubstr("t.bvh:5: expected CHANNELS followed by a channel count from 0 to 6, "
                        "found '-1'"));
  EXPECT_THAT(ErrorOf(OneJoint("three", "0")),
              HasSubstr("t.bvh:5: expected CHANNELS followed by a channel count from 0 to 6, "
                        "found 'three'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS\n}\n"),
              HasSubstr("t.bvh:5: expected CHANNELS followed by a channel count from 0 to 6, "
                        "found nothing"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\nCHANNELS 0\n}\n"),
              HasSubstr("t.bvh:6: expected one CHANNELS line in joint 'a'"));
  EXPECT_THAT(ErrorOf("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\n{\nOFFSET 0 0 0\n}\n"
                      "CHANNELS 1 Xrotation\n}\n"),
              HasSubstr("t.bvh:9: expected CHANNELS of joint 'a' before its first JOINT or End "
                        "Site"));
}

TEST(ParseBvhErrors, FrameHeader) {
  EXPECT_THAT(ErrorOf(TwoJoints("")), HasSubstr("t.bvh:12: expected 'Frames: <count>', found end "
                                                "of file"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frame Time: 0.1\n")),
              HasSubstr("t.bvh:13: expected 'Frames: <count>', found 'Frame Time: 0.1'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames 2\n")),
              HasSubstr("t.bvh:13: expected 'Frames: <count>', found 'Frames 2'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: -1\n")),
              HasSubstr("t.bvh:13: expected a frame count from 0 to 100000000 after 'Frames:', "
                        "found '-1'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1000000000000\n")),
              HasSubstr("t.bvh:13: expected a frame count from 0 to 100000000 after 'Frames:', "
                        "found '1000000000000'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: two\n")),
              HasSubstr("t.bvh:13: expected a frame count from 0 to 100000000 after 'Frames:', "
                        "found 'two'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\n")),
              HasSubstr("t.bvh:13: expected 'Frame Time: <seconds>', found end of file"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrameTime: 0.1\n")),
              HasSubstr("t.bvh:14: expected 'Frame Time: <seconds>', found 'FrameTime: 0.1'"));
  for (const char* bad : {"0", "-0.01", "abc", "inf", "nan", "1e-320", ""}) {
    EXPECT_THAT(ErrorOf(TwoJoints(std::string("Frames: 1\nFrame Time: ") + bad + "\n0 0 0 0\n")),
                HasSubstr(std::string("t.bvh:14: expected a positive, finite frame time in "
                                      "seconds, found '") +
                          bad + "'"))
        << bad;
  }
}

TEST(ParseBvhErrors, FrameValues) {
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 2\nFrame Time: 0.1\n0 0 0 0\n0 0 0\n")),
              HasSubstr("t.bvh:16: expected 4 values per frame (the total channel count), found "
                        "3 in frame 2"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n0 0 0 0 0\n")),
              HasSubstr("t.bvh:15: expected 4 values per frame (the total channel count), found "
                        "5 in frame 1"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n0 0 x 0\n")),
              HasSubstr("t.bvh:15: expected a number in frame 1 (value 3), found 'x'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n0 0 1e16 0\n")),
              HasSubstr("t.bvh:15: expected a number of magnitude at most 1e15, found '1e16'"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n0 0 0 inf\n")),
              HasSubstr("t.bvh:15: expected a number in frame 1 (value 4), found 'inf'"));
}

TEST(ParseBvhErrors, TruncatedAndTrailing) {
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 3\nFrame Time: 0.1\n0 0 0 0\n1 1 1 1\n")),
              HasSubstr("t.bvh:16: expected 3 frames (Frames: 3), found only 2 (truncated file)"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n")),
              HasSubstr("t.bvh:14: expected 1 frames (Frames: 1), found only 0 (truncated file)"));
  EXPECT_THAT(ErrorOf(TwoJoints("Frames: 1\nFrame Time: 0.1\n0 0 0 0\n1 1 1 1\n")),
              HasSubstr("t.bvh:16: expected end of file after 1 frames (Frames: 1), found more "
                        "lines"));
}

TEST(ParseBvhErrors, BadLengthUnit) {
  for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    absl::StatusOr<Motion> motion = ParseBvh(ReadFixture("simple.bvh"), "t.bvh", bad);
    ASSERT_FALSE(motion.ok());
    EXPECT_THAT(motion.status().message(), HasSubstr("t.bvh: length_to_m must be positive"));
  }
}

TEST(ReadBvhErrors, MissingFileNamesPath) {
  absl::StatusOr<Motion> motion = ReadBvh("/nonexistent/x.bvh");
  ASSERT_FALSE(motion.ok());
  EXPECT_THAT(motion.status().message(), HasSubstr("/nonexistent/x.bvh"));
}

// ---- Valid input ----

TEST(ParseBvh, FixtureSkeletonAndForwardKinematicsByHand) {
  absl::StatusOr<Motion> read = ReadBvh(testing::TestDataDir() + "/bvh/simple.bvh");
  ASSERT_TRUE(read.ok()) << read.status();
  const Motion& m = *read;
  EXPECT_EQ(m.name, "simple");
  EXPECT_EQ(m.fps, 30.0);  // 1/0.0333333 snapped
  EXPECT_EQ(m.num_frames(), 2);
  const Skeleton& s = m.skeleton;
  ASSERT_EQ(s.num_joints(), 4);
  EXPECT_EQ(s.joint_name(0), "Hips");
  EXPECT_EQ(s.joint_name(1), "Spine");
  EXPECT_EQ(s.joint_name(2), "Head");
  EXPECT_EQ(s.joint_name(3), "LeftLeg");
  EXPECT_EQ(s.parent(1), 0);
  EXPECT_EQ(s.parent(2), 1);
  EXPECT_EQ(s.parent(3), 0);
  EXPECT_THAT(s.dof_names(), ElementsAre("Hips.tx", "Hips.ty", "Hips.tz", "Hips.rz", "Hips.rx",
                                         "Hips.ry", "Spine.rz", "Spine.rx", "Spine.ry", "Head.rx"));
  EXPECT_EQ(s.joint(0).rotation_order, EulerOrder::kZXY);
  EXPECT_EQ(s.joint(1).rotation_order, EulerOrder::kZXY);
  EXPECT_EQ(EulerAxes(s.joint(2).rotation_order)[0], Axis::kX);
  EXPECT_EQ(s.dof_count(3), 0);
  EXPECT_THAT(s.joint(1).offset_m, VectorNear(Eigen::Vector3d(0, 0.1, 0), 1e-15));
  EXPECT_TRUE(s.joint(1).pre_rotation.coeffs().isApprox(Eigen::Quaterniond::Identity().coeffs()));
  ASSERT_EQ(s.num_end_sites(), 2);
  EXPECT_EQ(s.end_site(0).name, "Head_end");
  EXPECT_EQ(s.end_site(0).parent, 2);
  EXPECT_EQ(s.end_site(1).name, "LeftLeg_end");
  EXPECT_THAT(s.end_site(1).offset_m, VectorNear(Eigen::Vector3d(0, -0.4, 0), 1e-15));
  EXPECT_DOUBLE_EQ(s.units().length_to_m, 0.01);

  // Frame 1: root at (1, 0.9, -0.5) m turned 90° about Z (x→y, y→−x); Head turned 90° about X.
  const double kTol = 1e-12;
  std::map<std::string, Eigen::Vector3d> p = Positions(m, 1);
  EXPECT_THAT(p["Hips"], VectorNear(Eigen::Vector3d(1, 0.9, -0.5), kTol));
  EXPECT_THAT(p["Spine"], VectorNear(Eigen::Vector3d(0.9, 0.9, -0.5), kTol));
  EXPECT_THAT(p["Head"], VectorNear(Eigen::Vector3d(0.7, 0.9, -0.5), kTol));
  EXPECT_THAT(p["Head_end"], VectorNear(Eigen::Vector3d(0.7, 0.9, -0.45), kTol));
  EXPECT_THAT(p["LeftLeg"], VectorNear(Eigen::Vector3d(1, 1.0, -0.5), kTol));
  EXPECT_THAT(p["LeftLeg_end"], VectorNear(Eigen::Vector3d(1.4, 1.0, -0.5), kTol));
  // Frame 0 is the rest pose with the root at the origin.
  p = Positions(m, 0);
  EXPECT_THAT(p["Head_end"], VectorNear(Eigen::Vector3d(0, 0.35, 0), kTol));
  EXPECT_THAT(p["LeftLeg_end"], VectorNear(Eigen::Vector3d(0.1, -0.4, 0), kTol));
}

TEST(ParseBvh, ValuesAreScaledToMetresAndRadians) {
  const Motion m = ParseOrDie(ReadFixture("simple.bvh"));
  const std::span<const double> f = m.frame(1);
  EXPECT_DOUBLE_EQ(f[0], 1.0);
  EXPECT_DOUBLE_EQ(f[1], 0.9);
  EXPECT_DOUBLE_EQ(f[2], -0.5);
  EXPECT_DOUBLE_EQ(f[3], kPi / 2);
  EXPECT_DOUBLE_EQ(f[9], kPi / 2);
  const Motion mm = ParseOrDie(ReadFixture("simple.bvh"), 0.001);
  EXPECT_DOUBLE_EQ(mm.frame(1)[0], 0.1);
  EXPECT_DOUBLE_EQ(mm.skeleton.joint(1).offset_m.y(), 0.01);
  EXPECT_DOUBLE_EQ(mm.skeleton.units().length_to_m, 0.001);
}

TEST(ParseBvh, PositionChannelsReplaceOffsets) {
  // Bandai style: every joint carries 6 channels; Hips's OFFSET says (1, 90, −400) cm but its
  // position channels say (−0.5, 93.5, −9) cm, and the channels win.
  const Motion m = ParseOrDie(ReadFixture("positions.bvh"));
  EXPECT_THAT(m.skeleton.joint(1).offset_m, VectorNear(Eigen::Vector3d(0.01, 0.9, -4.0), 1e-15));
  std::map<std::string, Eigen::Vector3d> p = Positions(m, 0);
  EXPECT_THAT(p["Hips"], VectorNear(Eigen::Vector3d(-0.005, 0.935, -0.09), 1e-12));
  EXPECT_THAT(p["Hips_end"], VectorNear(Eigen::Vector3d(-0.005, 0.935, -0.09), 1e-12));
  // Rest pose keeps the offset.
  GlobalPose rest(m.skeleton);
  ASSERT_TRUE(ForwardKinematics(m.skeleton, m.skeleton.RestPose(), &rest));
  EXPECT_THAT(rest.joints[1].translation_m, VectorNear(Eigen::Vector3d(0.01, 0.9, -4.0), 1e-12));

  // A single position channel replaces only its component.
  const Motion one = ParseOrDie(OneJoint("1 Yposition", "50"));
  EXPECT_THAT(Positions(one, 0)["a"], VectorNear(Eigen::Vector3d(0.01, 0.5, 0.03), 1e-12));
}

TEST(ParseBvh, AllSixRotationOrders) {
  const Eigen::Vector3d deg(30, -50, 70);
  const Eigen::Vector3d rad = deg * (kPi / 180.0);
  const char* kLetters = "XYZ";
  for (EulerOrder order : kAllEulerOrders) {
    const auto axes = EulerAxes(order);
    std::string channels = "3";
    for (Axis a : axes) channels += std::string(" ") + kLetters[static_cast<int>(a)] + "rotation";
    const Motion m = ParseOrDie(OneJoint(channels, "30 -50 70"));
    EXPECT_EQ(m.skeleton.joint(0).rotation_order, order) << EulerOrderName(order);
    GlobalPose g(m.skeleton);
    ASSERT_TRUE(ForwardKinematics(m.skeleton, m.frame(0), &g));
    EXPECT_THAT(g.joints[0].rotation, QuaternionNear(EulerToQuaternion(order, rad), 1e-14))
        << EulerOrderName(order);
    // The end site is moved by the same rotation.
    EXPECT_THAT(g.end_sites_m[0],
                VectorNear(Eigen::Vector3d(0.01, 0.02, 0.03) +
                               EulerToQuaternion(order, rad) * Eigen::Vector3d(0, 0.1, 0),
                           1e-12));
  }
}

TEST(ParseBvh, PartialRotationChannelsComposeInListedOrder) {
  const char* kLetters = "XYZ";
  for (int a = 0; a < 3; ++a) {
    const std::string one = std::string("1 ") + kLetters[a] + "rotation";
    const Motion m1 = ParseOrDie(OneJoint(one, "40"));
    GlobalPose g1(m1.skeleton);
    ASSERT_TRUE(ForwardKinematics(m1.skeleton, m1.frame(0), &g1));
    EXPECT_THAT(g1.joints[0].rotation,
                QuaternionNear(AxisRotation(static_cast<Axis>(a), DegToRad(40)), 1e-14));
    for (int b = 0; b < 3; ++b) {
      if (a == b) continue;
      const std::string two =
          std::string("2 ") + kLetters[a] + "rotation " + kLetters[b] + "rotation";
      const Motion m = ParseOrDie(OneJoint(two, "40 -25"));
      const auto axes = EulerAxes(m.skeleton.joint(0).rotation_order);
      EXPECT_EQ(axes[0], static_cast<Axis>(a));
      EXPECT_EQ(axes[1], static_cast<Axis>(b));
      GlobalPose g(m.skeleton);
      ASSERT_TRUE(ForwardKinematics(m.skeleton, m.frame(0), &g));
      const Eigen::Quaterniond expected = AxisRotation(static_cast<Axis>(a), DegToRad(40)) *
                                          AxisRotation(static_cast<Axis>(b), DegToRad(-25));
      EXPECT_THAT(g.joints[0].rotation, QuaternionNear(expected, 1e-14)) << two;
    }
  }
}

TEST(ParseBvh, InterleavedPositionAndRotationChannels) {
  const Motion m = ParseOrDie(OneJoint("4 Yrotation Xposition Xrotation Zposition", "90 5 90 7"));
  EXPECT_THAT(m.skeleton.dof_names(), ElementsAre("a.ry", "a.tx", "a.rx", "a.tz"));
  GlobalPose g(m.skeleton);
  ASSERT_TRUE(ForwardKinematics(m.skeleton, m.frame(0), &g));
  EXPECT_THAT(g.joints[0].translation_m, VectorNear(Eigen::Vector3d(0.05, 0.02, 0.07), 1e-12));
  const Eigen::Quaterniond expected =
      AxisRotation(Axis::kY, kPi / 2) * AxisRotation(Axis::kX, kPi / 2);
  EXPECT_THAT(g.joints[0].rotation, QuaternionNear(expected, 1e-14));
}

TEST(ParseBvh, CrlfTabsAndKeywordCaseMatchLf) {
  const std::string lf = ReadFixture("simple.bvh");
  std::string crlf;
  for (char c : lf) {
    if (c == '\n')
      crlf += "\r\n";
    else if (c == ' ')
      crlf += "\t";
    else
      crlf += c;
  }
  std::string odd_case = lf;
  for (auto [from, to] :
       std::vector<std::pair<std::string, std::string>>{{"HIERARCHY", "hierarchy"},
                                                        {"ROOT", "Root"},
                                                        {"JOINT", "joint"},
                                                        {"End Site", "END  SITE"},
                                                        {"OFFSET", "Offset"},
                                                        {"CHANNELS", "channels"},
                                                        {"Zrotation", "ZROTATION"},
                                                        {"MOTION", "Motion"},
                                                        {"Frames: 2", "FRAMES:2"},
                                                        {"Frame Time: ", "frame\ttime :"}}) {
    for (size_t pos = odd_case.find(from); pos != std::string::npos;
         pos = odd_case.find(from, pos + to.size())) {
      odd_case.replace(pos, from.size(), to);
    }
  }
  const Motion a = ParseOrDie(lf);
  for (const std::string& text : {crlf, odd_case, "\xEF\xBB\xBF" + lf, lf + "\n\n  \n"}) {
    const Motion b = ParseOrDie(text);
    EXPECT_EQ(b.skeleton.dof_names(), a.skeleton.dof_names());
    EXPECT_EQ(b.poses, a.poses);
    EXPECT_EQ(b.fps, a.fps);
    EXPECT_EQ(b.skeleton.end_site(1).offset_m, a.skeleton.end_site(1).offset_m);
  }
}

TEST(ParseBvh, BracesOnTheNameLineAndBlankLinesBetweenFrames) {
  const Motion m = ParseOrDie(
      "HIERARCHY\nROOT a {\n OFFSET 0 0 0\n CHANNELS 1 Xposition\n JOINT b{ OFFSET 0 1 0\n"
      " CHANNELS 0 }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n1\n\n2\n");
  EXPECT_EQ(m.skeleton.num_joints(), 2);
  EXPECT_EQ(m.fps, 2.0);
  EXPECT_EQ(m.poses, (std::vector<double>{0.01, 0.02}));
}

TEST(ParseBvh, FrameRateSnapping) {
  const std::vector<std::pair<std::string, double>> cases = {
      {"0.0333333", 30.0},  {"0.00833333", 120.0}, {"0.04", 25.0},  {"0.016667", 60.0},
      {"0.03", 1.0 / 0.03}, {"0.5", 2.0},          {"3", 1.0 / 3.0}};
  for (const auto& [time, fps] : cases) {
    const Motion m = ParseOrDie(TwoJoints("Frames: 1\nFrame Time: " + time + "\n0 0 0 0\n"));
    EXPECT_DOUBLE_EQ(m.fps, fps) << time;
  }
}

TEST(ParseBvh, ZeroFramesAndZeroChannels) {
  const Motion m = ParseOrDie(TwoJoints("Frames: 0\nFrame Time: 0.1\n"));
  EXPECT_EQ(m.num_frames(), 0);
  EXPECT_EQ(m.num_dofs(), 4);
  const Motion none = ParseOrDie(OneJoint("0", ""));
  EXPECT_EQ(none.num_dofs(), 0);
  EXPECT_EQ(none.skeleton.num_end_sites(), 1);
}

TEST(ParseBvh, EndSiteNamesAvoidJointNames) {
  const Motion m = ParseOrDie(
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\nJOINT a_end\n{\nOFFSET 0 0 0\n}\n"
      "End Site\n{\nOFFSET 1 0 0\n}\nEnd Site\n{\nOFFSET 2 0 0\n}\n}\n"
      "MOTION\nFrames: 0\nFrame Time: 1\n");
  ASSERT_EQ(m.skeleton.num_end_sites(), 2);
  EXPECT_EQ(m.skeleton.end_site(0).name, "a_end2");
  EXPECT_EQ(m.skeleton.end_site(1).name, "a_end3");
  const Motion two = ParseOrDie(
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nEnd Site\n{\nOFFSET 1 0 0\n}\nEnd Site\n{\nOFFSET 2 "
      "0 0\n}\n}\nMOTION\nFrames: 0\nFrame Time: 1\n");
  EXPECT_EQ(two.skeleton.end_site(0).name, "a_end");
  EXPECT_EQ(two.skeleton.end_site(1).name, "a_end2");
}

TEST(ReadBvh, GzipFile) {
  const std::string text = ReadFixture("simple.bvh");
  const std::string path = ::testing::TempDir() + "/bvh_test_simple.bvh.gz";
  ASSERT_TRUE(WriteFileBytes(path, GzipStored(text)).ok());
  absl::StatusOr<Motion> gz = ReadBvh(path);
  ASSERT_TRUE(gz.ok()) << gz.status();
  EXPECT_EQ(gz->name, "bvh_test_simple");  // the file stem
  EXPECT_EQ(gz->poses, ParseOrDie(text).poses);
  std::filesystem::remove(path);
}

// ---- Writing ----

void ExpectPosesNear(const Motion& a, const Motion& b) {
  ASSERT_EQ(a.poses.size(), b.poses.size());
  for (size_t i = 0; i < a.poses.size(); ++i) {
    EXPECT_NEAR(b.poses[i], a.poses[i], kRelativeTol * std::max(1.0, std::abs(a.poses[i])))
        << "value " << i;
  }
}

// `b` read back what was written of `a`: every DOF of `a` has its value in `b` (by name), and
// what `b` has beyond them are the rotation axes that a 1- or 2-rotation joint of `a` was padded
// with (written as 0, so read as 0): each of b's joints has 0 or 3 rotation DOFs.
void ExpectSameValuesByName(const Motion& a, const Motion& b) {
  ASSERT_EQ(a.num_frames(), b.num_frames());
  for (int j = 0; j < b.skeleton.num_joints(); ++j) {
    int rotations = 0;
    for (const RawDof& dof : b.skeleton.joint(j).dofs) rotations += IsRotation(dof.type) ? 1 : 0;
    EXPECT_TRUE(rotations == 0 || rotations == 3) << b.skeleton.joint_name(j);
  }
  for (int d = 0; d < b.num_dofs(); ++d) {
    const std::optional<int> in_a = a.skeleton.FindDof(b.skeleton.dof_names()[d]);
    if (!in_a) {
      EXPECT_TRUE(IsRotation(b.skeleton.dofs()[d].type)) << b.skeleton.dof_names()[d];
      for (int f = 0; f < b.num_frames(); ++f) EXPECT_EQ(b.frame(f)[d], 0.0);
      continue;
    }
    for (int f = 0; f < a.num_frames(); ++f) {
      const double want = a.frame(f)[*in_a];
      EXPECT_NEAR(b.frame(f)[d], want, kRelativeTol * std::max(1.0, std::abs(want)))
          << b.skeleton.dof_names()[d] << " frame " << f;
    }
  }
  for (const std::string& name : a.skeleton.dof_names()) {
    EXPECT_TRUE(b.skeleton.FindDof(name).has_value()) << name;
  }
}

TEST(WriteBvh, BvhRoundTripIsExact) {
  // The fixture plus random values on every channel layout of OneJoint.
  std::vector<std::string> texts = {
      ReadFixture("simple.bvh"), ReadFixture("positions.bvh"),
      OneJoint("4 Yrotation Xposition Xrotation Zposition", "-173.25 5.123456789 90.5 -7.25e-3"),
      OneJoint("0", ""), OneJoint("2 Zrotation Yrotation", "1e-7 359.99")};
  for (const std::string& text : texts) {
    const Motion a = ParseOrDie(text);
    const std::string written = WriteBvh(a);
    const Motion b = ParseOrDie(written);
    // Joints with 0 or 3 rotation channels keep their DOFs; the others gain the missing axes.
    bool padded = false;
    for (int j = 0; j < a.skeleton.num_joints(); ++j) {
      int rotations = 0;
      for (const RawDof& dof : a.skeleton.joint(j).dofs) rotations += IsRotation(dof.type) ? 1 : 0;
      padded |= rotations != 0 && rotations != 3;
    }
    if (!padded) {
      EXPECT_EQ(b.skeleton.dof_names(), a.skeleton.dof_names()) << written;
      std::string difference;
      EXPECT_TRUE(b.skeleton.SameTopology(a.skeleton, &difference)) << difference;
      ExpectPosesNear(a, b);
    }
    ExpectSameValuesByName(a, b);
    EXPECT_EQ(b.fps, a.fps);
    ASSERT_EQ(b.skeleton.num_joints(), a.skeleton.num_joints());
    for (int j = 0; j < a.skeleton.num_joints(); ++j) {
      EXPECT_EQ(b.skeleton.joint_name(j), a.skeleton.joint_name(j));
      EXPECT_EQ(b.skeleton.parent(j), a.skeleton.parent(j));
      EXPECT_EQ(b.skeleton.joint(j).rotation_order, a.skeleton.joint(j).rotation_order);
      EXPECT_THAT(b.skeleton.joint(j).offset_m, VectorNear(a.skeleton.joint(j).offset_m, 1e-12));
    }
    ASSERT_EQ(b.skeleton.num_end_sites(), a.skeleton.num_end_sites());
    for (int e = 0; e < a.skeleton.num_end_sites(); ++e) {
      EXPECT_EQ(b.skeleton.end_site(e).name, a.skeleton.end_site(e).name);
      EXPECT_THAT(b.skeleton.end_site(e).offset_m,
                  VectorNear(a.skeleton.end_site(e).offset_m, 1e-12));
    }
    // Writing again gives the same text: nothing drifts.
    EXPECT_EQ(WriteBvh(b), written);
  }
}

// Frame by frame (as a take is recorded) gives WriteBvh's text, and a header whose count and
// frame time were padded to be patched in place still reads.
TEST(BvhWriter, FrameByFrameIsWriteBvhAndPaddedHeadersRead) {
  std::optional<Motion> walk = GenerateDefaultMotion("walk");
  ASSERT_TRUE(walk.has_value());
  BvhWriter writer(walk->skeleton);
  std::string frames;
  for (int f = 0; f < walk->num_frames(); ++f) writer.AppendFrame(walk->frame(f), &frames);
  EXPECT_EQ(
      writer.hierarchy() + BvhWriter::MotionHeader(walk->num_frames(), 1.0 / walk->fps) + frames,
      WriteBvh(*walk));
  EXPECT_EQ(writer.skeleton().num_dofs(), walk->skeleton.num_dofs());
  const std::string padded = writer.hierarchy() +
                             absl::StrFormat("MOTION\nFrames: %10d\nFrame Time: %-16.9f\n",
                                             walk->num_frames(), 1.0 / walk->fps) +
                             frames;
  const Motion read = ParseOrDie(padded);
  EXPECT_EQ(read.num_frames(), walk->num_frames());
  EXPECT_EQ(read.fps, walk->fps);
  EXPECT_EQ(read.poses, ParseOrDie(WriteBvh(*walk)).poses);
}

TEST(WriteBvh, KeepsChannelsAndWritesChannelsZero) {
  const std::string written = WriteBvh(ParseOrDie(ReadFixture("simple.bvh")));
  EXPECT_THAT(written, HasSubstr("ROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition "
                                 "Zposition Zrotation Xrotation Yrotation\n"));
  EXPECT_THAT(written, HasSubstr("CHANNELS 3 Zrotation Xrotation Yrotation\n"));
  // The 1-DOF Head is written with the three axes of its rotation order, Y and Z at 0.
  EXPECT_THAT(written, HasSubstr("JOINT Head\n    {\n      OFFSET 0 20 0\n      CHANNELS 3 "
                                 "Xrotation Yrotation Zrotation\n"));
  EXPECT_THAT(written, HasSubstr("JOINT LeftLeg\n  {\n    OFFSET 10 0 0\n    CHANNELS 0\n"));
  EXPECT_THAT(written, HasSubstr("MOTION\nFrames: 2\nFrame Time: 0.0333333333333\n"
                                 "0 0 0 0 0 0 0 0 0 0 0 0\n100 90 -50 90 0 0 0 0 0 90 0 0\n"));
}

TEST(WriteBvh, LengthUnit) {
  const Motion a = ParseOrDie(ReadFixture("simple.bvh"));
  const std::string mm = WriteBvh(a, 0.001);
  EXPECT_THAT(mm, HasSubstr("OFFSET 0 100 0"));
  const Motion b = ParseOrDie(mm, 0.001);
  ExpectSameValuesByName(a, b);
}

// An ASF-like root (identity pre-rotation, DOFs rx ry rz but rotation order ZYX) keeps its
// values exactly; the rotation channels are listed in product order.
TEST(WriteBvh, IdentityRestWithDofsOutOfProductOrder) {
  RawSkeleton raw;
  raw.name = "asf_like";
  RawJoint root;
  root.name = "root";
  root.rotation_order = EulerOrder::kZYX;
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
               {DofType::kRx}, {DofType::kRy}, {DofType::kRz}};
  raw.joints.push_back(root);
  RawJoint child;
  child.name = "child";
  child.parent = 0;
  child.offset_m = Eigen::Vector3d(0, 0.3, 0);
  child.rotation_order = EulerOrder::kZYX;
  child.dofs = {{DofType::kRx}, {DofType::kRz}};
  raw.joints.push_back(child);
  raw.end_sites.push_back({"child_end", 1, Eigen::Vector3d(0.1, 0.2, 0)});
  absl::StatusOr<Skeleton> skeleton = BuildSkeleton(raw);
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  Motion m{"asf_like", *skeleton, 120.0, {0.1, 0.2, 0.3, 0.4, -0.5, 0.6, 0.7, -0.8}};
  const std::string written = WriteBvh(m);
  EXPECT_THAT(written, HasSubstr("CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
                                 "Xrotation\n"));
  // Two DOFs are written as three channels in product order, the missing Y at 0.
  EXPECT_THAT(written, HasSubstr("CHANNELS 3 Zrotation Yrotation Xrotation\n"));
  EXPECT_THAT(written, HasSubstr("\n10 20 30 34.3774677078 -28.6478897565 22.9183118052 "
                                 "-45.8366236105 0 40.1070456592\n"));
  const Motion b = ParseOrDie(written);
  EXPECT_EQ(b.fps, 120.0);
  const auto pa = Positions(m, 0);
  const auto pb = Positions(b, 0);
  for (const auto& [name, position] : pa) {
    ASSERT_TRUE(pb.count(name)) << name;
    EXPECT_THAT(pb.at(name), VectorNear(position, 1e-12)) << name;
  }
  EXPECT_NEAR(b.poses[3], 0.6, 1e-12);  // root.rz comes first in product order
  EXPECT_NEAR(b.poses[5], 0.4, 1e-12);
}

// Skeletons with random pre-rotations: the written BVH reproduces every global position.
TEST(WriteBvh, RandomPreRotatedSkeletonsKeepGlobalPositions) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    Skeleton random = testing::RandomSkeleton(seed, 4 + seed % 12);
    // Also give a non-root joint a translation DOF under a rotated parent.
    RawSkeleton raw = random.raw();
    raw.joints.back().dofs.push_back({DofType::kTy});
    absl::StatusOr<Skeleton> built = BuildSkeleton(raw);
    ASSERT_TRUE(built.ok()) << built.status();
    Motion m;
    m.name = "random";
    m.skeleton = *built;
    m.fps = 40.0;
    for (uint32_t f = 0; f < 5; ++f) {
      const std::vector<double> pose = testing::RandomPose(m.skeleton, seed * 100 + f);
      m.poses.insert(m.poses.end(), pose.begin(), pose.end());
    }
    const std::string written = WriteBvh(m);
    absl::StatusOr<Motion> b = ParseBvh(written, "written.bvh");
    ASSERT_TRUE(b.ok()) << b.status() << "\n" << written;
    ASSERT_EQ(b->num_frames(), m.num_frames());
    EXPECT_EQ(b->fps, 40.0);
    for (int f = 0; f < m.num_frames(); ++f) {
      const auto joints_a = Positions(m, f);
      const auto joints_b = Positions(*b, f);
      for (int j = 0; j < m.skeleton.num_joints(); ++j) {
        const std::string& name = m.skeleton.joint_name(j);
        ASSERT_TRUE(joints_b.count(name)) << name;
        EXPECT_THAT(joints_b.at(name), VectorNear(joints_a.at(name), kRoundTripPositionTolM))
            << "seed " << seed << " frame " << f << " joint " << name;
      }
      const auto ends_a = EndSitesByParent(m, f);
      const auto ends_b = EndSitesByParent(*b, f);
      ASSERT_EQ(ends_a.size(), ends_b.size());
      for (const auto& [key, position] : ends_a) {
        ASSERT_TRUE(ends_b.count(key)) << key;
        EXPECT_THAT(ends_b.at(key), VectorNear(position, kRoundTripPositionTolM))
            << "seed " << seed << " frame " << f << " end site " << key;
      }
    }
  }
}

TEST(WriteBvh, EndSitesOfPreRotatedSkeletonKeepTheirNames) {
  // RandomSkeleton names end sites "end<j>"; ASF-derived skeletons use "<bone>_end", which BVH
  // reading reproduces.
  Skeleton random = testing::RandomSkeleton(7, 6);
  RawSkeleton raw = random.raw();
  for (RawEndSite& e : raw.end_sites) e.name = raw.joints[e.parent].name + "_end";
  absl::StatusOr<Skeleton> built = BuildSkeleton(raw);
  ASSERT_TRUE(built.ok()) << built.status();
  Motion m{"named", *built, 30.0, testing::RandomPose(*built, 3)};
  const Motion b = ParseOrDie(WriteBvh(m));
  const auto pa = Positions(m, 0);
  const auto pb = Positions(b, 0);
  EXPECT_EQ(pa.size(), pb.size());
  for (const auto& [name, position] : pa) {
    ASSERT_TRUE(pb.count(name)) << name;
    EXPECT_THAT(pb.at(name), VectorNear(position, kRoundTripPositionTolM)) << name;
  }
}

TEST(WriteBvh, NamesThatAreNotTokensStayUniqueWhenWritten) {
  // "left hand" must be written as one token; "left_hand" already exists, and a control byte
  // becomes '_' too (the bvh_fuzzer's finding: root "r\x0e" next to joint "r_").
  Skeleton random = testing::RandomSkeleton(5, 4);
  RawSkeleton raw = random.raw();
  ASSERT_GE(raw.joints.size(), 4u);
  raw.joints[0].name = "r\x0e";
  raw.joints[1].name = "r_";
  raw.joints[2].name = "left hand";
  raw.joints[3].name = "left_hand";
  absl::StatusOr<Skeleton> built = BuildSkeleton(raw);
  ASSERT_TRUE(built.ok()) << built.status();
  Motion m{"names", *built, 30.0, testing::RandomPose(*built, 2)};
  const Motion b = ParseOrDie(WriteBvh(m));
  ASSERT_EQ(b.skeleton.num_joints(), built->num_joints());
  EXPECT_EQ(b.skeleton.joint(0).name, "r__2");
  EXPECT_EQ(b.skeleton.joint(1).name, "r_");
  EXPECT_EQ(b.skeleton.joint(2).name, "left_hand_2");
  EXPECT_EQ(b.skeleton.joint(3).name, "left_hand");
  const auto pa = Positions(m, 0);
  const auto pb = Positions(b, 0);
  EXPECT_THAT(pb.at("left_hand_2"), VectorNear(pa.at("left hand"), kRoundTripPositionTolM));
  EXPECT_THAT(pb.at("left_hand"), VectorNear(pa.at("left_hand"), kRoundTripPositionTolM));
}

TEST(WriteBvh, ReexpressedAngleCurvesStayContinuous) {
  Skeleton s = testing::RandomSkeleton(11, 8);
  const std::vector<double> from = testing::RandomPose(s, 1, 0.5);
  const std::vector<double> to = testing::RandomPose(s, 2, 0.5);
  Motion m{"smooth", s, 60.0, {}};
  const int kFrames = 100;
  for (int f = 0; f < kFrames; ++f) {
    const double t = static_cast<double>(f) / (kFrames - 1);
    for (int d = 0; d < s.num_dofs(); ++d) m.poses.push_back((1 - t) * from[d] + t * to[d]);
  }
  const Motion b = ParseOrDie(WriteBvh(m));
  ASSERT_EQ(b.num_frames(), kFrames);
  for (int d = 0; d < b.num_dofs(); ++d) {
    if (!IsRotation(b.skeleton.dofs()[d].type)) continue;
    for (int f = 1; f < kFrames; ++f) {
      EXPECT_LT(std::abs(b.frame(f)[d] - b.frame(f - 1)[d]), DegToRad(5))
          << b.skeleton.dof_names()[d] << " frame " << f;
    }
  }
}

TEST(WriteBvh, WrittenFileHasBalancedBracesAndOneLinePerFrame) {
  Skeleton s = testing::RandomSkeleton(5, 10);
  Motion m{"random", s, 25.0, {}};
  for (int f = 0; f < 3; ++f) {
    const std::vector<double> pose = testing::RandomPose(s, f);
    m.poses.insert(m.poses.end(), pose.begin(), pose.end());
  }
  const std::string text = WriteBvh(m);
  EXPECT_EQ(std::count(text.begin(), text.end(), '{'), std::count(text.begin(), text.end(), '}'));
  EXPECT_THAT(text, HasSubstr("MOTION\nFrames: 3\nFrame Time: 0.04\n"));
  const size_t motion = text.find("MOTION\n");
  EXPECT_EQ(std::count(text.begin() + motion, text.end(), '\n'), 3 + 3);
}

}  // namespace
}  // namespace posecast
