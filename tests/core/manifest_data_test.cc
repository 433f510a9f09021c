// Data-driven: every CMU file listed in ../shared/data/MANIFEST.tsv parses, with the manifest's
// frame count. (BVH files are covered by bvh_roundtrip_data_test.cc.)
#include <filesystem>
#include <map>

#include <gtest/gtest.h>

#include "core/test_util.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"

namespace posecast {
namespace {

TEST(ManifestDataTest, EveryCmuSkeletonAndMotionParsesWithManifestFrameCounts) {
  POSECAST_REQUIRE_SHARED_DATA(data_dir);
  const std::vector<testing::ManifestRow> rows = testing::ReadManifest(data_dir);
  ASSERT_FALSE(rows.empty());
  std::map<std::string, Skeleton> skeletons;  // by folder
  int asf_count = 0;
  int amc_count = 0;
  int64_t frames = 0;
  for (const testing::ManifestRow& row : rows) {
    if (row.format != "ASF") continue;
    const std::string path = data_dir + "/" + row.path;
    absl::StatusOr<Skeleton> skeleton = ReadAsf(path);
    ASSERT_TRUE(skeleton.ok()) << skeleton.status();
    EXPECT_EQ(skeleton->num_dofs(), 62) << path;
    EXPECT_EQ(skeleton->num_joints(), 31) << path;
    skeletons.emplace(std::filesystem::path(path).parent_path().string(), *std::move(skeleton));
    ++asf_count;
  }
  for (const testing::ManifestRow& row : rows) {
    if (row.format.rfind("AMC", 0) != 0) continue;
    const std::string path = data_dir + "/" + row.path;
    const auto skeleton = skeletons.find(std::filesystem::path(path).parent_path().string());
    ASSERT_NE(skeleton, skeletons.end()) << "no ASF next to " << path;
    absl::StatusOr<Motion> motion = ReadAmc(path, skeleton->second);
    ASSERT_TRUE(motion.ok()) << motion.status();
    EXPECT_EQ(motion->num_frames(), row.frames) << path;
    EXPECT_DOUBLE_EQ(motion->fps, 120.0) << path;
    frames += motion->num_frames();
    ++amc_count;
  }
  EXPECT_EQ(asf_count, 21);
  EXPECT_EQ(amc_count, 171);
  EXPECT_EQ(frames, 94775);
}

}  // namespace
}  // namespace posecast
