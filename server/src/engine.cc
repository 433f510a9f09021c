#include "posecast/server/engine.h"

#include <algorithm>
#include <filesystem>
#include <numbers>

#include "default_skeleton_model.h"
#include "posecast/core/procedural.h"
#include "posecast/core/str_cat.h"
#include "posecast/server/frame_validation.h"
#include "posecast/server/wire_convert.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "spdlog/spdlog.h"

namespace posecast::server {

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

Engine::Engine(EngineOptions options, ServiceMetrics* metrics)
    : options_(options), metrics_(metrics) {}

Engine::~Engine() { Stop(); }

absl::Status Engine::Load(const std::string& db_path) {
  if (!options_.state_dir.empty()) {
    absl::StatusOr<CalibrationStore> store = CalibrationStore::Open(options_.state_dir);
    if (!store.ok()) return store.status();
    store_.emplace(*std::move(store));
    spdlog::info("state directory {}: calibrations in {}", options_.state_dir, store_->directory());
  }
  auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<MotionDatabase> db =
      db_path.empty() ? BuildDefaultDatabase() : MotionDatabase::Open(db_path);
  if (!db.ok()) return db.status();
  db_.emplace(std::move(*db));
  auto t1 = std::chrono::steady_clock::now();
  spdlog::info("database {}: {} sequences, {} frames, {} DOFs, loaded in {:.3f} s",
               db_path.empty() ? std::string("<embedded default>") : db_path, db_->num_sequences(),
               db_->num_frames(), db_->num_dofs(), std::chrono::duration<double>(t1 - t0).count());
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(db_->skeleton());
  if (!layout.ok()) {
    return absl::FailedPreconditionError(
        StrCat("the database skeleton has no default sensor layout: ", layout.status().message()));
  }
  layout_.emplace(std::move(*layout));
  synth::SynthesisOptions synthesis;
  synthesis.windows.mirror = options_.mirror_database;
  absl::StatusOr<std::shared_ptr<const synth::SynthesisModel>> model =
      synth::SynthesisModel::Build(*db_, *layout_, synthesis);
  if (!model.ok()) return model.status();
  model_ = std::move(*model);
  spdlog::info("synthesis model built in {:.3f} s: {} windows{}",
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count(),
               model_->windows().num_windows(),
               options_.mirror_database ? " (with the mirror images)" : "");

  // The calibration prior: its template (the calibrated skeletons' topology) must be the
  // database's, or calibrated bodies could not drive the synthesiser.
  absl::StatusOr<synth::SkeletonModel> skeleton_model = absl::FailedPreconditionError("");
  if (!options_.skeleton_model_path.empty()) {
    skeleton_model = synth::SkeletonModel::Load(options_.skeleton_model_path);
    if (!skeleton_model.ok()) return skeleton_model.status();
  } else if (db_->num_skeletons() >= 2) {
    std::vector<Skeleton> subjects;
    for (int i = 0; i < db_->num_skeletons(); ++i) subjects.push_back(db_->skeleton(i));
    skeleton_model = synth::SkeletonModel::Learn(subjects);
    if (!skeleton_model.ok()) {
      skeleton_model_error_ =
          StrCat("the server has no skeleton model: learning one from the database's ",
                 db_->num_skeletons(), " skeletons failed (", skeleton_model.status().message(),
                 "); start it with --skeleton-model FILE (posecast-db skeleton-model)");
    }
  } else if (db_path.empty()) {
    // The embedded default database comes with the CMU subjects' eigen-skeleton
    // (server/data/README.md).
    skeleton_model =
        synth::SkeletonModel::Parse(DefaultSkeletonModelText(), "<embedded CMU skeleton model>");
    if (!skeleton_model.ok())
      skeleton_model_error_ = std::string(skeleton_model.status().message());
  } else {
    skeleton_model_error_ =
        "the server has no skeleton model (the database has a single skeleton): start it with "
        "--skeleton-model FILE (posecast-db skeleton-model)";
  }
  if (skeleton_model.ok()) {
    std::string difference;
    if (!db_->skeleton().SameTopology(skeleton_model->template_skeleton(), &difference)) {
      return absl::FailedPreconditionError(
          StrCat("skeleton model ", options_.skeleton_model_path,
                 ": its skeleton does not match the database's: ", difference));
    }
    spdlog::info("calibration: skeleton model of {} subjects, {} bones",
                 skeleton_model->num_subjects(), skeleton_model->num_bones());
    skeleton_model_.emplace(*std::move(skeleton_model));
  } else {
    spdlog::warn("calibration unavailable: {}", skeleton_model_error_);
  }
  if (store_) RestoreCalibrations();

  int workers = std::max(1, options_.workers);
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { WorkerLoop(); });
  metrics_->workers.Set(workers);
  metrics_->max_actors.Set(options_.max_actors);
  ready_.store(true, std::memory_order_release);
  metrics_->ready.Set(1);
  return absl::OkStatus();
}

namespace {

// The body synthesis uses for a calibrated actor (misfits as the calibration reports them) and
// the calibration file it came from.
std::shared_ptr<const ActorBody> MakeBody(synth::CalibratedBody body, int64_t calibrated_ns,
                                          std::string file_text) {
  return std::make_shared<ActorBody>(ActorBody{
      std::move(body.skeleton), std::move(body.layout), calibrated_ns, 1e-3 * body.rms_position_mm,
      body.rms_orientation_deg * std::numbers::pi / 180, std::move(file_text)});
}

}  // namespace

std::string StateNotSavedWarning(const absl::Status& saved) {
  return StrCat("the calibration is applied but was not saved to the server's state directory (",
                saved.message(), "): the actor will be uncalibrated after a server restart");
}

absl::Status Engine::CheckFits(const Skeleton& skeleton, std::string_view name) const {
  std::string difference;
  if (!db_->skeleton().SameTopology(skeleton, &difference)) {
    return absl::FailedPreconditionError(
        StrCat(name, ": its skeleton does not match the database's: ", difference));
  }
  return absl::OkStatus();
}

absl::StatusOr<absl::Status> Engine::ApplyCalibration(Actor& actor,
                                                      const synth::CalibrationResult& result) {
  const int64_t calibrated_ns = NowNs();
  absl::StatusOr<std::string> text =
      skeleton_model_
          ? synth::CalibrationFileText(result, *skeleton_model_,
                                       {.actor = actor.name(), .calibrated_unix_ns = calibrated_ns})
          : absl::FailedPreconditionError("no skeleton model");
  if (absl::Status changed =
          actor.ChangeBody(MakeBody({.skeleton = result.skeleton,
                                     .layout = result.layout,
                                     .rms_position_mm = result.rms_position_mm,
                                     .rms_orientation_deg = result.rms_orientation_deg,
                                     .info = {}},
                                    calibrated_ns, text.ok() ? *text : std::string()));
      !changed.ok()) {
    return changed;
  }
  return SaveCalibration(actor.name(), text);
}

absl::Status Engine::CheckRegistered(const Actor& actor) const {
  std::lock_guard lock(actors_mu_);
  auto it = actors_.find(actor.name());
  if (it != actors_.end() && it->second.get() == &actor) return absl::OkStatus();
  return absl::NotFoundError(StrCat("actor '", actor.name(), "' was deleted"));
}

absl::StatusOr<Engine::Imported> Engine::ImportCalibration(Actor& actor, std::string_view text) {
  if (absl::Status registered = CheckRegistered(actor); !registered.ok()) return registered;
  constexpr std::string_view kName = "the imported calibration";
  const int64_t calibrated_ns = NowNs();
  absl::StatusOr<synth::StampedCalibration> stamped = synth::StampCalibration(
      text, kName, {.actor = actor.name(), .calibrated_unix_ns = calibrated_ns});
  if (!stamped.ok()) return stamped.status();
  if (absl::Status fits = CheckFits(stamped->body.skeleton, kName); !fits.ok()) return fits;
  const bool was_calibrated = actor.body() != nullptr;
  std::shared_ptr<const ActorBody> made =
      MakeBody(std::move(stamped->body), calibrated_ns, stamped->text);
  if (absl::Status changed = actor.ChangeBody(made); !changed.ok()) return changed;
  Imported imported{.was_calibrated = was_calibrated,
                    .body = std::move(made),
                    .saved = SaveCalibration(actor.name(), stamped->text),
                    .warnings = {}};
  spdlog::info("actor '{}': calibration imported ({} bytes)", actor.name(), text.size());
  return imported;
}

void Engine::RestoreCalibrations() {
  int restored = 0;
  for (CalibrationStore::Entry& entry : store_->Load()) {
    auto fail = [&](const std::string& why) {
      metrics_->calibration_state_errors.Add();
      spdlog::error("calibration not restored: {}; actor '{}' stays uncalibrated", why,
                    entry.actor);
    };
    if (!entry.body.ok()) {
      fail(std::string(entry.body.status().message()));
      continue;
    }
    if (absl::Status fits = CheckFits(entry.body->skeleton, entry.path); !fits.ok()) {
      fail(std::string(fits.message()));
      continue;
    }
    absl::StatusOr<std::shared_ptr<Actor>> actor = GetOrCreateActor(entry.actor);
    if (!actor.ok()) {
      fail(StrCat(entry.path, ": ", actor.status().message()));
      continue;
    }
    int64_t calibrated_ns = entry.body->info.calibrated_unix_ns;
    if (calibrated_ns == 0) {
      // A file made elsewhere (posecast-db calibrate): the time it was put there.
      std::error_code ec;
      const auto mtime = std::filesystem::last_write_time(entry.path, ec);
      if (!ec) {
        calibrated_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::file_clock::to_sys(mtime).time_since_epoch())
                            .count();
      }
    }
    // Exported as the calibration of this actor at this time, like an applied one. The files the
    // server wrote say so already; one made elsewhere (posecast-db) names neither and is stamped.
    std::string text = std::move(entry.text);
    if (entry.body->info.actor != entry.actor ||
        entry.body->info.calibrated_unix_ns != calibrated_ns) {
      absl::StatusOr<std::string> stamped = synth::StampCalibrationFile(
          text, entry.path, {.actor = entry.actor, .calibrated_unix_ns = calibrated_ns});
      if (stamped.ok()) text = *std::move(stamped);
    }
    (*actor)->SetBody(MakeBody(*std::move(entry.body), calibrated_ns, std::move(text)));
    metrics_->calibrations_restored.Add();
    ++restored;
    spdlog::info("actor '{}': calibration restored from {}", entry.actor, entry.path);
  }
  if (restored > 0) spdlog::info("{} calibrated actor(s) restored", restored);
}

absl::Status Engine::RestoreCalibration(Actor& actor, std::string_view text,
                                        std::string_view name) {
  absl::StatusOr<synth::CalibratedBody> body = synth::ParseCalibrationFile(text, name);
  if (!body.ok()) return absl::InvalidArgumentError(body.status().message());
  if (absl::Status fits = CheckFits(body->skeleton, name); !fits.ok()) return fits;
  const int64_t calibrated_ns = body->info.calibrated_unix_ns;
  actor.SetBody(MakeBody(*std::move(body), calibrated_ns, std::string(text)));
  metrics_->calibrations_restored.Add();
  spdlog::info("actor '{}': calibration restored from {}", actor.name(), name);
  return absl::OkStatus();
}

absl::Status Engine::SaveCalibration(const std::string& actor,
                                     const absl::StatusOr<std::string>& text) {
  if (calibration_observer_ && text.ok()) calibration_observer_(actor, &*text);
  if (!store_) return absl::OkStatus();
  absl::Status saved = text.ok() ? store_->Save(actor, *text) : text.status();
  if (!saved.ok()) {
    metrics_->calibration_state_errors.Add();
    spdlog::error("actor '{}': calibration applied but not saved to the state directory: {}", actor,
                  std::string(saved.message()));
  }
  return saved;
}

absl::StatusOr<bool> Engine::ResetCalibration(Actor& actor) {
  if (absl::Status registered = CheckRegistered(actor); !registered.ok()) return registered;
  const bool was_calibrated = actor.body() != nullptr;
  // The state file goes first (inside ChangeBody, so that a take cannot start in between):
  // when it cannot be removed nothing changes.
  if (absl::Status changed = actor.ChangeBody(nullptr,
                                              [&]() -> absl::Status {
                                                if (!store_) return absl::OkStatus();
                                                absl::Status removed = store_->Remove(actor.name());
                                                if (!removed.ok()) {
                                                  metrics_->calibration_state_errors.Add();
                                                  spdlog::error(
                                                      "actor '{}': calibration not reset: {}",
                                                      actor.name(), std::string(removed.message()));
                                                }
                                                return removed;
                                              });
      !changed.ok()) {
    return changed;
  }
  if (calibration_observer_) calibration_observer_(actor.name(), nullptr);
  spdlog::info("actor '{}': calibration reset{}", actor.name(),
               was_calibrated ? "" : " (it had none)");
  return was_calibrated;
}

absl::StatusOr<Engine::Deleted> Engine::DeleteActor(const std::string& name) {
  std::shared_ptr<Actor> actor = FindActor(name);
  if (!actor) return absl::NotFoundError(StrCat("no actor named '", name, "'"));
  auto streaming = [&]() -> absl::Status {
    const int publishers = actor->publishers();
    if (publishers == 0) return absl::OkStatus();
    return absl::FailedPreconditionError(
        StrCat("actor '", name, "' has ", publishers,
               " Publish stream(s) open; stop its sensor agent first (its next frame would create "
               "the actor again)"));
  };
  if (absl::Status s = streaming(); !s.ok()) return s;
  std::shared_ptr<const ActorBody> body = actor->body();
  const bool remove_file = store_ && body != nullptr;
  if (remove_file) {
    if (absl::Status removed = store_->Remove(name); !removed.ok()) {
      metrics_->calibration_state_errors.Add();
      spdlog::error("actor '{}' not deleted: {}", name, std::string(removed.message()));
      return absl::Status(removed.code(),
                          StrCat("actor '", name, "' not deleted: ", removed.message()));
    }
    if (options_.after_state_file_removed_for_testing) {
      options_.after_state_file_removed_for_testing(name);
    }
  }
  absl::Status still_streaming;
  {
    std::lock_guard lock(actors_mu_);
    // A Publish stream that opened meanwhile keeps the actor. (A stream whose first frame is
    // being ingested right now is not counted yet: its next frame creates the actor afresh.)
    still_streaming = streaming();
    if (still_streaming.ok()) {
      actors_.erase(name);
      metrics_->actors.Set(static_cast<int64_t>(actors_.size()));
    }
  }
  if (!still_streaming.ok()) {
    if (remove_file && !body->file_text.empty()) {  // put its file back: nothing changes
      if (absl::Status saved = store_->Save(name, body->file_text); !saved.ok()) {
        metrics_->calibration_state_errors.Add();
        spdlog::error("actor '{}': calibration file not put back after a refused deletion: {}",
                      name, std::string(saved.message()));
      }
    }
    return still_streaming;
  }
  if (calibration_observer_ && body != nullptr) calibration_observer_(name, nullptr);
  Deleted deleted;
  deleted.was_calibrated = body != nullptr;
  if (body) deleted.calibration_json = body->file_text;
  deleted.subscribers_ended =
      actor->Close(absl::NotFoundError(StrCat("actor '", name, "' was deleted")));
  spdlog::info("actor '{}' deleted ({} subscriber(s) ended{})", name, deleted.subscribers_ended,
               deleted.was_calibrated ? ", calibration file removed" : "");
  return deleted;
}

std::shared_ptr<Actor> Engine::FindActor(const std::string& name) const {
  std::lock_guard lock(actors_mu_);
  auto it = actors_.find(name);
  return it == actors_.end() ? nullptr : it->second;
}

absl::StatusOr<std::shared_ptr<Actor>> Engine::GetOrCreateActor(const std::string& name,
                                                                bool* created) {
  if (created != nullptr) *created = false;
  if (!IsValidActorName(name)) {
    return absl::InvalidArgumentError(
        StrCat("actor name must be 1-", kMaxActorNameLength, " characters from [A-Za-z0-9_.-]"));
  }
  std::lock_guard lock(actors_mu_);
  auto it = actors_.find(name);
  if (it != actors_.end()) return it->second;
  if (static_cast<int>(actors_.size()) >= options_.max_actors) {
    return absl::ResourceExhaustedError(
        StrCat("the server already has the maximum of ", options_.max_actors, " actors"));
  }
  auto actor = std::make_shared<Actor>(name, NowNs(), options_.input_queue_frames);
  actors_.emplace(name, actor);
  metrics_->actors.Set(static_cast<int64_t>(actors_.size()));
  if (created != nullptr) *created = true;
  spdlog::info("actor '{}' created", name);
  return actor;
}

std::vector<std::shared_ptr<Actor>> Engine::Actors() const {
  std::lock_guard lock(actors_mu_);
  std::vector<std::shared_ptr<Actor>> out;
  out.reserve(actors_.size());
  for (const auto& [name, actor] : actors_) out.push_back(actor);
  return out;
}

Engine::IngestResult Engine::Ingest(const v1::SensorFrame& frame, uint64_t stream_id,
                                    int64_t received_ns) {
  IngestResult result;
  auto reject = [&](v1::RejectReason reason, std::string message) {
    result.reason = reason;
    result.message = std::move(message);
    metrics_->reject(FromProto(reason)).Add();
    if (result.actor) result.actor->CountReject();
    return result;
  };
  if (!ready() || !accepting_.load(std::memory_order_acquire)) {
    return reject(v1::REJECT_REASON_NOT_READY,
                  ready() ? "the server is shutting down" : "the database is still loading");
  }
  PendingFrame pending;
  pending.sequence = frame.sequence();
  pending.received_ns = received_ns;
  pending.capture_ns = frame.t_capture_ns() > 0 ? frame.t_capture_ns() : received_ns;
  std::string message;
  v1::RejectReason reason = FromProto(frame, pending.capture_ns, &pending.frame, &message);
  // Looked up before the reject too, so that an existing actor's malformed frames count in its
  // ActorInfo.frames_rejected and posecast_actor_frames_rejected_total.
  result.actor = FindActor(frame.actor());
  if (reason != v1::REJECT_REASON_UNSPECIFIED) return reject(reason, std::move(message));

  if (!result.actor) {
    if (!options_.auto_create_actors) {
      return reject(v1::REJECT_REASON_UNKNOWN_ACTOR,
                    StrCat("actor '", frame.actor(),
                           "' does not exist and the server does not create actors on publish"));
    }
    absl::StatusOr<std::shared_ptr<Actor>> actor = GetOrCreateActor(frame.actor());
    if (!actor.ok()) {
      return reject(v1::REJECT_REASON_TOO_MANY_ACTORS, std::string(actor.status().message()));
    }
    result.actor = *actor;
  }
  for (int s = 0; s < kNumSensorSites; ++s) {
    pending.site_missing[s] =
        !pending.frame.sites[s].position_valid && !pending.frame.sites[s].orientation_valid;
  }
  Actor::IngestOutcome outcome = result.actor->Ingest(std::move(pending), stream_id);
  if (outcome.reason != v1::REJECT_REASON_UNSPECIFIED) {
    result.reason = outcome.reason;
    result.message = std::move(outcome.message);
    metrics_->reject(FromProto(outcome.reason)).Add();
    return result;
  }
  metrics_->frames_in.Add();
  if (outcome.superseded) metrics_->frames_dropped.Add();
  if (outcome.schedule) Schedule(result.actor);
  return result;
}

void Engine::Schedule(std::shared_ptr<Actor> actor) {
  {
    std::lock_guard lock(queue_mu_);
    queue_.push_back(std::move(actor));
  }
  queue_cv_.notify_one();
}

void Engine::WorkerLoop() {
  while (true) {
    std::shared_ptr<Actor> actor;
    {
      std::unique_lock lock(queue_mu_);
      queue_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      actor = std::move(queue_.front());
      queue_.pop_front();
      ++busy_workers_;
    }
    // Another frame arrived while this one was synthesised: requeue behind the other actors.
    bool again = Process(*actor) && actor->FinishWork();
    {
      std::lock_guard lock(queue_mu_);
      --busy_workers_;
      if (again) queue_.push_back(std::move(actor));
    }
    if (again) queue_cv_.notify_one();
    idle_cv_.notify_all();
  }
}

bool Engine::Process(Actor& actor) {
  PendingFrame frame;
  if (!actor.TakePending(&frame)) return false;
  const int64_t dequeued_ns = NowNs();
  metrics_->stage(Stage::kQueueWait).Observe((dequeued_ns - frame.received_ns) * 1e-9);
  Actor::Workspace& ws = actor.workspace();
  // A new calibration: rebuild the synthesiser for the actor's body.
  const uint64_t body_version = actor.body_version();
  if (ws.body_version != body_version) {
    ws.synthesizer.reset();
    ws.creation_failed = false;
    ws.body = actor.body();
    ws.body_version = body_version;
  }
  const Skeleton& skeleton = ws.body ? ws.body->skeleton : db_->skeleton();
  const SensorLayout& layout = ws.body ? ws.body->layout : *layout_;
  if (!ws.synthesizer) {
    if (ws.creation_failed) {
      metrics_->solve_failures.Add();
      return true;
    }
    absl::StatusOr<std::unique_ptr<synth::Synthesizer>> synthesizer =
        synth::Synthesizer::Create(model_, skeleton, layout);
    if (!synthesizer.ok()) {
      spdlog::error("actor '{}': cannot create its synthesiser: {}", actor.name(),
                    std::string(synthesizer.status().message()));
      ws.creation_failed = true;
      metrics_->solve_failures.Add();
      return true;
    }
    ws.synthesizer = std::move(*synthesizer);
    ws.pose.assign(skeleton.num_dofs(), 0.0);
    ws.global = GlobalPose(skeleton);
  }
  synth::StepStats stats = ws.synthesizer->Step(frame.frame, ws.pose);
  if (!stats.solver.valid_input) metrics_->solve_failures.Add();
  ForwardKinematics(skeleton, ws.pose, &ws.global);

  auto solved = std::make_shared<SolvedFrame>();
  v1::PoseFrame& pf = solved->base;
  pf.set_actor(actor.name());
  pf.set_sequence(frame.sequence);
  pf.mutable_dof_values()->Add(ws.pose.begin(), ws.pose.end());
  ToProto(ws.global.joints[0], pf.mutable_root());
  v1::PoseStatus* status = pf.mutable_status();
  int missing = 0;
  for (int s = 0; s < kNumSensorSites; ++s) {
    if (frame.site_missing[s]) {
      ++missing;
      status->add_missing_sites(static_cast<v1::SensorSite>(s + 1));
    }
  }
  status->set_sites_valid(kNumSensorSites - missing);
  status->set_sites_missing(missing);
  status->set_prior_only(stats.prior_only);
  status->set_cold_start(stats.cold_start);
  status->set_restarted(stats.restarted);
  status->set_neighbours(stats.neighbours);
  status->set_position_error_m(stats.position_error_m);
  v1::SolverStats* solver = status->mutable_solver();
  solver->set_iterations(stats.solver.iterations);
  solver->set_initial_cost(stats.solver.initial_cost);
  solver->set_final_cost(stats.solver.final_cost);
  solver->set_control_cost(stats.solver.control_cost);
  solver->set_prior_cost(stats.solver.prior_cost);
  solver->set_sites_used(stats.solver.sites_used);
  solver->set_converged(stats.solver.converged);
  status->set_knn_s(stats.knn_s);
  status->set_model_s(stats.model_s);
  status->set_solve_s(stats.solve_s);
  status->set_synth_total_s(stats.total_s);
  if (actor.any_wants_globals() || pose_observer_) {
    solved->has_globals = true;
    for (const RigidTransform& t : ws.global.joints) {
      ToProto(t, solved->globals.add_global_transforms());
    }
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& in = frame.frame.sites[s];
      v1::SiteReading* out = solved->globals.add_sensors();
      out->set_position_valid(in.position_valid);
      out->set_orientation_valid(in.orientation_valid);
      if (out->position_valid()) ToProto(in.position_m, out->mutable_position_m());
      if (out->orientation_valid()) ToProto(in.orientation, out->mutable_orientation());
    }
  }
  solved->capture_ns = frame.capture_ns;
  solved->solved_ns = NowNs();
  v1::StageTimestamps* ts = pf.mutable_timestamps();
  ts->set_capture_ns(frame.capture_ns);
  ts->set_received_ns(frame.received_ns);
  ts->set_dequeued_ns(dequeued_ns);
  ts->set_solved_ns(solved->solved_ns);
  if (encoder_) solved->encoded = encoder_(*solved);
  if (pose_observer_) pose_observer_(actor, *solved);
  metrics_->stage(Stage::kSolve).Observe((solved->solved_ns - dequeued_ns) * 1e-9);
  metrics_->frames_solved.Add();
  actor.Deliver(solved);
  actor.CountSolved();  // after the fan-out: a pose counted has reached every sink's queue
  return true;
}

bool Engine::WaitIdle(std::chrono::steady_clock::time_point deadline) {
  std::unique_lock lock(queue_mu_);
  return idle_cv_.wait_until(lock, deadline,
                             [&] { return stopping_ || (queue_.empty() && busy_workers_ == 0); });
}

void Engine::DrainSubscribers() {
  for (const std::shared_ptr<Actor>& actor : Actors()) actor->DrainSubscribers();
}

void Engine::Stop() {
  {
    std::lock_guard lock(queue_mu_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  queue_cv_.notify_all();
  idle_cv_.notify_all();
  for (std::thread& t : threads_) t.join();
  threads_.clear();
}

}  // namespace posecast::server
