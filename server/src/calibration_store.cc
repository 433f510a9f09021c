#include "posecast/server/calibration_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "posecast/core/str_cat.h"
#include "posecast/server/frame_validation.h"

namespace posecast::server {
namespace {

constexpr std::string_view kSuffix = ".json";

absl::Status ErrnoError(std::string_view path, std::string_view what) {
  return absl::InternalError(StrCat(path, ": ", what, ": ", std::strerror(errno)));
}

// Writes the whole of `bytes` to a new file and syncs it.
absl::Status WriteSynced(const std::string& path, std::string_view bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoError(path, "cannot create");
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      absl::Status s = ErrnoError(path, "write failed");
      ::close(fd);
      return s;
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    absl::Status s = ErrnoError(path, "fsync failed");
    ::close(fd);
    return s;
  }
  if (::close(fd) != 0) return ErrnoError(path, "close failed");
  return absl::OkStatus();
}

absl::Status SyncDirectory(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoError(dir, "cannot open the folder");
  const int rc = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  errno = saved;
  return rc == 0 ? absl::OkStatus() : ErrnoError(dir, "fsync failed");
}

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
  if (absl::Status s = WriteSynced(probe, "probe\n"); !s.ok()) {
    return absl::FailedPreconditionError(
        StrCat("state directory ", state_dir, " is not writable: ", s.message()));
  }
  std::filesystem::remove(probe, ec);
  return CalibrationStore(dir);
}

std::string CalibrationStore::PathFor(std::string_view actor) const {
  return StrCat(directory_, "/", actor, kSuffix);
}

absl::Status CalibrationStore::Save(std::string_view actor, std::string_view text) const {
  if (!IsValidActorName(actor)) {
    return absl::InvalidArgumentError(
        StrCat("cannot save a calibration for actor '", actor, "': not a valid actor name"));
  }
  const std::string path = PathFor(actor);
  const std::string temp = StrCat(directory_, "/.", actor, kSuffix, ".tmp");
  if (absl::Status s = WriteSynced(temp, text); !s.ok()) {
    std::remove(temp.c_str());
    return s;
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    absl::Status s = ErrnoError(path, "cannot rename into place");
    std::remove(temp.c_str());
    return s;
  }
  return SyncDirectory(directory_);
}

absl::Status CalibrationStore::Remove(std::string_view actor) const {
  if (!IsValidActorName(actor)) {
    return absl::InvalidArgumentError(
        StrCat("cannot remove the calibration of actor '", actor, "': not a valid actor name"));
  }
  const std::string path = PathFor(actor);
  if (::unlink(path.c_str()) != 0) {
    if (errno == ENOENT) return absl::OkStatus();
    return ErrnoError(path, "cannot remove");
  }
  return SyncDirectory(directory_);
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
    } else {
      entry.body = ReadCalibrationFile(entry.path);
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
