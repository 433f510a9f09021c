// The C API's calibration calls against the real posecast-server process: the error cases
// (unknown actor, nothing streamed, missing poses, cancelled session) and a whole session, the
// captures and the result read through C while a publisher streams a simulated calibration.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <future>
#include <numbers>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/client/c_api_calibration_check.h"
#include "tests/server/calibration_server_fixture.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

// The bounds tests/synth/calibration_test.cc holds the library to under the full simulated
// imperfection (docs/calibration.md).
constexpr double kLengthErrorTol = 0.05;
constexpr double kOffsetTranslationTolM = 0.03;
constexpr double kRmsPositionTolM = 0.01;
constexpr double kUnitTol = 1e-9;
constexpr double kAngleConsistencyTolDeg = 1e-6;
constexpr double kDirectionErrorTolDeg = 3.0;
// Publishing pace: 40 Hz capture time, sent 2.5 × faster than real time.
constexpr auto kFramePeriod = std::chrono::milliseconds(10);

class CApiCalibrationTest : public CalibrationServerFixture {
 protected:
  static void SetUpTestSuite() { StartServer(); }
  static void TearDownTestSuite() { StopServer(); }
};

TEST_F(CApiCalibrationTest, ErrorsMapToCStatusesWithTheServersMessage) {
  CreateActor("c_quiet");
  c_calibration_errors e;
  ASSERT_EQ(c_calibration_check_errors(server_->address().c_str(), "c_quiet", &e), 0);
  EXPECT_EQ(e.unknown_actor, POSECAST_ERROR_NOT_FOUND);
  EXPECT_EQ(e.empty_actor, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(e.num_poses, synth::kNumCalibrationPoses);
  EXPECT_STREQ(e.first_pose, "t_pose");
  EXPECT_TRUE(e.instructions_present);
  EXPECT_TRUE(e.out_of_range_pose_name_is_null);
  // Every target pose comes with its DOF values on the actor's (here the database's) skeleton.
  const Skeleton skeleton = MakeDefaultSkeleton();
  absl::StatusOr<std::vector<synth::CalibrationPose>> targets = synth::CalibrationPoses(skeleton);
  ASSERT_TRUE(targets.ok()) << targets.status();
  for (int p = 0; p < synth::kNumCalibrationPoses; ++p) {
    EXPECT_EQ(e.pose_num_dofs[p], skeleton.num_dofs()) << p;
  }
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    EXPECT_NEAR(e.squat_dofs[d], (*targets)[4].pose[d], 1e-12) << skeleton.dof_names()[d];
  }
  EXPECT_TRUE(e.out_of_range_dofs_null);
  EXPECT_EQ(e.capture_no_frames, POSECAST_ERROR_FAILED_PRECONDITION);
  EXPECT_THAT(e.capture_no_frames_error, HasSubstr("no frames arrived from actor 'c_quiet'"));
  EXPECT_EQ(e.capture_round_too_far, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(e.capture_round_too_far_error, HasSubstr("round 8 is out of range [0, 8)"));
  EXPECT_EQ(e.capture_round_negative, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(e.capture_round_negative_error,
              HasSubstr("timeout_ms, min_frames and round must be >= 0, got 300, 0 and -1"));
  // A capture in a later round names its round.
  EXPECT_EQ(e.capture_round_no_frames, POSECAST_ERROR_FAILED_PRECONDITION);
  EXPECT_THAT(e.capture_round_no_frames_error,
              HasSubstr("round 2 pose 3 'arms_forward' not captured: no frames arrived"));
  EXPECT_EQ(e.finish_missing, POSECAST_ERROR_FAILED_PRECONDITION);
  EXPECT_THAT(e.finish_missing_error, HasSubstr("missing pose 1 't_pose'"));
  EXPECT_EQ(e.cancel, POSECAST_OK);
  EXPECT_EQ(e.capture_after_cancel, POSECAST_ERROR_NOT_FOUND);
  EXPECT_EQ(e.reset_unknown, POSECAST_ERROR_NOT_FOUND);
  EXPECT_EQ(e.reset_uncalibrated, POSECAST_OK);
  EXPECT_EQ(e.reset_uncalibrated_was_calibrated, 0);
  EXPECT_EQ(e.export_uncalibrated, POSECAST_ERROR_FAILED_PRECONDITION);
  EXPECT_THAT(e.export_uncalibrated_error, HasSubstr("is not calibrated"));
  EXPECT_TRUE(e.export_uncalibrated_left_null);
  EXPECT_EQ(e.import_not_a_file, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(e.import_not_a_file_error,
              HasSubstr("the imported calibration: expected a string \"skeleton_asf\""));
  EXPECT_TRUE(e.import_not_a_file_left_null);
  EXPECT_EQ(e.import_null_text, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_STREQ(posecast_status_name(POSECAST_ERROR_FAILED_PRECONDITION), "FAILED_PRECONDITION");
}

TEST_F(CApiCalibrationTest, CalibratesALiveStreamAndReadsTheResultFromC) {
  const std::string actor = "c_alice";
  CreateActor(actor);
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, 5);
  ASSERT_TRUE(stream.ok()) << stream.status();
  const Skeleton& truth = stream->truth;
  const synth::SimulatedCalibration* sim = &stream->sim;
  const std::vector<v1::SensorFrame>& frames = stream->frames;

  posecast_client* client = nullptr;
  posecast_calibration* session = nullptr;
  ASSERT_EQ(c_calibration_open(server_->address().c_str(), actor.c_str(), &client, &session),
            POSECAST_OK)
      << posecast_last_error();
  ASSERT_NE(posecast_calibration_session_id(session), nullptr);
  EXPECT_GT(std::string(posecast_calibration_session_id(session)).size(), 0u);
  // The captures listen before the stream starts (each later one is issued when the previous
  // returns, during the previous hold or the transition after it).
  c_calibration_summary summary;
  std::future<void> driver = std::async(std::launch::async, [&] {
    c_calibration_capture_and_finish(client, session, synth::kNumCalibrationPoses, &summary);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::thread publisher_thread([&] { PublishPaced(stub_.get(), frames, kFramePeriod); });
  driver.get();
  publisher_thread.join();
  // The applied calibration exports as a file naming the actor, which imports again.
  c_calibration_round_trip round_trip;
  c_calibration_export_and_import(client, actor.c_str(), &round_trip);
  // Actors are created and deleted from C; a deleted actor hands its calibration back.
  c_actor_lifecycle lifecycle;
  c_actor_create_and_delete(client, actor.c_str(), &lifecycle);
  // The applied calibration can be forgotten again from C.
  int was_calibrated = -1;
  const posecast_status reset = posecast_calibration_reset(client, actor.c_str(), &was_calibrated);
  posecast_calibration_destroy(session);
  posecast_client_destroy(client);
  EXPECT_EQ(reset, POSECAST_OK) << posecast_last_error();
  EXPECT_EQ(was_calibrated, summary.finish == POSECAST_OK ? 1 : 0);
  EXPECT_EQ(round_trip.exported, POSECAST_OK);
  EXPECT_TRUE(round_trip.names_actor);
  EXPECT_EQ(round_trip.imported, POSECAST_OK);
  EXPECT_EQ(round_trip.was_calibrated, 1);
  EXPECT_TRUE(round_trip.no_warnings);
  EXPECT_EQ(lifecycle.create_new, POSECAST_OK);
  EXPECT_EQ(lifecycle.create_again, POSECAST_ERROR_ALREADY_EXISTS);
  EXPECT_STREQ(lifecycle.create_again_error, "CreateActor('c-new'): actor 'c-new' already exists");
  EXPECT_EQ(lifecycle.create_bad_name, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(lifecycle.imported, POSECAST_OK);
  EXPECT_EQ(lifecycle.delete_new, POSECAST_OK);
  EXPECT_EQ(lifecycle.delete_new_was_calibrated, 1);
  EXPECT_TRUE(lifecycle.delete_new_json_names_it);
  EXPECT_EQ(lifecycle.delete_again, POSECAST_ERROR_NOT_FOUND);
  EXPECT_STREQ(lifecycle.delete_again_error, "DeleteActor('c-new'): no actor named 'c-new'");
  EXPECT_TRUE(lifecycle.delete_again_left_null);
  EXPECT_EQ(lifecycle.delete_null, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_STREQ(posecast_status_name(POSECAST_ERROR_ALREADY_EXISTS), "ALREADY_EXISTS");
  EXPECT_STREQ(posecast_status_name(POSECAST_ERROR_RESOURCE_EXHAUSTED), "RESOURCE_EXHAUSTED");

  for (int p = 0; p < synth::kNumCalibrationPoses; ++p) {
    ASSERT_EQ(summary.captures[p], POSECAST_OK) << "pose " << p << ": " << summary.error;
    EXPECT_EQ(summary.poses_captured_after[p], p + 1);
    EXPECT_GT(summary.hold_s[p], 0.5);
  }
  ASSERT_EQ(summary.finish, POSECAST_OK) << summary.error;
  EXPECT_TRUE(summary.applied);
  EXPECT_TRUE(summary.converged);
  EXPECT_EQ(summary.num_bones, static_cast<int>(synth::BoneNames(truth)->size()));
  EXPECT_EQ(summary.num_sensors, kNumSensorSites);
  EXPECT_LT(summary.rms_position_error_m, kRmsPositionTolM);
  const double femur = (*synth::BoneLengths(truth))[1];
  EXPECT_NEAR(summary.lfemur_length_m, femur, kLengthErrorTol * femur);
  EXPECT_GT(summary.lfemur_sd_m, 0.0);
  EXPECT_TRUE(summary.lfemur_observed);
  // Bone vectors: unit directions, the reported change is the angle to the model's direction,
  // and the calibrated femur points where the subject's does.
  EXPECT_TRUE(summary.directions_calibrated);
  const Eigen::Vector3d direction(summary.lfemur_direction[0], summary.lfemur_direction[1],
                                  summary.lfemur_direction[2]);
  const Eigen::Vector3d model_direction(summary.lfemur_model_direction[0],
                                        summary.lfemur_model_direction[1],
                                        summary.lfemur_model_direction[2]);
  EXPECT_NEAR(direction.norm(), 1.0, kUnitTol);
  EXPECT_NEAR(model_direction.norm(), 1.0, kUnitTol);
  const double change_deg =
      std::atan2(direction.cross(model_direction).norm(), direction.dot(model_direction)) * 180.0 /
      std::numbers::pi;
  EXPECT_NEAR(summary.lfemur_direction_change_deg, change_deg, kAngleConsistencyTolDeg);
  const Eigen::Vector3d true_direction = (*synth::BoneDirections(truth))[1];
  EXPECT_LT(
      std::acos(std::clamp(direction.dot(true_direction), -1.0, 1.0)) * 180.0 / std::numbers::pi,
      kDirectionErrorTolDeg);
  const SiteAttachment& head = sim->layout.site(SensorSite::kHead);
  EXPECT_STREQ(summary.head_site, "head");
  EXPECT_EQ(summary.head_joint, head.joint_name);
  const Eigen::Vector3d t(summary.head_offset.translation_m.x, summary.head_offset.translation_m.y,
                          summary.head_offset.translation_m.z);
  EXPECT_LE((t - head.offset.translation_m).norm(), kOffsetTranslationTolM);
  EXPECT_GT(summary.head_translation_sd_norm_m, 0.0);
  EXPECT_EQ(summary.bone_out_of_range, POSECAST_ERROR_OUT_OF_RANGE);
  EXPECT_EQ(summary.sensor_out_of_range, POSECAST_ERROR_OUT_OF_RANGE);
}

}  // namespace
}  // namespace posecast::testing
