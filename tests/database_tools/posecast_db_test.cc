// Tests of the posecast-db commands: each test runs them in-process, through the library the
// executable forwards to (posecast/dbtools/commands.h: RunPosecastDb with `out` and `err`
// captured, the exit code returned), in a fresh temporary folder, and checks the exit codes, the
// messages and the JSON output. The executable itself (its main() and the start-up CPU check) is
// tested as a process in posecast_db_process_test.cc (e2e_test).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/compare.h"
#include "posecast/core/mirror.h"
#include "posecast/core/procedural.h"
#include "posecast/core/recording.h"
#include "posecast/core/sensor_signals.h"
#include "posecast/dbtools/commands.h"
#include "posecast/is900/encoder.h"
#include "posecast/is900/frame_transform.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

constexpr double kRoundTripPositionTolMm = 0.5;  // float32 storage + text formats
constexpr double kRoundTripAngleTolDeg = 0.05;

struct ToolResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

class PosecastDbTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) / ("posecast_db_" + std::string(info->test_suite_name()) +
                                             "_" + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  // Runs the posecast-db command line `args` (without the program name) in-process, capturing
  // what it writes to stdout and stderr.
  ToolResult Run(const std::vector<std::string>& args) {
    std::ostringstream out, err;
    ToolResult result;
    result.exit_code = dbtools::RunPosecastDb(args, out, err);
    result.out = out.str();
    result.err = err.str();
    return result;
  }

  nlohmann::json RunJson(const std::vector<std::string>& args) {
    const ToolResult r = Run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
    EXPECT_FALSE(j.is_discarded()) << "not JSON: " << r.out;
    return j;
  }

  // Copies the hand-written fixtures into the test folder (so that no MANIFEST.tsv from the
  // source tree's ancestors is involved).
  fs::path CopyFixtures() {
    const fs::path from = fs::path(POSECAST_TEST_DATA) / "tools";
    const fs::path to = dir_ / "fixtures";
    fs::copy(from, to, fs::copy_options::recursive);
    return to;
  }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // A calibration subject and model: g.pcdb (procedural, `seconds` long), walk.amc + walk.asf
  // exported from it, big/big.asf (every bone 6 % longer) and m.skm learnt from the two.
  void MakeWalkSubjectAndModel(const std::string& seconds);

  fs::path dir_;
};

const std::vector<std::string> kCommands = {"import",     "info",    "export-bvh",
                                            "export-amc", "compare", "generate"};

// ---- usage errors first ----------------------------------------------------------------------

TEST_F(PosecastDbTest, NoArgumentsIsAUsageError) {
  const ToolResult r = Run({});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("Usage: posecast-db COMMAND"));
}

TEST_F(PosecastDbTest, UnknownCommandIsAUsageError) {
  const ToolResult r = Run({"frobnicate"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("unknown command 'frobnicate'"));
}

TEST_F(PosecastDbTest, UnknownFlagIsNamed) {
  for (const std::string& command : kCommands) {
    const ToolResult r = Run({command, "--no-such-flag", "x"});
    EXPECT_EQ(r.exit_code, 2) << command;
    EXPECT_THAT(r.err, HasSubstr("unknown flag '--no-such-flag'")) << command;
    EXPECT_THAT(r.err, HasSubstr("posecast-db " + command + " --help")) << command;
    EXPECT_EQ(r.out, "") << command;
  }
}

TEST_F(PosecastDbTest, MissingFlagValueIsNamed) {
  const ToolResult r = Run({"import", "some/folder", "--out"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--out: 1 required DB missing"));
}

TEST_F(PosecastDbTest, MissingRequiredFlagIsNamed) {
  ToolResult r = Run({"import", "some/folder"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--out is required"));
  r = Run({"generate"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--out is required"));
  r = Run({"export-bvh", "db.pcdb", "--out", "x.bvh"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--sequence is required"));
  r = Run({"export-amc", "db.pcdb", "--sequence", "s"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--out is required"));
}

TEST_F(PosecastDbTest, MissingPositionalArgumentIsNamed) {
  ToolResult r = Run({"import", "--out", Path("a.pcdb")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("PATH is required"));
  r = Run({"info"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("DB is required"));
  r = Run({"compare", "a.bvh"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("B is required"));
  r = Run({"info", "a.pcdb", "b.pcdb"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("unexpected argument 'b.pcdb'"));
}

TEST_F(PosecastDbTest, MalformedNumbersAreUsageErrors) {
  ToolResult r = Run({"generate", "--out", Path("g.pcdb"), "--fps", "fast"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--fps: expects a positive number"));
  r = Run({"generate", "--out", Path("g.pcdb"), "--variations", "0"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--variations: expects an integer from 1 to 1000, got '0'"));
  r = Run({"import", "--out", Path("g.pcdb"), "--fps=-4", Path("x")});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--fps: expects a positive number, got '-4'"));
  r = Run({"info", "--json=yes", "x"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("json was given a disallowed flag override"));
  EXPECT_FALSE(fs::exists(Path("g.pcdb")));
}

TEST_F(PosecastDbTest, HelpPrintsUsageAndSucceeds) {
  for (const std::string& command : kCommands) {
    const ToolResult r = Run({command, "--help"});
    EXPECT_EQ(r.exit_code, 0) << command;
    EXPECT_THAT(r.out, HasSubstr("\nUsage: posecast-db " + command + " [OPTIONS]")) << command;
    EXPECT_THAT(r.out, HasSubstr("\nOptions:\n  -h,--help")) << command;
    EXPECT_THAT(r.out, HasSubstr("Example")) << command;
    EXPECT_EQ(r.err, "") << command;
  }
  const ToolResult r = Run({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const std::string& command : kCommands) EXPECT_THAT(r.out, HasSubstr(command));
  // --help wins over a malformed value.
  const ToolResult bad_value = Run({"generate", "--fps", "fast", "--help"});
  EXPECT_EQ(bad_value.exit_code, 0) << bad_value.err;
  EXPECT_THAT(bad_value.out, HasSubstr("Usage: posecast-db generate [OPTIONS]"));
}

// ---- runtime errors --------------------------------------------------------------------------

TEST_F(PosecastDbTest, InfoOnMissingOrBrokenDatabaseFails) {
  ToolResult r = Run({"info", Path("missing.pcdb")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("missing.pcdb"));
  WriteText(dir_ / "junk.pcdb", "this is not a motion database\n");
  r = Run({"info", Path("junk.pcdb")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("junk.pcdb"));
}

TEST_F(PosecastDbTest, ImportOfMissingPathFails) {
  const ToolResult r = Run({"import", "--out", Path("a.pcdb"), Path("nowhere")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("nowhere: no such file or directory"));
  EXPECT_FALSE(fs::exists(Path("a.pcdb")));
}

TEST_F(PosecastDbTest, ImportOfUnsupportedFileFails) {
  WriteText(dir_ / "notes.txt", "hello\n");
  const ToolResult r = Run({"import", "--out", Path("a.pcdb"), Path("notes.txt")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("notes.txt: unsupported file type"));
}

TEST_F(PosecastDbTest, ImportOfAmcWithoutSkeletonFails) {
  const fs::path fixtures = CopyFixtures();
  fs::create_directories(dir_ / "lonely");
  fs::copy_file(fixtures / "asf_amc" / "tiny_01.amc", dir_ / "lonely" / "tiny_01.amc");
  const ToolResult r = Run({"import", "--out", Path("a.pcdb"), Path("lonely")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("tiny_01.amc: no skeleton for this AMC: expected tiny.asf"));
  EXPECT_FALSE(fs::exists(Path("a.pcdb")));
}

// AMC lines: 1 ":FULLY-SPECIFIED", 2 ":DEGREES", then 6 lines per frame; frame 3's lfemur line
// is line 17.
std::string FixtureAmcWithLine17(const fs::path& fixtures, const std::string& line17,
                                 bool truncate_after) {
  std::istringstream in(ReadText(fixtures / "asf_amc" / "tiny_01.amc"));
  std::string line, out;
  for (int n = 1; std::getline(in, line); ++n) {
    if (n == 17) {
      out += line17 + "\n";
      if (truncate_after) break;
      continue;
    }
    out += line + "\n";
  }
  return out;
}

TEST_F(PosecastDbTest, ImportOfTruncatedAmcFailsNamingFileAndLineAndWritesNothing) {
  const fs::path fixtures = CopyFixtures();
  fs::create_directories(dir_ / "bad");
  fs::copy_file(fixtures / "asf_amc" / "tiny.asf", dir_ / "bad" / "tiny.asf");
  // The file ends in the middle of frame 3's lfemur line.
  WriteText(dir_ / "bad" / "tiny_02.amc", FixtureAmcWithLine17(fixtures, "lfemur -16", true));
  fs::copy_file(fixtures / "asf_amc" / "tiny_01.amc", dir_ / "bad" / "tiny_01.amc");
  const ToolResult r = Run({"import", "--out", Path("bad.pcdb"), Path("bad")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("tiny_02.amc:17:"));
  EXPECT_FALSE(fs::exists(Path("bad.pcdb")));
}

// --skip-invalid keeps the good files and lists every bad one with why; the strict default
// stays (the tests above).
TEST_F(PosecastDbTest, SkipInvalidImportsTheRestAndListsEveryFileLeftOut) {
  const fs::path fixtures = CopyFixtures();
  fs::create_directories(dir_ / "mixed");
  fs::copy_file(fixtures / "asf_amc" / "tiny.asf", dir_ / "mixed" / "tiny.asf");
  fs::copy_file(fixtures / "asf_amc" / "tiny_01.amc", dir_ / "mixed" / "tiny_01.amc");
  WriteText(dir_ / "mixed" / "tiny_02.amc", FixtureAmcWithLine17(fixtures, "lfemur -16", true));
  WriteText(dir_ / "mixed" / "tiny_03.amc",
            FixtureAmcWithLine17(fixtures, "lfemur -16 2x -18", false));
  WriteText(dir_ / "mixed" / "broken.bvh", "HIERARCHY\nROOT hips\n{\n  OFFSET 0 0\n");

  const ToolResult text =
      Run({"import", "--skip-invalid", "--out", Path("mixed.pcdb"), Path("mixed")});
  ASSERT_EQ(text.exit_code, 0) << text.err;
  EXPECT_THAT(text.out, HasSubstr("imported 1 sequences"));
  EXPECT_THAT(text.out, HasSubstr("left out 3 invalid files (--skip-invalid):"));
  EXPECT_THAT(text.out, HasSubstr("tiny_02.amc:17:"));
  EXPECT_THAT(text.out, HasSubstr("tiny_03.amc:17:"));
  EXPECT_THAT(text.out, HasSubstr("broken.bvh:"));
  const ToolResult info = Run({"info", Path("mixed.pcdb")});
  EXPECT_EQ(info.exit_code, 0) << info.err;
  EXPECT_THAT(info.out, HasSubstr("sequences:      1\n"));
  EXPECT_THAT(info.out, HasSubstr("subjects:       CMU-tiny\n"));

  const nlohmann::json j =
      RunJson({"import", "--skip-invalid", "--json", "--out", Path("j.pcdb"), Path("mixed")});
  EXPECT_EQ(j["sequences_added"], 1);
  EXPECT_EQ(j["invalid_skipped"], 3);
  ASSERT_EQ(j["invalid"].size(), 3u);
  std::set<std::string> names;
  for (const nlohmann::json& e : j["invalid"]) {
    names.insert(fs::path(e["path"].get<std::string>()).filename().string());
    EXPECT_THAT(e["error"].get<std::string>(),
                HasSubstr(fs::path(e["path"].get<std::string>()).filename().string()));
  }
  EXPECT_EQ(names, (std::set<std::string>{"broken.bvh", "tiny_02.amc", "tiny_03.amc"}));

  // Nothing valid: still an error, and nothing written.
  fs::remove(dir_ / "mixed" / "tiny_01.amc");
  const ToolResult none =
      Run({"import", "--skip-invalid", "--out", Path("none.pcdb"), Path("mixed")});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_THAT(none.err, HasSubstr("no file imported: --skip-invalid left out all 3"));
  EXPECT_FALSE(fs::exists(Path("none.pcdb")));
}

TEST_F(PosecastDbTest, ImportOfCorruptedAmcFailsNamingFileAndLineAndWritesNothing) {
  const fs::path fixtures = CopyFixtures();
  fs::create_directories(dir_ / "bad");
  fs::copy_file(fixtures / "asf_amc" / "tiny.asf", dir_ / "bad" / "tiny.asf");
  WriteText(dir_ / "bad" / "tiny_03.amc",
            FixtureAmcWithLine17(fixtures, "lfemur -16 2x -18", false));
  const ToolResult r = Run({"import", "--out", Path("bad.pcdb"), Path("bad")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("tiny_03.amc:17:"));
  EXPECT_FALSE(fs::exists(Path("bad.pcdb")));
}

TEST_F(PosecastDbTest, FailedAppendLeavesTheExistingDatabaseUntouched) {
  const fs::path fixtures = CopyFixtures();
  ASSERT_EQ(
      Run({"import", "--out", Path("a.pcdb"), "--fps", "120", (fixtures / "asf_amc").string()})
          .exit_code,
      0);
  const std::string before = ReadText(Path("a.pcdb"));
  fs::create_directories(dir_ / "bad");
  fs::copy_file(fixtures / "asf_amc" / "tiny.asf", dir_ / "bad" / "tiny.asf");
  WriteText(dir_ / "bad" / "tiny_03.amc",
            FixtureAmcWithLine17(fixtures, "lfemur -16 2x -18", false));
  const ToolResult r = Run({"import", "--append", "--out", Path("a.pcdb"), Path("bad")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(ReadText(Path("a.pcdb")), before);
}

TEST_F(PosecastDbTest, MismatchedTopologyIsRefusedNamingTheFile) {
  const fs::path fixtures = CopyFixtures();
  const ToolResult r =
      Run({"import", "--out", Path("mixed.pcdb"), (fixtures / "asf_amc" / "tiny_01.amc").string(),
           (fixtures / "bvh" / "tiny_walk.bvh").string()});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("tiny_walk.bvh"));
  EXPECT_FALSE(fs::exists(Path("mixed.pcdb")));
}

// ---- valid runs ------------------------------------------------------------------------------

TEST_F(PosecastDbTest, GenerateThenInfoReportsTheDefaultDatabase) {
  const ToolResult g =
      Run({"generate", "--out", Path("default.pcdb"), "--seconds", "2", "--variations", "2"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  EXPECT_THAT(g.out, HasSubstr("10 synthetic sequences"));
  const nlohmann::json j = RunJson({"info", "--json", Path("default.pcdb")});
  EXPECT_EQ(j["format_version"], 1);
  EXPECT_EQ(j["sequences"], 10);
  EXPECT_EQ(j["frames"], 10 * 80);
  EXPECT_EQ(j["dofs"], 62);
  EXPECT_EQ(j["dof_names"].size(), 62u);
  EXPECT_EQ(j["dof_names"][0], "root.tx");
  EXPECT_EQ(j["fps"], nlohmann::json::array({40.0}));
  for (const char* label : {"walk", "run", "boxing", "golf", "basketball"}) {
    ASSERT_TRUE(j["labels"].contains(label)) << label;
    EXPECT_EQ(j["labels"][label]["sequences"], 2) << label;
    EXPECT_EQ(j["labels"][label]["frames"], 160) << label;
  }
  EXPECT_EQ(j["subjects"], nlohmann::json::array({"synthetic"}));
  EXPECT_EQ(j["skeletons"], 1);
  ASSERT_EQ(j["sequence_list"].size(), 10u);
  EXPECT_EQ(j["sequence_list"][0]["name"], "synthetic_walk_01");
  EXPECT_EQ(j["sequence_list"][0]["label"], "walk");
  EXPECT_EQ(j["sequence_list"][0]["subject"], "synthetic");
  EXPECT_EQ(j["sequence_list"][0]["frames"], 80);

  const ToolResult text = Run({"info", Path("default.pcdb")});
  EXPECT_EQ(text.exit_code, 0);
  EXPECT_THAT(text.out, HasSubstr("dofs:           62"));
  EXPECT_THAT(text.out, HasSubstr("golf"));
}

TEST_F(PosecastDbTest, GenerateIsDeterministic) {
  ASSERT_EQ(Run({"generate", "--out", Path("a.pcdb"), "--seconds", "1", "--seed", "7"}).exit_code,
            0);
  ASSERT_EQ(Run({"generate", "--out", Path("b.pcdb"), "--seconds", "1", "--seed", "7"}).exit_code,
            0);
  ASSERT_EQ(Run({"generate", "--out", Path("c.pcdb"), "--seconds", "1", "--seed", "8"}).exit_code,
            0);
  EXPECT_EQ(ReadText(Path("a.pcdb")), ReadText(Path("b.pcdb")));
  EXPECT_NE(ReadText(Path("a.pcdb")), ReadText(Path("c.pcdb")));
}

TEST_F(PosecastDbTest, ImportsFixturesWithLabelsAndSubjects) {
  const fs::path fixtures = CopyFixtures();
  nlohmann::json s = RunJson({"import", "--json", "--out", Path("amc.pcdb"), "--fps", "120",
                              fixtures.string() + "/asf_amc"});
  EXPECT_EQ(s["sequences_added"], 1);
  EXPECT_EQ(s["frames_added"], 6);
  EXPECT_EQ(s["skeleton_files"], 1);
  nlohmann::json j = RunJson({"info", "--json", Path("amc.pcdb")});
  EXPECT_EQ(j["sequences"], 1);
  EXPECT_EQ(j["frames"], 6);
  EXPECT_EQ(j["dofs"], 6 + 3 + 1 + 3 + 1);
  EXPECT_EQ(j["sequence_list"][0]["name"], "tiny_01");
  EXPECT_EQ(j["sequence_list"][0]["label"], "");
  EXPECT_EQ(j["sequence_list"][0]["subject"], "CMU-tiny");

  // The default 40 fps keeps every third 120 fps frame.
  j = RunJson({"import", "--json", "--out", Path("amc40.pcdb"), "--label", "kick",
               (fixtures / "asf_amc" / "tiny_01.amc").string()});
  EXPECT_EQ(j["frames_added"], 2);
  j = RunJson({"info", "--json", Path("amc40.pcdb")});
  EXPECT_EQ(j["fps"], nlohmann::json::array({40.0}));
  EXPECT_EQ(j["labels"]["kick"]["sequences"], 1);

  // A MANIFEST.tsv above the files labels them; BVH subjects default to the folder name.
  WriteText(fixtures / "MANIFEST.tsv",
            "subject\tpath\tformat\tbehaviour\n"
            "Tiny-7\tasf_amc/tiny_01.amc\tAMC\twalk\n");
  ASSERT_EQ(Run({"import", "--out", Path("m.pcdb"), fixtures.string() + "/asf_amc"}).exit_code, 0);
  j = RunJson({"info", "--json", Path("m.pcdb")});
  EXPECT_EQ(j["sequence_list"][0]["label"], "walk");
  EXPECT_EQ(j["sequence_list"][0]["subject"], "Tiny-7");

  // --labels wins over the manifest.
  WriteText(dir_ / "labels.tsv", "path\tbehaviour\nfixtures/bvh/tiny_walk.bvh\tstroll\n");
  ASSERT_EQ(Run({"import", "--out", Path("b.pcdb"), "--labels", Path("labels.tsv"),
                 (fixtures / "bvh").string()})
                .exit_code,
            0);
  j = RunJson({"info", "--json", Path("b.pcdb")});
  EXPECT_EQ(j["sequence_list"][0]["name"], "tiny_walk");
  EXPECT_EQ(j["sequence_list"][0]["label"], "stroll");
  EXPECT_EQ(j["sequence_list"][0]["subject"], "bvh");
  EXPECT_EQ(j["frames"], 4);  // 40 fps already
  EXPECT_EQ(j["dofs"], 15);

  // Malformed tables name the table, the line and what was expected; nothing is written.
  const std::pair<std::string, std::string> bad[] = {
      {"file\tlabel\nfixtures/bvh/tiny_walk.bvh\twalk\n",
       "bad.tsv:1: expected a tab-separated header line naming the columns 'path' and "
       "'behaviour'"},
      {"# only a comment\n", "bad.tsv:1: expected a header line naming the columns"},
      {"path\tbehaviour\n \twalk\n", "bad.tsv:2: expected a path in column 1"},
      {"path\tbehaviour\r\nfixtures/bvh/tiny_walk.bvh\twalk\r\n# again\r\n"
       "fixtures/bvh/../bvh/tiny_walk.bvh\trun\r\n",
       "bad.tsv:4: 'fixtures/bvh/../bvh/tiny_walk.bvh' is already listed on line 2"},
  };
  for (const auto& [text, error] : bad) {
    WriteText(dir_ / "bad.tsv", text);
    ToolResult r = Run({"import", "--out", Path("bad.pcdb"), "--labels", Path("bad.tsv"),
                        (fixtures / "bvh").string()});
    EXPECT_EQ(r.exit_code, 1) << text;
    EXPECT_THAT(r.err, HasSubstr(error)) << text;
    EXPECT_FALSE(fs::exists(dir_ / "bad.pcdb")) << text;
  }
}

TEST_F(PosecastDbTest, AppendAddsToAnExistingDatabase) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("a.pcdb"), "--seconds", "1", "--variations", "1"}).exit_code,
      0);
  ASSERT_EQ(Run({"export-amc", Path("a.pcdb"), "--sequence", "synthetic_golf_01", "--out",
                 Path("x/golf_copy.amc")})
                .exit_code,
            0);
  ToolResult r = Run(
      {"import", "--append", "--out", Path("a.pcdb"), "--label", "golf", Path("x/golf_copy.amc")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = RunJson({"info", "--json", Path("a.pcdb")});
  EXPECT_EQ(j["sequences"], 6);
  EXPECT_EQ(j["labels"]["golf"]["sequences"], 2);
  // A second append of the same file collides on the sequence name.
  r = Run({"import", "--append", "--out", Path("a.pcdb"), Path("x/golf_copy.amc")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("golf_copy"));
}

TEST_F(PosecastDbTest, ExportMirrorWritesTheMirrorImage) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("a.pcdb"), "--seconds", "1", "--variations", "1"}).exit_code,
      0);
  for (const bool mirror : {false, true}) {
    std::vector<std::string> args = {"export-amc", Path("a.pcdb"),
                                     "--sequence", "synthetic_golf_01",
                                     "--out",      Path(mirror ? "m/golf.amc" : "x/golf.amc")};
    if (mirror) args.push_back("--mirror");
    const ToolResult r = Run(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  absl::StatusOr<Skeleton> skeleton = ReadAsf(Path("x/golf.asf"));
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  absl::StatusOr<Motion> original = ReadAmc(Path("x/golf.amc"), *skeleton);
  absl::StatusOr<Motion> mirrored = ReadAmc(Path("m/golf.amc"), *skeleton);
  ASSERT_TRUE(original.ok() && mirrored.ok());
  ASSERT_EQ(mirrored->num_frames(), original->num_frames());
  const PoseMirror mirror = *PoseMirror::Create(*skeleton);
  std::vector<double> expected(skeleton->num_dofs());
  for (int f = 0; f < original->num_frames(); ++f) {
    mirror.Apply(original->frame(f), expected);
    for (int d = 0; d < skeleton->num_dofs(); ++d) {
      ASSERT_NEAR(mirrored->frame(f)[d], expected[d], 1e-5) << "frame " << f << " dof " << d;
    }
  }
  const ToolResult bvh = Run({"export-bvh", Path("a.pcdb"), "--sequence", "synthetic_golf_01",
                              "--out", Path("m/golf.bvh"), "--mirror"});
  EXPECT_EQ(bvh.exit_code, 0) << bvh.err;
  EXPECT_THAT(bvh.out, HasSubstr("sequence synthetic_golf_01, 40 frames"));
}

TEST_F(PosecastDbTest, ExportUnknownSequenceListsCloseNames) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("a.pcdb"), "--seconds", "1", "--variations", "2"}).exit_code,
      0);
  ToolResult r =
      Run({"export-bvh", Path("a.pcdb"), "--sequence", "synthetic_walk_9", "--out", Path("w.bvh")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("no sequence named 'synthetic_walk_9'"));
  EXPECT_THAT(r.err, HasSubstr("synthetic_walk_01"));
  EXPECT_FALSE(fs::exists(Path("w.bvh")));
  r = Run({"compare", Path("a.pcdb") + ":nope", Path("a.pcdb") + ":synthetic_run_01"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("no sequence named 'nope'"));
}

TEST_F(PosecastDbTest, ExportAmcOfBvhSkeletonExplainsWhy) {
  const fs::path fixtures = CopyFixtures();
  ASSERT_EQ(Run({"import", "--out", Path("b.pcdb"), (fixtures / "bvh").string()}).exit_code, 0);
  const ToolResult r =
      Run({"export-amc", Path("b.pcdb"), "--sequence", "tiny_walk", "--out", Path("t.amc")});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("has no ASF data"));
  EXPECT_FALSE(fs::exists(Path("t.amc")));
}

TEST_F(PosecastDbTest, ExportReimportCompareRoundTripsWithNearZeroError) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("a.pcdb"), "--seconds", "2", "--variations", "1"}).exit_code,
      0);
  const std::string seq = Path("a.pcdb") + ":synthetic_walk_01";
  // AMC + ASF.
  ToolResult r = Run({"export-amc", Path("a.pcdb"), "--sequence", "synthetic_walk_01", "--out",
                      Path("amc/synthetic_walk_01.amc")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("read it back with --amc-fps 40"));
  EXPECT_TRUE(fs::exists(Path("amc/synthetic_walk_01.asf")));
  // BVH.
  r = Run({"export-bvh", Path("a.pcdb"), "--sequence", "synthetic_walk_01", "--out",
           Path("bvh/synthetic_walk_01.bvh")});
  ASSERT_EQ(r.exit_code, 0) << r.err;

  // Compare each exported file with the database sequence.
  // AMC files carry no frame rate: it has to be given when reading them back.
  nlohmann::json c =
      RunJson({"compare", "--json", "--amc-fps", "40", seq, Path("amc/synthetic_walk_01.amc")});
  EXPECT_EQ(c["frames"], 80);
  EXPECT_LT(c["mean_position_mm"].get<double>(), kRoundTripPositionTolMm);
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripPositionTolMm);
  EXPECT_LT(c["mean_angle_deg"].get<double>(), kRoundTripAngleTolDeg);
  EXPECT_EQ(c["per_frame_position_mm"].size(), 80u);
  EXPECT_EQ(c["dofs"].size(), 56u + 3u);  // every rotation DOF, root included
  c = RunJson({"compare", "--json", seq, Path("bvh/synthetic_walk_01.bvh")});
  EXPECT_EQ(c["frames"], 80);
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripPositionTolMm);

  // Re-import both and compare database against database.
  r = Run({"import", "--out", Path("back.pcdb"), "--label", "walk", Path("amc"), Path("bvh")});
  // Different topologies (ASF bones vs BVH joints) cannot share a database.
  EXPECT_EQ(r.exit_code, 1);
  ASSERT_EQ(Run({"import", "--out", Path("amc.pcdb"), "--amc-fps", "40", Path("amc")}).exit_code,
            0);
  ASSERT_EQ(Run({"import", "--out", Path("bvh.pcdb"), Path("bvh")}).exit_code, 0);
  c = RunJson({"compare", "--json", seq, Path("amc.pcdb") + ":synthetic_walk_01"});
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripPositionTolMm);
  EXPECT_LT(c["mean_angle_deg"].get<double>(), kRoundTripAngleTolDeg);
  c = RunJson({"compare", "--json", Path("bvh.pcdb") + ":synthetic_walk_01", seq});
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripPositionTolMm);

  // Text output names the figures.
  r = Run({"compare", seq, Path("bvh/synthetic_walk_01.bvh")});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("frames compared:      80"));
  EXPECT_THAT(r.out, HasSubstr("joint position error: mean"));
}

TEST_F(PosecastDbTest, CompareSeesARealDifference) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("a.pcdb"), "--seconds", "2", "--variations", "1"}).exit_code,
      0);
  const nlohmann::json c = RunJson({"compare", "--json", Path("a.pcdb") + ":synthetic_walk_01",
                                    Path("a.pcdb") + ":synthetic_run_01"});
  EXPECT_GT(c["mean_position_mm"].get<double>(), 50.0);
  EXPECT_GT(c["mean_angle_deg"].get<double>(), 1.0);
}

// ---- the real corpus (skipped when absent) ---------------------------------------------------

std::optional<fs::path> SharedData() {
  const fs::path dir = POSECAST_SHARED_DATA;
  if (fs::exists(dir / "MANIFEST.tsv")) return dir;
  return std::nullopt;
}

#define REQUIRE_CORPUS(var)                                                                    \
  const std::optional<fs::path> var##_opt = SharedData();                                      \
  if (!var##_opt) {                                                                            \
    GTEST_SKIP() << "real mocap corpus not found at " POSECAST_SHARED_DATA                     \
                 << " (expected ../shared/data with MANIFEST.tsv); skipping data-driven test"; \
  }                                                                                            \
  const fs::path var = *var##_opt

// Behaviour per sequence stem, from the manifest, for one format.
std::map<std::string, std::string> ManifestBehaviours(const fs::path& data,
                                                      const std::string& format_prefix) {
  std::map<std::string, std::string> out;
  std::istringstream in(ReadText(data / "MANIFEST.tsv"));
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) cells.push_back(cell);
    if (cells.size() < 4 || cells[1].rfind(format_prefix, 0) != 0) continue;
    std::string stem = fs::path(cells[0]).filename().string();
    stem = stem.substr(0, stem.find('.'));
    out[stem] = cells[3];
  }
  return out;
}

TEST_F(PosecastDbTest, ImportsTheCmuCorpusWithManifestLabels) {
  REQUIRE_CORPUS(data);
  const ToolResult r =
      Run({"import", "--out", Path("cmu.pcdb"), "--fps", "40", (data / "cmu").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = RunJson({"info", "--json", Path("cmu.pcdb")});
  const std::map<std::string, std::string> expected = ManifestBehaviours(data, "AMC");
  EXPECT_EQ(j["sequences"], 171);
  EXPECT_EQ(j["sequences"].get<size_t>(), expected.size());
  EXPECT_EQ(j["dofs"], 62);
  EXPECT_EQ(j["fps"], nlohmann::json::array({40.0}));
  std::set<std::string> labels;
  for (const auto& [label, counts] : j["labels"].items()) labels.insert(label);
  EXPECT_EQ(labels, (std::set<std::string>{"basketball", "boxing", "golf", "jump", "kick", "run",
                                           "walk", "walk_stylized"}));
  for (const auto& s : j["sequence_list"]) {
    const std::string name = s["name"];
    ASSERT_TRUE(expected.count(name)) << name;
    EXPECT_EQ(s["label"], expected.at(name)) << name;
    EXPECT_THAT(s["subject"].get<std::string>(), StartsWith("CMU-")) << name;
  }
}

TEST_F(PosecastDbTest, ImportsEveryBandaiBvh) {
  REQUIRE_CORPUS(data);
  const fs::path bandai = data / "bandai" / "data";
  if (!fs::exists(bandai)) GTEST_SKIP() << bandai << " not found";
  const ToolResult r = Run({"import", "--out", Path("bandai.pcdb"), bandai.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = RunJson({"info", "--json", Path("bandai.pcdb")});
  EXPECT_EQ(j["sequences"], 174);
  // The five Bandai skeletons share one hierarchy (22 joints with 6 channels each; they differ
  // in offsets only), so every file goes into the same database.
  EXPECT_EQ(j["dofs"], 22 * 6);
  EXPECT_GE(j["skeletons"].get<int>(), 5);
  const std::map<std::string, std::string> expected = ManifestBehaviours(data, "BVH");
  EXPECT_EQ(expected.size(), 174u);
  std::set<std::string> subjects;
  for (const auto& s : j["sequence_list"]) {
    const std::string name = s["name"];
    ASSERT_TRUE(expected.count(name)) << name;
    EXPECT_EQ(s["label"], expected.at(name)) << name;
    EXPECT_EQ(s["fps"], 40.0) << name;
    subjects.insert(s["subject"].get<std::string>());
  }
  EXPECT_EQ(subjects.size(), 5u);
  EXPECT_TRUE(subjects.count("Bandai-ds1-skeleton-E"));
}

// ---- calibration: simulate → calibrate → eval with the calibrated body ----------------------

// A second subject for the skeleton model: the same ASF with every bone 6 % longer.
std::string ScaledAsf(const std::string& asf, double factor) {
  std::istringstream in(asf);
  std::string line, out;
  bool bones = false;  // the :units section has a "length" too, which must stay
  while (std::getline(in, line)) {
    bones = bones || line.rfind(":bonedata", 0) == 0;
    const size_t at = line.find("length ");
    if (bones && at != std::string::npos && line.find_first_not_of(" \t") == at) {
      line =
          line.substr(0, at) + "length " + std::to_string(std::stod(line.substr(at + 7)) * factor);
    }
    out += line + "\n";
  }
  return out;
}

void PosecastDbTest::MakeWalkSubjectAndModel(const std::string& seconds) {
  ASSERT_EQ(Run({"generate", "--out", Path("g.pcdb"), "--seconds", seconds, "--variations", "1"})
                .exit_code,
            0);
  ASSERT_EQ(Run({"export-amc", Path("g.pcdb"), "--sequence", "synthetic_walk_01", "--out",
                 Path("walk.amc")})
                .exit_code,
            0);
  WriteText(dir_ / "big" / "big.asf", ScaledAsf(ReadText(dir_ / "walk.asf"), 1.06));
  const ToolResult model =
      Run({"skeleton-model", "--out", Path("m.skm"), Path("walk.asf"), Path("big/big.asf")});
  ASSERT_EQ(model.exit_code, 0) << model.err;
}

// A recording of sensor frames as the agent (or a take) writes it: the signals of the first
// `frames` frames of the default walk, with `edit` applied to each frame.
// The default walk's IS-900-like sensor signals (default layout and noise).
std::vector<SensorFrame> WalkSignals() {
  const std::optional<Motion> walk = GenerateDefaultMotion("walk");
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(walk->skeleton);
  absl::StatusOr<std::vector<SensorFrame>> signals =
      SynthesizeSignals(*walk, *layout, SignalOptions{});
  return signals.ok() ? *std::move(signals) : std::vector<SensorFrame>{};
}

void WriteWalkRecording(const std::string& path, int frames,
                        const std::function<void(int, TrackedFrame*)>& edit = {}) {
  const std::vector<SensorFrame> signals = WalkSignals();
  ASSERT_GE(signals.size(), static_cast<size_t>(frames));
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  header.start_unix_ns = 1'700'000'000'000'000'000;
  header.metadata = {{"source", "test"}, {"actor", "ann"}};
  auto writer = RecordingWriter::Create(path, header);
  ASSERT_TRUE(writer.ok()) << writer.status();
  for (int f = 0; f < frames; ++f) {
    TrackedFrame frame;
    frame.t_capture_ns =
        header.start_unix_ns + static_cast<int64_t>(std::llround(signals[f].time_s * 1e9));
    for (int s = 0; s < kNumSensorSites; ++s) {
      frame.sites[s] = signals[f].sites[s];
      frame.status[s] = TrackerStatus::kOk;
    }
    if (edit) edit(f, &frame);
    ASSERT_TRUE((*writer)->AppendFrame(frame.t_capture_ns - header.start_unix_ns, frame).ok());
  }
  ASSERT_TRUE((*writer)->Close().ok());
}

TEST_F(PosecastDbTest, SolveSynthesisesARecordingOfSensorFramesOffline) {
  constexpr int kFrames = 120;
  WriteWalkRecording(Path("walk.pcrec"), kFrames);
  if (HasFatalFailure()) return;
  const ToolResult r = Run(
      {"solve", "--recording", Path("walk.pcrec"), "--bvh", Path("o.bvh"), "--csv", Path("o.csv")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("120 frames solved (0 left out) on the database skeleton"));
  absl::StatusOr<Motion> solved = ReadBvh(Path("o.bvh"));
  ASSERT_TRUE(solved.ok()) << solved.status();
  ASSERT_EQ(solved->num_frames(), kFrames);
  const std::optional<Motion> walk = GenerateDefaultMotion("walk");
  EXPECT_NEAR(solved->fps, walk->fps, 1e-6);
  // The walk is in the embedded database and its signals are IS-900-like: the solve follows it
  // (mean joint-angle error over the rotation DOFs, root translation left out).
  double sum = 0.0;
  int n = 0;
  for (int f = 0; f < kFrames; ++f) {
    for (int d = 3; d < walk->skeleton.num_dofs(); ++d) {
      sum += std::abs(solved->frame(f)[d] - walk->frame(f)[d]);
      ++n;
    }
  }
  const double mean_deg = sum / n;
  EXPECT_LT(mean_deg, 3.0);
  std::printf("solve: mean joint-angle error %.3f deg over %d frames\n", mean_deg, kFrames);
  EXPECT_EQ(ReadText(dir_ / "o.csv").substr(0, 57),
            "frame,capture_unix_ns,sites_missing,prior_only,bvh_frame\n");

  // On a calibrated body (a `calibrate --json` file, as a take's calibration.json): the BVH is
  // on the calibrated skeleton.
  MakeWalkSubjectAndModel("2");
  if (HasFatalFailure()) return;
  ASSERT_EQ(Run({"simulate-calibration", "--asf", Path("walk.asf"), "--seed", "3", "--out",
                 Path("s.rec"), "--truth", Path("truth.json")})
                .exit_code,
            0);
  ASSERT_EQ(Run({"calibrate", "--model", Path("m.skm"), "--recording", Path("s.rec"), "--json",
                 Path("cal.json")})
                .exit_code,
            0);
  const ToolResult on_db = Run(
      {"solve", "--db", Path("g.pcdb"), "--recording", Path("walk.pcrec"), "--bvh", Path("g.bvh")});
  ASSERT_EQ(on_db.exit_code, 0) << on_db.err;
  const ToolResult calibrated =
      Run({"solve", "--db", Path("g.pcdb"), "--recording", Path("walk.pcrec"), "--bvh",
           Path("cal.bvh"), "--calibration", Path("cal.json")});
  ASSERT_EQ(calibrated.exit_code, 0) << calibrated.err;
  EXPECT_THAT(calibrated.out, HasSubstr("120 frames solved (0 left out) on the calibrated body"));
  absl::StatusOr<Motion> plain_bvh = ReadBvh(Path("g.bvh"));
  absl::StatusOr<Motion> cal_bvh = ReadBvh(Path("cal.bvh"));
  ASSERT_TRUE(plain_bvh.ok() && cal_bvh.ok());
  const std::optional<int> tibia = cal_bvh->skeleton.FindJoint("ltibia");
  ASSERT_TRUE(tibia.has_value());
  EXPECT_GT(std::abs(cal_bvh->skeleton.joint(*tibia).offset_m.norm() -
                     plain_bvh->skeleton.joint(*tibia).offset_m.norm()),
            1e-4);  // the calibrated femur, not the database's
  WriteText(dir_ / "bad-cal.json", "{\"format\": \"posecast-calibration\"}");
  const ToolResult bad_cal = Run({"solve", "--recording", Path("walk.pcrec"), "--bvh",
                                  Path("x.bvh"), "--calibration", Path("bad-cal.json")});
  EXPECT_EQ(bad_cal.exit_code, 1);
  EXPECT_THAT(bad_cal.err, HasSubstr(Path("bad-cal.json")));

  // A frame the server would reject is left out and named, and its pose interpolated so that
  // the BVH keeps the capture timeline; a site not tracking is invalid.
  WriteWalkRecording(Path("bad.pcrec"), kFrames, [](int f, TrackedFrame* frame) {
    if (f == 40) frame->sites[0].orientation.coeffs() *= 2.0;
    if (f == 5) frame->status[1] = TrackerStatus::kNotTracking;
  });
  const ToolResult bad = Run(
      {"solve", "--recording", Path("bad.pcrec"), "--bvh", Path("b.bvh"), "--csv", Path("b.csv")});
  ASSERT_EQ(bad.exit_code, 0) << bad.err;
  EXPECT_THAT(bad.err, HasSubstr("frame 41 left out (the server would reject it): site 0 (head): "
                                 "orientation |q| = 2, expected 1 within 0.001"));
  EXPECT_THAT(bad.out, HasSubstr("119 frames solved (1 left out; 1 missing filled, 0 gaps over "
                                 "10 s)"));
  EXPECT_THAT(ReadText(dir_ / "b.csv"), HasSubstr("\n6,1700000000125000000,1,0,5\n"));
  EXPECT_THAT(ReadText(dir_ / "b.csv"), HasSubstr("\n42,1700000001025000000,0,0,41\n"));
  absl::StatusOr<Motion> gap_filled = ReadBvh(Path("b.bvh"));
  ASSERT_TRUE(gap_filled.ok()) << gap_filled.status();
  EXPECT_EQ(gap_filled->num_frames(), kFrames);
  EXPECT_NEAR(gap_filled->fps, walk->fps, 1e-6);

  // What it cannot solve is refused, naming why.
  RecordingHeader raw;
  raw.kind = RecordingKind::kRawBytes;
  raw.metadata = {{"source", "is900"}};
  ASSERT_TRUE(RecordingWriter::Create(Path("raw.pcrec"), raw).value()->Close().ok());
  const ToolResult raw_run =
      Run({"solve", "--recording", Path("raw.pcrec"), "--bvh", Path("r.bvh")});
  EXPECT_EQ(raw_run.exit_code, 1);
  EXPECT_THAT(raw_run.err,
              HasSubstr(Path("raw.pcrec") + ": IS-900 recording: metadata has no 'format'"));
  raw.metadata = {{"source", "hid"}};
  ASSERT_TRUE(RecordingWriter::Create(Path("hid.pcrec"), raw).value()->Close().ok());
  EXPECT_THAT(Run({"solve", "--recording", Path("hid.pcrec"), "--bvh", Path("r.bvh")}).err,
              HasSubstr("a raw recording must come from the IS-900 source (metadata "
                        "source=is900)"));
  WriteText(dir_ / "map.txt", "1 head\n");
  const ToolResult map_on_frames = Run({"solve", "--recording", Path("walk.pcrec"), "--bvh",
                                        Path("m.bvh"), "--map", Path("map.txt")});
  EXPECT_EQ(map_on_frames.exit_code, 1);
  EXPECT_THAT(map_on_frames.err, HasSubstr("--map applies to raw IS-900 recordings"));
  WriteText(dir_ / "cut.pcrec", ReadText(dir_ / "walk.pcrec").substr(0, 500));
  const ToolResult cut = Run({"solve", "--recording", Path("cut.pcrec"), "--bvh", Path("c.bvh")});
  EXPECT_EQ(cut.exit_code, 1);
  EXPECT_THAT(cut.err, HasSubstr("truncated"));
  EXPECT_FALSE(fs::exists(dir_ / "c.bvh"));
  EXPECT_EQ(Run({"solve", "--recording", Path("walk.pcrec")}).exit_code, 2);  // no --bvh
  const ToolResult no_db = Run({"solve", "--recording", Path("walk.pcrec"), "--bvh", Path("d.bvh"),
                                "--db", Path("none.pcdb")});
  EXPECT_EQ(no_db.exit_code, 1);
  EXPECT_THAT(no_db.err, HasSubstr(Path("none.pcdb")));
}

// The walk's signals as an IS-900 agent records them (raw bytes, --record): per frame one read
// holding every site's binary record (the driver's output list, centimetres, tracker frame),
// each site on station `first_station` + its index; `garbage` bytes before the first record, as
// when a recording starts mid-record.
void WriteRawWalkRecording(const std::string& path, int frames, int first_station, bool store_map,
                           const std::string& garbage = "") {
  const std::vector<SensorFrame> signals = WalkSignals();
  ASSERT_GE(signals.size(), static_cast<size_t>(frames));
  const is900::OutputList list = is900::OutputList::Recommended();
  RecordingHeader header;
  header.kind = RecordingKind::kRawBytes;
  header.start_unix_ns = 1'700'000'000'000'000'000;
  std::string stations, map;
  for (int s = 0; s < kNumSensorSites; ++s) {
    absl::StrAppend(&stations, s ? "," : "", first_station + s);
    absl::StrAppend(&map, s ? "," : "", first_station + s, ":",
                    std::string(SensorSiteName(static_cast<SensorSite>(s))));
  }
  header.metadata = {{"source", "is900"},      {"format", "binary"},
                     {"units", "centimetres"}, {"output_list", list.ToString()},
                     {"stations", stations},   {"min_tracking_status", "1"},
                     {"actor", "ann"}};
  if (store_map) header.metadata["station_map"] = map;
  auto writer = RecordingWriter::Create(path, header);
  ASSERT_TRUE(writer.ok()) << writer.status();
  std::vector<uint8_t> read(garbage.begin(), garbage.end());
  std::array<uint8_t, 256> record;
  for (int f = 0; f < frames; ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& site = signals[f].sites[s];
      ASSERT_TRUE(site.position_valid && site.orientation_valid);
      const is900::Pose tracker = is900::ServerToTracker({site.position_m, site.orientation});
      is900::StationSample sample;
      sample.station = first_station + s;
      sample.position_m = tracker.position_m;
      sample.orientation = tracker.orientation;
      sample.tracker_time_s = signals[f].time_s;
      const size_t n = is900::EncodeRecord(sample, list, is900::Format::kBinary,
                                           is900::Units::kCentimetres, record);
      ASSERT_GT(n, 0u);
      read.insert(read.end(), record.begin(), record.begin() + n);
    }
    const int64_t t_ns = std::llround(signals[f].time_s * 1e9);
    ASSERT_TRUE((*writer)->AppendChunk(t_ns, read).ok());
    read.clear();
  }
  ASSERT_TRUE((*writer)->Close().ok());
}

TEST_F(PosecastDbTest, SolveDecodesARawIs900RecordingAsTheAgentWould) {
  constexpr int kFrames = 80;
  WriteWalkRecording(Path("frames.pcrec"), kFrames);
  if (HasFatalFailure()) return;
  WriteRawWalkRecording(Path("raw.pcrec"), kFrames, 1, true, "\x07\x13junk");
  if (HasFatalFailure()) return;
  const ToolResult frames = Run({"solve", "--recording", Path("frames.pcrec"), "--bvh",
                                 Path("f.bvh"), "--csv", Path("f.csv")});
  ASSERT_EQ(frames.exit_code, 0) << frames.err;
  const ToolResult raw = Run(
      {"solve", "--recording", Path("raw.pcrec"), "--bvh", Path("r.bvh"), "--csv", Path("r.csv")});
  ASSERT_EQ(raw.exit_code, 0) << raw.err;
  // Every read of a frame's six records completes that frame at once: the agent's assembler
  // emits when all six sites are in, at the read's arrival time.
  EXPECT_THAT(raw.out, HasSubstr(Path("raw.pcrec") +
                                 ": 80 frames decoded from 80 raw IS-900 chunks (480 records, 1 "
                                 "resyncs, 6 bytes skipped, 0 incomplete frames)"));
  EXPECT_THAT(raw.out, HasSubstr("80 frames solved (0 left out)"));
  // The frames carry the recorded times: frame for frame the same capture times, sites and BVH
  // frames as the decoded recording of the same signals.
  EXPECT_EQ(ReadText(dir_ / "r.csv"), ReadText(dir_ / "f.csv"));
  // And the same poses, up to the tracker's single-precision binary records.
  absl::StatusOr<Motion> from_frames = ReadBvh(Path("f.bvh"));
  absl::StatusOr<Motion> from_raw = ReadBvh(Path("r.bvh"));
  ASSERT_TRUE(from_frames.ok() && from_raw.ok());
  ASSERT_EQ(from_raw->num_frames(), kFrames);
  double largest = 0.0;
  for (size_t i = 0; i < from_raw->poses.size(); ++i) {
    largest = std::max(largest, std::abs(from_raw->poses[i] - from_frames->poses[i]));
  }
  EXPECT_LT(largest, 1e-5);  // degrees, centimetres
  std::printf("raw solve: largest BVH channel difference %.3g\n", largest);

  // Stations wired elsewhere and a recording without its map: no record is from a station the
  // default map knows; --map gives the wiring, and the solve is the same again.
  WriteRawWalkRecording(Path("wired.pcrec"), kFrames, 7, false);
  if (HasFatalFailure()) return;
  const ToolResult unmapped =
      Run({"solve", "--recording", Path("wired.pcrec"), "--bvh", Path("u.bvh")});
  EXPECT_EQ(unmapped.exit_code, 1);
  EXPECT_THAT(unmapped.err,
              HasSubstr(Path("wired.pcrec") +
                        ": none of its 480 IS-900 records is from a station the station map "
                        "wires to a site (the recording's map); give the wiring with --map FILE"));
  WriteText(dir_ / "wiring.txt",
            "7 head\n8 torso\n9 left_hand\n10 right_hand\n11 left_ankle\n12 right_ankle\n");
  const ToolResult mapped =
      Run({"solve", "--recording", Path("wired.pcrec"), "--bvh", Path("w.bvh"), "--csv",
           Path("w.csv"), "--map", Path("wiring.txt")});
  ASSERT_EQ(mapped.exit_code, 0) << mapped.err;
  EXPECT_EQ(ReadText(dir_ / "w.csv"), ReadText(dir_ / "r.csv"));
  EXPECT_EQ(ReadText(dir_ / "w.bvh"), ReadText(dir_ / "r.bvh"));
}

TEST_F(PosecastDbTest, CalibrationPosesAreWrittenAsBvhAndJsonToShowTheActor) {
  const ToolResult r =
      Run({"calibration-poses", "--out", Path("poses.bvh"), "--json", Path("poses.json")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, ::testing::HasSubstr("\n5 squat         half squat"));
  EXPECT_THAT(r.out, ::testing::HasSubstr("wrote " + Path("poses.bvh") +
                                          " (8 poses on skeleton 'posecast-default-adult')"));
  // The JSON: names, DOF names, the angles the poses are defined by.
  const nlohmann::json j = nlohmann::json::parse(ReadText(dir_ / "poses.json"));
  EXPECT_EQ(j["format"], "posecast-calibration-poses");
  const Skeleton skeleton = MakeDefaultSkeleton();
  ASSERT_EQ(j["dof_names"].size(), static_cast<size_t>(skeleton.num_dofs()));
  ASSERT_EQ(j["poses"].size(), 8u);
  std::vector<std::string> names;
  for (const auto& p : j["poses"]) names.push_back(p["name"]);
  EXPECT_THAT(names, ::testing::ElementsAre("t_pose", "a_pose", "arms_forward", "elbows_bent",
                                            "squat", "lunge", "bend_forward", "head_turn"));
  const int femur = *skeleton.FindDof("lfemur.rx"), knee = *skeleton.FindDof("rtibia.rx");
  const int height = *skeleton.FindDof("root.ty");
  EXPECT_NEAR(j["poses"][4]["pose"][femur].get<double>(), -70 * M_PI / 180, 1e-12);
  EXPECT_NEAR(j["poses"][4]["pose"][knee].get<double>(), 100 * M_PI / 180, 1e-12);
  EXPECT_LT(j["poses"][4]["pose"][height].get<double>(),
            j["poses"][0]["pose"][height].get<double>());  // a squat stands lower
  // The BVH is those poses, frame by frame.
  Motion expected{"expected", skeleton, 1.0, {}};
  for (const auto& p : j["poses"]) {
    for (double v : p["pose"]) expected.poses.push_back(v);
  }
  absl::StatusOr<Motion> bvh = ReadBvh(Path("poses.bvh"));
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  EXPECT_EQ(bvh->num_frames(), 8);
  absl::StatusOr<MotionComparison> diff = CompareMotions(expected, *bvh);
  ASSERT_TRUE(diff.ok()) << diff.status();
  EXPECT_EQ(diff->frames_compared, 8);
  EXPECT_LT(diff->max_position_mm, 0.01);

  // Another skeleton; wrong uses say what is wrong.
  const std::string tiny = (fs::path(POSECAST_TEST_DATA) / "tools/asf_amc/tiny.asf").string();
  const ToolResult other = Run({"calibration-poses", "--asf", tiny, "--out", Path("t.bvh")});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_THAT(other.err, ::testing::HasSubstr("has no DOF 'lhumerus.rx' (the poses need a "
                                              "CMU-topology skeleton)"));
  EXPECT_FALSE(fs::exists(dir_ / "t.bvh"));
  const ToolResult both =
      Run({"calibration-poses", "--asf", tiny, "--model", Path("m.skm"), "--out", Path("t.bvh")});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_THAT(both.err, ::testing::HasSubstr("give --asf or --model, not both"));
  EXPECT_EQ(Run({"calibration-poses"}).exit_code, 2);
}

TEST_F(PosecastDbTest, EvalSolvesWithTheCalibratedBodyAndSignalsFromTheTruth) {
  MakeWalkSubjectAndModel("2");
  if (HasFatalFailure()) return;
  const ToolResult sim = Run({"simulate-calibration", "--asf", Path("walk.asf"), "--seed", "3",
                              "--out", Path("s.rec"), "--truth", Path("truth.json")});
  ASSERT_EQ(sim.exit_code, 0) << sim.err;
  const ToolResult cal = Run({"calibrate", "--model", Path("m.skm"), "--recording", Path("s.rec"),
                              "--json", Path("cal.json")});
  ASSERT_EQ(cal.exit_code, 0) << cal.err;
  const nlohmann::json c = nlohmann::json::parse(ReadText(dir_ / "cal.json"));
  EXPECT_EQ(c["format"], "posecast-calibration");
  EXPECT_THAT(c["skeleton_asf"].get<std::string>(), HasSubstr(":bonedata"));

  auto eval = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> args = {
        "eval",      "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":synthetic_walk_01",
        "--methods", "ours", "--quiet",      "--json", Path("e.json")};
    args.insert(args.end(), extra.begin(), extra.end());
    const ToolResult r = Run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(ReadText(dir_ / "e.json"))["results"][0]["mean_deg"].get<double>();
  };
  const double plain = eval({});
  const double truth_signals = eval({"--signal-body", Path("truth.json")});
  const double oracle =
      eval({"--signal-body", Path("truth.json"), "--calibration", Path("truth.json")});
  const double calibrated =
      eval({"--signal-body", Path("truth.json"), "--calibration", Path("cal.json")});
  const double mean = eval({"--signal-body", Path("truth.json"), "--mean-skeleton", Path("m.skm")});
  // The randomised placement changes the signals; solving with the true placement undoes it.
  EXPECT_NE(truth_signals, plain);
  EXPECT_LT(oracle, truth_signals);
  EXPECT_NE(calibrated, mean);
  EXPECT_NE(calibrated, oracle);

  // Bad inputs are named.
  const ToolResult both =
      Run({"eval", "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":synthetic_walk_01",
           "--calibration", Path("cal.json"), "--mean-skeleton", Path("m.skm")});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_THAT(both.err, HasSubstr("--calibration and --mean-skeleton are alternatives"));
  ASSERT_EQ(Run({"simulate-calibration", "--asf", Path("big/big.asf"), "--out", Path("b.rec"),
                 "--truth", Path("big_truth.json")})
                .exit_code,
            0);
  const ToolResult other =
      Run({"eval", "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":synthetic_walk_01",
           "--signal-body", Path("big_truth.json")});
  EXPECT_EQ(other.exit_code, 1);
  EXPECT_THAT(other.err, HasSubstr("describes another subject than test 'synthetic_walk_01'"));
  WriteText(dir_ / "bad.json", "{\"sensors\": {}}");
  const ToolResult bad =
      Run({"eval", "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":synthetic_walk_01",
           "--calibration", Path("bad.json")});
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.err, HasSubstr("expected a string \"skeleton_asf\""));
  const ToolResult missing_site =
      Run({"eval", "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":synthetic_walk_01",
           "--signal-body", Path("bad.json")});
  EXPECT_EQ(missing_site.exit_code, 1);
  EXPECT_THAT(missing_site.err, HasSubstr("sensors.head: missing"));
}

// The motion-quality figures of every method come with the ground truth's own, in the table, the
// JSON and one chart per figure.
TEST_F(PosecastDbTest, EvalReportsEachMethodsMotionQualityBesideTheTruthsOwn) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("g.pcdb"), "--seconds", "2", "--variations", "2"}).exit_code,
      0);
  const ToolResult r =
      Run({"eval", "--db", Path("g.pcdb"), "--test", Path("g.pcdb") + ":*", "--leave-one-out",
           "--only-labels", "walk,boxing", "--methods", "ours,ik", "--quiet", "--json",
           Path("e.json"), "--plots", Path("plots")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("truth contact = toe base or ankle within 4 cm of its floor level "
                               "and slower than 30 cm/s"));
  for (const char* heading : {"skating_cm_s", "penetration_mean_cm", "penetration_p99_cm",
                              "jerk_m_s3", "spike_share_pct", "lag_frames"}) {
    EXPECT_THAT(r.out, HasSubstr(heading));
    EXPECT_TRUE(fs::exists(dir_ / "plots" / (std::string("quality_") + heading + "_pos_ori.png")))
        << heading;
  }
  EXPECT_THAT(r.out, HasSubstr("\ntruth   "));
  const nlohmann::json j = nlohmann::json::parse(ReadText(dir_ / "e.json"));
  const nlohmann::json& truth = j["truth"];
  EXPECT_EQ(truth["contact"]["height_m"], 0.04);
  EXPECT_EQ(truth["contact"]["speed_m_s"], 0.3);
  EXPECT_EQ(truth["quality"]["lag_frames"], 0.0);
  EXPECT_LT(truth["quality"]["penetration_mean_cm"].get<double>(), 0.1);
  EXPECT_GT(truth["quality"]["contact_share"].get<double>(), 0.1);
  EXPECT_GT(truth["quality"]["jerk_m_s3"].get<double>(), 0.0);
  ASSERT_TRUE(truth["by_label"].contains("boxing"));
  for (const nlohmann::json& result : j["results"]) {
    const nlohmann::json& q = result["quality"];
    // The synthesised motions follow noisy sensors: more jerk than the truth, feet that slide.
    EXPECT_GT(q["jerk_m_s3"].get<double>(), truth["quality"]["jerk_m_s3"].get<double>());
    EXPECT_GT(q["skating_cm_s"].get<double>(), truth["quality"]["skating_cm_s"].get<double>());
    EXPECT_EQ(result["truth_quality"], truth["quality"]);
    EXPECT_EQ(result["by_label"]["walk"]["truth_quality"], truth["by_label"]["walk"]);
    EXPECT_TRUE(result["sequences"][0]["quality"].contains("spike_share"));
  }
}

// --mirror-tests evaluates a performer of the other handedness; --mirror-db teaches the model
// the mirror images, and leave-one-out must drop a test's mirror image along with it.
TEST_F(PosecastDbTest, EvalMirrorsTheTestsAndTheDatabase) {
  ASSERT_EQ(
      Run({"generate", "--out", Path("g.pcdb"), "--seconds", "2", "--variations", "1"}).exit_code,
      0);
  auto eval = [&](const std::vector<std::string>& extra, std::string* progress = nullptr) {
    std::vector<std::string> args = {
        "eval",      "--db", Path("g.pcdb"), "--test",      Path("g.pcdb") + ":synthetic_golf_01",
        "--methods", "ours", "--json",       Path("e.json")};
    args.insert(args.end(), extra.begin(), extra.end());
    const ToolResult r = Run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (progress) *progress = r.err;
    return nlohmann::json::parse(ReadText(dir_ / "e.json"))["results"][0]["mean_deg"].get<double>();
  };
  const double plain = eval({});
  std::string progress;
  const double mirrored = eval({"--mirror-tests"}, &progress);
  EXPECT_THAT(progress, HasSubstr("synthetic_golf_01_mirror [golf] ours pos+ori"));
  // A left-handed swing against a right-handed database is far off; with the mirror images the
  // database holds the mirrored take itself (no leave-one-out), so it is as good as the original.
  EXPECT_GT(mirrored, 4 * plain);
  const double both = eval({"--mirror-tests", "--mirror-db"});
  EXPECT_LT(both, 0.25 * mirrored);
  EXPECT_LT(both, 2 * plain);
  // Leave-one-out removes the take and its mirror image: no longer near the original's error.
  const double left_out = eval({"--mirror-tests", "--mirror-db", "--leave-one-out"});
  EXPECT_GT(left_out, 4 * both);
}

TEST_F(PosecastDbTest, CalibrateCorrectsBoneDirectionsUnlessLengthsOnly) {
  MakeWalkSubjectAndModel("1");
  if (HasFatalFailure()) return;
  const nlohmann::json model = nlohmann::json::parse(ReadText(dir_ / "m.skm"));
  EXPECT_EQ(model["version"], 2);
  EXPECT_TRUE(model.contains("direction_sd_rad"));
  ASSERT_EQ(Run({"simulate-calibration", "--asf", Path("walk.asf"), "--seed", "2", "--out",
                 Path("s.rec"), "--truth", Path("truth.json")})
                .exit_code,
            0);
  const nlohmann::json truth = nlohmann::json::parse(ReadText(dir_ / "truth.json"));
  EXPECT_EQ(truth["bone_directions"]["lfemur"].size(), 3u);
  auto calibrate = [&](const std::string& model_path, const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"calibrate",   "--model", model_path,    "--recording",
                                     Path("s.rec"), "--json",  Path("c.json")};
    args.insert(args.end(), extra.begin(), extra.end());
    const ToolResult r = Run(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(ReadText(dir_ / "c.json"));
  };
  auto changed = [](const nlohmann::json& c) {
    double most = 0.0;
    for (const auto& [name, bone] : c["bones"].items()) {
      most = std::max(most, bone["direction_change_deg"].get<double>());
    }
    return most;
  };
  const nlohmann::json vectors = calibrate(Path("m.skm"), {});
  EXPECT_TRUE(vectors["directions_calibrated"].get<bool>());
  EXPECT_GT(changed(vectors), 0.0);
  EXPECT_GT(vectors["bones"]["lclavicle"]["direction_sd_deg"].get<double>(), 0.0);
  const nlohmann::json lengths = calibrate(Path("m.skm"), {"--lengths-only"});
  EXPECT_FALSE(lengths["directions_calibrated"].get<bool>());
  EXPECT_EQ(changed(lengths), 0.0);
  EXPECT_EQ(lengths["bones"]["lclavicle"]["direction"],
            lengths["bones"]["lclavicle"]["model_direction"]);
  // A version-1 model (no direction statistics) still calibrates, lengths only.
  std::string v1 = ReadText(dir_ / "m.skm");
  const size_t at = v1.find("\"version\": 2");
  ASSERT_NE(at, std::string::npos);
  v1.replace(at, 12, "\"version\": 1");
  WriteText(dir_ / "v1.skm", v1);
  EXPECT_FALSE(calibrate(Path("v1.skm"), {})["directions_calibrated"].get<bool>());
  // The other solver flags change the solution.
  const nlohmann::json heavy = calibrate(Path("m.skm"), {"--prior-weight", "20"});
  EXPECT_NE(heavy["bones"]["lfemur"]["length_m"], vectors["bones"]["lfemur"]["length_m"]);
  const nlohmann::json tight =
      calibrate(Path("m.skm"), {"--position-sigma-mm", "1", "--orientation-sigma-deg", "0.2"});
  EXPECT_NE(tight["bones"]["lfemur"]["length_m"], vectors["bones"]["lfemur"]["length_m"]);
  for (const auto& [flag, message] : std::vector<std::pair<std::string, std::string>>{
           {"--prior-weight", "--prior-weight: expects a number from 0 to 1000"},
           {"--position-sigma-mm", "--position-sigma-mm: expects millimetres above 0"},
           {"--orientation-sigma-deg", "--orientation-sigma-deg: expects degrees above 0"}}) {
    const ToolResult bad = Run({"calibrate", "--model", Path("m.skm"), "--recording", Path("s.rec"),
                                "--json", Path("x.json"), flag, "-1"});
    EXPECT_EQ(bad.exit_code, 2) << flag;
    EXPECT_THAT(bad.err, HasSubstr(message));
  }
}

TEST_F(PosecastDbTest, CalibrateTakesRoundsAndRejectsBadFlags) {
  const ToolResult bad = Run(
      {"simulate-calibration", "--asf", "x.asf", "--out", "x", "--truth", "y", "--rounds", "0"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--rounds: expects an integer from 1 to 100, got '0'"));
  const ToolResult sigma = Run(
      {"calibrate", "--model", "m", "--recording", "r", "--json", "j", "--pose-sigma-deg", "-1"});
  EXPECT_EQ(sigma.exit_code, 2);
  EXPECT_THAT(sigma.err, HasSubstr("--pose-sigma-deg: expects degrees above 0"));
}

}  // namespace
}  // namespace posecast
