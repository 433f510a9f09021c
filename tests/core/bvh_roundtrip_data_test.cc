// Data-driven BVH tests on the real corpus (skipped when ../shared/data is absent): every Bandai
// Namco BVH parses with the manifest's frame count and survives a write/read round trip, and
// CMU AMC motions written as BVH reproduce every joint's and end site's global position.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/forward_kinematics.h"

namespace posecast {
namespace {

constexpr int kBandaiBvhFiles = 174;
constexpr double kBandaiFps = 30.0;
constexpr double kExactRelativeTol = 1e-9;
// The acceptance threshold for AMC → BVH.
constexpr double kAmcToBvhPositionTolM = 1e-4;

TEST(BvhData, EveryBandaiFileParsesWithManifestFrameCountAndRoundTrips) {
  POSECAST_REQUIRE_SHARED_DATA(dir);
  int files = 0;
  for (const testing::ManifestRow& row : testing::ReadManifest(dir)) {
    if (row.format.rfind("BVH", 0) != 0 || row.path.rfind("bandai/", 0) != 0) continue;
    ++files;
    SCOPED_TRACE(row.path);
    absl::StatusOr<Motion> motion = ReadBvh(dir + "/" + row.path);
    ASSERT_TRUE(motion.ok()) << motion.status();
    EXPECT_EQ(motion->num_frames(), row.frames);
    EXPECT_EQ(motion->fps, kBandaiFps);
    EXPECT_GT(motion->skeleton.num_joints(), 10);
    EXPECT_EQ(motion->skeleton.joint(0).dofs.size(), 6u);

    // Bandai files are written by the same tool as ours reads: BVH → BVH is exact.
    absl::StatusOr<Motion> again = ParseBvh(WriteBvh(*motion), "rewritten.bvh");
    ASSERT_TRUE(again.ok()) << again.status();
    ASSERT_EQ(again->skeleton.dof_names(), motion->skeleton.dof_names());
    ASSERT_EQ(again->poses.size(), motion->poses.size());
    double worst = 0;
    for (size_t i = 0; i < motion->poses.size(); ++i) {
      const double a = motion->poses[i];
      worst = std::max(worst, std::abs(again->poses[i] - a) / std::max(1.0, std::abs(a)));
    }
    EXPECT_LE(worst, kExactRelativeTol);
  }
  EXPECT_EQ(files, kBandaiBvhFiles);
}

// Global position of every joint and end site, by name.
void Positions(const Motion& motion, int f, GlobalPose* scratch,
               std::unordered_map<std::string, Eigen::Vector3d>* out) {
  ASSERT_TRUE(ForwardKinematics(motion.skeleton, motion.frame(f), scratch));
  out->clear();
  for (int j = 0; j < motion.skeleton.num_joints(); ++j) {
    (*out)[motion.skeleton.joint_name(j)] = scratch->joints[j].translation_m;
  }
  for (int e = 0; e < motion.skeleton.num_end_sites(); ++e) {
    (*out)[motion.skeleton.end_site(e).name] = scratch->end_sites_m[e];
  }
}

TEST(BvhData, CmuAmcWrittenAsBvhReproducesGlobalPositions) {
  POSECAST_REQUIRE_SHARED_DATA(dir);
  // Every CMU AMC (so at least one per subject folder), each on its folder's NN.asf.
  std::map<std::string, std::vector<std::string>> amc_by_folder;
  for (const testing::ManifestRow& row : testing::ReadManifest(dir)) {
    if (row.format.rfind("AMC", 0) != 0 || row.path.rfind("cmu/", 0) != 0) continue;
    amc_by_folder[row.path.substr(0, row.path.find_last_of('/'))].push_back(row.path);
  }
  ASSERT_FALSE(amc_by_folder.empty()) << "no CMU AMC rows in MANIFEST.tsv";
  double corpus_worst_m = 0;
  int motions = 0;
  for (const auto& [folder, amc_paths] : amc_by_folder) {
    const std::string subject = folder.substr(folder.find_last_of('/') + 1);
    const std::string asf_path = dir + "/" + folder + "/" + subject + ".asf";
    absl::StatusOr<Skeleton> skeleton = ReadAsf(asf_path);
    ASSERT_TRUE(skeleton.ok()) << skeleton.status();
    for (const std::string& amc_path : amc_paths) {
      SCOPED_TRACE(amc_path);
      absl::StatusOr<Motion> amc = ReadAmc(dir + "/" + amc_path, *skeleton);
      ASSERT_TRUE(amc.ok()) << amc.status();
      ASSERT_GT(amc->num_frames(), 0);

      absl::StatusOr<Motion> bvh = ParseBvh(WriteBvh(*amc), "written.bvh");
      ASSERT_TRUE(bvh.ok()) << bvh.status();
      ASSERT_EQ(bvh->num_frames(), amc->num_frames());
      EXPECT_EQ(bvh->fps, amc->fps);
      ASSERT_EQ(bvh->skeleton.num_joints(), amc->skeleton.num_joints());
      ASSERT_EQ(bvh->skeleton.num_end_sites(), amc->skeleton.num_end_sites());

      GlobalPose ga(amc->skeleton);
      GlobalPose gb(bvh->skeleton);
      std::unordered_map<std::string, Eigen::Vector3d> pa;
      std::unordered_map<std::string, Eigen::Vector3d> pb;
      double worst_m = 0;
      std::string worst_point;
      int worst_frame = 0;
      for (int f = 0; f < amc->num_frames(); ++f) {
        Positions(*amc, f, &ga, &pa);
        Positions(*bvh, f, &gb, &pb);
        for (const auto& [name, position] : pa) {
          auto it = pb.find(name);
          ASSERT_NE(it, pb.end()) << "point '" << name << "' missing from the written BVH";
          const double d = (it->second - position).norm();
          if (d > worst_m) {
            worst_m = d;
            worst_point = name;
            worst_frame = f;
          }
        }
      }
      EXPECT_LE(worst_m, kAmcToBvhPositionTolM)
          << "worst point '" << worst_point << "' in frame " << worst_frame;
      corpus_worst_m = std::max(corpus_worst_m, worst_m);
      ++motions;
    }
  }
  RecordProperty("amc_motions", motions);
  RecordProperty("worst_position_error_mm", std::to_string(corpus_worst_m * 1e3));
  std::cout << "AMC -> BVH: " << motions << " motions in " << amc_by_folder.size()
            << " subject folders, worst position error " << corpus_worst_m * 1e3 << " mm\n";
}

}  // namespace
}  // namespace posecast
