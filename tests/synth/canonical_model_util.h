// Test fixtures shared by the cost and solver tests: a canonical skeleton with a sensor layout
// (the default CMU-topology one, or random), and the sites the public sensor model predicts.
#ifndef POSECAST_TESTS_SYNTH_CANONICAL_MODEL_UTIL_H_
#define POSECAST_TESTS_SYNTH_CANONICAL_MODEL_UTIL_H_

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "core/test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/features.h"

namespace posecast::synth::fixtures {

struct CanonicalModel {
  Skeleton canonical;
  SensorLayout layout;
};

// The procedural default skeleton, canonicalised, with its default sensor layout.
inline CanonicalModel DefaultCanonicalModel() {
  absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeDefaultSkeleton());
  EXPECT_TRUE(converter.ok()) << converter.status();
  CanonicalModel model{converter->canonical(), {}};
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(model.canonical);
  EXPECT_TRUE(layout.ok()) << layout.status();
  model.layout = *layout;
  return model;
}

struct RandomLayoutOptions {
  uint32_t seed = 1;
  int first_joint = 0;           // sites sit on joints first_joint..num_joints-1
  bool random_rotations = true;  // else identity offset rotations
};

// RandomSkeleton(skeleton_seed, num_joints), canonicalised, with six sites on random joints at
// random offsets within ±10 cm (and random rotations), drawn from `layout.seed`.
inline CanonicalModel RandomCanonicalModel(uint32_t skeleton_seed, int num_joints,
                                           const RandomLayoutOptions& layout) {
  absl::StatusOr<PoseConverter> converter =
      PoseConverter::Create(::posecast::testing::RandomSkeleton(skeleton_seed, num_joints));
  EXPECT_TRUE(converter.ok()) << converter.status();
  CanonicalModel model{converter->canonical(), {}};
  std::mt19937 rng(layout.seed);
  std::uniform_int_distribution<int> joint(layout.first_joint, num_joints - 1);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::array<SiteAttachment, kNumSensorSites> sites;
  for (SiteAttachment& site : sites) {
    site.joint_name = model.canonical.joint_name(joint(rng));
    site.offset.translation_m = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.1;
    if (layout.random_rotations) {
      site.offset.rotation =
          Eigen::Quaterniond(unit(rng), unit(rng), unit(rng), unit(rng)).normalized();
    }
  }
  absl::StatusOr<SensorLayout> created = SensorLayout::Create(model.canonical, sites);
  EXPECT_TRUE(created.ok()) << created.status();
  model.layout = *created;
  return model;
}

// Sites predicted at a normalised pose, via the public sensor model (independent of the
// synthesiser's own evaluation context).
inline SensorFrame PredictAt(const CanonicalModel& model, const std::vector<double>& normalized,
                             const HeadingFrame& reference) {
  std::vector<double> canonical(normalized.size());
  Denormalize(normalized, reference, canonical);
  SensorModelWorkspace workspace(model.canonical);
  SensorFrame frame;
  EXPECT_TRUE(PredictSites(model.canonical, model.layout, canonical, &workspace, &frame));
  return frame;
}

}  // namespace posecast::synth::fixtures

#endif  // POSECAST_TESTS_SYNTH_CANONICAL_MODEL_UTIL_H_
