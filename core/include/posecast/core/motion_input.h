// Finding and loading motions named on a command line: motion files (ASF/AMC, BVH, gzip or
// plain), the skeleton an AMC belongs to, `DB:sequence` references into a database file, and
// `builtin:LABEL` procedural motions. Shared by posecast-db and posecast-agent.
#ifndef POSECAST_CORE_MOTION_INPUT_H_
#define POSECAST_CORE_MOTION_INPUT_H_

#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/bvh.h"
#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"

namespace posecast {

enum class InputKind { kAsf, kAmc, kBvh, kOther };

// By file name (case-insensitive): .asf[.gz], .amc[.gz], .bvh[.gz].
InputKind ClassifyPath(std::string_view path);

// The absolute, normalised form of `path` (symlinks resolved where the file exists), so that
// the same file named two ways compares equal.
std::string NormalPath(const std::string& path);

// The skeleton file of an AMC: in the AMC's folder, the .asf whose stem equals the AMC's stem,
// else the one whose stem is the AMC stem's prefix before '_' (CMU "02_01.amc" → "02.asf"),
// else the only .asf there. Fails naming the AMC and what was looked for.
absl::StatusOr<std::string> FindAsfForAmc(const std::string& amc_path);

// Parsed ASF skeletons by path, each read once.
class SkeletonCache {
 public:
  absl::StatusOr<const Skeleton*> Get(const std::string& asf_path);

 private:
  std::map<std::string, std::unique_ptr<Skeleton>> skeletons_;
};

struct MotionLoadOptions {
  double amc_fps = 120.0;  // CMU AMC files are sampled at 120 Hz
  double bvh_length_to_m = kBvhDefaultLengthToM;
};

// Reads an AMC (with its ASF, see FindAsfForAmc) or a BVH. `asf_path`, if given, receives the
// skeleton file used for an AMC.
absl::StatusOr<Motion> LoadMotionFile(const std::string& path, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options,
                                      std::string* asf_path = nullptr);

// One motion by spec: a motion file, "DB:sequence" naming a sequence of a database file, or
// "builtin:LABEL" for one of the procedural default motions (at options.amc_fps). Fails naming
// the spec and what was expected.
absl::StatusOr<Motion> LoadMotionSpec(const std::string& spec, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options);

// The procedural default motion labelled `label` (walk, run, …) at `fps`, named "builtin:LABEL".
absl::StatusOr<Motion> BuiltinMotion(const std::string& label, double fps);

// Up to `max_count` names from `candidates` closest to `name` (edit distance, then substring).
std::vector<std::string> CloseNames(std::string_view name,
                                    const std::vector<std::string>& candidates, int max_count = 5);

}  // namespace posecast

#endif  // POSECAST_CORE_MOTION_INPUT_H_
