#include "posecast/server/calibration_store.h"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/frame_validation.h"

namespace posecast::server {
namespace {

constexpr std::string_view kSuffix = ".json";

}  // namespace

absl::StatusOr<CalibrationStore> CalibrationStore::Open(const std::string& state_dir) {
  if (state_dir.empty()) return absl::InvalidArgumentError("--state-dir: empty path");
  const std::string dir = (std::filesystem::path(state_dir) / "calibrations").string();
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return absl::FailedPreconditionError(
        StrCat("state directory ", state_dir, ": cannot create ", dir, ": ", ec.message()));
  }
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::FailedPreconditionError(
        StrCat("state directory ", state_dir, ": ", dir, " is not a folder"));
  }
  const std::string probe = (std::filesystem::path(dir) / ".write-probe").string();
  if (absl::Status s = WriteFileBytes(probe, "probe\n", WriteDurability::kSynced); !s.ok()) {
    return absl::FailedPreconditionError(
        StrCat("state directory ", state_dir, " is not writable: ", s.message()));
  }
  std::filesystem::remove(probe, ec);
  return CalibrationStore(dir);
}

std::string CalibrationStore::PathFor(std::string_view actor) const {
  return StrCat(directory_, "/", actor, kSuffix);
}

absl::StatusOr<std::string> CalibrationStore::CheckedPath(std::string_view actor) const {
  if (!IsValidActorName(actor)) {
    return absl::InvalidArgumentError(
        StrCat("no calibration file for actor '", actor, "': not a valid actor name"));
  }
  return PathFor(actor);
}

absl::Status CalibrationStore::Save(std::string_view actor, std::string_view text) const {
  absl::StatusOr<std::string> path = CheckedPath(actor);
  if (!path.ok()) return path.status();
  return WriteFileBytes(*path, text, WriteDurability::kSynced);
}

absl::Status CalibrationStore::Remove(std::string_view actor) const {
  absl::StatusOr<std::string> path = CheckedPath(actor);
  if (!path.ok()) return path.status();
  return RemoveFileSynced(*path);
}

std::vector<CalibrationStore::Entry> CalibrationStore::Load() const {
  std::vector<Entry> entries;
  std::error_code ec;
  for (const auto& file : std::filesystem::directory_iterator(directory_, ec)) {
    const std::string name = file.path().filename().string();
    if (name.size() <= kSuffix.size() || !name.ends_with(kSuffix)) continue;
    Entry entry;
    entry.actor = name.substr(0, name.size() - kSuffix.size());
    entry.path = file.path().string();
    if (!IsValidActorName(entry.actor)) {
      entry.body = absl::InvalidArgumentError(
          StrCat(entry.path, ": '", entry.actor, "' is not a valid actor name (1-",
                 kMaxActorNameLength, " characters from [A-Za-z0-9_.-])"));
    } else if (absl::StatusOr<std::string> text = ReadFileBytes(entry.path); !text.ok()) {
      entry.body = text.status();
    } else {
      entry.text = *std::move(text);
      entry.body = synth::ParseCalibrationFile(entry.text, entry.path);
    }
    entries.push_back(std::move(entry));
  }
  if (ec) {
    Entry entry;
    entry.path = directory_;
    entry.body = absl::InternalError(StrCat(directory_, ": cannot list: ", ec.message()));
    entries.push_back(std::move(entry));
  }
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.path < b.path; });
  return entries;
}

}  // namespace posecast::server
