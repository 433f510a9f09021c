// The inputs of posecast-db beyond single motions (posecast/core/motion_input.h): folders of
// motion files and behaviour/subject tables (MANIFEST.tsv or --labels).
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
#include "posecast/core/motion_input.h"
#include "posecast/core/skeleton.h"

namespace posecast::dbtools {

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

struct LabelEntry {
  std::string behaviour;
  std::string subject;
  int line = 0;  // in the table, for messages
};

// A tab-separated table with a header line naming the columns `path`, `behaviour` (or
// `behavior` / `label`) and optionally `subject`; paths are relative to the table's folder.
// A file listed twice is an error naming both lines (which label was meant is unknowable).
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

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_INPUTS_H_
