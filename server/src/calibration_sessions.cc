#include "posecast/server/calibration_sessions.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <utility>

#include "absl/strings/str_format.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/engine.h"
#include "spdlog/spdlog.h"

namespace posecast::server {
namespace {

constexpr auto kPollInterval = std::chrono::milliseconds(50);
constexpr int kMinFramesForFps = 10;

std::string PoseLabel(int p, const std::vector<synth::CalibrationPose>& poses) {
  return StrCat("pose ", p + 1, " '", poses[p].name, "'");
}

// Frame rate from the median capture-time step.
double EstimateFps(const std::vector<FrameTap::Sample>& samples) {
  std::vector<int64_t> steps;
  for (size_t i = 1; i < samples.size(); ++i) {
    const int64_t d = samples[i].capture_ns - samples[i - 1].capture_ns;
    if (d > 0) steps.push_back(d);
  }
  if (steps.empty()) return 0.0;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  return 1e9 / static_cast<double>(steps[steps.size() / 2]);
}

}  // namespace

CalibrationSessions::CalibrationSessions(Engine* engine)
    : engine_(engine), thread_([this] { Loop(); }) {}

CalibrationSessions::~CalibrationSessions() { Shutdown(); }

absl::StatusOr<CalibrationSessions::Started> CalibrationSessions::Start(
    const std::shared_ptr<Actor>& actor) {
  const synth::SkeletonModel* model = engine_->skeleton_model();
  if (model == nullptr) {
    return absl::FailedPreconditionError(
        StrCat("calibration is unavailable: ", engine_->skeleton_model_error()));
  }
  // Posed on the actor's skeleton (its calibrated one, or the database's), so that a client can
  // show each target on the skeleton GetSkeleton(actor) returns.
  std::shared_ptr<const ActorBody> body = actor->body();
  absl::StatusOr<std::vector<synth::CalibrationPose>> poses =
      synth::CalibrationPoses(body ? body->skeleton : engine_->skeleton());
  if (!poses.ok()) return poses.status();
  std::lock_guard lock(mu_);
  if (stopping_) return absl::UnavailableError("the server is shutting down");
  // One session per actor: a new one replaces the old (an idle one; a busy one must end first).
  if (const Session* open = SessionOfLocked(actor->name())) {
    if (open->busy) {
      return absl::FailedPreconditionError(
          StrCat("actor '", actor->name(), "' has calibration session '", open->id,
                 "' with a capture or solve running; wait for it or cancel the session"));
    }
    spdlog::info("calibration session '{}' of actor '{}' replaced", open->id, actor->name());
    EndSessionLocked(open->id, "");  // idle: no capture to tell
  }
  static thread_local std::mt19937_64 random(std::random_device{}());
  Session session;
  session.id = absl::StrFormat("%s-%016x-%d", actor->name(), random(), ++next_id_);
  session.actor = actor;
  session.actor_name = actor->name();
  const std::string id = session.id;
  sessions_.emplace(id, std::move(session));
  spdlog::info("calibration session '{}' started for actor '{}'", id, actor->name());
  return Started{id, *std::move(poses)};
}

absl::StatusOr<const CalibrationSessions::Session*> CalibrationSessions::FindLocked(
    const std::string& session_id) const {
  auto it = sessions_.find(session_id);
  if (it == sessions_.end()) {
    return absl::NotFoundError(StrCat("no calibration session '", session_id,
                                      "' (StartCalibration opens one; finished and cancelled "
                                      "sessions are gone)"));
  }
  return &it->second;
}

absl::StatusOr<CalibrationSessions::Session*> CalibrationSessions::FindLocked(
    const std::string& session_id) {
  absl::StatusOr<const Session*> session = std::as_const(*this).FindLocked(session_id);
  if (!session.ok()) return session.status();
  return const_cast<Session*>(*session);
}

absl::StatusOr<CalibrationSessions::Session*> CalibrationSessions::ClaimLocked(
    const std::string& session_id) {
  if (stopping_) return absl::UnavailableError("the server is shutting down");
  absl::StatusOr<Session*> session = FindLocked(session_id);
  if (!session.ok()) return session.status();
  if ((*session)->busy) {
    return absl::FailedPreconditionError(
        StrCat("calibration session '", session_id, "' already has a capture or solve running"));
  }
  (*session)->busy = true;
  return *session;
}

absl::StatusOr<std::string> CalibrationSessions::ActorOf(const std::string& session_id) const {
  std::lock_guard lock(mu_);
  absl::StatusOr<const Session*> session = FindLocked(session_id);
  if (!session.ok()) return session.status();
  return (*session)->actor_name;
}

int CalibrationSessions::Session::PosesCaptured() const {
  std::set<int> poses;
  for (const auto& [key, observation] : observations) poses.insert(key.second);
  return static_cast<int>(poses.size());
}

void CalibrationSessions::Capture(const std::string& session_id, int pose_index, int round,
                                  int min_frames, int timeout_ms, CaptureDone done) {
  if (pose_index < 0 || pose_index >= synth::kNumCalibrationPoses) {
    done(absl::InvalidArgumentError(StrCat("pose_index ", pose_index, " is out of range [0, ",
                                           synth::kNumCalibrationPoses, ")")));
    return;
  }
  if (round < 0 || round >= kMaxRounds) {
    done(absl::InvalidArgumentError(
        StrCat("round ", round, " is out of range [0, ", kMaxRounds, ")")));
    return;
  }
  if (timeout_ms < 0 || timeout_ms > kMaxTimeoutMs) {
    done(absl::InvalidArgumentError(
        StrCat("timeout_ms ", timeout_ms, " is out of range [0, ", kMaxTimeoutMs, "]")));
    return;
  }
  if (min_frames < 0 || min_frames > static_cast<int>(kMaxCaptureFrames) / 2) {
    done(absl::InvalidArgumentError(
        StrCat("frames ", min_frames, " is out of range [0, ", kMaxCaptureFrames / 2, "]")));
    return;
  }
  std::unique_lock lock(mu_);
  absl::StatusOr<Session*> session = ClaimLocked(session_id);
  if (!session.ok()) {
    lock.unlock();
    done(session.status());
    return;
  }
  std::shared_ptr<Actor> actor = (*session)->actor.lock();
  if (!actor) {
    (*session)->busy = false;
    const std::string name = (*session)->actor_name;
    lock.unlock();
    done(absl::FailedPreconditionError(StrCat("actor '", name, "' no longer exists")));
    return;
  }
  CaptureJob job;
  job.session_id = session_id;
  job.pose_index = pose_index;
  job.round = round;
  job.min_frames = min_frames;
  job.deadline = std::chrono::steady_clock::now() +
                 std::chrono::milliseconds(timeout_ms == 0 ? kDefaultTimeoutMs : timeout_ms);
  job.tap = std::make_shared<FrameTap>(kMaxCaptureFrames);
  job.actor = actor;
  job.done = std::move(done);
  actor->AddTap(job.tap);
  captures_.push_back(std::move(job));
  lock.unlock();
  cv_.notify_all();
}

void CalibrationSessions::Finish(const std::string& session_id, bool apply, FinishDone done) {
  std::unique_lock lock(mu_);
  absl::StatusOr<Session*> session = ClaimLocked(session_id);
  if (!session.ok()) {
    lock.unlock();
    done(session.status());
    return;
  }
  finishes_.push_back({session_id, apply, std::move(done)});
  lock.unlock();
  cv_.notify_all();
}

absl::Status CalibrationSessions::Cancel(const std::string& session_id) {
  std::lock_guard lock(mu_);
  absl::StatusOr<Session*> session = FindLocked(session_id);
  if (!session.ok()) return session.status();
  EndSessionLocked(session_id, "");
  spdlog::info("calibration session '{}' cancelled", session_id);
  return absl::OkStatus();
}

CalibrationSessions::Session* CalibrationSessions::SessionOfLocked(const std::string& actor) {
  for (auto& [id, session] : sessions_) {
    if (session.actor_name == actor) return &session;
  }
  return nullptr;
}

void CalibrationSessions::EndSessionLocked(std::string session_id, const std::string& because) {
  // By value: callers pass the session's own id, which the erase destroys.
  // A running capture ends with CANCELLED at its next poll (the session is gone).
  for (CaptureJob& job : captures_) {
    if (job.session_id != session_id) continue;
    job.deadline = std::chrono::steady_clock::time_point{};
    job.ended_because = because;
  }
  sessions_.erase(session_id);
}

void CalibrationSessions::Shutdown() {
  {
    std::lock_guard lock(mu_);
    if (stopping_ && !thread_.joinable()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void CalibrationSessions::EndCapture(CaptureJob& job, absl::StatusOr<CaptureOutcome> outcome) {
  if (std::shared_ptr<Actor> actor = job.actor.lock()) actor->RemoveTap(job.tap.get());
  {
    std::lock_guard lock(mu_);
    auto it = sessions_.find(job.session_id);
    if (it != sessions_.end()) it->second.busy = false;
  }
  job.done(std::move(outcome));
}

bool CalibrationSessions::Poll(CaptureJob& job, bool shutting_down) {
  const synth::SkeletonModel& model = *engine_->skeleton_model();
  const std::vector<synth::CalibrationPose> poses =
      *synth::CalibrationPoses(model.template_skeleton());
  const std::string label =
      job.round == 0 ? PoseLabel(job.pose_index, poses)
                     : StrCat("round ", job.round + 1, " ", PoseLabel(job.pose_index, poses));
  if (shutting_down) {
    EndCapture(job,
               absl::UnavailableError(StrCat(label, " not captured: the server is shutting down")));
    return true;
  }
  std::string actor_name;
  {
    std::lock_guard lock(mu_);
    auto it = sessions_.find(job.session_id);
    if (it != sessions_.end()) actor_name = it->second.actor_name;
  }
  if (actor_name.empty()) {
    EndCapture(job, absl::CancelledError(
                        StrCat(label, " not captured: calibration session '", job.session_id, "' ",
                               job.ended_because.empty() ? "was cancelled" : job.ended_because)));
    return true;
  }
  const bool timed_out = std::chrono::steady_clock::now() >= job.deadline;
  const std::vector<FrameTap::Sample> samples = job.tap->Snapshot();
  const double fps = samples.size() >= kMinFramesForFps ? EstimateFps(samples) : 0.0;
  std::vector<synth::HeldStretch> holds;
  double best_rms = std::numeric_limits<double>::infinity();
  synth::CalibrationRecording recording;
  synth::HoldDetectionOptions options;
  if (fps > 0.5 && fps < 2000) {
    recording.fps = fps;
    recording.frames.reserve(samples.size());
    for (size_t i = 0; i < samples.size(); ++i) {
      recording.frames.push_back(samples[i].frame);
      recording.frames.back().time_s = i / fps;
    }
    if (job.min_frames > 0) options.min_hold_s = job.min_frames / fps;
    absl::StatusOr<std::vector<synth::HeldStretch>> found = synth::DetectHolds(recording, options);
    if (found.ok()) holds = *std::move(found);
  }
  for (const synth::HeldStretch& hold : holds) {
    // A hold of another pose (e.g. the previous one, still held when the capture started) is
    // skipped; the first hold matching the requested pose is taken.
    absl::StatusOr<double> rms = synth::PoseSignatureRms(model, job.pose_index, hold.average);
    if (!rms.ok()) {
      EndCapture(job, rms.status());
      return true;
    }
    best_rms = std::min(best_rms, *rms);
    if (*rms > synth::CalibrationOptions{}.max_signature_rms_m) continue;
    std::string invalid;
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = hold.average.sites[s];
      if (!r.position_valid || !r.orientation_valid) {
        StrAppend(&invalid, invalid.empty() ? "" : ", ", SensorSiteName(kAllSensorSites[s]), " (",
                  !r.position_valid ? "position" : "orientation", ")");
      }
    }
    if (!invalid.empty()) {
      EndCapture(job, absl::FailedPreconditionError(StrCat(
                          label, " not captured: the actor held still but sensor(s) ", invalid,
                          " had too few valid samples during the hold; check "
                          "the tracker and capture again")));
      return true;
    }
    CaptureOutcome outcome;
    outcome.pose_index = job.pose_index;
    outcome.round = job.round;
    outcome.frames_used = hold.last_frame - hold.first_frame + 1;
    outcome.hold_s = hold.end_s - hold.start_s;
    {
      std::lock_guard lock(mu_);
      auto it = sessions_.find(job.session_id);
      if (it == sessions_.end()) return false;  // cancelled meanwhile: ends at the next poll
      synth::PoseObservation observation;
      observation.pose = job.pose_index;
      observation.reading = hold.average;
      observation.start_s = hold.start_s;
      observation.end_s = hold.end_s;
      observation.signature_rms_m = *rms;
      observation.round = job.round;
      // A recapture (same pose, same round) replaces.
      it->second.observations[{job.round, job.pose_index}] = observation;
      outcome.poses_captured = it->second.PosesCaptured();
      outcome.poses_remaining = synth::kNumCalibrationPoses - outcome.poses_captured;
      outcome.holds_captured = static_cast<int>(it->second.observations.size());
    }
    EndCapture(job, outcome);
    return true;
  }
  if (!timed_out) return false;
  std::string why;
  if (samples.empty()) {
    why = StrCat("no frames arrived from actor '", actor_name,
                 "' during the capture; is its publisher streaming?");
  } else if (holds.empty()) {
    // Longest still stretch, for the message: detect again with no minimum.
    double longest_still_s = 0.0;
    synth::HoldDetectionOptions any = options;
    any.min_hold_s = 0.0;
    if (!recording.frames.empty()) {
      if (absl::StatusOr<std::vector<synth::HeldStretch>> all = synth::DetectHolds(recording, any);
          all.ok()) {
        for (const synth::HeldStretch& h : *all) {
          longest_still_s = std::max(longest_still_s, h.end_s - h.start_s);
        }
      }
    }
    why = absl::StrFormat(
        "the actor did not hold still long enough (%d frames received; longest still stretch "
        "%.2f s after trimming, %.2f s needed)",
        samples.size(), longest_still_s,
        job.min_frames > 0 && fps > 0 ? job.min_frames / fps
                                      : synth::HoldDetectionOptions{}.min_hold_s);
  } else {
    why = absl::StrFormat(
        "the actor held still %d time(s) but not in this pose (closest signature RMS %.3f m, "
        "limit %.2f m)",
        holds.size(), best_rms, synth::CalibrationOptions{}.max_signature_rms_m);
  }
  EndCapture(job, absl::FailedPreconditionError(StrCat(label, " not captured: ", why)));
  return true;
}

void CalibrationSessions::RunFinish(FinishJob& job) {
  std::vector<synth::PoseObservation> observations;
  std::shared_ptr<Actor> actor;
  std::string actor_name;
  {
    std::lock_guard lock(mu_);
    auto it = sessions_.find(job.session_id);
    if (it == sessions_.end()) {
      job.done(
          absl::CancelledError(StrCat("calibration session '", job.session_id, "' was cancelled")));
      return;
    }
    for (const auto& [key, observation] : it->second.observations) {  // by round, then pose
      observations.push_back(observation);
    }
    actor = it->second.actor.lock();
    actor_name = it->second.actor_name;
  }
  auto release = [&](bool erase) {
    std::lock_guard lock(mu_);
    auto it = sessions_.find(job.session_id);
    if (it == sessions_.end()) return;
    if (erase) {
      sessions_.erase(it);
    } else {
      it->second.busy = false;
    }
  };
  // A session opened as its actor was being deleted must not give the name a body (and a state
  // file) back: DeleteActor runs on this thread, so the check holds until the apply below.
  if (job.apply && (!actor || !engine_->CheckRegistered(*actor).ok())) {
    release(false);
    job.done(absl::FailedPreconditionError(
        StrCat("actor '", actor_name, "' was deleted; the calibration is not applied")));
    return;
  }
  // A take holds one skeleton: refuse before solving, keeping the session and its captures for
  // a Finish once the take is stopped.
  if (job.apply) {
    if (const std::string take = actor->recording_take(); !take.empty()) {
      release(false);
      job.done(absl::FailedPreconditionError(
          StrCat("actor '", actor_name, "' is being recorded (take '", take,
                 "'); stop the take before changing its calibration (the session stays open: "
                 "finish it again then)")));
      return;
    }
  }
  absl::StatusOr<synth::CalibrationResult> result =
      synth::Calibrate(*engine_->skeleton_model(), observations, synth::CalibrationOptions{});
  if (!result.ok()) {
    release(false);  // capture the missing poses and finish again
    job.done(result.status());
    return;
  }
  FinishOutcome outcome;
  if (job.apply) {
    outcome.applied = true;
    absl::StatusOr<absl::Status> saved = engine_->ApplyCalibration(*actor, *result);
    if (!saved.ok()) {  // a take started while it solved
      release(false);
      job.done(saved.status());
      return;
    }
    if (!saved->ok()) result->warnings.push_back(StateNotSavedWarning(*saved));
    spdlog::info("actor '{}' calibrated (session '{}'): rms {:.2f} mm / {:.3f} deg", actor->name(),
                 job.session_id, result->rms_position_mm, result->rms_orientation_deg);
  }
  outcome.result = *std::move(result);
  release(job.apply);
  job.done(std::move(outcome));
}

void CalibrationSessions::PostStateJob(StateJob job) {
  std::unique_lock lock(mu_);
  if (stopping_) {
    lock.unlock();
    job.done(absl::UnavailableError("the server is shutting down"));
    return;
  }
  state_jobs_.push_back(std::move(job));
  lock.unlock();
  cv_.notify_all();
}

void CalibrationSessions::Reset(std::shared_ptr<Actor> actor, ResetDone done) {
  PostStateJob({[this, actor = std::move(actor), done] { done(engine_->ResetCalibration(*actor)); },
                [done](absl::Status s) { done(s); }});
}

void CalibrationSessions::Import(std::shared_ptr<Actor> actor, std::string text, ImportDone done) {
  PostStateJob({[this, actor = std::move(actor), text = std::move(text), done] {
                  {
                    std::lock_guard lock(mu_);
                    const Session* open = SessionOfLocked(actor->name());
                    if (open != nullptr && open->busy) {
                      done(absl::FailedPreconditionError(
                          StrCat("actor '", actor->name(), "' has calibration session '", open->id,
                                 "' with a capture or solve running; wait for it or cancel the "
                                 "session before importing")));
                      return;
                    }
                  }
                  absl::StatusOr<Engine::Imported> imported =
                      engine_->ImportCalibration(*actor, text);
                  if (imported.ok()) {
                    std::lock_guard lock(mu_);
                    // Only this thread imports, but a capture may have claimed it meanwhile.
                    if (const Session* open = SessionOfLocked(actor->name())) {
                      imported->warnings.push_back(absl::StrFormat(
                          "calibration session '%s' (%d of %d poses captured) was ended: the "
                          "imported calibration replaces it",
                          open->id, open->PosesCaptured(), synth::kNumCalibrationPoses));
                      spdlog::info("calibration session '{}' ended by an import", open->id);
                      EndSessionLocked(open->id, "was ended by an imported calibration");
                    }
                  }
                  done(std::move(imported));
                },
                [done](absl::Status s) { done(s); }});
}

void CalibrationSessions::Delete(std::string actor, DeleteDone done) {
  PostStateJob({[this, actor = std::move(actor), done] {
                  absl::StatusOr<Engine::Deleted> deleted = engine_->DeleteActor(actor);
                  if (deleted.ok()) {
                    std::lock_guard lock(mu_);
                    while (const Session* open = SessionOfLocked(actor)) {
                      spdlog::info("calibration session '{}' ended: actor '{}' was deleted",
                                   open->id, actor);
                      EndSessionLocked(open->id, StrCat("ended: actor '", actor, "' was deleted"));
                      ++deleted->calibration_sessions_cancelled;
                    }
                  }
                  done(std::move(deleted));
                },
                [done](absl::Status s) { done(s); }});
}

namespace {

// Runs (or, when stopping, fails with UNAVAILABLE) every job of `jobs`, oldest first, with `lock`
// (on the sessions' mutex) released while each runs.
template <typename Job, typename Run>
void RunJobs(std::unique_lock<std::mutex>& lock, std::deque<Job>& jobs, bool stopping, Run run) {
  while (!jobs.empty()) {
    Job job = std::move(jobs.front());
    jobs.pop_front();
    lock.unlock();
    if (stopping) {
      job.done(absl::UnavailableError("the server is shutting down"));
    } else {
      run(job);
    }
    lock.lock();
  }
}

}  // namespace

void CalibrationSessions::Loop() {
  std::unique_lock lock(mu_);
  while (true) {
    cv_.wait_for(lock, kPollInterval);
    const bool stopping = stopping_;
    RunJobs(lock, finishes_, stopping, [this](FinishJob& job) { RunFinish(job); });
    RunJobs(lock, state_jobs_, stopping, [](StateJob& job) { job.run(); });
    std::deque<CaptureJob> running = std::move(captures_);
    captures_.clear();
    lock.unlock();
    std::deque<CaptureJob> still;
    for (CaptureJob& job : running) {
      if (!Poll(job, stopping)) still.push_back(std::move(job));
    }
    lock.lock();
    for (CaptureJob& job : still) captures_.push_back(std::move(job));
    if (stopping && captures_.empty() && finishes_.empty() && state_jobs_.empty()) return;
  }
}

}  // namespace posecast::server
