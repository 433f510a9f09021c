#include "posecast/core/asf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/file_io.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using ::posecast::testing::kPositionTolM;
using ::posecast::testing::QuaternionNear;
using ::posecast::testing::VectorNear;
using ::testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeg = kPi / 180.0;

// A valid two-bone ASF; the invalid cases below edit one line of it (line numbers matter).
constexpr const char* kMiniLines[] = {
    ":version 1.10",              // 1
    ":name mini",                 // 2
    ":units",                     // 3
    "  mass 1.0",                 // 4
    "  length 1.0",               // 5
    "  angle deg",                // 6
    ":documentation",             // 7
    "  free text",                // 8
    ":root",                      // 9
    "  order TX TY TZ RX RY RZ",  // 10
    "  axis XYZ",                 // 11
    "  position 0 0 0",           // 12
    "  orientation 0 0 0",        // 13
    ":bonedata",                  // 14
    "  begin",                    // 15
    "    id 1",                   // 16
    "    name a",                 // 17
    "    direction 0 1 0",        // 18
    "    length 2",               // 19
    "    axis 0 0 0 XYZ",         // 20
    "    dof rx ry rz",           // 21
    "    limits (-10 10)",        // 22
    "           (-20 20)",        // 23
    "           (-30 30)",        // 24
    "  end",                      // 25
    "  begin",                    // 26
    "    id 2",                   // 27
    "    name b",                 // 28
    "    direction 1 0 0",        // 29
    "    length 1",               // 30
    "    axis 0 0 0 XYZ",         // 31
    "    dof rx",                 // 32
    "    limits (-inf inf)",      // 33
    "  end",                      // 34
    ":hierarchy",                 // 35
    "  begin",                    // 36
    "    root a",                 // 37
    "    a b",                    // 38
    "  end",                      // 39
};
constexpr int kMiniLineCount = sizeof(kMiniLines) / sizeof(kMiniLines[0]);

struct Edit {
  int line;                 // 1-based line of kMiniLines to replace
  const char* replacement;  // nullptr deletes the line; may hold several lines
};

std::string Mini(std::vector<Edit> edits = {}, const char* appended = nullptr) {
  std::string text;
  for (int i = 1; i <= kMiniLineCount; ++i) {
    bool replaced = false;
    for (const Edit& e : edits) {
      if (e.line != i) continue;
      replaced = true;
      if (e.replacement != nullptr) {
        text += e.replacement;
        text += "\n";
      }
    }
    if (!replaced) {
      text += kMiniLines[i - 1];
      text += "\n";
    }
  }
  if (appended != nullptr) text += appended;
  return text;
}

std::string FixturePath(const std::string& name) {
  return ::posecast::testing::TestDataDir() + "/acclaim/" + name;
}

std::string ReadText(const std::string& path) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  return bytes.ok() ? *bytes : std::string();
}

// --- Invalid input -----------------------------------------------------------------------------

struct InvalidCase {
  const char* what;
  std::string text;
  const char* message;  // "<line>: expected ..." after "mini.asf:"
};

std::vector<InvalidCase> InvalidCases() {
  return {
      {"text before any section", Mini({{1, "hello\n:version 1.10"}}),
       "1: expected a section keyword (':version', ':name', ':units', ':documentation', ':root', "
       "':bonedata', ':hierarchy'), got 'hello'"},
      {"unknown section", Mini({{7, ":bogus"}}), "7: expected a known section"},
      {"version without value", Mini({{1, ":version"}}),
       "1: expected one version number after ':version'"},
      {"repeated section", Mini({}, ":units\n  length 1\n"),
       "40: expected each section once; ':units' was already given at line 3"},
      {"tokens after a section keyword", Mini({{9, ":root now"}}),
       "9: expected nothing after ':root', got 'now'"},
      {"unknown units keyword", Mini({{4, "  weight 1"}}),
       "4: expected 'mass', 'length' or 'angle' in :units, got 'weight'"},
      {"zero length unit", Mini({{5, "  length 0"}}),
       "5: expected a positive 'length' unit, got '0'"},
      {"units length without number", Mini({{5, "  length"}}),
       "5: expected 1 number after 'length', got 0"},
      {"unknown angle unit", Mini({{6, "  angle grad"}}), "6: expected 'angle deg' or 'angle rad'"},
      {"repeated units keyword", Mini({{6, "  angle deg\n  angle rad"}}),
       "7: expected one 'angle' in :units, got it again"},
      {"unknown root keyword", Mini({{12, "  place 0 0 0"}}),
       "12: expected 'order', 'axis', 'position' or 'orientation' in :root, got 'place'"},
      {"unknown root DOF", Mini({{10, "  order TX TQ"}}),
       "10: expected DOFs TX, TY, TZ, RX, RY, RZ after 'order', got 'TQ'"},
      {"repeated root DOF", Mini({{10, "  order TX RX TX"}}),
       "10: expected each DOF once after 'order', 'TX' is repeated"},
      {"unknown root axis letters", Mini({{11, "  axis XXZ"}}),
       "11: expected 'axis' followed by three distinct letters X, Y, Z"},
      {"root without order", Mini({{10, nullptr}}), "9: expected 'order' in :root"},
      {"root without axis", Mini({{11, nullptr}}), "9: expected 'axis' in :root"},
      {"root position with two numbers", Mini({{12, "  position 0 0"}}),
       "12: expected 3 numbers after 'position', got 2"},
      {"non-numeric orientation", Mini({{13, "  orientation 0 x 0"}}),
       "13: expected a finite number (magnitude at most 1e15) after 'orientation', got 'x'"},
      {"repeated root keyword", Mini({{13, "  orientation 0 0 0\n  position 1 1 1"}}),
       "14: expected one 'position' in :root, got it again"},
      {"no begin in bonedata", Mini({{15, "  bogin"}}),
       "15: expected 'begin' starting a bone in :bonedata, got 'bogin'"},
      {"unknown bone keyword", Mini({{16, "    ident 1"}}),
       "16: expected a bone field ('id', 'name', 'direction', 'length', 'axis', 'dof', 'limits', "
       "'bodymass', 'cofmass') or 'end', got 'ident'"},
      {"bone without id", Mini({{16, nullptr}}),
       "24: expected 'id' in the bone that begins at line 15"},
      {"bone without name", Mini({{17, nullptr}}),
       "24: expected 'name' in the bone that begins at line 15"},
      {"bone without direction", Mini({{18, nullptr}}),
       "24: expected 'direction' in the bone that begins at line 15"},
      {"bone without length", Mini({{19, nullptr}}),
       "24: expected 'length' in the bone that begins at line 15"},
      {"bone without axis", Mini({{20, nullptr}}),
       "24: expected 'axis' in the bone that begins at line 15"},
      {"bone without end", Mini({{25, nullptr}}),
       "25: expected 'end' closing the bone that begins at line 15, got 'begin'"},
      {"section inside a bone", Mini({{34, nullptr}}),
       "34: expected 'end' closing the bone that begins at line 26, got ':hierarchy'"},
      {"file ends inside a bone",
       Mini({{25, "  end\n  begin\n    id 9"},
             {26, nullptr},
             {27, nullptr},
             {28, nullptr},
             {29, nullptr},
             {30, nullptr},
             {31, nullptr},
             {32, nullptr},
             {33, nullptr},
             {34, nullptr},
             {35, nullptr},
             {36, nullptr},
             {37, nullptr},
             {38, nullptr},
             {39, nullptr}}),
       "27: expected 'end' closing the bone that begins at line 26 before the end of the file"},
      {"negative id", Mini({{16, "    id -1"}}),
       "16: expected 'id' followed by one non-negative integer"},
      {"name starting with a comment sign", Mini({{17, "    name #a"}}),
       "17: expected a bone name not starting with ':' or '#', got '#a'"},
      {"huge number", Mini({{19, "    length 1e16"}}),
       "19: expected a finite number (magnitude at most 1e15) after 'length', got '1e16'"},
      {"name with two tokens", Mini({{17, "    name a b"}}),
       "17: expected 'name' followed by one name"},
      {"direction with two numbers", Mini({{18, "    direction 0 1"}}),
       "18: expected 3 numbers after 'direction', got 2"},
      {"non-numeric direction", Mini({{18, "    direction 0 one 0"}}),
       "18: expected a finite number (magnitude at most 1e15) after 'direction', got 'one'"},
      {"zero direction", Mini({{18, "    direction 0 0 0"}}),
       "18: expected a unit 'direction' vector, got one of length 0"},
      {"non-unit direction", Mini({{18, "    direction 0 2 0"}}),
       "18: expected a unit 'direction' vector, got one of length 2"},
      {"infinite direction", Mini({{18, "    direction 0 inf 0"}}),
       "18: expected a finite number (magnitude at most 1e15) after 'direction', got 'inf'"},
      {"zero length", Mini({{19, "    length 0"}}), "19: expected a positive 'length', got '0'"},
      {"negative length", Mini({{19, "    length -2"}}),
       "19: expected a positive 'length', got '-2'"},
      {"non-numeric length", Mini({{19, "    length abc"}}),
       "19: expected a finite number (magnitude at most 1e15) after 'length', got 'abc'"},
      {"length too long in metres", Mini({{5, "  length 1e-300"}, {19, "    length 1e15"}}),
       "19: expected a 'length' that is positive and finite in metres"},
      {"unknown axis letters", Mini({{20, "    axis 0 0 0 XYW"}}),
       "20: expected 'axis' followed by three angles and three distinct letters X, Y, Z"},
      {"axis with two angles", Mini({{20, "    axis 0 0 XYZ"}}),
       "20: expected 'axis' followed by three angles and three distinct letters X, Y, Z"},
      {"non-numeric axis angle", Mini({{20, "    axis 0 a 0 XYZ"}}),
       "20: expected a finite number (magnitude at most 1e15) after 'axis', got 'a'"},
      {"unknown DOF", Mini({{21, "    dof rx rq ry"}}),
       "21: expected rotation DOFs rx, ry, rz after 'dof', got 'rq'"},
      {"translation DOF on a bone", Mini({{21, "    dof tx ry rz"}}),
       "21: expected rotation DOFs rx, ry, rz after 'dof', got 'tx'"},
      {"repeated DOF", Mini({{21, "    dof rx rx ry"}}),
       "21: expected each DOF once after 'dof', 'rx' is repeated"},
      {"empty DOF list", Mini({{21, "    dof"}}), "21: expected at least one DOF after 'dof'"},
      {"fewer limits than DOFs", Mini({{24, nullptr}}),
       "22: expected 3 limit pairs (one per DOF), got 2"},
      {"more limits than DOFs", Mini({{24, "           (-30 30)\n           (-1 1)"}}),
       "22: expected 3 limit pairs (one per DOF), got 4"},
      {"unclosed limit pair", Mini({{23, "           (-20 20"}}),
       "23: expected ')' closing limit pair \"(min max)\""},
      {"limit pair with one number", Mini({{23, "           (-20)"}}),
       "23: expected two numbers in limit pair \"(min max)\""},
      {"limit without parenthesis", Mini({{22, "    limits -10 10"}}),
       "22: expected '(' starting a limit pair \"(min max)\", got '-10 10'"},
      {"non-numeric limit", Mini({{23, "           (-20 abc)"}}),
       "23: expected a number (magnitude at most 1e15) or inf in limit pair \"(min max)\", got "
       "'abc'"},
      {"limit min above max", Mini({{23, "           (20 -20)"}}),
       "23: expected limit min <= max, got (20 -20)"},
      {"limits without dof", Mini({{32, nullptr}}), "32: expected 'dof' before 'limits'"},
      {"repeated bone field", Mini({{16, "    id 1\n    id 3"}}),
       "17: expected one 'id' per bone, got it again"},
      {"duplicate bone name", Mini({{28, "    name a"}}),
       "28: expected unique bone names; 'a' is already defined at line 17"},
      {"bone named root", Mini({{17, "    name root"}, {37, "    root b"}, {38, nullptr}}),
       "17: expected a bone name other than 'root'"},
      {"hierarchy without begin", Mini({{36, "  start"}}),
       "36: expected 'begin' after ':hierarchy'"},
      {"hierarchy without end", Mini({{39, nullptr}}),
       "38: expected 'end' closing :hierarchy before the end of the file"},
      {"section inside the hierarchy", Mini({{39, ":units"}}),
       "39: expected 'end' closing :hierarchy, got ':units'"},
      {"hierarchy line with a parent only", Mini({{38, "    a b\n    a"}}),
       "39: expected a parent followed by its children, got only 'a'"},
      {"text after the hierarchy", Mini({}, "junk\n"),
       "40: expected a section keyword after the :hierarchy 'end', got 'junk'"},
      {"unknown parent", Mini({{38, "    c b"}}),
       "38: expected 'root' or a bone from :bonedata as parent, got 'c'"},
      {"unknown child", Mini({{38, "    a b c"}}),
       "38: expected a bone from :bonedata as child, got 'c'"},
      {"root as a child", Mini({{38, "    a b root"}}), "38: expected 'root' not to be a child"},
      {"bone with two parents", Mini({{38, "    a b\n    root b"}}),
       "39: expected one parent per bone; 'b' already has a parent at line 38"},
      {"bone missing from the hierarchy", Mini({{38, nullptr}}),
       "28: expected bone 'b' to be a child in :hierarchy"},
      {"cycle", Mini({{37, "    b a"}}),
       "37: expected a hierarchy without cycles; bone 'a' is not connected to 'root'"},
      {"bone its own parent", Mini({{38, "    b b"}}),
       "38: expected a hierarchy without cycles; bone 'b' is not connected to 'root'"},
      {"no root section",
       Mini({{9, nullptr}, {10, nullptr}, {11, nullptr}, {12, nullptr}, {13, nullptr}}),
       "34: expected a ':root' section"},
      {"no hierarchy section",
       Mini({{35, nullptr}, {36, nullptr}, {37, nullptr}, {38, nullptr}, {39, nullptr}}),
       "34: expected a ':hierarchy' section"},
      {"bone named like an end site",
       Mini({{17, "    name b_end"}, {37, "    root b_end"}, {38, "    b_end b"}}),
       "17: expected no bone named 'b_end': it names the end site of leaf bone 'b'"},
  };
}

TEST(ParseAsfTest, RejectsEveryInvalidCaseWithFileLineAndExpectation) {
  for (const InvalidCase& c : InvalidCases()) {
    SCOPED_TRACE(c.what);
    absl::StatusOr<Skeleton> skeleton = ParseAsf(c.text, "mini.asf");
    ASSERT_FALSE(skeleton.ok()) << c.text;
    EXPECT_EQ(skeleton.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(skeleton.status().message(), HasSubstr(std::string("mini.asf:") + c.message));
  }
}

TEST(ParseAsfTest, EveryInvalidCaseFailsAlsoWithCrlf) {
  for (const InvalidCase& c : InvalidCases()) {
    SCOPED_TRACE(c.what);
    std::string crlf;
    for (char ch : c.text) {
      if (ch == '\n') crlf.push_back('\r');
      crlf.push_back(ch);
    }
    absl::StatusOr<Skeleton> skeleton = ParseAsf(crlf, "mini.asf");
    ASSERT_FALSE(skeleton.ok());
    EXPECT_THAT(skeleton.status().message(), HasSubstr(std::string("mini.asf:") + c.message));
  }
}

TEST(ReadAsfTest, MissingFileNamesThePath) {
  absl::StatusOr<Skeleton> skeleton = ReadAsf("/nonexistent/dir/none.asf");
  ASSERT_FALSE(skeleton.ok());
  EXPECT_THAT(skeleton.status().message(), HasSubstr("/nonexistent/dir/none.asf"));
}

// --- Valid input -------------------------------------------------------------------------------

TEST(ParseAsfTest, MiniBaseIsValid) {
  absl::StatusOr<Skeleton> skeleton = ParseAsf(Mini(), "mini.asf");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  EXPECT_EQ(skeleton->num_joints(), 3);
  EXPECT_EQ(skeleton->num_dofs(), 10);
  EXPECT_EQ(skeleton->name(), "mini");
  // length 1.0: one inch.
  EXPECT_DOUBLE_EQ(skeleton->units().length_to_m, 0.0254);
  EXPECT_DOUBLE_EQ(skeleton->joint(1).asf->length_m, 2 * 0.0254);
  const Dof& b_rx = skeleton->dofs()[*skeleton->FindDof("b.rx")];
  EXPECT_EQ(b_rx.limit_min, -kInf);
  EXPECT_EQ(b_rx.limit_max, kInf);
}

TEST(ParseAsfTest, ReadsFixtureValues) {
  absl::StatusOr<Skeleton> s = ReadAsf(FixturePath("tiny.asf"));
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->name(), "tiny");
  const double l2m = 0.0254 / 0.5;
  EXPECT_DOUBLE_EQ(s->units().length_to_m, l2m);
  EXPECT_TRUE(s->units().angles_in_degrees);

  ASSERT_EQ(s->num_joints(), 6);
  const std::vector<std::string> names = {"root", "hip", "knee", "foot", "spine", "arm"};
  const std::vector<int> parents = {-1, 0, 1, 2, 0, 4};
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(s->joint_name(j), names[j]);
    EXPECT_EQ(s->parent(j), parents[j]);
  }
  const std::vector<std::string> dof_names = {
      "root.tx", "root.ty", "root.tz", "root.rx", "root.ry",  "root.rz",  "hip.rx",  "hip.ry",
      "hip.rz",  "knee.rx", "foot.rz", "foot.rx", "spine.ry", "spine.rx", "spine.rz"};
  EXPECT_EQ(s->dof_names(), dof_names);

  // Root: position in metres, orientation as the root's axis rotation.
  const RawJoint& root = s->joint(0);
  EXPECT_THAT(root.offset_m, VectorNear(Eigen::Vector3d(1, 2, 3) * l2m, 1e-15));
  EXPECT_EQ(root.rotation_order, EulerOrder::kZYX);
  ASSERT_TRUE(root.asf.has_value());
  EXPECT_EQ(root.asf->axis_order, EulerOrder::kZYX);
  EXPECT_THAT(root.asf->axis_rad, VectorNear(Eigen::Vector3d(30, -20, 10) * kDeg, 1e-15));
  const Eigen::Quaterniond c_root = Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(-20 * kDeg, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(10 * kDeg, Eigen::Vector3d::UnitX());
  EXPECT_THAT(root.pre_rotation, QuaternionNear(c_root, 1e-14));

  // knee: `axis 10 20 30 ZXY` applies Z(10) first, then X(20), then Y(30).
  const RawJoint& knee = s->joint(2);
  ASSERT_TRUE(knee.asf.has_value());
  EXPECT_EQ(knee.asf->id, 2);
  EXPECT_EQ(knee.asf->axis_order, EulerOrder::kYXZ);
  EXPECT_THAT(knee.asf->axis_rad, VectorNear(Eigen::Vector3d(30, 20, 10) * kDeg, 1e-15));
  EXPECT_THAT(knee.asf->direction, VectorNear(Eigen::Vector3d(0.6, -0.8, 0), 1e-15));
  EXPECT_DOUBLE_EQ(knee.asf->length_m, 2.5 * l2m);
  // The knee sits at the hip's tip: C_hip⁻¹ · d_hip · l_hip.
  const Eigen::Quaterniond c_hip(Eigen::AngleAxisd(15 * kDeg, Eigen::Vector3d::UnitZ()));
  EXPECT_THAT(knee.offset_m,
              VectorNear(c_hip.conjugate() * Eigen::Vector3d(0, -2 * l2m, 0), 1e-15));
  const Eigen::Quaterniond c_knee = Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(20 * kDeg, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(10 * kDeg, Eigen::Vector3d::UnitZ());
  EXPECT_THAT(knee.pre_rotation, QuaternionNear(c_hip.conjugate() * c_knee, 1e-14));
  // Children of the root start at the root's origin.
  EXPECT_THAT(s->joint(1).offset_m, VectorNear(Eigen::Vector3d::Zero(), 0));
  EXPECT_THAT(s->joint(4).offset_m, VectorNear(Eigen::Vector3d::Zero(), 0));

  // DOF rotation orders follow the dof lists' application order.
  EXPECT_EQ(s->joint(1).rotation_order, EulerOrder::kZYX);  // rx ry rz
  EXPECT_EQ(s->joint(2).rotation_order, EulerOrder::kZYX);  // rx
  EXPECT_EQ(s->joint(3).rotation_order, EulerOrder::kYXZ);  // rz rx: Z applied before X
  EXPECT_EQ(s->joint(4).rotation_order, EulerOrder::kZXY);  // ry rx rz
  EXPECT_TRUE(s->joint(5).dofs.empty());

  // Limits in radians, infinities kept, two pairs on one line read in order.
  auto limits = [&](const char* dof) {
    const Dof& d = s->dofs()[*s->FindDof(dof)];
    return std::make_pair(d.limit_min, d.limit_max);
  };
  EXPECT_DOUBLE_EQ(limits("hip.rx").first, -kPi / 2);
  EXPECT_DOUBLE_EQ(limits("hip.rx").second, kPi / 2);
  EXPECT_DOUBLE_EQ(limits("hip.ry").second, 45 * kDeg);
  EXPECT_EQ(limits("hip.rz").first, -kInf);
  EXPECT_EQ(limits("hip.rz").second, kInf);
  EXPECT_DOUBLE_EQ(limits("knee.rx").first, 0.0);
  EXPECT_DOUBLE_EQ(limits("knee.rx").second, 150 * kDeg);
  EXPECT_DOUBLE_EQ(limits("foot.rz").first, -30 * kDeg);
  EXPECT_DOUBLE_EQ(limits("foot.rx").first, -20 * kDeg);
  EXPECT_DOUBLE_EQ(limits("foot.rx").second, 60 * kDeg);
  EXPECT_DOUBLE_EQ(limits("spine.rz").second, 10 * kDeg);
  EXPECT_EQ(limits("root.tx").first, -kInf);

  // Leaf bones end in "<bone>_end" at their tip.
  ASSERT_EQ(s->num_end_sites(), 2);
  EXPECT_EQ(s->end_site(0).name, "foot_end");
  EXPECT_EQ(s->end_site(0).parent, 3);
  EXPECT_EQ(s->end_site(1).name, "arm_end");
  EXPECT_EQ(s->end_site(1).parent, 5);
  const Eigen::Quaterniond c_arm(Eigen::AngleAxisd(-40 * kDeg, Eigen::Vector3d::UnitZ()));
  EXPECT_THAT(s->end_site(1).offset_m,
              VectorNear(c_arm.conjugate() * Eigen::Vector3d(0.8, 0, 0.6) * 1.2 * l2m, 1e-15));
}

TEST(ParseAsfTest, RadianUnitsAreNotConverted) {
  absl::StatusOr<Skeleton> s =
      ParseAsf(Mini({{6, "  angle rad"}, {20, "    axis 0 0 0.5 XYZ"}}), "mini.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_FALSE(s->units().angles_in_degrees);
  EXPECT_DOUBLE_EQ(s->dofs()[*s->FindDof("a.rx")].limit_min, -10.0);
  EXPECT_DOUBLE_EQ(s->joint(1).asf->axis_rad[0], 0.5);  // Z comes first in kZYX
}

TEST(ParseAsfTest, UnitsAfterBonedataStillApply) {
  std::string text = Mini({{3, nullptr}, {4, nullptr}, {5, nullptr}, {6, nullptr}},
                          ":units\n  length 0.45\n  angle rad\n");
  absl::StatusOr<Skeleton> s = ParseAsf(text, "mini.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_DOUBLE_EQ(s->joint(1).asf->length_m, 2 * 0.0254 / 0.45);
  EXPECT_DOUBLE_EQ(s->dofs()[*s->FindDof("a.rx")].limit_min, -10.0);
}

TEST(ParseAsfTest, AcceptsCaseVariantsAndSparseRoot) {
  // Lower-case order letters, no position/orientation, comments between fields.
  absl::StatusOr<Skeleton> s = ParseAsf(Mini({{10, "  order rx ry rz tx"},
                                              {11, "  axis xzy\n# a comment"},
                                              {12, nullptr},
                                              {13, nullptr},
                                              {33, "    limits (-INF +inf)"}}),
                                        "mini.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->dof_count(0), 4);
  EXPECT_EQ(s->dof_names()[3], "root.tx");
  EXPECT_EQ(s->joint(0).asf->axis_order, EulerOrder::kYZX);
  EXPECT_THAT(s->joint(0).offset_m, VectorNear(Eigen::Vector3d::Zero(), 0));
}

// --- Forward kinematics against the CMU formula -----------------------------------------------

Eigen::Quaterniond AboutAxis(Axis axis, double angle) {
  const Eigen::Vector3d unit = axis == Axis::kX   ? Eigen::Vector3d::UnitX()
                               : axis == Axis::kY ? Eigen::Vector3d::UnitY()
                                                  : Eigen::Vector3d::UnitZ();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, unit));
}

// C_b from the bone's `axis` data: the matrix-product-order angles multiplied left to right.
Eigen::Quaterniond AxisRotation(const AsfBone& asf) {
  const std::array<Axis, 3> axes = EulerAxes(asf.axis_order);
  return AboutAxis(axes[0], asf.axis_rad[0]) * AboutAxis(axes[1], asf.axis_rad[1]) *
         AboutAxis(axes[2], asf.axis_rad[2]);
}

struct CmuPose {
  std::vector<Eigen::Vector3d> origin;     // per joint: the parent bone's tip (root: its position)
  std::vector<Eigen::Quaterniond> global;  // G_b
  std::vector<Eigen::Vector3d> tip;
};

// The CMU convention, written directly: M_b applies the DOF rotations in `dof` order,
// G_b = G_parent · C_b · M_b · C_b⁻¹ and tip_b = tip_parent + l_b · G_b · d_b.
CmuPose CmuReference(const Skeleton& s, const std::vector<double>& pose) {
  CmuPose out;
  const int n = s.num_joints();
  out.origin.resize(n);
  out.global.resize(n);
  out.tip.resize(n);
  for (int j = 0; j < n; ++j) {
    const RawJoint& joint = s.joint(j);
    const Eigen::Quaterniond c = AxisRotation(*joint.asf);
    Eigen::Quaterniond m = Eigen::Quaterniond::Identity();
    Eigen::Vector3d translation = joint.offset_m;
    for (int k = 0; k < s.dof_count(j); ++k) {
      const Dof& dof = s.dofs()[s.first_dof(j) + k];
      const double v = pose[s.first_dof(j) + k];
      if (IsRotation(dof.type)) {
        m = AboutAxis(DofAxis(dof.type), v) * m;
      } else {
        translation[static_cast<int>(DofAxis(dof.type))] = v;
      }
    }
    const int p = s.parent(j);
    if (p < 0) {
      out.global[j] = c * m * c.conjugate();
      out.origin[j] = translation;
      out.tip[j] = translation;
    } else {
      out.global[j] = out.global[p] * c * m * c.conjugate();
      out.origin[j] = out.tip[p];
      out.tip[j] = out.origin[j] + joint.asf->length_m * (out.global[j] * joint.asf->direction);
    }
  }
  return out;
}

std::vector<double> RandomAsfPose(const Skeleton& s, std::mt19937* rng) {
  std::uniform_real_distribution<double> angle(-2.0, 2.0);
  std::uniform_real_distribution<double> position(-1.0, 1.0);
  std::vector<double> pose(s.num_dofs());
  for (int d = 0; d < s.num_dofs(); ++d) {
    pose[d] = IsRotation(s.dofs()[d].type) ? angle(*rng) : position(*rng);
  }
  return pose;
}

void ExpectFkMatchesCmu(const Skeleton& s, uint32_t seed, int poses) {
  std::mt19937 rng(seed);
  GlobalPose global(s);
  for (int i = 0; i < poses; ++i) {
    std::vector<double> pose = i == 0 ? s.RestPose() : RandomAsfPose(s, &rng);
    ASSERT_TRUE(ForwardKinematics(s, pose, &global));
    const CmuPose ref = CmuReference(s, pose);
    for (int j = 0; j < s.num_joints(); ++j) {
      SCOPED_TRACE(s.joint_name(j));
      EXPECT_THAT(global.joints[j].translation_m, VectorNear(ref.origin[j], kPositionTolM));
      // The joint frame is the CMU global rotation followed by the bone's axis frame.
      EXPECT_THAT(global.joints[j].rotation,
                  QuaternionNear(ref.global[j] * AxisRotation(*s.joint(j).asf), 1e-12));
    }
    for (int e = 0; e < s.num_end_sites(); ++e) {
      const RawEndSite& site = s.end_site(e);
      SCOPED_TRACE(site.name);
      EXPECT_EQ(site.name, s.joint_name(site.parent) + "_end");
      EXPECT_TRUE(s.children(site.parent).empty());
      EXPECT_THAT(global.end_sites_m[e], VectorNear(ref.tip[site.parent], kPositionTolM));
    }
  }
}

TEST(AsfForwardKinematicsTest, FixtureMatchesCmuFormula) {
  absl::StatusOr<Skeleton> s = ReadAsf(FixturePath("tiny.asf"));
  ASSERT_TRUE(s.ok()) << s.status();
  ExpectFkMatchesCmu(*s, 7, 50);
}

TEST(AsfForwardKinematicsTest, RestPoseTipsFollowDirections) {
  // At rest (DOFs zero, root at its position), every tip is the sum of the bones' vectors along
  // the chain, rotated only by the root orientation.
  absl::StatusOr<Skeleton> s = ReadAsf(FixturePath("tiny.asf"));
  ASSERT_TRUE(s.ok()) << s.status();
  std::vector<double> pose(s->num_dofs(), 0.0);
  GlobalPose global(*s);
  ASSERT_TRUE(ForwardKinematics(*s, pose, &global));
  const double l2m = 0.0254 / 0.5;
  const Eigen::Vector3d foot_end =
      (Eigen::Vector3d(0, -1, 0) * 2 + Eigen::Vector3d(0.6, -0.8, 0) * 2.5 +
       Eigen::Vector3d(0, 0, 1) * 0.5) *
      l2m;
  EXPECT_THAT(global.end_sites_m[*s->FindEndSite("foot_end")], VectorNear(foot_end, 1e-12));
}

TEST(AsfForwardKinematicsTest, CmuSubject02MatchesCmuFormula) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  ExpectFkMatchesCmu(*s, 11, 30);
}

TEST(ParseAsfTest, CmuSubject02LayoutAndUnits) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->name(), "VICON");
  EXPECT_EQ(s->num_joints(), 31);
  EXPECT_EQ(s->num_dofs(), 62);
  EXPECT_EQ(s->num_end_sites(), 7);  // toes, head, fingers and thumbs
  const double l2m = 0.0254 / 0.45;
  EXPECT_DOUBLE_EQ(s->units().length_to_m, l2m);
  EXPECT_NEAR(l2m, 0.056444, 1e-6);
  const std::vector<std::string> first = {"root",  "lhipjoint", "lfemur",   "ltibia",
                                          "lfoot", "ltoes",     "rhipjoint"};
  for (size_t j = 0; j < first.size(); ++j) EXPECT_EQ(s->joint_name(j), first[j]);
  EXPECT_EQ(s->dof_names()[0], "root.tx");
  EXPECT_EQ(s->dof_names()[6], "lfemur.rx");
  const RawJoint& lfemur = s->joint(*s->FindJoint("lfemur"));
  EXPECT_DOUBLE_EQ(lfemur.asf->length_m, 7.59371 * l2m);
  EXPECT_THAT(lfemur.asf->direction,
              VectorNear(Eigen::Vector3d(0.34202, -0.939693, 0).normalized(), 1e-15));
  EXPECT_THAT(lfemur.asf->axis_rad, VectorNear(Eigen::Vector3d(20, 0, 0) * kDeg, 1e-15));
  EXPECT_DOUBLE_EQ(s->dofs()[6].limit_min, -160 * kDeg);
  EXPECT_DOUBLE_EQ(s->dofs()[6].limit_max, 20 * kDeg);
}

TEST(ParseAsfTest, CmuSubject03CrlfParses) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/03/03.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->num_dofs(), 62);
  ExpectFkMatchesCmu(*s, 3, 5);
}

TEST(ParseAsfTest, AllCmuSkeletonsParse) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  int parsed = 0;
  for (const ::posecast::testing::ManifestRow& row : ::posecast::testing::ReadManifest(data)) {
    if (row.format != "ASF") continue;
    SCOPED_TRACE(row.path);
    absl::StatusOr<Skeleton> s = ReadAsf(data + "/" + row.path);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_EQ(s->num_dofs(), 62);
    ++parsed;
  }
  EXPECT_GT(parsed, 0);
}

void ExpectSameSkeleton(const Skeleton& a, const Skeleton& b, double tol) {
  std::string difference;
  EXPECT_TRUE(a.SameTopology(b, &difference)) << difference;
  ASSERT_EQ(a.num_dofs(), b.num_dofs());
  EXPECT_EQ(a.name(), b.name());
  EXPECT_NEAR(a.units().length_to_m, b.units().length_to_m, 1e-15);
  EXPECT_EQ(a.units().angles_in_degrees, b.units().angles_in_degrees);
  for (int d = 0; d < a.num_dofs(); ++d) {
    EXPECT_EQ(a.dofs()[d].type, b.dofs()[d].type);
    for (auto [x, y] : {std::pair{a.dofs()[d].limit_min, b.dofs()[d].limit_min},
                        std::pair{a.dofs()[d].limit_max, b.dofs()[d].limit_max}}) {
      if (std::isinf(x)) {
        EXPECT_EQ(x, y) << a.dof_names()[d];
      } else {
        EXPECT_NEAR(x, y, tol) << a.dof_names()[d];
      }
    }
  }
  ASSERT_EQ(a.num_end_sites(), b.num_end_sites());
  for (int e = 0; e < a.num_end_sites(); ++e) {
    EXPECT_EQ(a.end_site(e).name, b.end_site(e).name);
  }
  std::mt19937 rng(5);
  GlobalPose ga(a), gb(b);
  for (int i = 0; i < 20; ++i) {
    const std::vector<double> pose = RandomAsfPose(a, &rng);
    ASSERT_TRUE(ForwardKinematics(a, pose, &ga));
    ASSERT_TRUE(ForwardKinematics(b, pose, &gb));
    for (int j = 0; j < a.num_joints(); ++j) {
      EXPECT_THAT(gb.joints[j].translation_m, VectorNear(ga.joints[j].translation_m, tol));
      EXPECT_THAT(gb.joints[j].rotation, QuaternionNear(ga.joints[j].rotation, 1e-12));
    }
    for (int e = 0; e < a.num_end_sites(); ++e) {
      EXPECT_THAT(gb.end_sites_m[e], VectorNear(ga.end_sites_m[e], tol));
    }
  }
}

TEST(ParseAsfTest, CrlfEqualsLf) {
  absl::StatusOr<Skeleton> lf = ReadAsf(FixturePath("tiny.asf"));
  absl::StatusOr<Skeleton> crlf = ReadAsf(FixturePath("tiny_crlf.asf"));
  ASSERT_TRUE(lf.ok()) << lf.status();
  ASSERT_TRUE(crlf.ok()) << crlf.status();
  ASSERT_NE(ReadText(FixturePath("tiny_crlf.asf")).find("\r\n"), std::string::npos);
  ExpectSameSkeleton(*lf, *crlf, 0.0);
  for (int j = 0; j < lf->num_joints(); ++j) {
    EXPECT_EQ(lf->joint(j).offset_m, crlf->joint(j).offset_m);
    EXPECT_EQ(lf->joint(j).pre_rotation.coeffs(), crlf->joint(j).pre_rotation.coeffs());
  }
}

TEST(ReadAsfTest, ReadsGzip) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("posecast_asf_gz_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "tiny.asf.gz").string();
  ASSERT_TRUE(
      WriteFileBytes(path, posecast::testing::GzipBytes(ReadText(FixturePath("tiny.asf")))).ok());
  absl::StatusOr<Skeleton> gz = ReadAsf(path);
  absl::StatusOr<Skeleton> plain = ReadAsf(FixturePath("tiny.asf"));
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(gz.ok()) << gz.status();
  ASSERT_TRUE(plain.ok()) << plain.status();
  ExpectSameSkeleton(*plain, *gz, 0.0);
}

TEST(ReadAsfTest, ErrorsInGzipNameTheFile) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("posecast_asf_gz_err_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "bad.asf.gz").string();
  ASSERT_TRUE(
      WriteFileBytes(path, posecast::testing::GzipBytes(Mini({{19, "    length 0"}}))).ok());
  absl::StatusOr<Skeleton> s = ReadAsf(path);
  std::filesystem::remove_all(dir);
  ASSERT_FALSE(s.ok());
  EXPECT_THAT(s.status().message(), HasSubstr(path + ":19: expected a positive 'length'"));
}

// --- Writing ----------------------------------------------------------------------------------

TEST(WriteAsfTest, FixtureRoundTrips) {
  absl::StatusOr<Skeleton> s = ReadAsf(FixturePath("tiny.asf"));
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Skeleton> again = ParseAsf(*text, "written.asf");
  ASSERT_TRUE(again.ok()) << again.status() << "\n" << *text;
  ExpectSameSkeleton(*s, *again, 1e-9);
  for (int j = 0; j < s->num_joints(); ++j) {
    EXPECT_EQ(again->joint(j).rotation_order, s->joint(j).rotation_order);
    EXPECT_EQ(again->joint(j).asf->id, s->joint(j).asf->id);
    EXPECT_EQ(again->joint(j).asf->axis_order, s->joint(j).asf->axis_order);
  }
  // Writing the re-read skeleton gives the same text: the writer is a fixed point.
  absl::StatusOr<std::string> text2 = WriteAsf(*again);
  ASSERT_TRUE(text2.ok());
  EXPECT_EQ(*text, *text2);
}

TEST(WriteAsfTest, RadianSkeletonRoundTrips) {
  absl::StatusOr<Skeleton> s = ParseAsf(Mini({{6, "  angle rad"}}), "mini.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_THAT(*text, HasSubstr("angle rad"));
  absl::StatusOr<Skeleton> again = ParseAsf(*text, "written.asf");
  ASSERT_TRUE(again.ok()) << again.status();
  ExpectSameSkeleton(*s, *again, 1e-9);
}

TEST(WriteAsfTest, CmuSubject02RoundTrips) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Skeleton> again = ParseAsf(*text, "written.asf");
  ASSERT_TRUE(again.ok()) << again.status();
  ExpectSameSkeleton(*s, *again, 1e-9);
}

TEST(WriteAsfTest, NameIsWrittenBackAsParsed) {
  // `:name` is the trimmed rest of its line; blanks inside (even a lone CR) are kept.
  absl::StatusOr<Skeleton> s = ParseAsf(Mini({{2, ":name   my\rodd  name  "}}), "mini.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->name(), "my\rodd  name");
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Skeleton> again = ParseAsf(*text, "written.asf");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->name(), s->name());
}

RawSkeleton HandBuilt() {
  RawSkeleton raw;
  raw.name = "hand_built";
  RawJoint root;
  root.name = "root";
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
               {DofType::kRx}, {DofType::kRy}, {DofType::kRz}};
  RawJoint hand;
  hand.name = "hand";
  hand.parent = 0;
  hand.offset_m = Eigen::Vector3d(0, 0.3, 0);
  hand.dofs = {{DofType::kRx}};
  raw.joints = {root, hand};
  return raw;
}

TEST(WriteAsfTest, RefusesJointWithoutAsfDataNamingIt) {
  absl::StatusOr<Skeleton> s = BuildSkeleton(HandBuilt());
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(text.status().message(), HasSubstr("joint 1 'hand' has no ASF bone data"));
}

TEST(WriteAsfTest, RefusesWhatAsfCannotExpress) {
  {
    RawSkeleton raw = HandBuilt();
    raw.joints[0].name = "Hips";
    raw.joints[1].asf = AsfBone{};
    absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_THAT(WriteAsf(*s).status().message(),
                HasSubstr("joint 0 'Hips' is the root; ASF requires it to be named 'root'"));
  }
  {
    RawSkeleton raw = HandBuilt();
    raw.joints[1].asf = AsfBone{};
    raw.joints[1].dofs = {{DofType::kTx}};
    absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_THAT(WriteAsf(*s).status().message(), HasSubstr("joint 1 'hand' has a translation DOF"));
  }
  {
    // rx then rz listed, but Rx · Rz applies Z first: not expressible as an ASF dof line.
    RawSkeleton raw = HandBuilt();
    raw.joints[1].asf = AsfBone{};
    raw.joints[1].dofs = {{DofType::kRx}, {DofType::kRz}};
    raw.joints[1].rotation_order = EulerOrder::kXYZ;
    absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_THAT(WriteAsf(*s).status().message(),
                HasSubstr("joint 1 'hand' has rotation order XYZ"));
  }
  {
    RawSkeleton raw = HandBuilt();
    raw.joints[1].asf = AsfBone{};
    raw.joints[1].name = "#hand";
    absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_THAT(WriteAsf(*s).status().message(),
                HasSubstr("joint 1 '#hand' has a name that cannot be written"));
  }
}

TEST(WriteAsfTest, RefusesNameThatCannotBeReadBack) {
  for (const char* name : {"two\nlines", " padded"}) {
    RawSkeleton raw = HandBuilt();
    raw.name = name;
    raw.joints[1].asf = AsfBone{};
    absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_THAT(WriteAsf(*s).status().message(),
                HasSubstr("the skeleton name must be one line without leading or trailing blanks"));
  }
}

TEST(WriteAsfTest, RootWithoutAsfDataUsesItsPreRotation) {
  RawSkeleton raw = HandBuilt();
  raw.joints[0].pre_rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  raw.joints[0].offset_m = Eigen::Vector3d(0.1, 0.2, 0.3);
  raw.joints[1].asf =
      AsfBone{1, Eigen::Vector3d::UnitY(), 0.3, Eigen::Vector3d::Zero(), EulerOrder::kZYX};
  raw.joints[1].pre_rotation = raw.joints[0].pre_rotation.conjugate();
  raw.joints[1].offset_m = Eigen::Vector3d::Zero();
  raw.units.length_to_m = 0.0254;
  absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = WriteAsf(*s);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Skeleton> again = ParseAsf(*text, "written.asf");
  ASSERT_TRUE(again.ok()) << again.status() << "\n" << *text;
  EXPECT_THAT(again->joint(0).pre_rotation, QuaternionNear(raw.joints[0].pre_rotation, 1e-12));
  EXPECT_THAT(again->joint(0).offset_m, VectorNear(raw.joints[0].offset_m, 1e-12));
  EXPECT_THAT(again->joint(1).pre_rotation, QuaternionNear(raw.joints[1].pre_rotation, 1e-12));
}

}  // namespace
}  // namespace posecast
