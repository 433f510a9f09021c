// Takes (posecast-server --takes-dir DIR, docs/service.md "Takes"): the server records an
// actor's synthesised poses as they are made, every pose from StartTake to StopTake whatever
// the actor's subscribers keep up with. A take is a folder DIR/TAKE/:
//
//   motion.bvh        the poses on the actor's skeleton as it was at the start (calibrated or
//                     not), written a frame at a time; its "Frames:" and "Frame Time:" (the mean
//                     capture interval) are patched in place when the take ends
//   frames.csv        one line per pose: sequence, capture_unix_ns, solved_unix_ns,
//                     sites_missing, prior_only — the exact timing the uniform BVH cannot hold
//   take.json         what TakeInfo says (format "posecast-take", version 1)
//   calibration.json  the actor's calibration file, when it was calibrated
//   sensors.pcrec     every sensor frame the actor accepted while recording, as received (the
//                     agent's frame recording format, docs/agent.md), so that the take can be
//                     solved again: `posecast-agent replay --file sensors.pcrec` publishes it
//
// The recorder is one more PoseSink of the actor (not counted as a subscriber) and one of its
// SensorTaps: Offer() and the tap only queue (they run under the actor's locks, on a synthesis
// worker and in ingest); a thread per take writes. A queue that outgrows `max_backlog` poses or
// frames (the disk fell behind) drops the newest and counts them. The files are flushed after every
// batch, so a crash loses at most the last batch; a take found "recording" when the store opens is
// repaired (frames counted, header patched) and reported INTERRUPTED. No gRPC here.
#ifndef POSECAST_SERVER_TAKES_H_
#define POSECAST_SERVER_TAKES_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/skeleton.h"
#include "posecast/server/actor.h"
#include "posecast/server/metrics.h"

namespace posecast::server {

enum class TakeState { kRecording, kComplete, kInterrupted };
std::string_view TakeStateName(TakeState state);  // "recording", "complete", "interrupted"

struct TakeFileInfo {
  std::string name;
  uint64_t bytes = 0;
};

struct TakeInfo {
  std::string take;
  std::string actor;
  TakeState state = TakeState::kRecording;
  int64_t started_unix_ns = 0;
  int64_t stopped_unix_ns = 0;
  uint64_t frames = 0;           // poses written
  uint64_t filled_frames = 0;    // interpolated into motion.bvh where poses were missing
  uint64_t timeline_breaks = 0;  // gaps too long to fill (UniformTimeline)
  uint64_t dropped = 0;
  double frame_time_s = 0.0;
  std::string end_reason;
  bool calibrated = false;
  uint64_t sensor_frames = 0;  // in sensors.pcrec
  uint64_t sensor_frames_dropped = 0;
  std::vector<TakeFileInfo> files;  // filled by List/Get/Stop from the folder
};

struct TakeStoreOptions {
  // Poses (and, separately, sensor frames) queued for the writer before new ones are dropped.
  size_t max_backlog = 4096;
  // posecast_take_poses_{written,dropped}_total, posecast_take_write_errors_total,
  // posecast_takes_recording; may be null.
  ServiceMetrics* metrics = nullptr;
};

class TakeRecorder;

class TakeStore {
 public:
  // Creates DIR when missing; fails naming the path when it cannot, or when it is not writable.
  // Repairs takes a crash left "recording".
  static absl::StatusOr<std::unique_ptr<TakeStore>> Open(const std::string& dir,
                                                         TakeStoreOptions options = {});
  ~TakeStore();  // ends every running take ("server shutdown")

  const std::string& directory() const { return dir_; }

  // Starts recording `actor` on its calibrated skeleton (and keeps its calibration file), or on
  // `uncalibrated` (the database's) when it has none; its body cannot change until the take
  // ends (Actor::ChangeBody). `name` empty: ACTOR_YYYYMMDDTHHMMSSZ.
  absl::StatusOr<TakeInfo> Start(const std::shared_ptr<Actor>& actor, const Skeleton& uncalibrated,
                                 const std::string& name);
  // Waits until every pose queued so far is written, then ends the take. Idempotent: an ended
  // take returns its info.
  absl::StatusOr<TakeInfo> Stop(const std::string& take);
  absl::StatusOr<TakeInfo> Get(const std::string& take) const;
  // Newest first; `actor` empty: all.
  std::vector<TakeInfo> List(const std::string& actor) const;
  // Removes an ended take's folder; returns what it was (FAILED_PRECONDITION while recording).
  absl::StatusOr<TakeInfo> Delete(const std::string& take);
  // The path of one of an ended take's files (FAILED_PRECONDITION while recording).
  absl::StatusOr<std::string> FilePath(const std::string& take, const std::string& file) const;
  // Ends every running take with `reason` (shutdown).
  void StopAll(const std::string& reason);

 private:
  TakeStore(std::string dir, TakeStoreOptions options);
  absl::StatusOr<TakeInfo> ReadInfo(const std::string& take) const;

  const std::string dir_;
  const TakeStoreOptions options_;
  mutable std::mutex mu_;
  std::map<std::string, std::unique_ptr<TakeRecorder>> running_;  // by take id
};

// Valid take ids: 1-64 characters from [A-Za-z0-9_.-], not starting with '.'.
bool IsValidTakeName(std::string_view name);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_TAKES_H_
