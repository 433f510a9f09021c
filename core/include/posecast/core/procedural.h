// The procedural motion generator behind the embedded default database: deterministic,
// synthetic (every sequence's subject is "synthetic"), on a CMU-topology skeleton (the 31 CMU
// bones, 62 DOFs) with typical adult bone lengths. Cyclic walk, run, boxing jab/cross, golf swing
// and basketball dribble, each in variations of speed, amplitude and heading, so that the
// service works out of the box without any downloaded data. It is not real motion capture.
#ifndef POSECAST_CORE_PROCEDURAL_H_
#define POSECAST_CORE_PROCEDURAL_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/motion_database.h"

namespace posecast {

inline constexpr char kSyntheticSubject[] = "synthetic";

// A CMU-topology skeleton (same bone names, hierarchy, axes and DOFs as the CMU ASF files) with
// typical adult bone lengths (about 1.75 m tall).
Skeleton MakeDefaultSkeleton();

struct ProceduralOptions {
  double fps = 40.0;
  double seconds_per_sequence = 12.0;
  int variations_per_behaviour = 4;  // speed × amplitude × heading variations
  uint64_t seed = 1;
};

struct LabelledMotion {
  Motion motion;
  std::string label;  // "walk", "run", "boxing", "golf", "basketball"
};

// The same options always give bit-identical motions.
std::vector<LabelledMotion> GenerateDefaultMotions(const ProceduralOptions& options = {});

// The behaviour labels of the default motions, in generation order.
std::vector<std::string> DefaultBehaviourLabels();
// The first variation of one behaviour, equal to GenerateDefaultMotions(options)'s for that label
// but without generating the others; nullopt for an unknown label or invalid options.
std::optional<Motion> GenerateDefaultMotion(const std::string& label,
                                            const ProceduralOptions& options = {});

// Builds the default database from GenerateDefaultMotions(options).
absl::StatusOr<MotionDatabase> BuildDefaultDatabase(const ProceduralOptions& options = {});
absl::StatusOr<MotionDatabaseBuilder> DefaultDatabaseBuilder(const ProceduralOptions& options = {});

}  // namespace posecast

#endif  // POSECAST_CORE_PROCEDURAL_H_
