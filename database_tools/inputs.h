// Finding and loading the inputs of posecast-db: motion files (ASF/AMC, BVH, gzip or plain), the
// skeleton an AMC belongs to, behaviour/subject tables (MANIFEST.tsv or --labels), and
// `DB:sequence` references.
#ifndef POSECAST_DATABASE_TOOLS_INPUTS_H_
#define POSECAST_DATABASE_TOOLS_INPUTS_H_

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/skeleton.h"

namespace posecast::dbtools {

enum class InputKind { kAsf, kAmc, kBvh, kOther };

// By file name (case-insensitive): .asf[.gz], .amc[.gz], .bvh[.gz].
InputKind ClassifyPath(std::string_view path);

struct InputFile {
  std::string path;
  InputKind kind;
};

struct ExpandedInputs {
  std::vector<InputFile> files;  // explicit files in argument order, folders expanded sorted
  int skipped = 0;               // files in folders that are not motion or skeleton files
};

// Expands files and folders (recursively) into the ASF/AMC/BVH files they hold, each once (by
// NormalPath). Fails naming the path when one does not exist, a folder cannot be listed, or an
// explicitly named file is not of a supported type.
absl::StatusOr<ExpandedInputs> ExpandInputPaths(const std::vector<std::string>& paths);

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
  double amc_fps = 120.0;
  double bvh_length_to_m = 0.01;
};

// Reads an AMC (with its ASF, see FindAsfForAmc) or a BVH. `asf_path`, if given, receives the
// skeleton file used for an AMC.
absl::StatusOr<Motion> LoadMotionFile(const std::string& path, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options,
                                      std::string* asf_path = nullptr);

// A motion file, or "DB:sequence" naming a sequence of a database file.
absl::StatusOr<Motion> LoadMotionSpec(const std::string& spec, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options);

struct LabelEntry {
  std::string behaviour;
  std::string subject;
};

// A tab-separated table with a header line naming the columns `path`, `behaviour` (or
// `behavior` / `label`) and optionally `subject`; paths are relative to the table's folder.
class LabelTable {
 public:
  static absl::StatusOr<LabelTable> Read(const std::string& tsv_path);
  // By NormalPath of the file.
  const LabelEntry* Find(const std::string& normal_path) const;
  int size() const { return static_cast<int>(entries_.size()); }

 private:
  std::map<std::string, LabelEntry> entries_;
};

// Finds the MANIFEST.tsv in a file's folder or the nearest ancestor, each read once.
class ManifestLookup {
 public:
  // The entry for `path`, nullptr when no manifest lists it. Fails when a manifest is malformed.
  absl::StatusOr<const LabelEntry*> Find(const std::string& path);

 private:
  absl::StatusOr<const LabelTable*> ManifestFor(const std::string& folder);
  std::map<std::string, const LabelTable*> by_folder_;  // nullptr: no manifest at or above
  std::vector<std::unique_ptr<LabelTable>> tables_;
};

// Up to `max_count` names from `candidates` closest to `name` (edit distance, then substring).
std::vector<std::string> CloseNames(std::string_view name,
                                    const std::vector<std::string>& candidates, int max_count = 5);

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_INPUTS_H_
