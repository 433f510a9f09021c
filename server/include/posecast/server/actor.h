// One performer on the server: its input queue (at most `input_queue_frames` unsynthesised
// frames, oldest first; when it is full the oldest is superseded and counted as dropped, so the
// newest wins when synthesis falls behind while a short burst is synthesised whole), its
// synthesis workspace (used by one worker at a time), and its subscribers (each a PoseSink with
// its own bounded queue). No gRPC here beyond the message types.
#ifndef POSECAST_SERVER_ACTOR_H_
#define POSECAST_SERVER_ACTOR_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/synthesizer.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

// A frame waiting in an actor's input queue.
struct PendingFrame {
  SensorFrame frame;
  uint64_t sequence = 0;
  int64_t capture_ns = 0;
  int64_t received_ns = 0;
  std::array<bool, kNumSensorSites> site_missing{};
};

// A synthesised pose shared by every subscriber of the actor. `base` has everything but the
// per-subscriber fields (missed, totals, sent_ns); `globals` holds only global_transforms and is
// merged in for subscribers that asked for them.
struct SolvedFrame {
  v1::PoseFrame base;
  v1::PoseFrame globals;
  bool has_globals = false;
  int64_t solved_ns = 0;
  int64_t capture_ns = 0;
  // The transport's encoding of `base` and `globals`, made once per pose by the engine's frame
  // encoder (Engine::SetFrameEncoder) before the pose is delivered, and then shared read-only by
  // every subscriber's write (see pose_wire.h). Null when no encoder is set.
  std::shared_ptr<const void> encoded;
};

// A subscriber. Offer() must not block; it is called under the actor's subscriber lock, so an
// implementation must not call back into the actor.
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual void Offer(const std::shared_ptr<const SolvedFrame>& frame) = 0;
  // Finish with `status` once everything queued so far has been written (OK at shutdown,
  // NOT_FOUND when the actor was deleted).
  virtual void Drain(const absl::Status& status) = 0;
  virtual bool wants_globals() const = 0;
  // False for the server's own sinks (a take's recorder): not counted as subscribers
  // (ActorInfo.subscribers, posecast_actor_subscribers, DeleteActor's subscribers_ended).
  virtual bool is_subscription() const { return true; }
};

// The actor's calibrated body: the skeleton (database topology) and sensor layout synthesis
// solves with instead of the database skeleton and the default layout.
struct ActorBody {
  Skeleton skeleton;
  SensorLayout layout;
  int64_t calibrated_ns = 0;
  double rms_position_error_m = 0.0;
  double rms_orientation_error_rad = 0.0;
  // The calibration file this body came from (applied, restored or imported; ExportCalibration
  // returns it). Empty when the calibrated skeleton could not be written as a file.
  std::string file_text;
};

// Sees every frame an actor accepts, as it is accepted (Actor::AddTap). Add is called from
// ingest, under the actor's input lock: it must not block or call back into the actor.
class SensorTap {
 public:
  virtual ~SensorTap() = default;
  virtual void Add(const PendingFrame& frame) = 0;
};

// Collects the frames an actor accepts while a calibration capture listens (thread-safe).
class FrameTap final : public SensorTap {
 public:
  explicit FrameTap(size_t max_frames) : max_frames_(max_frames) {}
  struct Sample {
    SensorFrame frame;
    int64_t capture_ns = 0;
  };
  void Add(const PendingFrame& frame) override;
  std::vector<Sample> Snapshot() const;

 private:
  const size_t max_frames_;
  mutable std::mutex mu_;
  std::vector<Sample> samples_;
};

// An actor's figures at one instant (ActorInfo on the wire, the per-actor metrics).
struct ActorSnapshot {
  std::string name;
  int publishers = 0;            // open Publish streams that sent a frame for it
  int subscribers = 0;           // open Subscribe streams
  uint64_t frames_received = 0;  // accepted frames
  uint64_t frames_rejected = 0;
  uint64_t frames_dropped = 0;  // superseded in the input queue before synthesis
  uint64_t frames_synthesized = 0;
  uint64_t last_sequence = 0;
  int64_t last_frame_ns = 0;  // receive time of the last accepted frame (0: none yet)
  int64_t created_ns = 0;
  bool calibrated = false;
  std::string recording_take;  // "" when none
};

class Actor {
 public:
  static constexpr int kMaxInputQueueFrames = 64;
  // 100 ms at 40 Hz: what a publisher sends back to back after the host froze this virtual
  // machine for 100 ms (measured, docs/service.md "Publish").
  static constexpr int kDefaultInputQueueFrames = 4;
  // `input_queue_frames` in [1, kMaxInputQueueFrames]; the queue is allocated here, once.
  Actor(std::string name, int64_t created_ns, int input_queue_frames = kDefaultInputQueueFrames);

  const std::string& name() const { return name_; }
  int64_t created_ns() const { return created_ns_; }

  struct IngestOutcome {
    v1::RejectReason reason = v1::REJECT_REASON_UNSPECIFIED;
    std::string message;
    bool schedule = false;    // the caller must hand the actor to the worker pool
    bool superseded = false;  // the queue was full: its oldest frame was dropped (counted)
  };
  // Sequence checks (per stream epoch: a new stream_id restarts the sequence), then the frame
  // joins the input queue (superseding the oldest waiting frame when the queue is full).
  IngestOutcome Ingest(PendingFrame frame, uint64_t stream_id);
  // Worker side: takes the oldest waiting frame (false, and unscheduled, when there is none).
  bool TakePending(PendingFrame* out);
  int input_queue_frames() const { return static_cast<int>(queue_.size()); }
  int frames_waiting() const;
  // Worker side, after a frame: true when another frame arrived meanwhile (stay scheduled).
  bool FinishWork();
  // Rejected frames are counted here too (ActorInfo.frames_rejected).
  void CountReject() { frames_rejected_.fetch_add(1, std::memory_order_relaxed); }

  void AddSubscriber(PoseSink* sink);
  void RemoveSubscriber(PoseSink* sink);
  int num_subscribers() const;
  bool any_wants_globals() const { return wants_globals_.load(std::memory_order_relaxed) > 0; }
  void Deliver(const std::shared_ptr<const SolvedFrame>& frame);
  // Drains every subscriber (with OK: the server is shutting down).
  void DrainSubscribers() { DrainSubscribersWith(absl::OkStatus(), false); }
  // The actor was deleted: drains every subscriber with `status`, and any subscriber added from
  // now on at once; returns how many there were.
  int Close(const absl::Status& status) { return DrainSubscribersWith(status, true); }

  void AddPublisher(int n) { publishers_.fetch_add(n, std::memory_order_relaxed); }
  // Publish streams that sent a frame for this actor and are still open.
  int publishers() const { return publishers_.load(std::memory_order_relaxed); }
  void CountSolved() { frames_synthesized_.fetch_add(1, std::memory_order_relaxed); }
  uint64_t frames_dropped() const { return frames_dropped_.load(std::memory_order_relaxed); }

  ActorSnapshot Snapshot() const;
  // ToProto(Snapshot(), nullptr, info) (posecast/server/wire_convert.h).
  void FillInfo(v1::ActorInfo* info) const;

  // The take being recorded of this actor (ActorInfo.recording_take). A take holds one
  // skeleton, so while it records the body cannot change: BeginRecording marks the actor and
  // returns its body in one step (what the take's BVH is on), ChangeBody refuses, and
  // EndRecording (which only clears `take`) lets it change again.
  std::shared_ptr<const ActorBody> BeginRecording(const std::string& take);
  void EndRecording(const std::string& take);
  std::string recording_take() const;  // "" when none

  // The calibrated body (null: the database skeleton and the default layout). body_version()
  // changes with every change, so the worker knows to rebuild the synthesiser. SetBody is for
  // an actor nobody records yet (restoring the state at start-up); every other change goes
  // through ChangeBody: FAILED_PRECONDITION while a take records ("actor 'ann' is being
  // recorded (take 'walk-1'); stop the take before changing its calibration"), else `commit`
  // (may be empty: e.g. removing the state file) runs, and only when it succeeds the body
  // changes — all under the body lock, so no take starts in between.
  void SetBody(std::shared_ptr<const ActorBody> body);
  absl::Status ChangeBody(std::shared_ptr<const ActorBody> body,
                          const std::function<absl::Status()>& commit = {});
  std::shared_ptr<const ActorBody> body() const;
  uint64_t body_version() const { return body_version_.load(std::memory_order_acquire); }

  // Frame taps (calibration captures, takes): every accepted frame is shown to each tap. After
  // RemoveTap returns the tap is not called again.
  void AddTap(std::shared_ptr<SensorTap> tap);
  void RemoveTap(const SensorTap* tap);

  // The synthesis workspace: touched only by the worker holding the actor (between
  // TakePending and FinishWork).
  struct Workspace {
    std::unique_ptr<synth::Synthesizer> synthesizer;
    std::shared_ptr<const ActorBody> body;  // what the synthesiser was built for
    uint64_t body_version = 0;
    bool creation_failed = false;
    std::vector<double> pose;
    GlobalPose global;
  };
  Workspace& workspace() { return workspace_; }

 private:
  const std::string name_;
  const int64_t created_ns_;

  mutable std::mutex slot_mu_;
  std::vector<PendingFrame> queue_;  // ring of capacity input_queue_frames
  size_t queue_head_ = 0;            // oldest waiting frame
  size_t queue_count_ = 0;
  bool scheduled_ = false;
  bool busy_ = false;
  uint64_t last_stream_id_ = 0;
  uint64_t last_sequence_ = 0;
  bool has_sequence_ = false;

  int DrainSubscribersWith(const absl::Status& status, bool close);

  mutable std::mutex subscribers_mu_;
  std::vector<PoseSink*> subscribers_;
  int subscriptions_ = 0;  // subscribers_ that are subscriptions (PoseSink::is_subscription)
  absl::Status closed_;    // not OK once Close()d
  std::atomic<int> wants_globals_{0};

  std::atomic<int> publishers_{0};
  std::atomic<uint64_t> frames_received_{0};
  std::atomic<uint64_t> frames_rejected_{0};
  std::atomic<uint64_t> frames_dropped_{0};
  std::atomic<uint64_t> frames_synthesized_{0};
  std::atomic<uint64_t> last_sequence_seen_{0};
  std::atomic<int64_t> last_frame_ns_{0};

  mutable std::mutex body_mu_;
  std::shared_ptr<const ActorBody> body_;
  std::string recording_take_;  // under body_mu_
  std::atomic<uint64_t> body_version_{0};

  mutable std::mutex taps_mu_;
  std::vector<std::shared_ptr<SensorTap>> taps_;
  std::atomic<int> num_taps_{0};

  Workspace workspace_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_ACTOR_H_
