#include "posecast/is900/simulator.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "posecast/core/sensor_model.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {
namespace {

std::string Errno() { return std::strerror(errno); }

}  // namespace

absl::StatusOr<std::unique_ptr<Pty>> Pty::Open(const std::string& link_path) {
  std::unique_ptr<Pty> pty(new Pty());
  pty->master_fd_ = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (pty->master_fd_ < 0) return absl::UnavailableError(StrCat("pty: posix_openpt: ", Errno()));
  if (grantpt(pty->master_fd_) != 0 || unlockpt(pty->master_fd_) != 0) {
    return absl::UnavailableError(StrCat("pty: grantpt/unlockpt: ", Errno()));
  }
  char name[256];
  if (ptsname_r(pty->master_fd_, name, sizeof(name)) != 0) {
    return absl::UnavailableError(StrCat("pty: ptsname: ", Errno()));
  }
  pty->slave_path_ = name;
  pty->slave_fd_ = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (pty->slave_fd_ < 0) {
    return absl::UnavailableError(StrCat("pty: open ", name, ": ", Errno()));
  }
  if (absl::Status s = ConfigureRawTty(pty->slave_fd_, 0, StrCat("pty slave ", name)); !s.ok()) {
    return s;
  }
  if (absl::Status s = ConfigureRawTty(pty->master_fd_, 0, "pty master"); !s.ok()) return s;
  if (!link_path.empty()) {
    struct stat st;
    if (lstat(link_path.c_str(), &st) == 0) {
      if (!S_ISLNK(st.st_mode)) {
        return absl::AlreadyExistsError(
            StrCat("pty: ", link_path, " exists and is not a symlink; not replacing it"));
      }
      if (unlink(link_path.c_str()) != 0) {
        return absl::UnavailableError(StrCat("pty: removing stale ", link_path, ": ", Errno()));
      }
    }
    if (symlink(name, link_path.c_str()) != 0) {
      return absl::UnavailableError(
          StrCat("pty: symlink ", link_path, " -> ", name, ": ", Errno()));
    }
    pty->link_path_ = link_path;
  }
  return pty;
}

Pty::~Pty() {
  if (!link_path_.empty()) {
    char target[256];
    const ssize_t n = readlink(link_path_.c_str(), target, sizeof(target) - 1);
    if (n > 0 && std::string(target, size_t(n)) == slave_path_) unlink(link_path_.c_str());
  }
  if (master_fd_ >= 0) close(master_fd_);
  if (slave_fd_ >= 0) close(slave_fd_);
}

std::unique_ptr<Link> Pty::TakeMasterLink(absl::Duration write_timeout) {
  if (master_fd_ < 0) return nullptr;
  const int fd = master_fd_;
  master_fd_ = -1;
  return MakeFdLink(fd, StrCat("pty master of ", slave_path_), write_timeout);
}

absl::Status RunSimulatedIs900(const SimulatorOptions& options, PoseSource source,
                               const std::atomic<bool>* stop) {
  if (!source) return absl::InvalidArgumentError("simulated IS-900: no pose source");
  if (absl::Status s = options.emulator.Validate(); !s.ok()) return s;
  absl::StatusOr<std::unique_ptr<Pty>> pty = Pty::Open(options.link_path);
  if (!pty.ok()) return pty.status();
  std::unique_ptr<Link> master = (*pty)->TakeMasterLink();
  Is900Emulator emulator(options.emulator, std::move(source));
  if (options.on_ready) options.on_ready((*pty)->device_path());
  absl::Status status = emulator.Run(master.get(), stop);
  if (options.on_finish) options.on_finish(emulator);
  return status;
}

absl::StatusOr<PoseSource> MakeMotionPoseSource(const Motion& motion, const TrackerFrame& frame,
                                                bool loop) {
  if (motion.num_frames() == 0 || !(motion.fps > 0)) {
    return absl::InvalidArgumentError(
        StrCat("motion \"", motion.name, "\": no frames or no frame rate for the simulator"));
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(motion.skeleton);
  if (!layout.ok()) {
    return absl::InvalidArgumentError(
        StrCat("motion \"", motion.name, "\": ", layout.status().message()));
  }
  // Site poses of every frame, in the tracker frame (computed once).
  const int frames = motion.num_frames();
  auto poses = std::make_shared<std::vector<std::array<Pose, kNumSensorSites>>>(size_t(frames));
  SensorModelWorkspace workspace(motion.skeleton);
  SensorFrame sensors;
  for (int f = 0; f < frames; ++f) {
    if (!PredictSites(motion.skeleton, *layout, motion.frame(f), &workspace, &sensors)) {
      return absl::InternalError(
          StrCat("motion \"", motion.name, "\": sensor model refused frame ", f));
    }
    for (int s = 0; s < kNumSensorSites; ++s) {
      Pose server{sensors.sites[size_t(s)].position_m, sensors.sites[size_t(s)].orientation};
      (*poses)[size_t(f)][size_t(s)] = ServerToTracker(server, frame);
    }
  }
  const double fps = motion.fps;
  return PoseSource([poses, fps, loop](const CycleInfo& info, StationPoses* out) {
    const int n = int(poses->size());
    double x = info.stream_time_s * fps;
    if (!loop && x > n - 1) return false;
    if (loop && n > 1) x = std::fmod(x, double(n));
    const int f0 = std::min(int(std::floor(x)), n - 1);
    const int f1 = loop ? (f0 + 1) % n : std::min(f0 + 1, n - 1);
    const double w = std::clamp(x - f0, 0.0, 1.0);
    for (int s = 0; s < kNumSensorSites; ++s) {
      const Pose& a = (*poses)[size_t(f0)][size_t(s)];
      const Pose& b = (*poses)[size_t(f1)][size_t(s)];
      StationPose& p = (*out)[size_t(DefaultStationForSite(SensorSite(s)) - 1)];
      p.present = true;
      p.position_m = (1 - w) * a.position_m + w * b.position_m;
      p.orientation = a.orientation.slerp(w, b.orientation).normalized();
    }
    return true;
  });
}

}  // namespace posecast::is900
