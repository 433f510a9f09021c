// posecast-calibrate: calibrates an actor from the command line (docs/calibration.md, "Service").
// While the actor's agent streams, it walks the performer through the eight calibration poses —
// prints each pose, waits until the server has seen it held still, asks again when it was not —
// then has the server solve, prints the bone lengths, sensor offsets and residuals and (unless
// --dry-run) applies them. --reset forgets an actor's calibration instead; --import makes a
// calibration file the actor's body, --export saves the actor's calibration as one.
#include <pthread.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "posecast/client/client.h"
#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"
#include "posecast/core/rotation.h"
#include "tool_flags.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT

constexpr int kExitFailed = 1;
constexpr int kExitInterrupted = 130;

int Fail(const std::string& message, int code = kExitFailed) {
  std::cerr << "posecast-calibrate: " << message << "\n";
  return code;
}

// SIGINT / SIGTERM, taken by a dedicated thread (sigwait): while a session is open they cancel it
// on the server, so that a capture blocked there returns at once and the main thread exits;
// before (connecting, starting) they end the program directly. SIGUSR1 ends the thread.
class Interrupts {
 public:
  // Blocks the signals in this thread and every thread started afterwards (the client's too).
  Interrupts() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    sigaddset(&set_, SIGUSR1);
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);
    thread_ = std::thread([this] { Run(); });
  }
  ~Interrupts() {
    done_ = true;
    pthread_kill(thread_.native_handle(), SIGUSR1);
    thread_.join();
  }
  void SetSession(Client* client, const std::string& id) {
    std::lock_guard lock(mu_);
    client_ = client;
    session_ = id;
  }
  bool interrupted() const { return interrupted_; }

 private:
  void Run() {
    while (!done_) {
      int signal = 0;
      if (sigwait(&set_, &signal) != 0 || signal == SIGUSR1) continue;
      interrupted_ = true;
      std::lock_guard lock(mu_);
      if (client_ == nullptr || session_.empty()) {
        std::fputs("posecast-calibrate: interrupted\n", stderr);
        std::_Exit(kExitInterrupted);
      }
      (void)client_->CancelCalibration(session_);
    }
  }

  sigset_t set_;
  std::mutex mu_;
  Client* client_ = nullptr;
  std::string session_;
  std::atomic<bool> interrupted_{false};
  std::atomic<bool> done_{false};
  std::thread thread_;
};

nlohmann::ordered_json ResultJson(const std::string& actor, const CalibrationOutcome& r) {
  nlohmann::ordered_json j;
  j["format"] = "posecast-calibration-result";
  j["actor"] = actor;
  j["applied"] = r.applied;
  j["converged"] = r.converged;
  j["iterations"] = r.iterations;
  j["message"] = r.message;
  j["rms_position_mm"] = 1e3 * r.rms_position_error_m;
  j["rms_orientation_deg"] = RadToDeg(r.rms_orientation_error_rad);
  j["directions_calibrated"] = r.directions_calibrated;
  nlohmann::ordered_json bones = nlohmann::ordered_json::object();
  for (const BoneLengthEstimate& b : r.bone_lengths) {
    bones[b.bone] = {{"length_m", b.length_m},
                     {"sd_m", b.sd_m},
                     {"model_mean_m", b.model_mean_m},
                     {"observed", b.observed},
                     {"direction", {b.direction.x(), b.direction.y(), b.direction.z()}},
                     {"direction_change_deg", b.direction_change_deg},
                     {"direction_sd_deg", b.direction_sd_deg}};
  }
  j["bones"] = bones;
  nlohmann::ordered_json sensors = nlohmann::ordered_json::object();
  for (size_t s = 0; s < r.sensor_sites.size() && s < kAllSensorSites.size(); ++s) {
    const SiteAttachment& a = r.sensor_sites[s];
    const Eigen::Quaterniond& q = a.offset.rotation;
    nlohmann::ordered_json o = {
        {"joint", a.joint_name},
        {"translation_m",
         {a.offset.translation_m.x(), a.offset.translation_m.y(), a.offset.translation_m.z()}},
        {"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
    if (s < r.translation_sd_m.size()) {
      const Eigen::Vector3d& sd = r.translation_sd_m[s];
      o["translation_sd_m"] = {sd.x(), sd.y(), sd.z()};
    }
    if (s < r.rotation_sd_rad.size()) o["rotation_sd_deg"] = RadToDeg(r.rotation_sd_rad[s]);
    sensors[std::string(SensorSiteName(kAllSensorSites[s]))] = o;
  }
  j["sensors"] = sensors;
  j["warnings"] = r.warnings;
  return j;
}

void PrintResult(const std::string& actor, const CalibrationOutcome& r) {
  std::printf(
      "calibration %s in %d iterations%s\n", r.converged ? "converged" : "did NOT converge",
      r.iterations,
      r.applied ? (" and is now the body of '" + actor + "'").c_str() : " (dry run: not applied)");
  std::printf("residuals: rms position %.2f mm, rms orientation %.3f deg\n",
              1e3 * r.rms_position_error_m, RadToDeg(r.rms_orientation_error_rad));
  std::printf("bone lengths (m):\n");
  for (const BoneLengthEstimate& b : r.bone_lengths) {
    std::printf("  %-12s %.4f +- %.4f  (model mean %.4f)%s\n", b.bone.c_str(), b.length_m, b.sd_m,
                b.model_mean_m, b.observed ? "" : "  [prior only]");
  }
  std::printf("sensor offsets:\n");
  for (size_t s = 0; s < r.sensor_sites.size() && s < kAllSensorSites.size(); ++s) {
    const SiteAttachment& a = r.sensor_sites[s];
    const Eigen::Vector3d& t = a.offset.translation_m;
    std::printf("  %-11s on %-7s t = (%+.4f %+.4f %+.4f) m, rotated %.2f deg\n",
                std::string(SensorSiteName(kAllSensorSites[s])).c_str(), a.joint_name.c_str(),
                t.x(), t.y(), t.z(),
                RadToDeg(GeodesicAngle(a.offset.rotation, Eigen::Quaterniond::Identity())));
  }
  for (const std::string& w : r.warnings) std::printf("warning: %s\n", w.c_str());
}

// The session's target poses on the actor's skeleton, one BVH frame per pose (1 fps).
absl::Status WritePosesBvh(Client& client, const std::string& actor,
                           const CalibrationSessionInfo& session, const std::string& path) {
  absl::StatusOr<ActorSkeleton> skeleton = client.GetSkeleton(actor);
  if (!skeleton.ok()) return skeleton.status();
  Motion motion{"calibration_poses", skeleton->skeleton, 1.0, {}};
  for (const CalibrationPoseInfo& pose : session.poses) {
    if (static_cast<int>(pose.dof_values.size()) != motion.num_dofs()) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "pose '%s' has %d DOF values for a skeleton of %d (is the server older than this "
          "tool?)",
          pose.name, pose.dof_values.size(), motion.num_dofs()));
    }
    motion.poses.insert(motion.poses.end(), pose.dof_values.begin(), pose.dof_values.end());
  }
  return WriteFileBytes(path, WriteBvh(motion));
}

int Run(const std::vector<std::string>& args) {
  ToolCommandLine line(
      "posecast-calibrate",
      "Calibrates an actor; run it while the actor's agent streams. For each of the eight\n"
      "poses it says what to do and waits until the actor holds the pose still (up to T\n"
      "seconds; a pose not held is asked again, N attempts in all). --rounds R goes through\n"
      "the eight poses R times: every hold is solved with the others, and the sensor offsets\n"
      "come out about 1/sqrt(R) as uncertain (docs/calibration.md, \"Rounds\"). The server\n"
      "then solves; the result is printed and, unless --dry-run, becomes the actor's body.\n"
      "Instead of a session: --reset forgets the actor's calibration, --import makes a\n"
      "calibration file (from 'posecast-db calibrate --json', or --export) the actor's body,\n"
      "--export writes the actor's calibration as one (to keep, or to import on another\n"
      "server). Ctrl-C cancels the session.\n"
      "Exit: 0 done, 1 failed (the message says why), 2 usage, 130 interrupted.\n");
  CLI::App& app = line.app();
  ConnectionFlags connection;
  std::string actor;
  double timeout_s = 15.0;
  int64_t attempts = 3, rounds = 1;
  std::optional<std::string> json_path, import_path, export_path, poses_bvh_path;
  bool dry_run = false, reset = false, quiet = false;
  AddConnectionFlags(app, &connection);
  app.add_option("--actor", actor, "the actor to calibrate")->type_name("NAME")->required();
  app.add_option("--timeout-s", timeout_s, "how long to wait for each pose to be held")
      ->type_name("T")
      ->transform(NumberIn(0.1, 120.0))
      ->capture_default_str();
  app.add_option("--attempts", attempts, "times each pose is asked for")
      ->type_name("N")
      ->transform(IntegerIn(1, 100))
      ->capture_default_str();
  app.add_option("--rounds", rounds, "times through the eight poses")
      ->type_name("R")
      ->transform(IntegerIn(1, 8))
      ->capture_default_str();
  app.add_flag("--dry-run", dry_run, "print the result, do not apply it")->disable_flag_override();
  app.add_option("--json", json_path, "write the result as JSON")->type_name("FILE");
  app.add_option("--poses-bvh", poses_bvh_path,
                 "write the eight target poses on the actor's skeleton as BVH (one\n"
                 "frame per pose), for a display that shows the performer what to do")
      ->type_name("FILE");
  app.add_flag("--quiet", quiet, "no pose instructions")->disable_flag_override();
  app.add_flag("--reset", reset, "forget the actor's calibration")->disable_flag_override();
  app.add_option("--import", import_path, "make this calibration file the actor's body")
      ->type_name("FILE");
  app.add_option("--export", export_path, "write the actor's calibration to FILE")
      ->type_name("FILE");
  if (std::optional<int> done = line.Parse(args)) return *done;
  const int one_shot = reset + import_path.has_value() + export_path.has_value();
  if (one_shot > 1) return line.UsageError("give one of --reset, --import and --export");
  if (one_shot == 1 && (dry_run || json_path || poses_bvh_path)) {
    return line.UsageError(
        "--reset, --import and --export take no --dry-run, --json or --poses-bvh");
  }
  std::string import_text;
  if (import_path) {
    absl::StatusOr<std::string> text = ReadFileBytes(*import_path);
    if (!text.ok()) return Fail(std::string(text.status().message()));
    import_text = *std::move(text);
  }

  absl::StatusOr<ClientOptions> options = ConnectionFromFlags(connection);
  if (!options.ok()) return Fail(std::string(options.status().message()));
  Interrupts interrupts;  // before the client starts its threads
  auto client = Client::Connect(*options);
  if (!client.ok()) return Fail(client.status().ToString());
  // Destroyed before the client: a late signal must not reach a destroyed client.
  struct ForgetSession {
    Interrupts& interrupts;
    ~ForgetSession() { interrupts.SetSession(nullptr, ""); }
  } forget_session{interrupts};

  if (reset) {
    absl::StatusOr<bool> was = (*client)->ResetCalibration(actor);
    if (!was.ok()) return Fail(was.status().ToString());
    std::printf("%s\n", *was ? ("calibration of '" + actor + "' reset").c_str()
                             : ("'" + actor + "' had no calibration").c_str());
    return 0;
  }
  if (import_path) {
    absl::StatusOr<ImportedCalibration> imported = (*client)->ImportCalibration(actor, import_text);
    if (!imported.ok()) {
      return Fail(*import_path + ": " + imported.status().ToString());
    }
    std::printf("%s is now the calibration of '%s'%s\n", import_path->c_str(), actor.c_str(),
                imported->was_calibrated ? " (it replaced the previous one)" : "");
    for (const std::string& w : imported->warnings) std::printf("warning: %s\n", w.c_str());
    return 0;
  }
  if (export_path) {
    absl::StatusOr<ExportedCalibration> exported = (*client)->ExportCalibration(actor);
    if (!exported.ok()) return Fail(exported.status().ToString());
    if (absl::Status s = WriteFileBytes(*export_path, exported->calibration_json); !s.ok()) {
      return Fail(std::string(s.message()));
    }
    std::printf("calibration of '%s' written to %s\n", actor.c_str(), export_path->c_str());
    return 0;
  }

  absl::StatusOr<CalibrationSessionInfo> session = (*client)->StartCalibration(actor);
  if (!session.ok()) return Fail(session.status().ToString());
  interrupts.SetSession(client->get(), session->session_id);
  const int num_poses = static_cast<int>(session->poses.size());
  if (poses_bvh_path) {
    absl::Status written = WritePosesBvh(**client, actor, *session, *poses_bvh_path);
    if (!written.ok()) {
      (void)(*client)->CancelCalibration(session->session_id);
      return Fail(std::string(written.message()) + "; the calibration session was cancelled");
    }
    std::printf("the %d target poses are in %s\n", num_poses, poses_bvh_path->c_str());
  }
  std::printf("calibrating '%s' (session %s): hold each of the %d poses still when asked%s\n",
              actor.c_str(), session->session_id.c_str(), num_poses,
              rounds > 1 ? absl::StrFormat(", %d times through", rounds).c_str() : "");
  std::fflush(stdout);
  auto abandon = [&](const std::string& why) {
    if (!interrupts.interrupted()) (void)(*client)->CancelCalibration(session->session_id);
    return interrupts.interrupted()
               ? Fail("interrupted: the calibration session was cancelled", kExitInterrupted)
               : Fail(why + "; the calibration session was cancelled");
  };
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(1e3 * timeout_s));
  for (int k = 0; k < rounds * num_poses; ++k) {
    const int round = k / num_poses;
    const int p = k % num_poses;
    const CalibrationPoseInfo& pose = session->poses[p];
    if (rounds > 1 && p == 0) std::printf("round %d/%d\n", round + 1, static_cast<int>(rounds));
    std::printf("pose %d/%d '%s'", p + 1, num_poses, pose.name.c_str());
    if (!quiet) std::printf(": %s", pose.instructions.c_str());
    std::printf("\n");
    std::fflush(stdout);
    absl::Status last;
    bool captured = false;
    for (int a = 1; a <= attempts && !captured; ++a) {
      absl::StatusOr<CapturedPose> got =
          (*client)->CapturePose(session->session_id, p, timeout, 0, round);
      if (interrupts.interrupted()) return abandon("interrupted");
      if (got.ok()) {
        std::printf("  held: %.2f s still, %d frames averaged\n", got->hold_s, got->frames_used);
        captured = true;
      } else if (got.status().code() == absl::StatusCode::kFailedPrecondition) {
        last = got.status();
        std::printf("  not held (attempt %d of %d): %s\n", a, static_cast<int>(attempts),
                    std::string(got.status().message()).c_str());
      } else {
        return abandon(got.status().ToString());
      }
      std::fflush(stdout);
    }
    if (!captured) {
      return abandon(absl::StrFormat("%spose %d '%s' was not held in %d attempt(s): %s",
                                     rounds > 1 ? absl::StrFormat("round %d ", round + 1) : "",
                                     p + 1, pose.name, attempts, last.message()));
    }
  }
  std::printf("solving...\n");
  std::fflush(stdout);
  absl::StatusOr<CalibrationOutcome> outcome =
      (*client)->FinishCalibration(session->session_id, !dry_run);
  if (interrupts.interrupted()) return abandon("interrupted");
  if (!outcome.ok()) return abandon(outcome.status().ToString());
  if (dry_run) (void)(*client)->CancelCalibration(session->session_id);
  PrintResult(actor, *outcome);
  if (json_path) {
    if (absl::Status s = WriteFileBytes(*json_path, ResultJson(actor, *outcome).dump(2) + "\n");
        !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  return outcome->converged ? 0 : Fail("the calibration did not converge: " + outcome->message);
}

}  // namespace

int main(int argc, char** argv) { return Run(std::vector<std::string>(argv + 1, argv + argc)); }
