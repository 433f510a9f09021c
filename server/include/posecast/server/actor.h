// One performer on the server: its input slot (only the newest unsynthesised frame is kept; a
// superseded frame is counted as dropped), its synthesis workspace (used by one worker at a
// time), and its subscribers (each a PoseSink with its own bounded queue). No gRPC here beyond
// the message types.
#ifndef POSECAST_SERVER_ACTOR_H_
#define POSECAST_SERVER_ACTOR_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "posecast/core/forward_kinematics.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/synthesizer.h"
#include "posecast/v1/posecast.pb.h"

namespace posecast::server {

// A frame waiting in an actor's input slot.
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
};

// A subscriber. Offer() must not block; it is called under the actor's subscriber lock, so an
// implementation must not call back into the actor.
class PoseSink {
 public:
  virtual ~PoseSink() = default;
  virtual void Offer(const std::shared_ptr<const SolvedFrame>& frame) = 0;
  // Finish once everything queued so far has been written.
  virtual void Drain() = 0;
  virtual bool wants_globals() const = 0;
};

class Actor {
 public:
  Actor(std::string name, int64_t created_ns);

  const std::string& name() const { return name_; }
  int64_t created_ns() const { return created_ns_; }

  struct IngestOutcome {
    v1::RejectReason reason = v1::REJECT_REASON_UNSPECIFIED;
    std::string message;
    bool schedule = false;    // the caller must hand the actor to the worker pool
    bool superseded = false;  // an unsynthesised frame was replaced (counted as dropped)
  };
  // Sequence checks (per stream epoch: a new stream_id restarts the sequence), then the frame
  // replaces any pending one.
  IngestOutcome Ingest(PendingFrame frame, uint64_t stream_id);
  // Worker side: takes the pending frame (false, and unscheduled, when there is none).
  bool TakePending(PendingFrame* out);
  // Worker side, after a frame: true when another frame arrived meanwhile (stay scheduled).
  bool FinishWork();
  // Rejected frames are counted here too (ActorInfo.frames_rejected).
  void CountReject() { frames_rejected_.fetch_add(1, std::memory_order_relaxed); }

  void AddSubscriber(PoseSink* sink);
  void RemoveSubscriber(PoseSink* sink);
  int num_subscribers() const;
  bool any_wants_globals() const { return wants_globals_.load(std::memory_order_relaxed) > 0; }
  void Deliver(const std::shared_ptr<const SolvedFrame>& frame);
  void DrainSubscribers();

  void AddPublisher(int n) { publishers_.fetch_add(n, std::memory_order_relaxed); }
  void CountSolved() { frames_synthesized_.fetch_add(1, std::memory_order_relaxed); }
  uint64_t frames_dropped() const { return frames_dropped_.load(std::memory_order_relaxed); }

  void FillInfo(v1::ActorInfo* info) const;

  // The synthesis workspace: touched only by the worker holding the actor (between
  // TakePending and FinishWork).
  struct Workspace {
    std::unique_ptr<synth::Synthesizer> synthesizer;
    bool creation_failed = false;
    std::vector<double> pose;
    GlobalPose global;
  };
  Workspace& workspace() { return workspace_; }

 private:
  const std::string name_;
  const int64_t created_ns_;

  mutable std::mutex slot_mu_;
  std::optional<PendingFrame> pending_;
  bool scheduled_ = false;
  bool busy_ = false;
  uint64_t last_stream_id_ = 0;
  uint64_t last_sequence_ = 0;
  bool has_sequence_ = false;

  mutable std::mutex subscribers_mu_;
  std::vector<PoseSink*> subscribers_;
  std::atomic<int> wants_globals_{0};

  std::atomic<int> publishers_{0};
  std::atomic<uint64_t> frames_received_{0};
  std::atomic<uint64_t> frames_rejected_{0};
  std::atomic<uint64_t> frames_dropped_{0};
  std::atomic<uint64_t> frames_synthesized_{0};
  std::atomic<uint64_t> last_sequence_seen_{0};
  std::atomic<int64_t> last_frame_ns_{0};

  Workspace workspace_;
};

}  // namespace posecast::server

#endif  // POSECAST_SERVER_ACTOR_H_
