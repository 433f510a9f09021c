// Fixtures of the calibration tests that run a real server: procedural subjects of varied
// proportions and the skeleton model learnt from them (the server's --skeleton-model).
#ifndef POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
#define POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::testing {

// The procedural default skeleton scaled by a random factor in [0.9, 1.1] and each bone by a
// further ±3 %, drawn from `seed`.
inline Skeleton ScaledDefaultSkeleton(uint32_t seed) {
  const Skeleton base = MakeDefaultSkeleton();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> scale(0.9, 1.1), bone(-0.03, 0.03);
  const double s = scale(rng);
  std::vector<double> lengths = *BoneLengths(base);
  for (double& l : lengths) l *= s * (1.0 + bone(rng));
  return *WithBoneLengths(base, lengths);
}

// Learns a skeleton model from ScaledDefaultSkeleton(100 … 119) and saves it at `path`.
inline absl::Status SaveProceduralSkeletonModel(const std::string& path) {
  std::vector<Skeleton> subjects;
  for (uint32_t i = 100; i < 120; ++i) subjects.push_back(ScaledDefaultSkeleton(i));
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(subjects);
  if (!model.ok()) return model.status();
  return model->Save(path);
}

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
