// Calibration sessions of the service (docs/calibration.md, "Service"): one open session per
// actor; a capture listens to the actor's accepted frames (a FrameTap), waits for a hold
// (DetectHolds over the frames received since the call) and stores its robust average as that
// pose's observation; finishing solves (Calibrate) and may make the result the actor's body.
// Captures and solves run on the sessions' own thread; callers get the outcome through a
// callback, so gRPC reactions never block. No gRPC here.
#ifndef POSECAST_SERVER_CALIBRATION_SESSIONS_H_
#define POSECAST_SERVER_CALIBRATION_SESSIONS_H_

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/server/actor.h"
#include "posecast/server/engine.h"
#include "posecast/synth/calibration.h"

namespace posecast::server {

struct CaptureOutcome {
  int pose_index = 0;
  int round = 0;
  int frames_used = 0;
  int poses_captured = 0;   // poses with at least one hold
  int poses_remaining = 0;  // poses with none
  int holds_captured = 0;   // over every round
  double hold_s = 0.0;
};

struct FinishOutcome {
  synth::CalibrationResult result;
  bool applied = false;
};

class CalibrationSessions {
 public:
  static constexpr int kDefaultTimeoutMs = 10000;
  static constexpr int kMaxTimeoutMs = 120000;
  // Frames a capture keeps at most (a minute at 120 Hz).
  static constexpr size_t kMaxCaptureFrames = 7200;
  // Times through the eight poses a session may hold (CapturePoseRequest.round 0 … kMaxRounds−1).
  static constexpr int kMaxRounds = 8;

  explicit CalibrationSessions(Engine* engine);
  ~CalibrationSessions();  // Shutdown()

  struct Started {
    std::string session_id;
    std::vector<synth::CalibrationPose> poses;  // posed on the actor's current skeleton
  };
  // FAILED_PRECONDITION when the server has no skeleton model.
  absl::StatusOr<Started> Start(const std::shared_ptr<Actor>& actor);
  // The actor of an open session; NOT_FOUND otherwise.
  absl::StatusOr<std::string> ActorOf(const std::string& session_id) const;

  using CaptureDone = std::function<void(absl::StatusOr<CaptureOutcome>)>;
  // `done` runs exactly once, on the sessions' thread (or inline for an immediate error). A hold
  // of pose `pose_index` in `round` replaces an earlier one of the same pose and round; holds of
  // other rounds are kept, and all of them are solved together.
  void Capture(const std::string& session_id, int pose_index, int round, int min_frames,
               int timeout_ms, CaptureDone done);
  using FinishDone = std::function<void(absl::StatusOr<FinishOutcome>)>;
  void Finish(const std::string& session_id, bool apply, FinishDone done);
  absl::Status Cancel(const std::string& session_id);
  // Engine::ResetCalibration on the sessions' thread (it touches the state directory); `done`
  // gets whether the actor was calibrated.
  using ResetDone = std::function<void(absl::StatusOr<bool>)>;
  void Reset(std::shared_ptr<Actor> actor, ResetDone done);
  // Engine::ImportCalibration on the sessions' thread, likewise. The import replaces an open
  // session of the actor, as a new session does: an idle one ends (a warning says so; its
  // captures are lost), one with a capture or solve running refuses the import.
  using ImportDone = std::function<void(absl::StatusOr<Engine::Imported>)>;
  void Import(std::shared_ptr<Actor> actor, std::string text, ImportDone done);
  // Engine::DeleteActor on the sessions' thread; the actor's sessions end with it (a capture
  // running for one fails saying the actor was deleted).
  using DeleteDone = std::function<void(absl::StatusOr<Engine::Deleted>)>;
  void Delete(std::string actor, DeleteDone done);

  // Fails every pending capture, finish and reset with UNAVAILABLE and stops the thread.
  void Shutdown();

 private:
  struct Session {
    std::string id;
    std::weak_ptr<Actor> actor;
    std::string actor_name;
    std::map<std::pair<int, int>, synth::PoseObservation> observations;  // by (round, pose index)
    int PosesCaptured() const;
    bool busy = false;  // a capture or finish is running
  };
  struct CaptureJob {
    std::string session_id;
    int pose_index = 0;
    int round = 0;
    int min_frames = 0;
    std::chrono::steady_clock::time_point deadline;
    std::shared_ptr<FrameTap> tap;
    std::weak_ptr<Actor> actor;
    CaptureDone done;
    std::string ended_because;  // why its session ended early (empty: it was cancelled)
  };
  struct FinishJob {
    std::string session_id;
    bool apply = false;
    FinishDone done;
  };
  // A job that touches the state directory (reset, import): `run` does it and reports;
  // `done` gets UNAVAILABLE instead when the server shuts down first.
  struct StateJob {
    std::function<void()> run;
    std::function<void(absl::Status)> done;
  };
  void PostStateJob(StateJob job);

  // Under mu_: the session, or NOT_FOUND naming it.
  absl::StatusOr<Session*> FindLocked(const std::string& session_id);
  absl::StatusOr<const Session*> FindLocked(const std::string& session_id) const;
  // Under mu_: the session marked busy for a capture or solve, or why it cannot be (shutting
  // down, unknown, already busy).
  absl::StatusOr<Session*> ClaimLocked(const std::string& session_id);
  // Under mu_: the open session of `actor`, or null.
  Session* SessionOfLocked(const std::string& actor);
  // Under mu_: ends the session; a capture running for it fails at its next poll, saying
  // `because` ("… was cancelled" when empty).
  void EndSessionLocked(std::string session_id, const std::string& because);

  void Loop();
  // Checks one capture: true when it is finished (done called).
  bool Poll(CaptureJob& job, bool shutting_down);
  void RunFinish(FinishJob& job);
  void EndCapture(CaptureJob& job, absl::StatusOr<CaptureOutcome> outcome);

  Engine* const engine_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, Session> sessions_;
  std::deque<CaptureJob> captures_;
  std::deque<FinishJob> finishes_;
  std::deque<StateJob> state_jobs_;
  uint64_t next_id_ = 0;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_CALIBRATION_SESSIONS_H_
