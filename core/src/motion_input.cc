#include "posecast/core/motion_input.h"

#include <algorithm>
#include <filesystem>
#include <optional>
#include <system_error>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"

namespace posecast {
namespace fs = std::filesystem;

namespace {

constexpr char kBuiltinPrefix[] = "builtin:";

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

absl::StatusOr<Motion> BuiltinMotion(const std::string& label, double fps) {
  ProceduralOptions procedural;
  procedural.fps = fps;
  std::optional<Motion> motion = GenerateDefaultMotion(label, procedural);
  if (!motion) {
    return absl::NotFoundError(absl::StrCat(kBuiltinPrefix, label,
                                            ": no such procedural motion (expected ",
                                            absl::StrJoin(DefaultBehaviourLabels(), ", "), ")"));
  }
  motion->name = absl::StrCat(kBuiltinPrefix, label);
  return *std::move(motion);
}

absl::StatusOr<Motion> LoadMotionSpec(const std::string& spec, SkeletonCache* skeletons,
                                      const MotionLoadOptions& options) {
  if (spec.starts_with(kBuiltinPrefix)) {
    return BuiltinMotion(spec.substr(std::string_view(kBuiltinPrefix).size()), options.amc_fps);
  }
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
  return absl::NotFoundError(absl::StrCat(
      spec, ": no such file (expected a .amc/.bvh file, DB:SEQUENCE or builtin:LABEL)"));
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

}  // namespace posecast
