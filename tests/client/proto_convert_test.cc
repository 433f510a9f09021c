#include "proto_convert.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"

namespace posecast::client::internal {
namespace {

namespace pb = posecast::v1;
using ::testing::HasSubstr;

void Vec(const Eigen::Vector3d& v, pb::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

// What a server sends for `skeleton` (written here independently of the SDK's reader).
pb::SkeletonInfo ServerSkeletonInfo(const Skeleton& skeleton) {
  pb::SkeletonInfo info;
  info.set_name(skeleton.name());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RawJoint& raw = skeleton.joint(j);
    pb::Joint* joint = info.add_joints();
    joint->set_name(raw.name);
    joint->set_parent(skeleton.parent(j));
    Vec(raw.offset_m, joint->mutable_offset_m());
    joint->mutable_pre_rotation()->set_w(raw.pre_rotation.w());
    joint->mutable_pre_rotation()->set_x(raw.pre_rotation.x());
    joint->mutable_pre_rotation()->set_y(raw.pre_rotation.y());
    joint->mutable_pre_rotation()->set_z(raw.pre_rotation.z());
    joint->set_rotation_order(
        static_cast<pb::EulerOrder>(static_cast<int>(raw.rotation_order) + 1));
    joint->set_first_dof(skeleton.first_dof(j));
    joint->set_dof_count(skeleton.dof_count(j));
  }
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    const Dof& dof = skeleton.dofs()[d];
    pb::Dof* out = info.add_dofs();
    out->set_name(skeleton.dof_names()[d]);
    out->set_type(static_cast<pb::DofType>(static_cast<int>(dof.type) + 1));
    out->set_joint(dof.joint);
    out->set_limit_min(dof.limit_min);
    out->set_limit_max(dof.limit_max);
  }
  for (int e = 0; e < skeleton.num_end_sites(); ++e) {
    pb::EndSite* site = info.add_end_sites();
    site->set_name(skeleton.end_site(e).name);
    site->set_parent(skeleton.end_site(e).parent);
    Vec(skeleton.end_site(e).offset_m, site->mutable_offset_m());
  }
  for (double v : skeleton.RestPose()) info.add_rest_pose(v);
  return info;
}

absl::StatusOr<ActorSkeleton> SkeletonFromProto(const pb::SkeletonInfo& info) {
  ActorSkeleton out;
  if (absl::Status read = FromProto(info, &out); !read.ok()) return read;
  return out;
}

// ---- invalid skeletons first ----------------------------------------------------------------

TEST(SkeletonFromProtoTest, RejectsUnspecifiedEulerOrder) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  info.mutable_joints(3)->set_rotation_order(pb::EULER_ORDER_UNSPECIFIED);
  EXPECT_THAT(SkeletonFromProto(info).status().message(),
              HasSubstr("joint 3 '" + info.joints(3).name() + "': expected an Euler order, got 0"));
}

TEST(SkeletonFromProtoTest, RejectsUnspecifiedDofType) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  info.mutable_dofs(7)->set_type(pb::DOF_TYPE_UNSPECIFIED);
  EXPECT_THAT(SkeletonFromProto(info).status().message(),
              HasSubstr("dof 7 '" + info.dofs(7).name() + "': expected a DOF type, got 0"));
}

TEST(SkeletonFromProtoTest, RejectsDofOfMissingJoint) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  info.mutable_dofs(0)->set_joint(1000);
  EXPECT_THAT(SkeletonFromProto(info).status().message(),
              HasSubstr("joint index 1000 out of range"));
}

TEST(SkeletonFromProtoTest, RejectsDofsNotGroupedByJoint) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  // Move the last DOF to the front: it still names a valid joint, but the wire order no longer
  // matches the pose layout BuildSkeleton derives.
  pb::Dof last = info.dofs(info.dofs_size() - 1);
  for (int d = info.dofs_size() - 1; d > 0; --d) *info.mutable_dofs(d) = info.dofs(d - 1);
  *info.mutable_dofs(0) = last;
  EXPECT_THAT(SkeletonFromProto(info).status().message(), HasSubstr("grouped by joint"));
}

TEST(SkeletonFromProtoTest, RejectsWhatBuildSkeletonRejects) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  info.mutable_joints(2)->set_name(info.joints(1).name());  // duplicate joint name
  const absl::Status status = SkeletonFromProto(info).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("skeleton '" + info.name() + "': "));
  EXPECT_THAT(status.message(), HasSubstr(info.joints(1).name()));
}

TEST(SkeletonFromProtoTest, RejectsEmptySkeleton) {
  pb::SkeletonInfo info;
  info.set_name("nothing");
  EXPECT_FALSE(SkeletonFromProto(info).ok());
}

// ---- valid ----------------------------------------------------------------------------------

TEST(SkeletonFromProtoTest, RoundTripKeepsTopologyAndForwardKinematics) {
  const Skeleton original = MakeDefaultSkeleton();
  pb::SkeletonInfo info = ServerSkeletonInfo(original);
  info.set_actor("alice");
  info.mutable_calibration()->set_calibrated(true);
  auto site = info.mutable_sensor_layout()->add_sites();
  site->set_site(pb::SENSOR_SITE_HEAD);
  site->set_joint("head");
  site->mutable_offset()->mutable_translation_m()->set_y(0.1);
  absl::StatusOr<ActorSkeleton> got = SkeletonFromProto(info);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->actor, "alice");
  EXPECT_TRUE(got->calibrated);
  std::string difference;
  EXPECT_TRUE(got->skeleton.SameTopology(original, &difference)) << difference;
  EXPECT_EQ(got->skeleton.num_end_sites(), original.num_end_sites());
  EXPECT_EQ(got->rest_pose, original.RestPose());
  ASSERT_EQ(got->sensor_sites.size(), 1u);
  EXPECT_EQ(got->sensor_sites[0].joint_name, "head");
  EXPECT_DOUBLE_EQ(got->sensor_sites[0].offset.translation_m.y(), 0.1);
  EXPECT_DOUBLE_EQ(got->sensor_sites[0].offset.rotation.w(), 1.0);  // unset → identity

  // A non-trivial pose gives the same global frames on both skeletons.
  std::vector<double> pose = original.RestPose();
  for (size_t d = 0; d < pose.size(); ++d) pose[d] += 0.05 * std::sin(1.7 * d);
  GlobalPose a(original), b(got->skeleton);
  ASSERT_TRUE(ForwardKinematics(original, std::span<const double>(pose), &a));
  ASSERT_TRUE(ForwardKinematics(got->skeleton, std::span<const double>(pose), &b));
  for (int j = 0; j < original.num_joints(); ++j) {
    EXPECT_LT((a.joints[j].translation_m - b.joints[j].translation_m).norm(), 1e-12) << j;
    EXPECT_LT(a.joints[j].rotation.angularDistance(b.joints[j].rotation), 1e-12) << j;
  }
  for (int e = 0; e < original.num_end_sites(); ++e) {
    EXPECT_LT((a.end_sites_m[e] - b.end_sites_m[e]).norm(), 1e-12) << e;
  }
}

TEST(SkeletonFromProtoTest, MissingRestPoseFallsBackToTheSkeletons) {
  const Skeleton original = MakeDefaultSkeleton();
  pb::SkeletonInfo info = ServerSkeletonInfo(original);
  info.clear_rest_pose();
  auto got = SkeletonFromProto(info);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->rest_pose, original.RestPose());
}

TEST(PoseFromProtoTest, CopiesFieldsAndComputesLatency) {
  pb::PoseFrame frame;
  frame.set_actor("bob");
  frame.set_sequence(17);
  frame.add_dof_values(0.5);
  frame.add_dof_values(-1.25);
  frame.mutable_root()->mutable_translation_m()->set_x(2.0);
  frame.mutable_root()->mutable_rotation()->set_w(1.0);
  frame.mutable_status()->set_sites_valid(5);
  frame.mutable_status()->set_sites_missing(1);
  frame.mutable_status()->set_prior_only(false);
  frame.mutable_status()->mutable_solver()->set_iterations(4);
  frame.mutable_timestamps()->set_capture_ns(1'000'000'000);
  frame.mutable_timestamps()->set_received_ns(1'000'200'000);
  frame.mutable_timestamps()->set_solved_ns(1'001'000'000);
  frame.mutable_timestamps()->set_sent_ns(1'001'100'000);
  frame.set_missed(3);
  frame.set_delivered_total(10);
  frame.set_missed_total(4);
  Pose pose;
  pose.global_joints.resize(5);  // stale contents from a previous frame must go
  FromProto(frame, 1'002'500'000, &pose);
  EXPECT_EQ(pose.actor, "bob");
  EXPECT_EQ(pose.sequence, 17u);
  EXPECT_EQ(pose.dof_values, (std::vector<double>{0.5, -1.25}));
  EXPECT_EQ(pose.root.translation_m.x(), 2.0);
  EXPECT_TRUE(pose.global_joints.empty());
  EXPECT_FALSE(pose.global_joints_from_server);
  EXPECT_EQ(pose.status.sites_valid, 5);
  EXPECT_EQ(pose.status.sites_missing, 1);
  EXPECT_EQ(pose.status.solver_iterations, 4);
  EXPECT_EQ(pose.times.received_ns, 1'000'200'000);
  EXPECT_EQ(pose.times.client_received_ns, 1'002'500'000);
  EXPECT_EQ(pose.missed, 3u);
  EXPECT_EQ(pose.delivered_total, 10u);
  EXPECT_EQ(pose.missed_total, 4u);
  EXPECT_NEAR(pose.latency_s, 2.5e-3, 1e-12);
}

TEST(PoseFromProtoTest, GlobalTransformsFromTheServer) {
  pb::PoseFrame frame;
  pb::Transform* t = frame.add_global_transforms();
  t->mutable_rotation()->set_w(0.0);
  t->mutable_rotation()->set_z(1.0);
  t->mutable_translation_m()->set_y(1.5);
  frame.add_global_transforms();  // unset: identity
  Pose pose;
  FromProto(frame, 0, &pose);
  ASSERT_EQ(pose.global_joints.size(), 2u);
  EXPECT_TRUE(pose.global_joints_from_server);
  EXPECT_EQ(pose.global_joints[0].rotation.z(), 1.0);
  EXPECT_EQ(pose.global_joints[0].translation_m.y(), 1.5);
  EXPECT_EQ(pose.global_joints[1].rotation.w(), 1.0);
}

TEST(PoseFromProtoTest, CaptureUnknownUsesTheReceiveTime) {
  pb::PoseFrame frame;
  frame.mutable_timestamps()->set_received_ns(5'000'000);
  Pose pose;
  FromProto(frame, 6'000'000, &pose);
  EXPECT_NEAR(pose.latency_s, 1e-3, 1e-12);
}

TEST(SensorFrameToProtoTest, SixSitesInOrderWithValidity) {
  SensorFrame frame;
  for (int s = 0; s < kNumSensorSites; ++s) {
    frame.sites[s].position_m = Eigen::Vector3d(s, 2.0 * s, -s);
    frame.sites[s].orientation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * s, Eigen::Vector3d::UnitY()));
  }
  frame.sites[4].position_valid = false;
  frame.sites[4].orientation_valid = false;
  frame.sites[5].orientation_valid = false;
  pb::SensorFrame out;
  ToProto(frame, "carol", 9, 123, &out);
  ToProto(frame, "carol", 10, 456, &out);  // reuse keeps exactly six sites
  EXPECT_EQ(out.actor(), "carol");
  EXPECT_EQ(out.sequence(), 10u);
  EXPECT_EQ(out.t_capture_ns(), 456);
  ASSERT_EQ(out.sites_size(), 6);
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_EQ(out.sites(s).position_m().y(), 2.0 * s);
    EXPECT_NEAR(out.sites(s).orientation().w(), std::cos(0.05 * s), 1e-12);
  }
  EXPECT_FALSE(out.sites(4).position_valid());
  EXPECT_EQ(out.sites(4).status(), pb::TRACKER_STATUS_NOT_TRACKING);
  EXPECT_TRUE(out.sites(5).position_valid());
  EXPECT_FALSE(out.sites(5).orientation_valid());
  EXPECT_EQ(out.sites(5).status(), pb::TRACKER_STATUS_OK);
}

TEST(SkeletonFromProtoTest, KeepsTheCalibrationState) {
  pb::SkeletonInfo info = ServerSkeletonInfo(MakeDefaultSkeleton());
  info.mutable_calibration()->set_calibrated(true);
  info.mutable_calibration()->set_calibrated_ns(1'700'000'000'123'456'789);
  info.mutable_calibration()->set_rms_position_error_m(0.0042);
  info.mutable_calibration()->set_rms_orientation_error_rad(0.031);
  absl::StatusOr<ActorSkeleton> got = SkeletonFromProto(info);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_TRUE(got->calibrated);
  EXPECT_EQ(got->calibrated_ns, 1'700'000'000'123'456'789);
  EXPECT_EQ(got->rms_position_error_m, 0.0042);
  EXPECT_EQ(got->rms_orientation_error_rad, 0.031);
}

TEST(CalibrationFromProtoTest, ImportAndExportKeepTheMisfits) {
  pb::ImportCalibrationResponse imported;
  imported.set_was_calibrated(true);
  imported.mutable_calibration()->set_calibrated_ns(17);
  imported.mutable_calibration()->set_rms_position_error_m(0.005);
  imported.mutable_calibration()->set_rms_orientation_error_rad(0.02);
  imported.add_warnings("not kept");
  ImportedCalibration in;
  FromProto(imported, &in);
  EXPECT_EQ(in, (ImportedCalibration{true, 17, {"not kept"}, 0.005, 0.02}));

  pb::ExportCalibrationResponse exported;
  exported.set_calibration_json("{}");
  exported.mutable_calibration()->set_calibrated_ns(18);
  exported.mutable_calibration()->set_rms_position_error_m(0.006);
  exported.mutable_calibration()->set_rms_orientation_error_rad(0.03);
  ExportedCalibration out;
  FromProto(exported, &out);
  EXPECT_EQ(out, (ExportedCalibration{"{}", 18, 0.006, 0.03}));
}

TEST(CalibrationFromProtoTest, ResultKeepsPoseResidualsAndSolveTime) {
  pb::CalibrationResult result;
  result.set_solve_s(1.25);
  pb::PoseResidual* r = result.add_pose_residuals();
  r->set_pose_index(3);
  r->set_name("arms_forward");
  r->set_round(1);
  for (int s = 0; s < kNumSensorSites; ++s) {
    r->add_position_residual_m(0.001 * s);
    r->add_orientation_residual_rad(s == 4 ? std::nan("") : 0.01 * s);
  }
  CalibrationOutcome outcome;
  FromProto(result, &outcome);
  EXPECT_EQ(outcome.solve_s, 1.25);
  ASSERT_EQ(outcome.pose_residuals.size(), 1u);
  const CalibrationPoseResidual& got = outcome.pose_residuals[0];
  EXPECT_EQ(got.pose_index, 3);
  EXPECT_EQ(got.name, "arms_forward");
  EXPECT_EQ(got.round, 1);
  ASSERT_EQ(got.position_residual_m.size(), 6u);
  ASSERT_EQ(got.orientation_residual_rad.size(), 6u);
  EXPECT_EQ(got.position_residual_m[5], 0.005);
  EXPECT_TRUE(std::isnan(got.orientation_residual_rad[4]));  // an invalid reading stays NaN
  EXPECT_EQ(got.orientation_residual_rad[2], 0.02);
}

TEST(TakeFromProtoTest, StatesAreEnumsNamedAsTheToolsPrintThem) {
  const std::pair<pb::TakeState, TakeState> states[] = {
      {pb::TAKE_RECORDING, TakeState::kRecording},
      {pb::TAKE_COMPLETE, TakeState::kComplete},
      {pb::TAKE_INTERRUPTED, TakeState::kInterrupted},
      {pb::TAKE_STATE_UNSPECIFIED, TakeState::kUnspecified},
      {static_cast<pb::TakeState>(9), TakeState::kUnspecified},  // a newer server's state
  };
  for (const auto& [wire, want] : states) {
    pb::TakeInfo take;
    take.set_state(wire);
    TakeInfo got;
    FromProto(take, &got);
    EXPECT_EQ(got.state, want) << static_cast<int>(wire);
  }
  EXPECT_EQ(TakeStateName(TakeState::kRecording), "recording");
  EXPECT_EQ(TakeStateName(TakeState::kComplete), "complete");
  EXPECT_EQ(TakeStateName(TakeState::kInterrupted), "interrupted");
  EXPECT_EQ(TakeStateName(TakeState::kUnspecified), "unspecified");
}

TEST(PublishAckTest, CountsAcceptsAndRejectsWithTheLastMessage) {
  PublisherStats stats;
  pb::PublishAck ack;
  ack.set_accepted(true);
  CountAck(ack, &stats);
  ack.set_accepted(false);
  ack.set_message("site 2: orientation |q|=0.5");
  CountAck(ack, &stats);
  EXPECT_EQ(stats, (PublisherStats{0, 2, 1, 1, "site 2: orientation |q|=0.5"}));
}

TEST(SubscribeRequestToProtoTest, ServerTransformsOnlyWhenBothAreAsked) {
  SubscribeOptions options;
  options.actor = "alice";
  options.server_queue_size = 16;
  options.wait_for_actor = false;
  options.global_transforms = true;
  pb::SubscribeRequest request;
  ToProto(options, &request);
  EXPECT_EQ(request.actor(), "alice");
  EXPECT_EQ(request.queue_size(), 16u);
  EXPECT_FALSE(request.wait_for_actor());
  EXPECT_FALSE(request.include_global_transforms());  // client-side FK
  options.server_global_transforms = true;
  ToProto(options, &request);
  EXPECT_TRUE(request.include_global_transforms());
}

TEST(FromGrpcStatusTest, KeepsCodeAndPrefixesTheMessage) {
  EXPECT_TRUE(FromGrpcStatus(grpc::Status::OK, "x").ok());
  const absl::Status s =
      FromGrpcStatus(grpc::Status(grpc::StatusCode::PERMISSION_DENIED, "no token"), "Subscribe");
  EXPECT_EQ(s.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(s.message(), "Subscribe: no token");
}

}  // namespace
}  // namespace posecast::client::internal
