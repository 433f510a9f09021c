// The simulated IS-900 on a pseudo-terminal: a pty pair in raw mode on both ends (cfmakeraw;
// otherwise the line discipline rewrites 0x0D and swallows 0x11/0x13), optionally reachable
// through a symlink at a user-given path, served by an Is900Emulator. Real drivers open the
// path like a serial port (OpenSerialLink) and cannot tell the difference, except that a pty
// has no baud pacing (the emulator paces itself).
//
// Also: a PoseSource built from a Motion through core's sensor model, sites wired to stations
// 1…6 (frame_transform.h) and expressed in the tracker frame.
#ifndef POSECAST_IS900_SIMULATOR_H_
#define POSECAST_IS900_SIMULATOR_H_

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/is900/emulator.h"
#include "posecast/is900/frame_transform.h"
#include "posecast/is900/link.h"

namespace posecast::is900 {

class Pty {
 public:
  // Opens a pty pair, both ends raw. With a non-empty `link_path`, creates a symlink there to
  // the slave, replacing an existing symlink (a stale one from an earlier run); refuses to
  // replace anything that is not a symlink.
  static absl::StatusOr<std::unique_ptr<Pty>> Open(const std::string& link_path = "");
  // Closes the pty and removes the symlink if it still points to this pty's slave.
  ~Pty();
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  const std::string& slave_path() const { return slave_path_; }
  // link_path if given, else slave_path.
  const std::string& device_path() const { return link_path_.empty() ? slave_path_ : link_path_; }
  // The master end (the tracker side). Writes that nobody reads time out after
  // `write_timeout` (the emulator counts them as dropped). Once only.
  std::unique_ptr<Link> TakeMasterLink(absl::Duration write_timeout = absl::Milliseconds(20));

 private:
  Pty() = default;
  int master_fd_ = -1;
  int slave_fd_ = -1;  // held open so the master never sees a hang-up between clients
  std::string slave_path_;
  std::string link_path_;
};

struct SimulatorOptions {
  std::string link_path;  // symlink to create (empty: use the /dev/pts path)
  EmulatorOptions emulator;
  // Called once the device path exists (with the path), before serving.
  std::function<void(const std::string& device_path)> on_ready;
  // Called after serving stopped, with the emulator (for its stats).
  std::function<void(const Is900Emulator& emulator)> on_finish;
};

// Creates the pty (and symlink), serves it with an emulator driven by `source` until *stop is
// set or the source ends, then removes the symlink. Fails on bad options or pty errors.
absl::Status RunSimulatedIs900(const SimulatorOptions& options, PoseSource source,
                               const std::atomic<bool>* stop);

// A PoseSource playing `motion` through the default sensor layout of its skeleton
// (SensorLayout::DefaultFor), sites on stations 1…6, converted to the tracker frame with
// `frame`. The cycle's stream time picks the frame (linear interpolation of positions, slerp of
// orientations); the motion loops when `loop`, else the source ends after the last frame.
// Fails when the skeleton lacks the default sites' joints or the motion is empty.
absl::StatusOr<PoseSource> MakeMotionPoseSource(const Motion& motion, const TrackerFrame& frame,
                                                bool loop = true);

}  // namespace posecast::is900

#endif  // POSECAST_IS900_SIMULATOR_H_
