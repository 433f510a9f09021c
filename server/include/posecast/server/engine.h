// The service's core, independent of gRPC: the loaded database and shared synthesis model, the
// actor registry, ingest (validate → the actor's input queue) and the synthesis worker pool that
// turns each actor's queued frames, oldest first, into PoseFrames and fans them out to the
// actor's subscribers.
#ifndef POSECAST_SERVER_ENGINE_H_
#define POSECAST_SERVER_ENGINE_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/sensor_model.h"
#include "posecast/server/actor.h"
#include "posecast/server/calibration_store.h"
#include "posecast/server/metrics.h"
#include "posecast/synth/skeleton_model.h"
#include "posecast/synth/synthesizer.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

// Wall-clock nanoseconds since the Unix epoch (the wire timestamps' clock).
int64_t NowNs();

struct EngineOptions {
  bool auto_create_actors = true;
  int max_actors = 1024;
  int workers = 1;
  // Unsynthesised frames an actor may hold (Actor); beyond that the oldest is superseded.
  int input_queue_frames = Actor::kDefaultInputQueueFrames;
  // The calibration prior (posecast-db skeleton-model). Empty: learnt from the database's
  // skeletons when it has two or more ASF skeletons; otherwise calibration is unavailable.
  std::string skeleton_model_path;
  // Learn from the database's mirror images too (synth::WindowOptions::mirror).
  bool mirror_database = false;
  // The state directory (CalibrationStore); empty: calibrations live in memory only.
  std::string state_dir;
  // Tests only: called by DeleteActor once the actor's state file is removed and before the
  // actor leaves the registry, the window a Publish stream can open in.
  std::function<void(const std::string& actor)> after_state_file_removed_for_testing;
};

// The warning a calibration result carries when ApplyCalibration / ImportCalibration could not
// keep it in the state directory (`saved` is their status).
std::string StateNotSavedWarning(const absl::Status& saved);

class Engine {
 public:
  Engine(EngineOptions options, ServiceMetrics* metrics);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  // Encodes a solved pose for the transport once, on the worker, before fan-out (the result is
  // SolvedFrame::encoded). Set it before Load() starts the workers.
  using FrameEncoder = std::function<std::shared_ptr<const void>(const SolvedFrame&)>;
  void SetFrameEncoder(FrameEncoder encoder) { encoder_ = std::move(encoder); }
  // Sees every solved pose once it is encoded, before the actor's subscribers get it, on the
  // worker (must not block): the cluster publishes it to NATS (cluster.h). With an observer
  // every pose carries its global transforms (the cluster's subscribers may want them). Set it
  // before Load() starts the workers.
  using PoseObserver = std::function<void(const Actor& actor, const SolvedFrame& frame)>;
  void SetPoseObserver(PoseObserver observer) { pose_observer_ = std::move(observer); }
  // Told of every change of an actor's calibration file: the new text (applied or imported),
  // or null (reset, or the actor deleted). The cluster keeps it in NATS so that the actor's
  // next owner synthesises on it. Called on the calibration thread. Set before serving.
  using CalibrationObserver =
      std::function<void(const std::string& actor, const std::string* calibration_text)>;
  void SetCalibrationObserver(CalibrationObserver observer) {
    calibration_observer_ = std::move(observer);
  }
  // Makes the calibration file `text` (kept by the cluster for the actor) its body, as a
  // restart restores one from the state directory; nothing is saved. INVALID_ARGUMENT naming
  // the field for a file that cannot be read, FAILED_PRECONDITION for another skeleton's.
  absl::Status RestoreCalibration(Actor& actor, std::string_view text, std::string_view name);

  // Opens the state directory when one is configured, opens (memory-maps) `db_path` or builds
  // the embedded default database when empty, builds the shared synthesis model, gives every
  // actor with a calibration in the state directory its calibrated body back, then starts the
  // workers. Call once.
  absl::Status Load(const std::string& db_path);
  bool ready() const { return ready_.load(std::memory_order_acquire); }

  // Valid once ready().
  const MotionDatabase& database() const { return *db_; }
  const Skeleton& skeleton() const { return db_->skeleton(); }
  const SensorLayout& layout() const { return *layout_; }
  int workers() const { return static_cast<int>(threads_.size()); }
  // The calibration prior, or null with the reason in skeleton_model_error().
  const synth::SkeletonModel* skeleton_model() const {
    return skeleton_model_ ? &*skeleton_model_ : nullptr;
  }
  const std::string& skeleton_model_error() const { return skeleton_model_error_; }

  // Makes the result the actor's body (from its next frame) and keeps it in the state directory
  // when there is one; the value is the save's status (counted in
  // posecast_calibration_state_errors_total and logged when it fails; the body is set anyway).
  // While a take records the actor nothing changes: FAILED_PRECONDITION (Actor::ChangeBody), as
  // for ImportCalibration and ResetCalibration.
  absl::StatusOr<absl::Status> ApplyCalibration(Actor& actor,
                                                const synth::CalibrationResult& result);
  // Makes a calibration file (posecast-db calibrate --json, or ExportCalibration's) the actor's
  // body, stamped with the actor and now, and keeps it in the state directory like
  // ApplyCalibration. INVALID_ARGUMENT naming the field for a file that cannot be read,
  // FAILED_PRECONDITION for a skeleton other than the database's; nothing changes then.
  struct Imported {
    bool was_calibrated = false;
    std::shared_ptr<const ActorBody> body;  // the actor's new body
    absl::Status saved;                     // as ApplyCalibration's status
    std::vector<std::string> warnings;      // e.g. a calibration session it ended (sessions')
  };
  absl::StatusOr<Imported> ImportCalibration(Actor& actor, std::string_view text);
  // Forgets the actor's calibration (body back to the database skeleton and default layout) and
  // removes its file from the state directory; returns whether it had one. When the file cannot
  // be removed nothing changes (the error says why).
  absl::StatusOr<bool> ResetCalibration(Actor& actor);
  // ImportCalibration and ResetCalibration of an actor deleted since it was looked up are
  // NOT_FOUND "actor 'bob' was deleted".

  // Removes the actor from the registry (its name is free, --max-actors no longer counts it),
  // removes its calibration file from the state directory, and ends its subscribers' streams
  // with NOT_FOUND "actor 'NAME' was deleted" after what is queued for them (a Subscribe that
  // races the deletion is ended the same way). NOT_FOUND for an unknown actor;
  // FAILED_PRECONDITION while a Publish stream for it is open; when the file cannot be removed
  // nothing changes. Call on the calibration thread (it touches the state directory, and
  // serialises with imports and resets).
  struct Deleted {
    bool was_calibrated = false;
    std::string calibration_json;  // the actor's calibration file (empty: it had none)
    int subscribers_ended = 0;
    int calibration_sessions_cancelled = 0;  // filled by CalibrationSessions
  };
  absl::StatusOr<Deleted> DeleteActor(const std::string& name);
  // OK while `actor` is the registry's actor of its name; NOT_FOUND "actor 'NAME' was deleted"
  // after DeleteActor (also when a new actor took the name since).
  absl::Status CheckRegistered(const Actor& actor) const;

  std::shared_ptr<Actor> FindActor(const std::string& name) const;
  // The existing actor, or a new one (regardless of auto-create). Fails with
  // INVALID_ARGUMENT / RESOURCE_EXHAUSTED on a bad name / too many actors.
  absl::StatusOr<std::shared_ptr<Actor>> GetOrCreateActor(const std::string& name,
                                                          bool* created = nullptr);
  std::vector<std::shared_ptr<Actor>> Actors() const;  // sorted by name
  bool auto_create_actors() const { return options_.auto_create_actors; }

  uint64_t NewStreamId() { return next_stream_id_.fetch_add(1) + 1; }

  struct IngestResult {
    v1::RejectReason reason = v1::REJECT_REASON_UNSPECIFIED;
    std::string message;
    std::shared_ptr<Actor> actor;  // set when the actor exists (accepted or sequence-rejected)
  };
  // Validates the frame, finds/creates the actor, applies its sequence checks, stores the frame
  // in its input queue and schedules synthesis. Counts accepts and rejects. Never blocks on
  // synthesis.
  IngestResult Ingest(const v1::SensorFrame& frame, uint64_t stream_id, int64_t received_ns);

  // Stops accepting frames (Ingest rejects with NOT_READY from now on).
  void StopIngest() { accepting_.store(false, std::memory_order_release); }
  // Waits until no actor has a pending or running frame, or the deadline passes.
  bool WaitIdle(std::chrono::steady_clock::time_point deadline);
  void DrainSubscribers();
  // Joins the workers (pending frames are abandoned).
  void Stop();

 private:
  void WorkerLoop();
  // Load(): the actors' calibrated bodies from the state directory.
  void RestoreCalibrations();
  // A calibration file's text into the state directory (a no-op without one); counts and logs
  // a failure, including a file that could not be made (`text` not OK).
  absl::Status SaveCalibration(const std::string& actor, const absl::StatusOr<std::string>& text);
  // OK when `skeleton` can drive the synthesiser (the database's topology); else
  // FAILED_PRECONDITION "NAME: its skeleton does not match the database's: …".
  absl::Status CheckFits(const Skeleton& skeleton, std::string_view name) const;

  void Schedule(std::shared_ptr<Actor> actor);
  // Synthesises the actor's pending frame; false when there was none.
  bool Process(Actor& actor);

  const EngineOptions options_;
  ServiceMetrics* const metrics_;
  FrameEncoder encoder_;
  PoseObserver pose_observer_;
  CalibrationObserver calibration_observer_;
  std::optional<MotionDatabase> db_;
  std::optional<SensorLayout> layout_;
  std::optional<synth::SkeletonModel> skeleton_model_;
  std::string skeleton_model_error_;
  std::optional<CalibrationStore> store_;
  std::shared_ptr<const synth::SynthesisModel> model_;
  std::atomic<bool> ready_{false};
  std::atomic<bool> accepting_{true};
  std::atomic<uint64_t> next_stream_id_{0};

  mutable std::mutex actors_mu_;
  std::map<std::string, std::shared_ptr<Actor>, std::less<>> actors_;

  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::condition_variable idle_cv_;
  std::deque<std::shared_ptr<Actor>> queue_;
  int busy_workers_ = 0;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_ENGINE_H_
