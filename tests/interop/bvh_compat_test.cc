// BVH files of earlier posecast versions (joints with 1 or 2 rotation channels, as the writer
// gave them before every joint got 0 or 3) still import with `posecast-db import`, and what it
// exports now is the same motion with 0 or 3 rotation channels on every joint.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_split.h"
#include "posecast/core/bvh.h"
#include "tests/client/client_test_util.h"

namespace posecast {
namespace {

using client::testing::ReadFile;
using client::testing::RunProcess;
using client::testing::TempDir;
using std::chrono::seconds;
using ::testing::HasSubstr;

// The database stores poses as float32 (about 1e-5 mm here); the BVH text has 12 significant
// digits. A micrometre bounds both with room.
constexpr double kRoundTripMm = 1e-3;

constexpr char kOldFile[] = POSECAST_TEST_DATA "/tools/bvh_v0/synthetic_walk_v0.bvh";

nlohmann::json RunJson(const std::vector<std::string>& args) {
  std::string out;
  const int code = RunProcess(args, &out, seconds(120));
  EXPECT_EQ(code, 0) << out;
  const size_t brace = out.find('{');
  return brace == std::string::npos ? nlohmann::json() : nlohmann::json::parse(out.substr(brace));
}

TEST(BvhCompat, AFileWithTwoChannelJointsStillImportsAndExportsWithThreeChannels) {
  const std::string old_text = ReadFile(kOldFile);
  ASSERT_THAT(old_text, HasSubstr("CHANNELS 2 Zrotation Yrotation"));  // the old clavicles
  TempDir dir;
  std::string log;
  ASSERT_EQ(RunProcess({POSECAST_DB_BIN, "import", "--out", dir.File("old.pcdb"), "--fps", "40",
                        "--label", "walk", kOldFile},
                       &log, seconds(120)),
            0)
      << log;
  // The database holds the file's motion: compared with the file, nothing moved.
  nlohmann::json c = RunJson({POSECAST_DB_BIN, "compare", "--json", kOldFile,
                              dir.File("old.pcdb") + ":synthetic_walk_v0"});
  EXPECT_EQ(c["frames"], 6);
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripMm);

  ASSERT_EQ(RunProcess({POSECAST_DB_BIN, "export-bvh", dir.File("old.pcdb"), "--sequence",
                        "synthetic_walk_v0", "--out", dir.File("new.bvh")},
                       &log, seconds(120)),
            0)
      << log;
  const std::string new_text = ReadFile(dir.File("new.bvh"));
  const std::string hierarchy = new_text.substr(0, new_text.find("MOTION"));
  int joints = 0;
  for (absl::string_view line : absl::StrSplit(hierarchy, '\n')) {
    if (!absl::StrContains(line, "CHANNELS")) continue;
    ++joints;
    int rotations = 0;
    for (absl::string_view word : absl::StrSplit(line, ' ')) {
      rotations += absl::EndsWith(word, "rotation") ? 1 : 0;
    }
    EXPECT_TRUE(rotations == 0 || rotations == 3) << line;
  }
  EXPECT_EQ(joints, 31);
  // The clavicles' missing X rotation is written as 0.
  EXPECT_THAT(hierarchy, ::testing::Not(HasSubstr("CHANNELS 2")));
  // Same joint positions in every frame; the new file has the clavicles' third DOF.
  c = RunJson({POSECAST_DB_BIN, "compare", "--json", kOldFile, dir.File("new.bvh")});
  EXPECT_EQ(c["frames"], 6);
  EXPECT_LT(c["max_position_mm"].get<double>(), kRoundTripMm);
  absl::StatusOr<Motion> old_motion = ReadBvh(kOldFile);
  absl::StatusOr<Motion> new_motion = ReadBvh(dir.File("new.bvh"));
  ASSERT_TRUE(old_motion.ok() && new_motion.ok());
  EXPECT_EQ(new_motion->num_dofs(), old_motion->num_dofs() + 2);
}

}  // namespace
}  // namespace posecast
