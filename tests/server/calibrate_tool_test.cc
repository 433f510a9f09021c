// posecast-calibrate as a real process against the real server: it walks a live simulated
// session through the eight poses and applies the result; a pose nobody holds is asked again and
// then the session is cancelled; Ctrl-C cancels it at once; --import and --export move
// calibration files; --reset and usage errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "posecast/core/bvh.h"
#include "posecast/core/compare.h"
#include "posecast/core/file_io.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_server_fixture.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

constexpr auto kFramePeriod = std::chrono::milliseconds(10);  // 2.5 × real time at 40 Hz
constexpr double kMedianLengthErrorTol = 0.03;                // as calibration_integration_test.cc

class CalibrateToolTest : public CalibrationServerFixture {
 protected:
  static void SetUpTestSuite() { StartServer(); }
  static void TearDownTestSuite() { StopServer(); }

  std::vector<std::string> Tool(const std::string& actor, std::vector<std::string> extra) {
    std::vector<std::string> args = {POSECAST_CALIBRATE_BIN, "--server", server_->address(),
                                     "--actor", actor};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
  // Waits until the tool's output contains `text`.
  static bool WaitForOutput(const std::string& log, const std::string& text,
                            std::chrono::seconds timeout = std::chrono::seconds(30)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      if (ReadFile(log).find(text) != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  // The performer: starts once the tool asks for the first pose (it is listening by then) and
  // streams `frames` through a publisher.
  void Perform(const std::string& log, const std::vector<v1::SensorFrame>& frames) {
    ASSERT_TRUE(WaitForOutput(log, "pose 1/8 't_pose'")) << ReadFile(log);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    PublishPaced(stub_.get(), frames, kFramePeriod);
  }
  // The session id the tool printed ("calibrating 'A' (session S): …").
  static std::string SessionOf(const std::string& output) {
    std::smatch m;
    return std::regex_search(output, m, std::regex(R"(\(session ([^)]+)\))")) ? m[1].str() : "";
  }
  grpc::StatusCode CaptureCode(const std::string& session) {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::CapturePoseRequest request;
    request.set_session_id(session);
    request.set_timeout_ms(100);
    v1::CapturePoseResponse response;
    return stub_->CapturePose(&context, request, &response).error_code();
  }
};

TEST_F(CalibrateToolTest, CalibratesALiveActorAndAppliesTheResult) {
  const std::string actor = "tool_alice";
  CreateActor(actor);
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, 4);
  ASSERT_TRUE(stream.ok()) << stream.status();
  const std::string log = dir_->File("tool_alice.log");
  const std::string json = dir_->File("tool_alice.json");
  const std::string poses_bvh = dir_->File("tool_alice_poses.bvh");
  const pid_t pid = SpawnProcess(Tool(actor, {"--json", json, "--poses-bvh", poses_bvh}), log);
  Perform(log, stream->frames);
  if (HasFatalFailure()) return;
  ASSERT_EQ(WaitExit(pid, std::chrono::seconds(60)), 0) << ReadFile(log);
  const std::string output = ReadFile(log);
  for (const char* pose : {"t_pose", "a_pose", "arms_forward", "elbows_bent", "squat", "lunge",
                           "bend_forward", "head_turn"}) {
    EXPECT_THAT(output, HasSubstr(std::string("'") + pose + "'")) << pose;
  }
  EXPECT_THAT(output, HasSubstr("  held: "));
  // The target poses it wrote for the stage display: the eight poses on the actor's skeleton
  // (the database's, as the actor was not calibrated yet).
  EXPECT_THAT(output, HasSubstr("the 8 target poses are in " + poses_bvh));
  absl::StatusOr<Motion> shown = ReadBvh(poses_bvh);
  ASSERT_TRUE(shown.ok()) << shown.status();
  absl::StatusOr<Motion> targets = synth::CalibrationPoseMotion(MakeDefaultSkeleton());
  ASSERT_TRUE(targets.ok()) << targets.status();
  absl::StatusOr<MotionComparison> diff = CompareMotions(*targets, *shown);
  ASSERT_TRUE(diff.ok()) << diff.status();
  EXPECT_EQ(diff->frames_compared, synth::kNumCalibrationPoses);
  EXPECT_LT(diff->max_position_mm, 0.01);
  EXPECT_THAT(output, HasSubstr("calibration converged in "));
  EXPECT_THAT(output, HasSubstr("and is now the body of 'tool_alice'"));
  EXPECT_THAT(output, HasSubstr("  lfemur "));
  EXPECT_THAT(output, HasSubstr("  left_hand   on lhand"));

  // The JSON: applied, every bone, six sensors, lengths near the simulated subject's.
  const nlohmann::json j = nlohmann::json::parse(ReadFile(json));
  EXPECT_EQ(j["format"], "posecast-calibration-result");
  EXPECT_EQ(j["actor"], actor);
  EXPECT_TRUE(j["applied"].get<bool>());
  EXPECT_TRUE(j["converged"].get<bool>());
  EXPECT_EQ(j["sensors"].size(), static_cast<size_t>(kNumSensorSites));
  const std::vector<std::string> names = *synth::BoneNames(stream->truth);
  const std::vector<double> lengths = *synth::BoneLengths(stream->truth);
  ASSERT_EQ(j["bones"].size(), names.size());
  std::vector<double> errors;
  for (size_t b = 0; b < names.size(); ++b) {
    const nlohmann::json& bone = j["bones"][names[b]];
    if (bone["observed"].get<bool>()) {
      errors.push_back(std::abs(bone["length_m"].get<double>() - lengths[b]) / lengths[b]);
    }
  }
  ASSERT_FALSE(errors.empty());
  std::sort(errors.begin(), errors.end());
  EXPECT_LE(errors[errors.size() / 2], kMedianLengthErrorTol);

  // The server has the body the tool printed.
  v1::SkeletonInfo info;
  ASSERT_TRUE(GetSkeletonInfo(stub_.get(), actor, &info).ok());
  EXPECT_TRUE(info.calibration().calibrated());
  for (const v1::Joint& joint : info.joints()) {
    if (joint.name() != "lfemur") continue;
    EXPECT_NEAR(joint.bone_length_m(), j["bones"]["lfemur"]["length_m"].get<double>(), 1e-9);
  }
}

// --rounds 2: the tool goes through the eight poses twice, capturing each round's holds with
// its round, and the server solves all sixteen.
TEST_F(CalibrateToolTest, RoundsGoThroughTheEightPosesAgain) {
  const std::string actor = "tool_carol";
  CreateActor(actor);
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, 6, /*rounds=*/2);
  ASSERT_TRUE(stream.ok()) << stream.status();
  const std::string log = dir_->File("tool_carol.log");
  const pid_t pid = SpawnProcess(Tool(actor, {"--rounds", "2", "--dry-run", "--quiet"}), log);
  Perform(log, stream->frames);
  if (HasFatalFailure()) return;
  ASSERT_EQ(WaitExit(pid, std::chrono::seconds(60)), 0) << ReadFile(log);
  const std::string output = ReadFile(log);
  EXPECT_THAT(output, HasSubstr("hold each of the 8 poses still when asked, 2 times through\n"));
  EXPECT_THAT(output, HasSubstr("round 1/2\npose 1/8 't_pose'\n"));
  EXPECT_THAT(output, HasSubstr("round 2/2\npose 1/8 't_pose'\n"));
  EXPECT_THAT(output, ::testing::Not(HasSubstr("round 3/")));
  EXPECT_THAT(output, HasSubstr("calibration converged in "));
  size_t holds = 0;
  for (size_t at = output.find("  held: "); at != std::string::npos;
       at = output.find("  held: ", at + 1)) {
    ++holds;
  }
  EXPECT_EQ(holds, 16u);
}

TEST_F(CalibrateToolTest, AsksAgainForAPoseNotHeldThenCancelsTheSession) {
  const std::string actor = "tool_bob";
  CreateActor(actor);  // nobody streams for bob
  const std::string log = dir_->File("tool_bob.log");
  const pid_t pid =
      SpawnProcess(Tool(actor, {"--timeout-s", "0.3", "--attempts", "2", "--quiet"}), log);
  EXPECT_EQ(WaitExit(pid, std::chrono::seconds(30)), 1);
  const std::string output = ReadFile(log);
  EXPECT_THAT(output, HasSubstr("pose 1/8 't_pose'\n"));  // --quiet: no instructions
  EXPECT_THAT(
      output,
      HasSubstr("  not held (attempt 1 of 2): CapturePose(0): pose 1 't_pose' not captured: no "
                "frames arrived from actor 'tool_bob'"));
  EXPECT_THAT(output, HasSubstr("  not held (attempt 2 of 2)"));
  EXPECT_THAT(output, HasSubstr("posecast-calibrate: pose 1 't_pose' was not held in 2 "
                                "attempt(s): "));
  EXPECT_THAT(output, HasSubstr("; the calibration session was cancelled"));
  EXPECT_THAT(output, ::testing::Not(HasSubstr("pose 2/8")));
  const std::string session = SessionOf(output);
  ASSERT_FALSE(session.empty()) << output;
  EXPECT_EQ(CaptureCode(session), grpc::StatusCode::NOT_FOUND);
}

TEST_F(CalibrateToolTest, CtrlCCancelsTheSessionAtOnce) {
  const std::string actor = "tool_carol";
  CreateActor(actor);
  const std::string log = dir_->File("tool_carol.log");
  const pid_t pid = SpawnProcess(Tool(actor, {"--timeout-s", "60"}), log);
  ASSERT_TRUE(WaitForOutput(log, "pose 1/8 't_pose'")) << ReadFile(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the capture is waiting
  const auto sent = std::chrono::steady_clock::now();
  kill(pid, SIGINT);
  EXPECT_EQ(WaitExit(pid, std::chrono::seconds(10)), 130);
  EXPECT_LT(std::chrono::steady_clock::now() - sent, std::chrono::seconds(5));  // not the 60 s
  const std::string output = ReadFile(log);
  EXPECT_THAT(output, HasSubstr("posecast-calibrate: interrupted: the calibration session was "
                                "cancelled"));
  const std::string session = SessionOf(output);
  ASSERT_FALSE(session.empty()) << output;
  EXPECT_EQ(CaptureCode(session), grpc::StatusCode::NOT_FOUND);
}

TEST_F(CalibrateToolTest, ImportsAndExportsCalibrationFiles) {
  // A calibration made offline, as `posecast-db calibrate --json` writes it.
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir_->File("model.skm"));
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<OfflineCalibration> made = CalibrateOffline(*model, "tool_erin", 9);
  ASSERT_TRUE(made.ok()) << made.status();
  const synth::CalibrationResult* offline = &made->result;
  const std::string offline_file = dir_->File("offline.json");
  WriteFile(offline_file, made->text);
  CreateActor("tool_erin");
  CreateActor("tool_frank");
  const std::string log = dir_->File("tool_erin.log");
  auto run = [&](const std::string& actor, std::vector<std::string> extra) {
    return WaitExit(SpawnProcess(Tool(actor, std::move(extra)), log), std::chrono::seconds(20));
  };

  ASSERT_EQ(run("tool_erin", {"--import", offline_file}), 0) << ReadFile(log);
  EXPECT_THAT(ReadFile(log), HasSubstr(offline_file + " is now the calibration of 'tool_erin'\n"));
  v1::SkeletonInfo erin;
  ASSERT_TRUE(GetSkeletonInfo(stub_.get(), "tool_erin", &erin).ok());
  EXPECT_TRUE(erin.calibration().calibrated());
  for (const v1::Joint& joint : erin.joints()) {
    if (joint.name() != "lfemur") continue;
    EXPECT_NEAR(joint.bone_length_m(), (*synth::BoneLengths(offline->skeleton))[1], 1e-9);
  }

  // Exported, it names erin; imported for frank, frank has erin's body.
  const std::string exported = dir_->File("erin-export.json");
  ASSERT_EQ(run("tool_erin", {"--export", exported}), 0) << ReadFile(log);
  EXPECT_THAT(ReadFile(log), HasSubstr("calibration of 'tool_erin' written to " + exported));
  absl::StatusOr<synth::CalibratedBody> body = synth::ReadCalibrationFile(exported);
  ASSERT_TRUE(body.ok()) << body.status();
  EXPECT_EQ(body->info.actor, "tool_erin");
  EXPECT_EQ(body->info.calibrated_unix_ns, erin.calibration().calibrated_ns());
  ASSERT_EQ(run("tool_frank", {"--import", exported}), 0) << ReadFile(log);
  ASSERT_EQ(run("tool_frank", {"--import", exported}), 0) << ReadFile(log);
  EXPECT_THAT(ReadFile(log), HasSubstr("(it replaced the previous one)"));
  v1::SkeletonInfo frank;
  ASSERT_TRUE(GetSkeletonInfo(stub_.get(), "tool_frank", &frank).ok());
  ASSERT_EQ(frank.joints_size(), erin.joints_size());
  for (int j = 0; j < erin.joints_size(); ++j) {
    EXPECT_NEAR(frank.joints(j).bone_length_m(), erin.joints(j).bone_length_m(), 1e-9);
  }

  // Failures name the file or the actor.
  EXPECT_EQ(run("tool_erin", {"--import", dir_->File("missing.json")}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr(dir_->File("missing.json")));
  WriteFile(dir_->File("truncated.json"), "{\"format\": ");
  EXPECT_EQ(run("tool_erin", {"--import", dir_->File("truncated.json")}), 1);
  EXPECT_THAT(ReadFile(log),
              HasSubstr(dir_->File("truncated.json") +
                        ": INVALID_ARGUMENT: ImportCalibration: the imported calibration: not a "
                        "JSON object"));
  CreateActor("tool_gina");
  EXPECT_EQ(run("tool_gina", {"--export", dir_->File("gina.json")}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("actor 'tool_gina' is not calibrated"));
  EXPECT_FALSE(std::filesystem::exists(dir_->File("gina.json")));
  EXPECT_EQ(run("tool_erin", {"--import", offline_file, "--export", exported}), 2);
  EXPECT_THAT(ReadFile(log), HasSubstr("give one of --reset, --import and --export"));
}

TEST_F(CalibrateToolTest, ResetAndUsageErrors) {
  CreateActor("tool_dave");
  const std::string log = dir_->File("tool_dave.log");
  EXPECT_EQ(WaitExit(SpawnProcess(Tool("tool_dave", {"--reset"}), log), std::chrono::seconds(20)),
            0);
  EXPECT_THAT(ReadFile(log), HasSubstr("'tool_dave' had no calibration"));
  EXPECT_EQ(WaitExit(SpawnProcess(Tool("nobody", {"--reset"}), log), std::chrono::seconds(20)), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("no actor named 'nobody'"));
  EXPECT_EQ(WaitExit(SpawnProcess(Tool("tool_dave", {"--timeout-s", "0"}), log),
                     std::chrono::seconds(20)),
            2);
  EXPECT_THAT(ReadFile(log), HasSubstr("--timeout-s"));
  EXPECT_EQ(
      WaitExit(SpawnProcess(Tool("tool_dave", {"--rounds", "9"}), log), std::chrono::seconds(20)),
      2);
  EXPECT_THAT(ReadFile(log), HasSubstr("--rounds"));
  for (const char* flag : {"--dry-run", "--poses-bvh"}) {
    std::vector<std::string> extra = {"--reset", flag};
    if (std::string(flag) == "--poses-bvh") extra.push_back(dir_->File("p.bvh"));
    EXPECT_EQ(WaitExit(SpawnProcess(Tool("tool_dave", extra), log), std::chrono::seconds(20)), 2)
        << flag;
    EXPECT_THAT(ReadFile(log),
                HasSubstr("--reset, --import and --export take no --dry-run, --json or "
                          "--poses-bvh"));
  }
  EXPECT_EQ(WaitExit(SpawnProcess({POSECAST_CALIBRATE_BIN, "--server", server_->address()}, log),
                     std::chrono::seconds(20)),
            2);
  EXPECT_THAT(ReadFile(log), HasSubstr("--actor is required"));
}

}  // namespace
}  // namespace posecast::testing
