// Motion specs as posecast-db and posecast-agent accept them: files, DB:sequence, builtin:LABEL.
#include "posecast/core/motion_input.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "core/test_util.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"

namespace posecast {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(MotionInputTest, ClassifiesByExtensionIgnoringCaseAndGzip) {
  EXPECT_EQ(ClassifyPath("a/02.ASF"), InputKind::kAsf);
  EXPECT_EQ(ClassifyPath("02_01.amc.gz"), InputKind::kAmc);
  EXPECT_EQ(ClassifyPath("take.Bvh"), InputKind::kBvh);
  EXPECT_EQ(ClassifyPath("notes.txt.gz"), InputKind::kOther);
}

TEST(MotionInputTest, AmcFindsItsSkeletonAndLoadsAtTheGivenRate) {
  const std::string amc = testing::TestDataDir() + "/tools/asf_amc/tiny_01.amc";
  SkeletonCache skeletons;
  std::string asf;
  MotionLoadOptions options;
  options.amc_fps = 60.0;
  absl::StatusOr<Motion> motion = LoadMotionFile(amc, &skeletons, options, &asf);
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(std::filesystem::path(asf).filename(), "tiny.asf");
  EXPECT_DOUBLE_EQ(motion->fps, 60.0);
  EXPECT_GT(motion->num_frames(), 0);
  // The second load reuses the parsed skeleton.
  absl::StatusOr<const Skeleton*> a = skeletons.Get(asf);
  absl::StatusOr<const Skeleton*> b = skeletons.Get(asf);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(MotionInputTest, BuiltinSpecsAreTheProceduralDefaults) {
  SkeletonCache skeletons;
  absl::StatusOr<Motion> walk = LoadMotionSpec("builtin:walk", &skeletons, {});
  ASSERT_TRUE(walk.ok()) << walk.status();
  EXPECT_EQ(walk->name, "builtin:walk");
  EXPECT_DOUBLE_EQ(walk->fps, MotionLoadOptions{}.amc_fps);
  EXPECT_GT(walk->num_frames(), 10);
  EXPECT_THAT(std::string(LoadMotionSpec("builtin:dance", &skeletons, {}).status().message()),
              HasSubstr("builtin:dance: no such procedural motion (expected walk, run"));
}

TEST(MotionInputTest, DatabaseSequencesByNameWithCloseNamesOnAMiss) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("posecast_motion_input_" + std::to_string(getpid()) + ".pcdb"))
                               .string();
  ProceduralOptions small;
  small.variations_per_behaviour = 1;
  small.seconds_per_sequence = 1.0;
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(small);
  ASSERT_TRUE(builder.ok()) << builder.status();
  ASSERT_TRUE(builder->WriteFile(path).ok());
  absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(path);
  ASSERT_TRUE(db.ok()) << db.status();
  const std::string name = db->sequence(0).name;
  SkeletonCache skeletons;
  absl::StatusOr<Motion> motion = LoadMotionSpec(path + ":" + name, &skeletons, {});
  ASSERT_TRUE(motion.ok()) << motion.status();
  EXPECT_EQ(motion->num_frames(), static_cast<int>(db->sequence(0).num_frames));
  const std::string miss(
      LoadMotionSpec(path + ":" + name + "x", &skeletons, {}).status().message());
  EXPECT_THAT(miss, HasSubstr("no sequence named '" + name + "x'; close names: " + name));
  std::filesystem::remove(path);
}

TEST(MotionInputTest, MissingAndUnsupportedSpecsNameWhatWasExpected) {
  SkeletonCache skeletons;
  EXPECT_THAT(std::string(LoadMotionSpec("/no/such.bvh", &skeletons, {}).status().message()),
              HasSubstr("/no/such.bvh: no such file (expected a .amc/.bvh file, DB:SEQUENCE or "
                        "builtin:LABEL)"));
  const std::string asf = testing::TestDataDir() + "/acclaim/tiny.asf";
  EXPECT_THAT(std::string(LoadMotionSpec(asf, &skeletons, {}).status().message()),
              HasSubstr("is a skeleton (ASF), not a motion"));
}

TEST(MotionInputTest, CloseNamesRanksByEditDistanceThenSubstring) {
  EXPECT_THAT(CloseNames("walk", {"run", "walk_2", "talk", "golf"}, 2),
              ElementsAre("walk_2", "talk"));
}

}  // namespace
}  // namespace posecast
