#include "inputs.h"

#include <algorithm>
#include <filesystem>
#include <set>
#include <system_error>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/motion_database.h"

namespace posecast::dbtools {
namespace fs = std::filesystem;

absl::StatusOr<ExpandedInputs> ExpandInputPaths(const std::vector<std::string>& paths) {
  ExpandedInputs expanded;
  std::set<std::string> seen;
  for (const std::string& path : paths) {
    std::error_code ec;
    const fs::file_status status = fs::status(path, ec);
    if (ec || !fs::exists(status)) {
      return absl::NotFoundError(absl::StrCat(path, ": no such file or directory"));
    }
    if (fs::is_directory(status)) {
      std::vector<std::string> found;
      for (fs::recursive_directory_iterator it(path, ec), end; !ec && it != end; it.increment(ec)) {
        if (!it->is_regular_file(ec)) continue;
        found.push_back(it->path().string());
      }
      if (ec) {
        return absl::PermissionDeniedError(
            absl::StrCat(path, ": cannot list folder: ", ec.message()));
      }
      std::sort(found.begin(), found.end());
      for (const std::string& file : found) {
        const InputKind kind = ClassifyPath(file);
        if (kind == InputKind::kOther) {
          ++expanded.skipped;
        } else if (seen.insert(NormalPath(file)).second) {
          expanded.files.push_back({file, kind});
        }
      }
      continue;
    }
    const InputKind kind = ClassifyPath(path);
    if (kind == InputKind::kOther) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": unsupported file type (expected .asf, .amc, .amc.gz, .bvh or .bvh.gz)"));
    }
    if (seen.insert(NormalPath(path)).second) expanded.files.push_back({path, kind});
  }
  return expanded;
}

absl::StatusOr<LabelTable> LabelTable::Read(const std::string& tsv_path) {
  absl::StatusOr<std::string> text = ReadFileBytes(tsv_path);
  if (!text.ok()) return text.status();
  LabelTable table;
  const fs::path folder = fs::path(NormalPath(tsv_path)).parent_path();
  int path_col = -1, behaviour_col = -1, subject_col = -1;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line[0] == '#') continue;
    std::vector<absl::string_view> cells = absl::StrSplit(line, '\t');
    if (path_col < 0) {
      for (int c = 0; c < static_cast<int>(cells.size()); ++c) {
        const std::string cell = absl::AsciiStrToLower(absl::StripAsciiWhitespace(cells[c]));
        if (cell == "path") path_col = c;
        if (cell == "behaviour" || cell == "behavior" || cell == "label") behaviour_col = c;
        if (cell == "subject") subject_col = c;
      }
      if (path_col < 0 || behaviour_col < 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            tsv_path, ":", line_number,
            ": expected a tab-separated header line naming the columns 'path' and 'behaviour'"));
      }
      continue;
    }
    auto cell = [&](int c) {
      return c >= 0 && c < static_cast<int>(cells.size())
                 ? std::string(absl::StripAsciiWhitespace(cells[c]))
                 : std::string();
    };
    const std::string rel = cell(path_col);
    if (rel.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(tsv_path, ":", line_number, ": expected a path in column ", path_col + 1));
    }
    auto [it, added] =
        table.entries_.try_emplace(NormalPath((folder / rel).string()),
                                   LabelEntry{cell(behaviour_col), cell(subject_col), line_number});
    if (!added) {
      return absl::InvalidArgumentError(absl::StrCat(
          tsv_path, ":", line_number, ": '", rel, "' is already listed on line ", it->second.line));
    }
  }
  if (path_col < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(tsv_path,
                     ":1: expected a header line naming the columns 'path' and "
                     "'behaviour'"));
  }
  return table;
}

const LabelEntry* LabelTable::Find(const std::string& normal_path) const {
  auto it = entries_.find(normal_path);
  return it == entries_.end() ? nullptr : &it->second;
}

absl::StatusOr<const LabelTable*> ManifestLookup::ManifestFor(const std::string& folder) {
  auto it = by_folder_.find(folder);
  if (it != by_folder_.end()) return it->second;
  const fs::path manifest = fs::path(folder) / "MANIFEST.tsv";
  std::error_code ec;
  const LabelTable* result = nullptr;
  if (fs::is_regular_file(manifest, ec)) {
    absl::StatusOr<LabelTable> table = LabelTable::Read(manifest.string());
    if (!table.ok()) return table.status();
    tables_.push_back(std::make_unique<LabelTable>(*std::move(table)));
    result = tables_.back().get();
  } else {
    const fs::path parent = fs::path(folder).parent_path();
    if (!parent.empty() && parent != fs::path(folder)) {
      absl::StatusOr<const LabelTable*> above = ManifestFor(parent.string());
      if (!above.ok()) return above.status();
      result = *above;
    }
  }
  by_folder_[folder] = result;
  return result;
}

absl::StatusOr<const LabelEntry*> ManifestLookup::Find(const std::string& path) {
  const std::string normal = NormalPath(path);
  absl::StatusOr<const LabelTable*> table = ManifestFor(fs::path(normal).parent_path().string());
  if (!table.ok()) return table.status();
  if (*table == nullptr) return nullptr;
  return (*table)->Find(normal);
}

}  // namespace posecast::dbtools
