// The posecast client SDK for renderers and game clients: connect to a posecast-server, list
// actors, fetch an actor's skeleton, and subscribe to its pose stream with a callback or a pull
// queue. Subscriptions reconnect by themselves (exponential backoff with jitter, see backoff.h)
// and resume streaming the same actor after a server restart.
//
// Units and frames follow the wire protocol (proto/posecast/v1/posecast.proto): metres,
// radians, world frame Y up; timestamps are nanoseconds since the Unix epoch (CLOCK_REALTIME),
// so a pose's latency (client receive time − capture time) is meaningful when the agent's and
// the client's clocks agree (always on one machine).
//
// Threading: Client methods may be called from any thread. Pose callbacks run on the SDK's
// network threads, one at a time per subscription, in stream order; they must return quickly
// (copy what is needed) and must not destroy or Stop() their own subscription.
//
// The structs that carry what the server sent compare with == member by member, exactly (doubles
// by ==, so a NaN residual is unequal to itself; transforms by their coefficients, skeletons by
// their raw description).
#ifndef POSECAST_CLIENT_CLIENT_H_
#define POSECAST_CLIENT_CLIENT_H_

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/client/backoff.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"

namespace posecast::client {

struct TlsOptions {
  bool enabled = false;
  std::string root_ca_pem;  // PEM text; empty: the system's roots
  // Both or neither: a client certificate for servers started with --tls-client-ca.
  std::string client_cert_pem;
  std::string client_key_pem;
  // Name to check in the server certificate instead of the host in `server` (test certificates).
  std::string server_name_override;
};

struct ClientOptions {
  std::string server;  // "host:port"
  std::string token;   // bearer token (viewer, publish or admin); empty: none
  // Instead of `token`: a token file (ReadTokenFile), read at Connect and again before each call
  // and stream whenever the file changed, so a rotated token (the server reloads its tokens on
  // SIGHUP) is picked up without a new Client; a subscription refused with UNAUTHENTICATED is
  // retried (with backoff) while the file holds a token other than the refused one.
  std::string token_file;
  TlsOptions tls;
  std::chrono::milliseconds rpc_timeout{5000};      // deadline of unary calls
  std::chrono::milliseconds connect_timeout{5000};  // Connect() waits this long for the server
  BackoffOptions reconnect;                         // stream reconnect schedule
  // Open a TCP connection of this client's own instead of sharing one with other clients of
  // the process that talk to the same server (load tools simulating separate machines).
  bool dedicated_connection = false;

  // Fails on an empty server, non-positive timeouts, half a client key pair, bad backoff.
  absl::Status Validate() const;
};

// The first line of a token file, surrounding whitespace removed. Fails naming the file when
// it cannot be read or holds no token.
absl::StatusOr<std::string> ReadTokenFile(const std::string& path);

struct ActorInfo {
  std::string name;
  int publishers = 0;
  int subscribers = 0;
  uint64_t frames_received = 0;
  uint64_t frames_rejected = 0;
  uint64_t frames_dropped = 0;  // superseded before synthesis (newest frame wins)
  uint64_t frames_synthesized = 0;
  uint64_t last_sequence = 0;
  int64_t last_frame_ns = 0;  // when the server received its last accepted frame (0: none yet)
  int64_t created_ns = 0;
  bool calibrated = false;
  std::string skeleton_name;
  int num_dofs = 0;
  std::string recording_take;  // the take the server is recording of this actor, or empty

  bool operator==(const ActorInfo&) const = default;
};
// A take the server recorded or is recording (docs/service.md "Takes").
struct TakeFile {
  // "motion.bvh", "frames.csv", "sensors.pcrec", "take.json", "calibration.json"
  std::string name;
  uint64_t bytes = 0;

  bool operator==(const TakeFile&) const = default;
};
// posecast.v1.TakeState. kUnspecified: the server sent none, or a state this SDK does not know.
enum class TakeState {
  kUnspecified = 0,
  kRecording = 1,
  kComplete = 2,     // stopped, or ended by the actor's deletion or the server's shutdown
  kInterrupted = 3,  // the server stopped without ending it (its files were repaired)
};
// "recording", "complete", "interrupted" ("unspecified" for kUnspecified).
std::string_view TakeStateName(TakeState state);
struct TakeInfo {
  std::string take;
  std::string actor;
  TakeState state = TakeState::kUnspecified;
  int64_t started_unix_ns = 0;
  int64_t stopped_unix_ns = 0;
  uint64_t frames = 0;
  uint64_t dropped = 0;
  double frame_time_s = 0.0;
  std::string end_reason;
  bool calibrated = false;
  // Sensor frames in sensors.pcrec (`posecast-agent replay` publishes them again), and lost.
  uint64_t sensor_frames = 0;
  uint64_t sensor_frames_dropped = 0;
  // motion.bvh holds frames + filled_frames frames, frame_time_s apart: poses missing from the
  // stream are interpolated so that it keeps the capture timeline; gaps over 10 s are not
  // filled (timeline_breaks).
  uint64_t filled_frames = 0;
  uint64_t timeline_breaks = 0;
  std::vector<TakeFile> files;

  bool operator==(const TakeInfo&) const = default;
};

// How DownloadTake goes about a file.
struct TakeDownloadOptions {
  // Continue a PATH.part an interrupted download left (the server checks that its last 64 KiB
  // are the file's; when they are not, the download starts again from the beginning).
  bool resume = true;
  // A stream that breaks (UNAVAILABLE: the connection dropped, the server restarted) continues
  // where it stopped after the client's reconnect backoff, up to this many streams in all.
  int max_attempts = 8;
  // Called after every chunk written (bytes in PATH.part so far, the file's size).
  std::function<void(uint64_t received, uint64_t total)> on_progress;
};
// What DownloadTake did.
struct TakeDownload {
  uint64_t bytes = 0;       // the file's size
  uint64_t resumed_at = 0;  // bytes kept from a PATH.part of an earlier download (0: none)
  int attempts = 0;         // streams it took (1 when nothing broke)
};

// What DeleteActor removed.
struct DeletedActor {
  bool was_calibrated = false;
  std::string calibration_json;  // its calibration file (ImportCalibration takes it back)
  int subscribers_ended = 0;
  int calibration_sessions_cancelled = 0;

  bool operator==(const DeletedActor&) const = default;
};

// An actor's skeleton as the server holds it (calibrated bone lengths once calibrated).
struct ActorSkeleton {
  std::string actor;  // empty for the database's reference skeleton
  Skeleton skeleton;  // built with BuildSkeleton, so core FK and writers (WriteBvh) work on it
  std::vector<double> rest_pose;
  std::vector<SiteAttachment> sensor_sites;  // in SensorSite order, when the server sent them
  bool calibrated = false;
  // Of the calibration in force (0 when not calibrated): when the server applied it, and its
  // RMS misfits over the calibration poses.
  int64_t calibrated_ns = 0;
  double rms_position_error_m = 0.0;
  double rms_orientation_error_rad = 0.0;

  bool operator==(const ActorSkeleton&) const;
};

// Calibration (docs/calibration.md, "Service"): open a session for an actor, capture each of
// the eight poses while the actor holds it (the actor's publisher keeps streaming), finish.
struct CalibrationPoseInfo {
  int index = 0;
  std::string name;  // e.g. "t_pose"
  std::string instructions;
  // The target pose on the actor's skeleton (GetSkeleton(actor)), to show the actor.
  std::vector<double> dof_values;

  bool operator==(const CalibrationPoseInfo&) const = default;
};
struct CalibrationSessionInfo {
  std::string session_id;
  std::vector<CalibrationPoseInfo> poses;

  bool operator==(const CalibrationSessionInfo&) const = default;
};
// A calibration file (JSON; docs/calibration.md, "Calibration files") made the actor's body.
struct ImportedCalibration {
  bool was_calibrated = false;        // it replaced an earlier calibration
  int64_t calibrated_ns = 0;          // when the server applied it
  std::vector<std::string> warnings;  // e.g. not kept in the server's state directory
  // The file's RMS misfits over its calibration poses (0 when the file has none).
  double rms_position_error_m = 0.0;
  double rms_orientation_error_rad = 0.0;

  bool operator==(const ImportedCalibration&) const = default;
};
// An actor's calibration as a calibration file, stamped with the actor and when it was applied.
struct ExportedCalibration {
  std::string calibration_json;
  int64_t calibrated_ns = 0;
  double rms_position_error_m = 0.0;  // its RMS misfits over the calibration poses
  double rms_orientation_error_rad = 0.0;

  bool operator==(const ExportedCalibration&) const = default;
};
struct CapturedPose {
  int pose_index = 0;
  int frames_used = 0;
  int poses_captured = 0;   // poses with at least one hold (Finish needs all eight)
  int poses_remaining = 0;  // poses with none
  double hold_s = 0.0;
  int round = 0;
  int holds_captured = 0;  // over every round

  bool operator==(const CapturedPose&) const = default;
};
struct BoneLengthEstimate {
  std::string bone;  // ASF bone name
  double length_m = 0.0;
  double sd_m = 0.0;
  bool observed = false;  // false: from the skeleton model only
  double model_mean_m = 0.0;
  // Unit ASF bone direction (global rest frame) and the model's mean one; the angle between them
  // and its σ in degrees (0 when directions were not calibrated).
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  Eigen::Vector3d model_direction = Eigen::Vector3d::Zero();
  double direction_change_deg = 0.0;
  double direction_sd_deg = 0.0;

  bool operator==(const BoneLengthEstimate&) const = default;
};
// How far one captured hold is from the calibrated body's prediction.
struct CalibrationPoseResidual {
  int pose_index = 0;
  std::string name;  // the pose's, e.g. "t_pose"
  int round = 0;     // the hold's round (CapturePose's `round`)
  // Six values each, in SensorSite order (metres, radians); NaN where that reading was invalid.
  std::vector<double> position_residual_m;
  std::vector<double> orientation_residual_rad;

  bool operator==(const CalibrationPoseResidual&) const = default;
};
struct CalibrationOutcome {
  bool applied = false;
  bool converged = false;
  int iterations = 0;
  std::string message;
  std::vector<BoneLengthEstimate> bone_lengths;
  bool directions_calibrated = false;        // bone directions calibrated, not the model's kept
  std::vector<SiteAttachment> sensor_sites;  // in SensorSite order
  std::vector<Eigen::Vector3d> translation_sd_m;  // per site
  std::vector<double> rotation_sd_rad;            // per site
  double rms_position_error_m = 0.0;
  double rms_orientation_error_rad = 0.0;
  std::vector<std::string> warnings;
  std::vector<CalibrationPoseResidual> pose_residuals;  // one per hold
  double solve_s = 0.0;                                 // the server's solve time

  bool operator==(const CalibrationOutcome&) const;
};

struct PoseStatus {
  int sites_valid = 0;
  int sites_missing = 0;
  std::array<bool, kNumSensorSites> site_missing{};  // by SensorSite: no valid component
  bool prior_only = false;  // no valid site: the motion model's prediction alone
  bool cold_start = false;
  bool restarted = false;
  int solver_iterations = 0;
  double solver_final_cost = 0.0;
  bool solver_converged = false;
  double position_error_m = 0.0;
  double synth_total_s = 0.0;

  bool operator==(const PoseStatus&) const = default;
};

// Stage timestamps, ns since the Unix epoch (0 when the server did not set one).
struct StageTimes {
  int64_t capture_ns = 0;
  int64_t received_ns = 0;
  int64_t dequeued_ns = 0;
  int64_t solved_ns = 0;
  int64_t sent_ns = 0;
  int64_t client_received_ns = 0;  // stamped by the SDK when the frame was read

  bool operator==(const StageTimes&) const = default;
};

struct Pose {
  std::string actor;
  uint64_t sequence = 0;
  std::vector<double> dof_values;  // skeleton DOF order
  RigidTransform root;
  // Joint frame → world per joint, skeleton order; empty unless SubscribeOptions asked for them.
  std::vector<RigidTransform> global_joints;
  bool global_joints_from_server = false;
  // The six sensor readings the pose was solved from (SensorSite order; invalid components
  // zero); sent by the server with its global transforms (server_global_transforms), else empty.
  std::vector<SiteReading> sensors;
  PoseStatus status;
  StageTimes times;
  uint64_t missed = 0;  // poses this subscriber lost (queue overflow) since its previous pose
  uint64_t delivered_total = 0;
  uint64_t missed_total = 0;
  double latency_s = 0.0;  // client_received_ns − capture_ns, seconds

  bool operator==(const Pose&) const;
};

using PoseCallback = std::function<void(const Pose&)>;

struct SubscribeOptions {
  std::string actor;
  // Fill Pose::global_joints. Computed on the client with core FK from the fetched skeleton
  // unless `server_global_transforms` asks the server to send them (costs bandwidth).
  bool global_transforms = false;
  bool server_global_transforms = false;
  uint32_t server_queue_size = 0;   // 0: the server's default
  bool wait_for_actor = true;       // subscribe before the actor's first frame
  size_t pull_queue_capacity = 64;  // pull mode: the oldest pose is dropped when full
  // Called (on an SDK thread) whenever the stream ends other than by Stop(), with the reason.
  std::function<void(const absl::Status&)> on_disconnect;
};

struct SubscriptionStats {
  uint64_t poses = 0;          // delivered to the callback or the pull queue
  uint64_t server_missed = 0;  // sum of Pose::missed
  uint64_t sequence_gaps = 0;  // sequences skipped within a stream and not counted as missed
  uint64_t pull_dropped = 0;   // pull queue overflow
  uint64_t fk_failures = 0;    // pose size did not match the fetched skeleton
  int streams_started = 0;
  int reconnects = 0;       // streams started after the first
  bool connected = false;   // a stream is open and has delivered data
  bool finished = false;    // stopped, or ended by a permanent error (see last_error)
  absl::Status last_error;  // why the most recent stream ended
};

class Subscription {
 public:
  struct State;
  explicit Subscription(std::shared_ptr<State> state);
  ~Subscription();  // Stop()
  Subscription(const Subscription&) = delete;
  Subscription& operator=(const Subscription&) = delete;

  // Ends the stream and waits until no callback is running; no callback starts afterwards.
  void Stop();
  // Pull mode: the oldest queued pose, waiting up to `timeout`. nullopt on timeout, after the
  // subscription finished (queue drained), or in callback mode.
  std::optional<Pose> Pop(std::chrono::milliseconds timeout);
  // Waits until a stream is open and has delivered a pose or the server's headers.
  bool WaitConnected(std::chrono::milliseconds timeout);
  SubscriptionStats stats() const;
  const std::string& actor() const;

 private:
  std::shared_ptr<State> state_;
};

class Publisher;

class Client {
 public:
  struct Core;
  // Opens the channel and waits up to options.connect_timeout for the server to answer.
  // UNAVAILABLE / DEADLINE_EXCEEDED when it does not; INVALID_ARGUMENT for bad options.
  static absl::StatusOr<std::unique_ptr<Client>> Connect(const ClientOptions& options);
  ~Client();

  absl::StatusOr<std::vector<ActorInfo>> ListActors();
  absl::StatusOr<ActorInfo> GetActor(const std::string& actor);
  // The admin token. CreateActor: ALREADY_EXISTS when it exists. DeleteActor (docs/service.md,
  // "Actors"): NOT_FOUND when unknown, FAILED_PRECONDITION while its agent still publishes.
  absl::StatusOr<ActorInfo> CreateActor(const std::string& actor);
  absl::StatusOr<DeletedActor> DeleteActor(const std::string& actor);
  // Empty `actor`: the database's reference skeleton.
  absl::StatusOr<ActorSkeleton> GetSkeleton(const std::string& actor);

  // Calibration. CapturePose blocks until the actor held the pose (or `timeout`, 0 = the
  // server's 10 s; FAILED_PRECONDITION saying why); `min_frames` 0 = a 1 s hold. `round` (0 … 7):
  // an actor going through the eight poses several times gives each pose a hold per round, all
  // solved together for more precise sensor offsets; the same pose and round again replaces
  // that hold. Finish with missing poses is FAILED_PRECONDITION naming them; `apply` makes the
  // result the actor's body.
  absl::StatusOr<CalibrationSessionInfo> StartCalibration(const std::string& actor);
  absl::StatusOr<CapturedPose> CapturePose(
      const std::string& session_id, int pose_index,
      std::chrono::milliseconds timeout = std::chrono::milliseconds(0), int min_frames = 0,
      int round = 0);
  absl::StatusOr<CalibrationOutcome> FinishCalibration(const std::string& session_id,
                                                       bool apply = true);
  absl::Status CancelCalibration(const std::string& session_id);
  // Forgets the actor's calibration (back to the database skeleton and default sensor layout,
  // and off the server's state directory); returns whether it had one. NOT_FOUND for an unknown
  // actor.
  absl::StatusOr<bool> ResetCalibration(const std::string& actor);
  // Makes a calibration file (posecast-db calibrate --json, or another server's export) the
  // actor's body. NOT_FOUND for an unknown actor, INVALID_ARGUMENT naming the field of a file
  // the server cannot read, FAILED_PRECONDITION for a skeleton of another topology.
  absl::StatusOr<ImportedCalibration> ImportCalibration(const std::string& actor,
                                                        const std::string& calibration_json);
  // FAILED_PRECONDITION when the actor is not calibrated.
  absl::StatusOr<ExportedCalibration> ExportCalibration(const std::string& actor);

  // Takes, recorded on the server (posecast-server --takes-dir). Start / Stop: the tokens of
  // calibration; List / Download: those of GetSkeleton. `name` empty: ACTOR_YYYYMMDDTHHMMSSZ.
  // StopTake waits until every pose made so far is written. DownloadTake writes one file of an
  // ended take to `path` (replacing it; streamed into PATH.part and renamed when complete, so
  // the final name never holds a partial file) and returns its size; FAILED_PRECONDITION while
  // it records. A download that fails for good (the server's answer, or `max_attempts`
  // exhausted) keeps PATH.part when it holds something, for the next DownloadTake to resume.
  absl::StatusOr<TakeInfo> StartTake(const std::string& actor, const std::string& name = "");
  absl::StatusOr<TakeInfo> StopTake(const std::string& take);
  absl::StatusOr<std::vector<TakeInfo>> ListTakes(const std::string& actor = "");
  absl::StatusOr<uint64_t> DownloadTake(const std::string& take, const std::string& file,
                                        const std::string& path);
  absl::StatusOr<TakeDownload> DownloadTake(const std::string& take, const std::string& file,
                                            const std::string& path,
                                            const TakeDownloadOptions& options);
  // Removes an ended take from the server (tokens as StopTake); returns what it was.
  absl::StatusOr<TakeInfo> DeleteTake(const std::string& take);

  // Streams poses to `callback` until the subscription is stopped or destroyed. Returns at once;
  // the stream (and any skeleton fetch) happens on SDK threads. A subscription may outlive its
  // Client. Permanent errors (UNAUTHENTICATED, PERMISSION_DENIED, INVALID_ARGUMENT, NOT_FOUND)
  // finish the subscription; any other error is retried with backoff.
  absl::StatusOr<std::unique_ptr<Subscription>> Subscribe(const SubscribeOptions& options,
                                                          PoseCallback callback);
  // The same, queuing poses for Subscription::Pop().
  absl::StatusOr<std::unique_ptr<Subscription>> SubscribePull(const SubscribeOptions& options);

  // A sensor-frame publisher for `actor` (simulated agents, tools and tests).
  absl::StatusOr<std::unique_ptr<Publisher>> Publish(const std::string& actor);

 private:
  explicit Client(std::shared_ptr<Core> core);
  std::shared_ptr<Core> core_;
};

struct PublisherStats {
  uint64_t sent = 0;  // frames the transport took (a Send's write completes after it returns)
  uint64_t acked = 0;
  uint64_t accepted = 0;
  uint64_t rejected = 0;
  std::string last_reject;  // the server's message for the most recent reject

  bool operator==(const PublisherStats&) const = default;
};

// One Publish stream (gRPC callback API, no thread of its own). Send() starts the frame's write
// and returns; it blocks only while the previous frame is still being handed to the transport
// (one write in flight). Acks are read on gRPC's threads. Not thread-safe: one sending thread at
// a time.
class Publisher {
 public:
  struct State;
  explicit Publisher(std::unique_ptr<State> state);
  ~Publisher();  // Finish()

  // `t_capture_ns` 0: the server stamps its receive time. Fails once the stream has broken.
  absl::Status Send(const SensorFrame& frame, uint64_t sequence, int64_t t_capture_ns);
  // Closes the stream, waits for the remaining acks, and returns the stream's final status.
  absl::Status Finish();
  // Waits until `n` acks arrived (or the stream ended); false on timeout.
  bool WaitForAcks(uint64_t n, std::chrono::milliseconds timeout);
  PublisherStats stats() const;

 private:
  std::unique_ptr<State> state_;
};

// Nanoseconds since the Unix epoch, the clock of every wire timestamp.
int64_t NowUnixNs();

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_CLIENT_H_
