#include "posecast/core/amc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using ::testing::HasSubstr;

constexpr double kDeg = kPi / 180.0;
constexpr double kTinyLengthToM = 0.0254 / 0.5;

std::string FixturePath(const std::string& name) {
  return ::posecast::testing::TestDataDir() + "/acclaim/" + name;
}

Skeleton Tiny() {
  absl::StatusOr<Skeleton> s = ReadAsf(FixturePath("tiny.asf"));
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

// A valid two-frame AMC for tiny.asf; the invalid cases edit its lines (line numbers matter).
constexpr const char* kMiniLines[] = {
    "# comment",            // 1
    ":FULLY-SPECIFIED",     // 2
    ":DEGREES",             // 3
    "1",                    // 4
    "root 1 2 3 10 20 30",  // 5
    "hip 5 -10 15",         // 6
    "knee 45",              // 7
    "foot 10 -5",           // 8
    "spine 1 2 3",          // 9
    "2",                    // 10
    "root 0 0 0 0 0 0",     // 11
    "hip 0 0 0",            // 12
    "knee 0",               // 13
    "foot 0 0",             // 14
    "spine 0 0 0",          // 15
};
constexpr int kMiniLineCount = sizeof(kMiniLines) / sizeof(kMiniLines[0]);

struct Edit {
  int line;
  const char* replacement;  // nullptr deletes the line
};

std::string Mini(std::vector<Edit> edits = {}, const char* appended = nullptr) {
  std::string text;
  for (int i = 1; i <= kMiniLineCount; ++i) {
    bool replaced = false;
    for (const Edit& e : edits) {
      if (e.line != i) continue;
      replaced = true;
      if (e.replacement != nullptr) text += std::string(e.replacement) + "\n";
    }
    if (!replaced) text += std::string(kMiniLines[i - 1]) + "\n";
  }
  if (appended != nullptr) text += appended;
  return text;
}

std::string ToCrlf(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '\n') out.push_back('\r');
    out.push_back(c);
  }
  return out;
}

// --- Invalid input -----------------------------------------------------------------------------

struct InvalidCase {
  const char* what;
  std::string text;
  const char* message;  // after "mini.amc:"
};

std::vector<InvalidCase> InvalidCases() {
  return {
      {"unknown keyword", Mini({{2, ":PARTIALLY-SPECIFIED"}}),
       "2: expected ':FULLY-SPECIFIED', ':DEGREES' or ':RADIANS', got ':PARTIALLY-SPECIFIED'"},
      {"two angle units", Mini({{3, ":DEGREES\n:RADIANS"}}),
       "4: expected one of ':DEGREES' or ':RADIANS', given more than once"},
      {"keyword between frames", Mini({{10, ":DEGREES\n2"}}),
       "10: expected a frame number or bone values, got ':DEGREES' (keywords belong before the "
       "first frame)"},
      {"bone before any frame number", Mini({{4, nullptr}}),
       "4: expected a frame number before bone values, got 'root'"},
      {"unknown bone", Mini({{7, "kneecap 45"}}),
       "7: expected a frame number or a bone of skeleton 'tiny', got 'kneecap'"},
      {"non-integer frame number", Mini({{10, "2.5"}}),
       "10: expected a frame number or a bone of skeleton 'tiny', got '2.5'"},
      {"bone without DOFs", Mini({{9, "spine 1 2 3\narm 1"}}),
       "10: expected a bone with DOFs; 'arm' has none in the skeleton"},
      {"repeated bone", Mini({{9, "spine 1 2 3\nknee 4"}}),
       "10: expected each bone once per frame; 'knee' is repeated in frame 1 (missing frame "
       "number?)"},
      {"missing frame number", Mini({{10, nullptr}}),
       "10: expected each bone once per frame; 'root' is repeated in frame 1 (missing frame "
       "number?)"},
      {"too few values", Mini({{6, "hip 5 -10"}}),
       "6: expected 3 values for bone 'hip' (rx ry rz), got 2"},
      {"too many values", Mini({{6, "hip 5 -10 15 20"}}),
       "6: expected 3 values for bone 'hip' (rx ry rz), got 4"},
      {"root with three values", Mini({{5, "root 1 2 3"}}),
       "5: expected 6 values for bone 'root' (tx ty tz rx ry rz), got 3"},
      {"bone name alone", Mini({{7, "knee"}}), "7: expected 1 value for bone 'knee' (rx), got 0"},
      {"non-numeric value", Mini({{8, "foot 10 abc"}}),
       "8: expected a finite number (magnitude at most 1e15) for 'foot.rx', got 'abc'"},
      {"nan value", Mini({{7, "knee nan"}}),
       "7: expected a finite number (magnitude at most 1e15) for 'knee.rx', got 'nan'"},
      {"infinite value", Mini({{7, "knee -inf"}}),
       "7: expected a finite number (magnitude at most 1e15) for 'knee.rx', got '-inf'"},
      {"huge value", Mini({{7, "knee 1e16"}}),
       "7: expected a finite number (magnitude at most 1e15) for 'knee.rx', got '1e16'"},
      // 1e14 rad is 5.7e15 degrees, which WriteAmc could not write back within the bound.
      {"huge radian value", Mini({{3, ":RADIANS"}, {7, "knee 1e14"}}),
       "7: expected a finite number (magnitude at most 1e15 degrees) for 'knee.rx', got '1e14'"},
      {"skipped frame number", Mini({{10, "3"}}),
       "10: expected frame number 2 (frames are contiguous), got 3"},
      {"repeated frame number", Mini({{10, "1"}}),
       "10: expected frame number 2 (frames are contiguous), got 1"},
      {"incomplete frame", Mini({{8, nullptr}}), "9: frame 1 is incomplete: missing 'foot'"},
      {"truncated last frame", Mini({{13, nullptr}, {14, nullptr}, {15, nullptr}}),
       "12: frame 2 is incomplete at end of file: missing 'knee', 'foot', 'spine'"},
      {"frame number as last line", Mini({}, "3\n"),
       "16: frame 3 is incomplete at end of file: missing 'root', 'hip', 'knee', 'foot', "
       "'spine'"},
  };
}

TEST(ParseAmcTest, RejectsEveryInvalidCaseWithFileLineAndExpectation) {
  const Skeleton tiny = Tiny();
  for (const InvalidCase& c : InvalidCases()) {
    SCOPED_TRACE(c.what);
    absl::StatusOr<Motion> motion = ParseAmc(c.text, tiny, "mini.amc");
    ASSERT_FALSE(motion.ok()) << c.text;
    EXPECT_EQ(motion.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(motion.status().message(), HasSubstr(std::string("mini.amc:") + c.message));
    absl::StatusOr<Motion> crlf = ParseAmc(ToCrlf(c.text), tiny, "mini.amc");
    ASSERT_FALSE(crlf.ok());
    EXPECT_THAT(crlf.status().message(), HasSubstr(std::string("mini.amc:") + c.message));
  }
}

TEST(ParseAmcTest, RejectsNonPositiveFps) {
  const Skeleton tiny = Tiny();
  for (double fps : {0.0, -120.0, std::nan("")}) {
    absl::StatusOr<Motion> motion = ParseAmc(Mini(), tiny, "mini.amc", fps);
    ASSERT_FALSE(motion.ok());
    EXPECT_THAT(motion.status().message(), HasSubstr("mini.amc: expected a positive finite fps"));
  }
}

TEST(ReadAmcTest, MissingFileNamesThePath) {
  absl::StatusOr<Motion> motion = ReadAmc("/nonexistent/none.amc", Tiny());
  ASSERT_FALSE(motion.ok());
  EXPECT_THAT(motion.status().message(), HasSubstr("/nonexistent/none.amc"));
}

// --- Valid input -------------------------------------------------------------------------------

double Value(const Motion& m, int frame, const char* dof) {
  const std::optional<int> d = m.skeleton.FindDof(dof);
  EXPECT_TRUE(d.has_value()) << dof;
  return d ? m.frame(frame)[*d] : std::nan("");
}

TEST(ParseAmcTest, ReadsFixtureValues) {
  const Skeleton tiny = Tiny();
  absl::StatusOr<Motion> m = ReadAmc(FixturePath("tiny.amc"), tiny);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->name, "tiny");
  EXPECT_EQ(m->fps, kCmuAmcFps);
  EXPECT_EQ(m->num_frames(), 3);
  EXPECT_EQ(m->num_dofs(), 15);
  EXPECT_TRUE(m->skeleton.SameTopology(tiny));
  // Frame 1: translations in file length units, angles in degrees.
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.tx"), 1 * kTinyLengthToM);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.tz"), 3 * kTinyLengthToM);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.rx"), 10 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.rz"), 30 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "hip.ry"), -10 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "knee.rx"), 45 * kDeg);
  // foot lists `dof rz rx`: values come in that order.
  EXPECT_DOUBLE_EQ(Value(*m, 0, "foot.rz"), 10 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "foot.rx"), -5 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "spine.ry"), 1 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "spine.rz"), 3 * kDeg);
  // Frame 2 lists the bones in another order.
  EXPECT_DOUBLE_EQ(Value(*m, 1, "spine.rx"), -2 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 1, "root.ty"), 2.5 * kTinyLengthToM);
  EXPECT_DOUBLE_EQ(Value(*m, 1, "root.rz"), -30 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 1, "knee.rx"), 90 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 1, "foot.rz"), -10 * kDeg);
  // Frame 3: exponents.
  EXPECT_DOUBLE_EQ(Value(*m, 2, "hip.rx"), 10 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 2, "hip.ry"), -25 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 2, "hip.rz"), 0.5 * kDeg);
}

TEST(ParseAmcTest, NameIsTheStemAndFpsIsKept) {
  absl::StatusOr<Motion> m = ParseAmc(Mini(), Tiny(), "some/dir/walk_03.amc", 60.0);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->name, "walk_03");
  EXPECT_EQ(m->fps, 60.0);
  EXPECT_EQ(m->num_frames(), 2);
}

TEST(ParseAmcTest, RadiansAreNotConverted) {
  absl::StatusOr<Motion> m = ParseAmc(Mini({{3, ":RADIANS"}}), Tiny(), "mini.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_DOUBLE_EQ(Value(*m, 0, "knee.rx"), 45.0);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.tx"), 1 * kTinyLengthToM);
}

TEST(ParseAmcTest, LargestRadianValueWritesBackAndReparses) {
  // 1.7e13 rad ≈ 9.7e14 degrees: accepted, and WriteAmc's degrees stay within the bound.
  const Skeleton tiny = Tiny();
  absl::StatusOr<Motion> m =
      ParseAmc(Mini({{3, ":RADIANS"}, {7, "knee 1.7e13"}}), tiny, "mini.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  absl::StatusOr<std::string> written = WriteAmc(*m);
  ASSERT_TRUE(written.ok()) << written.status();
  absl::StatusOr<Motion> again = ParseAmc(*written, tiny, "again.amc");
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_NEAR(Value(*again, 0, "knee.rx") / 1.7e13, 1.0, 1e-6);
}

TEST(ParseAmcTest, DegreesAreTheDefault) {
  absl::StatusOr<Motion> m = ParseAmc(Mini({{2, nullptr}, {3, nullptr}}), Tiny(), "mini.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_DOUBLE_EQ(Value(*m, 0, "knee.rx"), 45 * kDeg);
}

TEST(ParseAmcTest, AcceptsCommentsBlankLinesAndAnyFirstFrameNumber) {
  absl::StatusOr<Motion> m =
      ParseAmc(Mini({{4, "\n-7\n# inside a frame\n"}, {10, "  \t\n-6"}, {12, "   hip\t0 0 0  "}}),
               Tiny(), "mini.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_frames(), 2);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "hip.rz"), 15 * kDeg);
}

TEST(ParseAmcTest, HeaderOnlyGivesNoFrames) {
  absl::StatusOr<Motion> m = ParseAmc(":FULLY-SPECIFIED\n:DEGREES\n", Tiny(), "mini.amc");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_frames(), 0);
  EXPECT_TRUE(m->poses.empty());
}

TEST(ParseAmcTest, CrlfEqualsLf) {
  const Skeleton tiny = Tiny();
  absl::StatusOr<std::string> text = ReadFileBytes(FixturePath("tiny.amc"));
  ASSERT_TRUE(text.ok());
  absl::StatusOr<Motion> lf = ParseAmc(*text, tiny, "tiny.amc");
  absl::StatusOr<Motion> crlf = ParseAmc(ToCrlf(*text), tiny, "tiny.amc");
  ASSERT_TRUE(lf.ok()) << lf.status();
  ASSERT_TRUE(crlf.ok()) << crlf.status();
  EXPECT_EQ(lf->poses, crlf->poses);
}

TEST(ReadAmcTest, ReadsGzipAndNamesItByStem) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("posecast_amc_gz_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "tiny_walk.amc.gz").string();
  absl::StatusOr<std::string> text = ReadFileBytes(FixturePath("tiny.amc"));
  ASSERT_TRUE(text.ok());
  ASSERT_TRUE(WriteFileBytes(path, posecast::testing::GzipBytes(*text)).ok());
  const Skeleton tiny = Tiny();
  absl::StatusOr<Motion> gz = ReadAmc(path, tiny, 30.0);
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(gz.ok()) << gz.status();
  absl::StatusOr<Motion> plain = ParseAmc(*text, tiny, "tiny.amc");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(gz->name, "tiny_walk");
  EXPECT_EQ(gz->fps, 30.0);
  EXPECT_EQ(gz->poses, plain->poses);
}

// --- Writing ----------------------------------------------------------------------------------

void ExpectSamePoses(const Motion& a, const Motion& b) {
  ASSERT_EQ(a.num_dofs(), b.num_dofs());
  ASSERT_EQ(a.num_frames(), b.num_frames());
  for (size_t i = 0; i < a.poses.size(); ++i) {
    const double tol = 1e-9 * std::max(1.0, std::abs(a.poses[i]));
    ASSERT_NEAR(a.poses[i], b.poses[i], tol) << "value " << i;
  }
}

TEST(WriteAmcTest, WritesHeaderFramesFromOneBonesInSkeletonOrderInDegrees) {
  const Skeleton tiny = Tiny();
  Motion m;
  m.skeleton = tiny;
  m.fps = 120;
  m.poses.assign(tiny.num_dofs(), 0.0);
  m.poses[*tiny.FindDof("root.tx")] = 2 * kTinyLengthToM;
  m.poses[*tiny.FindDof("knee.rx")] = kPi / 3;  // 60 degrees
  m.poses[*tiny.FindDof("foot.rz")] = 1.0 / 3.0 * kDeg;
  absl::StatusOr<std::string> text = WriteAmc(m);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ(*text,
            ":FULLY-SPECIFIED\n:DEGREES\n1\n"
            "root 2 0 0 0 0 0\n"
            "hip 0 0 0\n"
            "knee 60\n"
            "foot 0.3333333333 0\n"
            "spine 0 0 0\n");
}

TEST(WriteAmcTest, FixtureRoundTrips) {
  const Skeleton tiny = Tiny();
  absl::StatusOr<Motion> m = ReadAmc(FixturePath("tiny.amc"), tiny);
  ASSERT_TRUE(m.ok()) << m.status();
  absl::StatusOr<std::string> text = WriteAmc(*m);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Motion> again = ParseAmc(*text, tiny, "tiny.amc");
  ASSERT_TRUE(again.ok()) << again.status();
  ExpectSamePoses(*m, *again);
}

TEST(WriteAmcTest, RandomPosesRoundTrip) {
  const Skeleton tiny = Tiny();
  Motion m;
  m.skeleton = tiny;
  m.fps = 120;
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> value(-4.0, 4.0);
  for (int i = 0; i < 50 * tiny.num_dofs(); ++i) m.poses.push_back(value(rng));
  absl::StatusOr<std::string> text = WriteAmc(m);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Motion> again = ParseAmc(*text, tiny, "random.amc");
  ASSERT_TRUE(again.ok()) << again.status();
  ExpectSamePoses(m, *again);
}

TEST(WriteAmcTest, RefusesSkeletonWithoutAsfDataNamingTheJoint) {
  RawSkeleton raw;
  raw.joints.resize(2);
  raw.joints[0].name = "root";
  raw.joints[0].dofs = {{DofType::kTx}, {DofType::kRx}};
  raw.joints[1].name = "hand";
  raw.joints[1].parent = 0;
  raw.joints[1].dofs = {{DofType::kRz}};
  absl::StatusOr<Skeleton> s = BuildSkeleton(raw);
  ASSERT_TRUE(s.ok()) << s.status();
  Motion m;
  m.skeleton = *s;
  m.fps = 120;
  m.poses.assign(3, 0.0);
  absl::StatusOr<std::string> text = WriteAmc(m);
  ASSERT_FALSE(text.ok());
  EXPECT_EQ(text.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(text.status().message(), HasSubstr("joint 1 'hand' has no ASF bone data"));
}

TEST(WriteAmcTest, RefusesNonFiniteValues) {
  const Skeleton tiny = Tiny();
  Motion m;
  m.skeleton = tiny;
  m.poses.assign(tiny.num_dofs(), 0.0);
  m.poses[*tiny.FindDof("knee.rx")] = std::nan("");
  absl::StatusOr<std::string> text = WriteAmc(m);
  ASSERT_FALSE(text.ok());
  EXPECT_THAT(text.status().message(), HasSubstr("frame 0 value of 'knee.rx' is not finite"));
}

// --- Real data ----------------------------------------------------------------------------------

TEST(ReadAmcTest, CmuTrial02_01) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<Motion> m = ReadAmc(data + "/cmu/subjects/02/02_01.amc.gz", *s);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->name, "02_01");
  EXPECT_EQ(m->num_frames(), 343);
  EXPECT_EQ(m->num_dofs(), 62);
  const double l2m = 0.0254 / 0.45;
  // "root 10.4194 16.7048 -30.1003 -2.48972 -9.82194 -3.00914"
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.tx"), 10.4194 * l2m);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.tz"), -30.1003 * l2m);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "root.rz"), -3.00914 * kDeg);
  // "lfemur -28.0191 -1.02078 -20.1783", "rhand -25.9429 18.5743"
  EXPECT_DOUBLE_EQ(Value(*m, 0, "lfemur.rx"), -28.0191 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "lfemur.rz"), -20.1783 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 0, "rhand.rz"), 18.5743 * kDeg);
  EXPECT_DOUBLE_EQ(Value(*m, 1, "root.tx"), 10.4117 * l2m);

  absl::StatusOr<std::string> text = WriteAmc(*m);
  ASSERT_TRUE(text.ok()) << text.status();
  absl::StatusOr<Motion> again = ParseAmc(*text, *s, "02_01.amc");
  ASSERT_TRUE(again.ok()) << again.status();
  ExpectSamePoses(*m, *again);
}

TEST(ReadAmcTest, CmuTruncatedTrialNamesTheIncompleteFrame) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  absl::StatusOr<Skeleton> s = ReadAsf(data + "/cmu/subjects/02/02.asf");
  ASSERT_TRUE(s.ok()) << s.status();
  absl::StatusOr<std::string> text = ReadFileBytes(data + "/cmu/subjects/02/02_01.amc.gz");
  ASSERT_TRUE(text.ok()) << text.status();
  // Cut the last frame after its lfemur line: ltibia, lfoot, ltoes are missing.
  const size_t cut = text->rfind("ltibia");
  ASSERT_NE(cut, std::string::npos);
  const std::string truncated = text->substr(0, cut);
  const int lines = static_cast<int>(std::count(truncated.begin(), truncated.end(), '\n'));
  absl::StatusOr<Motion> m = ParseAmc(truncated, *s, "02_01.amc");
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(),
              HasSubstr("02_01.amc:" + std::to_string(lines) +
                        ": frame 343 is incomplete at end of file: missing 'ltibia', 'lfoot', "
                        "'ltoes'"));
}

TEST(ReadAmcTest, CmuTrialsOfSeveralSubjectsMatchManifest) {
  POSECAST_REQUIRE_SHARED_DATA(data);
  int checked = 0;
  std::vector<std::string> seen;
  for (const ::posecast::testing::ManifestRow& row : ::posecast::testing::ReadManifest(data)) {
    if (row.format != "AMC (gzip)") continue;
    // One trial per subject keeps the test quick while covering every skeleton and both
    // line-ending styles.
    const std::string subject_dir = row.path.substr(0, row.path.rfind('/'));
    if (std::find(seen.begin(), seen.end(), subject_dir) != seen.end()) continue;
    seen.push_back(subject_dir);
    SCOPED_TRACE(row.path);
    const std::string subject = subject_dir.substr(subject_dir.rfind('/') + 1);
    absl::StatusOr<Skeleton> s = ReadAsf(data + "/" + subject_dir + "/" + subject + ".asf");
    ASSERT_TRUE(s.ok()) << s.status();
    absl::StatusOr<Motion> m = ReadAmc(data + "/" + row.path, *s);
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_EQ(m->num_frames(), row.frames);
    ++checked;
  }
  EXPECT_GT(checked, 10);
}

}  // namespace
}  // namespace posecast
