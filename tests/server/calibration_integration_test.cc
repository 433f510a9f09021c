// Calibration RPCs against the real posecast-server process: a publisher streams a simulated
// calibration session (SimulateCalibrationSession) in (accelerated) real time while the test
// drives StartCalibration / CapturePose / FinishCalibration; the result must be close to the
// simulation's truth and subsequent poses must come from the calibrated body.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <random>
#include <thread>

#include "posecast/client/client.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_recording.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_server_fixture.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

// The bounds tests/synth/calibration_test.cc holds the library to under the full simulated
// imperfection (docs/calibration.md, "Offsets and the actor's imperfection").
constexpr double kMedianLengthErrorTol = 0.03;
constexpr double kOffsetTranslationTolM = 0.03;
constexpr double kOffsetRotationTolDeg = 6.0;
constexpr double kBoneLengthMatchTolM = 1e-9;  // GetSkeleton reports the solved lengths exactly
constexpr double kForwardKinematicsTolM = 1e-6;
// Publishing pace: 40 Hz capture time, sent 2.5 × faster than real time.
constexpr auto kFramePeriod = std::chrono::milliseconds(10);

// The default skeleton scaled overall and per bone (as tests/synth/calibration_test.cc).

class CalibrationServerTest : public CalibrationServerFixture {
 protected:
  static void SetUpTestSuite() { StartServer(); }
  static void TearDownTestSuite() { StopServer(); }

  grpc::Status Start(const std::string& actor, v1::StartCalibrationResponse* response) {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::StartCalibrationRequest request;
    request.set_actor(actor);
    return stub_->StartCalibration(&context, request, response);
  }
  grpc::Status Finish(const std::string& session, bool apply, v1::CalibrationResult* result) {
    grpc::ClientContext context;
    Prepare(&context, "", std::chrono::seconds(60));
    v1::FinishCalibrationRequest request;
    request.set_session_id(session);
    request.set_apply(apply);
    return stub_->FinishCalibration(&context, request, result);
  }
};

TEST_F(CalibrationServerTest, CalibratesFromALiveStreamAndSynthesisUsesTheCalibratedBody) {
  const std::string actor = "calib_alice";
  CreateActor(actor);
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, 3);
  ASSERT_TRUE(stream.ok()) << stream.status();
  const Skeleton& truth = stream->truth;
  const synth::SimulatedCalibration* sim = &stream->sim;
  const std::vector<v1::SensorFrame>& frames = stream->frames;

  v1::StartCalibrationResponse started;
  ASSERT_TRUE(Start(actor, &started).ok());
  ASSERT_EQ(started.poses_size(), synth::kNumCalibrationPoses);
  EXPECT_EQ(started.poses(0).name(), "t_pose");
  EXPECT_FALSE(started.poses(3).instructions().empty());

  const LiveCaptures captures =
      CaptureLive(stub_.get(), started.session_id(), frames, kFramePeriod);
  ASSERT_TRUE(captures.status.ok())
      << "pose " << captures.failed_pose << ": " << captures.status.error_message();
  ASSERT_EQ(captures.responses.size(), static_cast<size_t>(synth::kNumCalibrationPoses));
  EXPECT_EQ(captures.responses[0].poses_captured(), 1);
  // The detector takes ceil(min_hold_s · fps) frames, which span one frame period less.
  EXPECT_GE(captures.responses[0].hold_s(),
            synth::HoldDetectionOptions{}.min_hold_s - 1.0 / sim->recording.fps - 1e-9);
  for (int p = 1; p < synth::kNumCalibrationPoses; ++p) {
    const v1::CapturePoseResponse& response = captures.responses[p];
    EXPECT_EQ(response.pose_index(), p);
    EXPECT_EQ(response.poses_captured(), p + 1);
    EXPECT_EQ(response.poses_remaining(), synth::kNumCalibrationPoses - p - 1);
    EXPECT_GT(response.frames_used(), 30u);
  }

  v1::CalibrationResult result;
  grpc::Status finished = Finish(started.session_id(), true, &result);
  ASSERT_TRUE(finished.ok()) << finished.error_message();
  EXPECT_TRUE(result.applied());
  EXPECT_TRUE(result.converged()) << result.message();
  EXPECT_EQ(result.pose_residuals_size(), synth::kNumCalibrationPoses);
  EXPECT_EQ(result.sensor_uncertainties_size(), kNumSensorSites);
  EXPECT_LT(result.rms_position_error_m(), 0.01);

  // Close to the truth.
  const std::vector<std::string> names = *synth::BoneNames(truth);
  const std::vector<double> lengths = *synth::BoneLengths(truth);
  std::map<std::string, double> solved;
  std::vector<double> errors;
  for (const v1::BoneLength& b : result.bone_lengths()) {
    solved[b.joint()] = b.length_m();
    const auto it = std::find(names.begin(), names.end(), b.joint());
    ASSERT_NE(it, names.end()) << b.joint();
    EXPECT_GT(b.sd_m(), 0.0) << b.joint();
    const double l = lengths[it - names.begin()];
    if (b.observed()) errors.push_back(std::abs(b.length_m() - l) / l);
  }
  ASSERT_EQ(solved.size(), names.size());
  std::sort(errors.begin(), errors.end());
  EXPECT_LE(errors[errors.size() / 2], kMedianLengthErrorTol);
  ASSERT_EQ(result.sensor_layout().sites_size(), kNumSensorSites);
  for (int s = 0; s < kNumSensorSites; ++s) {
    const v1::Transform& got = result.sensor_layout().sites(s).offset();
    const RigidTransform& want = sim->layout.sites()[s].offset;
    const Eigen::Vector3d t(got.translation_m().x(), got.translation_m().y(),
                            got.translation_m().z());
    const Eigen::Quaterniond q(got.rotation().w(), got.rotation().x(), got.rotation().y(),
                               got.rotation().z());
    EXPECT_LE((t - want.translation_m).norm(), kOffsetTranslationTolM) << s;
    EXPECT_LE(RadToDeg(GeodesicAngle(q, want.rotation)), kOffsetRotationTolDeg) << s;
  }

  // GetSkeleton now describes the calibrated body.
  v1::SkeletonInfo info;
  ASSERT_TRUE(GetSkeletonInfo(stub_.get(), actor, &info).ok());
  EXPECT_TRUE(info.calibration().calibrated());
  EXPECT_GT(info.calibration().calibrated_ns(), 0);
  int matched = 0;
  for (const v1::Joint& j : info.joints()) {
    auto it = solved.find(j.name());
    if (it == solved.end()) continue;
    EXPECT_NEAR(j.bone_length_m(), it->second, kBoneLengthMatchTolM) << j.name();
    ++matched;
  }
  EXPECT_EQ(matched, static_cast<int>(solved.size()));
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_NEAR(info.sensor_layout().sites(s).offset().translation_m().x(),
                result.sensor_layout().sites(s).offset().translation_m().x(), 1e-12);
  }
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::GetActorRequest request;
    request.set_actor(actor);
    v1::ActorInfo actor_info;
    ASSERT_TRUE(stub_->GetActor(&context, request, &actor_info).ok());
    EXPECT_TRUE(actor_info.calibrated());
  }

  // Subsequent poses come from the calibrated body: the global joint positions the server sends
  // are forward kinematics on the calibrated skeleton (the femur as long as calibrated).
  absl::StatusOr<double> femur_m =
      SynthesisedFemurLength(stub_.get(), actor, frames, frames.size() + 1, kFramePeriod);
  ASSERT_TRUE(femur_m.ok()) << femur_m.status();
  EXPECT_NEAR(*femur_m, solved["lfemur"], kForwardKinematicsTolM);
  const double default_femur = (*synth::BoneLengths(
      MakeDefaultSkeleton()))[std::find(names.begin(), names.end(), "lfemur") - names.begin()];
  EXPECT_GT(std::abs(solved["lfemur"] - default_femur), 100 * kForwardKinematicsTolM);
}

// An actor going through the eight poses twice: sixteen holds, each kept with its round and all
// solved together, so that the offsets come out more precisely than from one round's holds of
// the same session (docs/calibration.md, "Rounds").
TEST_F(CalibrationServerTest, HoldsOfSeveralRoundsAreSolvedTogether) {
  const std::string actor = "calib_rounds";
  CreateActor(actor);
  constexpr int kRounds = 2;
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, 5, kRounds);
  ASSERT_TRUE(stream.ok()) << stream.status();
  v1::StartCalibrationResponse started;
  ASSERT_TRUE(Start(actor, &started).ok());
  const LiveCaptures captures =
      CaptureLive(stub_.get(), started.session_id(), stream->frames, kFramePeriod, "", kRounds);
  ASSERT_TRUE(captures.status.ok())
      << "hold " << captures.failed_pose << ": " << captures.status.error_message();
  ASSERT_EQ(captures.responses.size(), static_cast<size_t>(kRounds * synth::kNumCalibrationPoses));
  for (int k = 0; k < kRounds * synth::kNumCalibrationPoses; ++k) {
    const v1::CapturePoseResponse& r = captures.responses[k];
    EXPECT_EQ(r.pose_index(), k % synth::kNumCalibrationPoses) << k;
    EXPECT_EQ(r.round(), static_cast<uint32_t>(k / synth::kNumCalibrationPoses)) << k;
    EXPECT_EQ(r.holds_captured(), k + 1) << k;
    EXPECT_EQ(r.poses_captured(), std::min(k + 1, synth::kNumCalibrationPoses)) << k;
    EXPECT_EQ(r.poses_remaining(),
              synth::kNumCalibrationPoses - std::min(k + 1, synth::kNumCalibrationPoses));
  }
  v1::CalibrationResult result;
  grpc::Status finished = Finish(started.session_id(), /*apply=*/false, &result);
  ASSERT_TRUE(finished.ok()) << finished.error_message();
  EXPECT_TRUE(result.converged()) << result.message();
  ASSERT_EQ(result.pose_residuals_size(), kRounds * synth::kNumCalibrationPoses);
  for (int k = 0; k < result.pose_residuals_size(); ++k) {
    EXPECT_EQ(result.pose_residuals(k).pose_index(), k % synth::kNumCalibrationPoses) << k;
    EXPECT_EQ(result.pose_residuals(k).round(),
              static_cast<uint32_t>(k / synth::kNumCalibrationPoses));
  }

  // The same session offline: its two rounds solved together, and one round's holds alone.
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir_->File("model.skm"));
  ASSERT_TRUE(model.ok()) << model.status();
  synth::CalibrationOptions one_round, two_rounds;
  two_rounds.rounds = kRounds;
  absl::StatusOr<synth::CalibrationResult> one =
      synth::CalibrateRecording(*model, stream->sim.recording, one_round);
  absl::StatusOr<synth::CalibrationResult> two =
      synth::CalibrateRecording(*model, stream->sim.recording, two_rounds);
  ASSERT_TRUE(one.ok() && two.ok());
  ASSERT_EQ(result.sensor_uncertainties_size(), kNumSensorSites);
  for (int s = 0; s < kNumSensorSites; ++s) {
    const double live_deg = RadToDeg(result.sensor_uncertainties(s).rotation_sd_rad());
    // As uncertain as the offline solve of both rounds, and clearly less than one round's.
    EXPECT_NEAR(live_deg, two->sensors[s].rotation_sd_deg, 0.1 * two->sensors[s].rotation_sd_deg)
        << s;
    EXPECT_LT(live_deg, 0.85 * one->sensors[s].rotation_sd_deg) << s;
    std::printf(
        "site %d rotation sd: live 2 rounds %.2f deg, offline 2 rounds %.2f, 1 round %.2f\n", s,
        live_deg, two->sensors[s].rotation_sd_deg, one->sensors[s].rotation_sd_deg);
    const v1::Transform& got = result.sensor_layout().sites(s).offset();
    const RigidTransform& want = stream->sim.layout.sites()[s].offset;
    const Eigen::Vector3d t(got.translation_m().x(), got.translation_m().y(),
                            got.translation_m().z());
    EXPECT_LE((t - want.translation_m).norm(), kOffsetTranslationTolM) << s;
  }
}

// The error cases, through the C++ SDK's calibration calls.
TEST_F(CalibrationServerTest, ErrorsNameTheProblemThroughTheSdk) {
  client::ClientOptions options;
  options.server = server_->address();
  absl::StatusOr<std::unique_ptr<client::Client>> sdk = client::Client::Connect(options);
  ASSERT_TRUE(sdk.ok()) << sdk.status();
  client::Client& c = **sdk;
  using std::chrono::milliseconds;

  absl::StatusOr<client::CapturedPose> unknown =
      c.CapturePose("no-such-session", 0, milliseconds(100));
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(unknown.status().message(), HasSubstr("no calibration session 'no-such-session'"));
  EXPECT_EQ(c.StartCalibration("calib_nobody").status().code(), absl::StatusCode::kNotFound);

  const std::string actor = "calib_bob";
  CreateActor(actor);
  // Capture before start: there is no session for the actor yet.
  EXPECT_EQ(c.CapturePose("", 0, milliseconds(100)).status().code(), absl::StatusCode::kNotFound);

  absl::StatusOr<client::CalibrationSessionInfo> session = c.StartCalibration(actor);
  ASSERT_TRUE(session.ok()) << session.status();
  ASSERT_EQ(session->poses.size(), 8u);
  EXPECT_EQ(session->poses[7].name, "head_turn");
  absl::StatusOr<client::CapturedPose> bad_pose =
      c.CapturePose(session->session_id, 8, milliseconds(100));
  EXPECT_EQ(bad_pose.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad_pose.status().message(), HasSubstr("pose_index 8 is out of range"));
  absl::StatusOr<client::CapturedPose> bad_round =
      c.CapturePose(session->session_id, 0, milliseconds(100), 0, 8);
  EXPECT_EQ(bad_round.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad_round.status().message(), HasSubstr("round 8 is out of range [0, 8)"));
  // Nobody streams for bob: the capture times out saying so.
  absl::StatusOr<client::CapturedPose> silent =
      c.CapturePose(session->session_id, 2, milliseconds(300));
  EXPECT_EQ(silent.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(silent.status().message(),
              HasSubstr("pose 3 'arms_forward' not captured: no frames arrived from actor "
                        "'calib_bob'"));
  // A stream that never holds still (a walk).
  std::atomic<bool> stop{false};
  std::thread moving([&] {
    Publisher publisher(stub_.get());
    for (const v1::SensorFrame& f : SimulatedFrames(actor, 200)) {
      v1::PublishAck ack;
      if (stop || !publisher.Send(f, &ack)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    publisher.Finish();
  });
  absl::StatusOr<client::CapturedPose> restless =
      c.CapturePose(session->session_id, 0, milliseconds(800));
  stop = true;
  moving.join();
  EXPECT_EQ(restless.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(restless.status().message(), HasSubstr("pose 1 't_pose' not captured: the actor"));

  absl::StatusOr<client::CalibrationOutcome> missing = c.FinishCalibration(session->session_id);
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(missing.status().message(), HasSubstr("missing pose 1 't_pose', pose 2 'a_pose'"));
  EXPECT_THAT(missing.status().message(), HasSubstr("pose 8 'head_turn'"));

  EXPECT_TRUE(c.CancelCalibration(session->session_id).ok());
  EXPECT_EQ(c.FinishCalibration(session->session_id).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(c.CancelCalibration(session->session_id).code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace posecast::testing
