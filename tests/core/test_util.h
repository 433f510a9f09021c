// Shared test helpers: named tolerances, quaternion/vector matchers, synthetic skeletons, and
// access to the real mocap corpus (tests skip with a clear message when it is absent).
#ifndef POSECAST_TESTS_CORE_TEST_UTIL_H_
#define POSECAST_TESTS_CORE_TEST_UTIL_H_

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"

namespace posecast::testing {

inline constexpr double kAngleTolRad = 1e-9;
inline constexpr double kPositionTolM = 1e-9;

// Folder of the real corpus (../shared/data), or nullopt when absent.
std::optional<std::string> SharedDataDir();
// Folder of the small committed fixtures (tests/data).
std::string TestDataDir();

// Use at the top of a data-driven test body.
#define POSECAST_REQUIRE_SHARED_DATA(dir_var)                                                  \
  const auto dir_var##_opt = ::posecast::testing::SharedDataDir();                             \
  if (!dir_var##_opt) {                                                                        \
    GTEST_SKIP() << "real mocap corpus not found at " POSECAST_SHARED_DATA                     \
                 << " (expected ../shared/data with MANIFEST.tsv); skipping data-driven test"; \
  }                                                                                            \
  const std::string dir_var = *dir_var##_opt

// One row of ../shared/data/MANIFEST.tsv.
struct ManifestRow {
  std::string path;  // relative to the data folder
  std::string format;
  std::string subject;
  std::string behaviour;
  double fps = 0;
  int64_t frames = -1;  // -1 when the column is empty
};
std::vector<ManifestRow> ReadManifest(const std::string& data_dir);

// `data` as a gzip file (zlib, level 9), for tests of the readers' .gz support.
std::string GzipBytes(std::string_view data);

// A small random humanoid-like chain skeleton: `num_joints` joints, random parents (each parent
// earlier), random offsets, pre-rotations, Euler orders and 0–3 rotation DOFs; root has 6 DOFs.
Skeleton RandomSkeleton(uint32_t seed, int num_joints);
// A random pose for `skeleton` (angles within ±max_angle_rad, root translation within ±1 m).
std::vector<double> RandomPose(const Skeleton& skeleton, uint32_t seed, double max_angle_rad = 1.5);

// q ≡ -q.
MATCHER_P2(QuaternionNear, expected, tol, "") {
  const double d = std::abs(arg.dot(expected));
  if (1.0 - d > tol) {
    *result_listener << "dot=" << d;
    return false;
  }
  return true;
}

MATCHER_P2(VectorNear, expected, tol, "") {
  const double d = (arg - expected).norm();
  if (d > tol) {
    *result_listener << "distance " << d << " (got " << arg.transpose() << ")";
    return false;
  }
  return true;
}

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_CORE_TEST_UTIL_H_
