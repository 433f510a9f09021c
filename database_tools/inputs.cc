#include "database_tools/inputs.h"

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

namespace {

bool EndsWithNoCase(std::string_view s, std::string_view suffix) {
  return absl::EndsWithIgnoreCase(absl::string_view(s.data(), s.size()),
                                  absl::string_view(suffix.data(), suffix.size()));
}

size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

}  // namespace

InputKind ClassifyPath(std::string_view path) {
  std::string_view name = path;
  if (EndsWithNoCase(name, ".gz")) name.remove_suffix(3);
  if (EndsWithNoCase(name, ".asf")) return InputKind::kAsf;
  if (EndsWithNoCase(name, ".amc")) return InputKind::kAmc;
  if (EndsWithNoCase(name, ".bvh")) return InputKind::kBvh;
  return InputKind::kOther;
}

std::string NormalPath(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(path, ec), ec);
  if (ec) p = fs::absolute(path, ec).lexically_normal();
  return p.string();
}

absl::StatusOr<std::string> FindAsfForAmc(const std::string& amc_path) {
  const fs::path folder =
      fs::path(amc_path).parent_path().empty() ? fs::path(".") : fs::path(amc_path).parent_path();
  const std::string stem = StemOf(amc_path);
  const std::string prefix = stem.substr(0, stem.find('_'));
  std::vector<fs::path> asfs;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_regular_file(ec) &&
        ClassifyPath(it->path().filename().string()) == InputKind::kAsf) {
      asfs.push_back(it->path());
    }
  }
  if (ec) {
    return absl::NotFoundError(
        absl::StrCat(amc_path, ": cannot list its folder ", folder.string(), ": ", ec.message()));
  }
  std::sort(asfs.begin(), asfs.end());
  for (const std::string& wanted : {stem, prefix}) {
    for (const fs::path& asf : asfs) {
      if (StemOf(asf.string()) == wanted) return asf.string();
    }
  }
  if (asfs.size() == 1) return asfs.front().string();
  if (asfs.empty()) {
    return absl::NotFoundError(absl::StrCat(amc_path, ": no skeleton for this AMC: expected ",
                                            prefix, ".asf (or any single .asf) in ",
                                            folder.string()));
  }
  std::vector<std::string> names;
  for (const fs::path& asf : asfs) names.push_back(asf.filename().string());
  return absl::NotFoundError(absl::StrCat(amc_path, ": no skeleton for this AMC: expected ", prefix,
                                          ".asf in ", folder.string(), ", found only ",
                                          absl::StrJoin(names, ", ")));
}

absl::StatusOr<const Skeleton*> SkeletonCache::Get(const std::string& asf_path) {
  const std::string key = NormalPath(asf_path);
  auto it = skeletons_.find(key);
  if (it != skeletons_.end()) return it->second.get();
  absl::StatusOr<Skeleton> skeleton = ReadAsf(asf_path);
  if (!skeleton.ok()) return skeleton.status();
  auto owned = std::make_unique<Skeleton>(*std::move(skeleton));
  const Skeleton* result = owned.get();
  skeletons_.emplace(key, std::move(owned));
  return result;
}

absl::StatusOr<Motion> LoadMotionFile(const std::string& path, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options, std::string* asf_path) {
  switch (ClassifyPath(path)) {
    case InputKind::kAmc: {
      absl::StatusOr<std::string> asf = FindAsfForAmc(path);
      if (!asf.ok()) return asf.status();
      absl::StatusOr<const Skeleton*> skeleton = skeletons->Get(*asf);
      if (!skeleton.ok()) return skeleton.status();
      if (asf_path != nullptr) *asf_path = *asf;
      return ReadAmc(path, **skeleton, options.amc_fps);
    }
    case InputKind::kBvh:
      return ReadBvh(path, options.bvh_length_to_m);
    case InputKind::kAsf:
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": is a skeleton (ASF), not a motion; give an AMC or a BVH"));
    case InputKind::kOther:
      break;
  }
  return absl::InvalidArgumentError(absl::StrCat(
      path, ": unsupported file type (expected .asf, .amc, .amc.gz, .bvh or .bvh.gz)"));
}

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

absl::StatusOr<Motion> LoadMotionSpec(const std::string& spec, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options) {
  std::error_code ec;
  if (fs::is_regular_file(spec, ec)) {
    if (ClassifyPath(spec) == InputKind::kOther) {
      return absl::InvalidArgumentError(
          absl::StrCat(spec, ": not a motion file (.amc or .bvh); for a database sequence write ",
                       spec, ":SEQUENCE"));
    }
    return LoadMotionFile(spec, skeletons, options);
  }
  const size_t colon = spec.rfind(':');
  if (colon != std::string::npos && colon > 0 && fs::is_regular_file(spec.substr(0, colon), ec)) {
    const std::string db_path = spec.substr(0, colon);
    const std::string name = spec.substr(colon + 1);
    absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(db_path);
    if (!db.ok()) return db.status();
    const std::optional<int> s = db->FindSequence(name);
    if (!s) {
      std::vector<std::string> names;
      for (const SequenceInfo& info : db->sequences()) names.push_back(info.name);
      return absl::NotFoundError(
          absl::StrCat(db_path, ": no sequence named '", name,
                       "'; close names: ", absl::StrJoin(CloseNames(name, names), ", ")));
    }
    return db->ExtractMotion(*s);
  }
  return absl::NotFoundError(
      absl::StrCat(spec, ": no such file (expected a motion file or DB:SEQUENCE)"));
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
    table.entries_[NormalPath((folder / rel).string())] = {cell(behaviour_col), cell(subject_col)};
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

std::vector<std::string> CloseNames(std::string_view name,
                                    const std::vector<std::string>& candidates, int max_count) {
  std::vector<std::pair<size_t, std::string>> scored;
  for (const std::string& c : candidates) {
    size_t d = EditDistance(name, c);
    const absl::string_view n(name.data(), name.size());
    if (!n.empty() && (absl::StrContains(c, n) || absl::StrContains(n, c))) d /= 4;
    scored.emplace_back(d, c);
  }
  std::sort(scored.begin(), scored.end());
  std::vector<std::string> out;
  for (const auto& [d, c] : scored) {
    if (static_cast<int>(out.size()) >= max_count) break;
    out.push_back(c);
  }
  return out;
}

}  // namespace posecast::dbtools
