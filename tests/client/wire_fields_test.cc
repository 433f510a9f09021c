// Every field of every posecast.v1 message is converted by the client SDK (proto_convert.h) or
// listed here as deliberately unconverted, with the reason (tests/common/wire_fields.h says how a
// field counts as converted). A new proto field fails ClientSide until it is converted or listed.
#include "tests/common/wire_fields.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/core/skeleton.h"
#include "proto_convert.h"

namespace posecast::client::internal {
namespace {

namespace pb = posecast::v1;
using ::testing::AllOf;
using ::testing::Contains;
using ::testing::HasSubstr;
using ::testing::Not;
using wire_fields::Check;
using wire_fields::CheckResult;
using wire_fields::Variants;
using wire_fields::WireSide;

const google::protobuf::FileDescriptor& WireFile() { return *pb::PoseFrame::descriptor()->file(); }

std::string Lines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& line : lines) out += "\n  " + line;
  return out;
}

// What a server sends for the default skeleton: every joint, DOF and end site, the rest pose,
// six sensor sites and a calibration (FromProto(SkeletonInfo) only accepts a valid skeleton).
pb::SkeletonInfo SampleSkeleton() {
  const Skeleton skeleton = MakeDefaultSkeleton();
  pb::SkeletonInfo info;
  info.set_name(skeleton.name());
  info.set_actor("alice");
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const RawJoint& raw = skeleton.joint(j);
    pb::Joint* joint = info.add_joints();
    joint->set_name(raw.name);
    joint->set_parent(skeleton.parent(j));
    joint->mutable_offset_m()->set_x(raw.offset_m.x());
    joint->mutable_offset_m()->set_y(raw.offset_m.y());
    joint->mutable_offset_m()->set_z(raw.offset_m.z());
    joint->mutable_pre_rotation()->set_w(raw.pre_rotation.w());
    joint->mutable_pre_rotation()->set_x(raw.pre_rotation.x());
    joint->mutable_pre_rotation()->set_y(raw.pre_rotation.y());
    joint->mutable_pre_rotation()->set_z(raw.pre_rotation.z());
    joint->set_rotation_order(
        static_cast<pb::EulerOrder>(static_cast<int>(raw.rotation_order) + 1));
    joint->set_first_dof(skeleton.first_dof(j));
    joint->set_dof_count(skeleton.dof_count(j));
    joint->set_bone_length_m(0.25);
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
    site->mutable_offset_m()->set_x(skeleton.end_site(e).offset_m.x());
    site->mutable_offset_m()->set_y(skeleton.end_site(e).offset_m.y());
    site->mutable_offset_m()->set_z(skeleton.end_site(e).offset_m.z());
  }
  for (double v : skeleton.RestPose()) info.add_rest_pose(v);
  for (int s = 0; s < kNumSensorSites; ++s) {
    pb::SiteAttachment* site = info.mutable_sensor_layout()->add_sites();
    site->set_site(static_cast<pb::SensorSite>(s + 1));
    site->set_joint(skeleton.joint_name(s));
    site->set_joint_index(s);
    site->mutable_offset()->mutable_rotation()->set_w(1.0);
  }
  info.mutable_calibration()->set_calibrated(true);
  info.mutable_calibration()->set_calibrated_ns(1'700'000'000'000'000'000);
  return info;
}

// Publisher::Send's arguments.
struct PublishedFrame {
  SensorFrame frame;
  std::string actor = "carol";
  uint64_t sequence = 9;
  int64_t t_capture_ns = 123;
};

template <typename T, typename M>
T From(const M& message) {
  T out{};
  FromProto(message, &out);
  return out;
}

// The client SDK's side: every converter of proto_convert.h on the message it reads or fills,
// and what the SDK leaves unconverted.
WireSide ClientSide() {
  WireSide side("client");
  side.FromProto(pb::ActorInfo(), From<ActorInfo, pb::ActorInfo>)
      .FromProto(pb::ListActorsResponse(), From<std::vector<ActorInfo>, pb::ListActorsResponse>)
      .FromProto(pb::DeleteActorResponse(), From<DeletedActor, pb::DeleteActorResponse>)
      .FromProto(SampleSkeleton(),
                 [](const pb::SkeletonInfo& info) -> absl::StatusOr<ActorSkeleton> {
                   ActorSkeleton out;
                   if (absl::Status read = FromProto(info, &out); !read.ok()) return read;
                   return out;
                 })
      .FromProto(pb::StartCalibrationResponse(),
                 From<CalibrationSessionInfo, pb::StartCalibrationResponse>)
      .FromProto(pb::CapturePoseResponse(), From<CapturedPose, pb::CapturePoseResponse>)
      .FromProto(pb::CalibrationResult(), From<CalibrationOutcome, pb::CalibrationResult>)
      .FromProto(pb::ResetCalibrationResponse(), From<bool, pb::ResetCalibrationResponse>)
      .FromProto(pb::ImportCalibrationResponse(),
                 From<ImportedCalibration, pb::ImportCalibrationResponse>)
      .FromProto(pb::ExportCalibrationResponse(),
                 From<ExportedCalibration, pb::ExportCalibrationResponse>)
      .FromProto(pb::TakeInfo(), From<TakeInfo, pb::TakeInfo>)
      .FromProto(pb::ListTakesResponse(), From<std::vector<TakeInfo>, pb::ListTakesResponse>)
      .FromProto(pb::DeleteTakeResponse(), From<TakeInfo, pb::DeleteTakeResponse>)
      .FromProto(pb::PoseFrame(),
                 [](const pb::PoseFrame& frame) {
                   Pose pose;
                   FromProto(frame, 1'000'000'000, &pose);
                   return pose;
                 })
      .FromProto(
          [] {
            pb::PublishAck ack;  // a reject: its message is kept
            ack.set_reason(pb::REJECT_REASON_NON_FINITE);
            ack.set_message("site 2: position is NaN");
            return ack;
          }(),
          [](const pb::PublishAck& ack) {
            PublisherStats stats;
            CountAck(ack, &stats);
            return stats;
          });

  const Variants<PublishedFrame> frame_variants = {
      {"actor", [](PublishedFrame* f) { f->actor = "dave"; }},
      {"sequence", [](PublishedFrame* f) { ++f->sequence; }},
      {"t_capture_ns", [](PublishedFrame* f) { ++f->t_capture_ns; }},
      {"position",
       [](PublishedFrame* f) { f->frame.sites[1].position_m += Eigen::Vector3d(1, 2, 3); }},
      {"orientation",
       [](PublishedFrame* f) {
         f->frame.sites[1].orientation =
             Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized());
       }},
      {"position invalid", [](PublishedFrame* f) { f->frame.sites[1].position_valid = false; }},
      {"orientation invalid",
       [](PublishedFrame* f) { f->frame.sites[1].orientation_valid = false; }},
      // The tracker status follows from the validity flags (the SDK's SensorFrame has none).
      {"site lost",
       [](PublishedFrame* f) {
         f->frame.sites[1].position_valid = false;
         f->frame.sites[1].orientation_valid = false;
       }},
  };
  side.ToProto(PublishedFrame{}, frame_variants, [](const PublishedFrame& f, pb::SensorFrame* out) {
    ToProto(f.frame, f.actor, f.sequence, f.t_capture_ns, out);
  });
  SubscribeOptions subscribe;
  subscribe.actor = "alice";
  const Variants<SubscribeOptions> subscribe_variants = {
      {"actor", [](SubscribeOptions* o) { o->actor = "bob"; }},
      {"server global transforms",
       [](SubscribeOptions* o) { o->global_transforms = o->server_global_transforms = true; }},
      {"server queue size", [](SubscribeOptions* o) { o->server_queue_size = 8; }},
      {"wait for actor", [](SubscribeOptions* o) { o->wait_for_actor = !o->wait_for_actor; }},
  };
  side.ToProto(subscribe, subscribe_variants,
               [](const SubscribeOptions& o, pb::SubscribeRequest* out) { ToProto(o, out); });

  // What the server sends that the SDK's types do not keep.
  side.Unconverted("posecast.v1.Joint.first_dof",
                   "redundant with Dof.joint: BuildSkeleton derives each joint's DOF range (and "
                   "FromProto checks the DOF names and count against it)")
      .Unconverted("posecast.v1.Joint.dof_count", "redundant with Dof.joint, as first_dof")
      .Unconverted("posecast.v1.Joint.bone_length_m",
                   "core's Skeleton keeps no bone length: it follows from the child joints' "
                   "offsets")
      .Unconverted("posecast.v1.SiteAttachment.site",
                   "the sites arrive in SensorSite order (SensorLayout.sites); the SDK keeps "
                   "them by position")
      .Unconverted("posecast.v1.SiteAttachment.joint_index",
                   "redundant with the joint's name (Skeleton::FindJoint)")
      .Unconverted("posecast.v1.SensorOffsetUncertainty.site",
                   "in SensorSite order like the layout; CalibrationOutcome keeps the sigmas by "
                   "position")
      .Unconverted("posecast.v1.ImportCalibrationResponse.calibration.calibrated",
                   "always true in a successful import")
      .Unconverted("posecast.v1.ExportCalibrationResponse.calibration.calibrated",
                   "always true: exporting an uncalibrated actor fails")
      .Unconverted("posecast.v1.PoseFrame.sensors.status",
                   "Pose::sensors keeps position_valid / orientation_valid, which say the same")
      .Unconverted("posecast.v1.PoseStatus.neighbours",
                   "synthesis diagnostics: the SDK's PoseStatus keeps a renderer's summary "
                   "(iterations, final cost, convergence, position error, synth_total_s)")
      .Unconverted("posecast.v1.PoseStatus.knn_s", "synthesis time split, as neighbours")
      .Unconverted("posecast.v1.PoseStatus.model_s", "synthesis time split, as neighbours")
      .Unconverted("posecast.v1.PoseStatus.solve_s", "synthesis time split, as neighbours")
      .Unconverted("posecast.v1.SolverStats.initial_cost", "solver diagnostics, as neighbours")
      .Unconverted("posecast.v1.SolverStats.control_cost", "solver diagnostics, as neighbours")
      .Unconverted("posecast.v1.SolverStats.prior_cost", "solver diagnostics, as neighbours")
      .Unconverted("posecast.v1.SolverStats.sites_used",
                   "solver diagnostics (PoseStatus.sites_valid has the count)")
      .Unconverted("posecast.v1.PublishAck.actor", "echoes the frame's (one actor per Publisher)")
      .Unconverted("posecast.v1.PublishAck.sequence",
                   "echoes the frame's; acks come in send order and the Publisher counts them")
      .Unconverted("posecast.v1.PublishAck.reason",
                   "PublisherStats keeps the reject's message (last_reject), which says what was "
                   "wrong; posecast-agent's uplink counts rejects by reason itself")
      .Unconverted("posecast.v1.PublishAck.t_received_ns",
                   "per frame; subscribers get it as PoseFrame.timestamps.received_ns")
      .Unconverted("posecast.v1.PublishAck.actor_frames_dropped",
                   "the actor's running count, also ActorInfo.frames_dropped (GetActor)")
      .Unconverted("posecast.v1.TakeChunk.data",
                   "Client::DownloadTake writes it to PATH.part: a file's bytes, not a value")
      .Unconverted("posecast.v1.TakeChunk.offset",
                   "Client::DownloadTake checks it against the bytes received so far")
      .Unconverted("posecast.v1.TakeChunk.total_bytes",
                   "Client::DownloadTake returns it (TakeDownload.bytes, on_progress)");

  // Requests the Client methods fill from their arguments where they make the call.
  for (const char* field : {"GetActorRequest.actor",
                            "CreateActorRequest.actor",
                            "DeleteActorRequest.actor",
                            "GetSkeletonRequest.actor",
                            "StartCalibrationRequest.actor",
                            "CapturePoseRequest.session_id",
                            "CapturePoseRequest.pose_index",
                            "CapturePoseRequest.frames",
                            "CapturePoseRequest.timeout_ms",
                            "CapturePoseRequest.round",
                            "FinishCalibrationRequest.session_id",
                            "FinishCalibrationRequest.apply",
                            "CancelCalibrationRequest.session_id",
                            "ResetCalibrationRequest.actor",
                            "ImportCalibrationRequest.actor",
                            "ImportCalibrationRequest.calibration_json",
                            "ExportCalibrationRequest.actor",
                            "StartTakeRequest.actor",
                            "StartTakeRequest.name",
                            "StopTakeRequest.take",
                            "ListTakesRequest.actor",
                            "DownloadTakeRequest.take",
                            "DownloadTakeRequest.file",
                            "DownloadTakeRequest.offset",
                            "DownloadTakeRequest.check_crc32",
                            "DeleteTakeRequest.take"}) {
    const std::string request = std::string(field).substr(0, std::string(field).find("Request"));
    side.Unconverted(std::string("posecast.v1.") + field,
                     "a request: Client::" + request + " sets it from its arguments");
  }

  for (const char* message : {"posecast.v1.WatchStatsRequest", "posecast.v1.ServerStats",
                              "posecast.v1.StageStats", "posecast.v1.RejectCount"}) {
    side.Unused(message, "the SDK has no WatchStats call");
  }
  return side;
}

TEST(WireFieldsTest, EveryFieldIsConvertedByTheClientOrListed) {
  const CheckResult result = Check(WireFile(), ClientSide());
  EXPECT_TRUE(result.problems.empty()) << Lines(result.problems);
  EXPECT_GT(result.converted, 200);  // the walk went through every converter's fields
}

// ---- the check itself ------------------------------------------------------------------------

TEST(WireFieldsTest, AFieldTheConverterDropsIsReported) {
  WireSide side("test");
  side.FromProto(pb::TakeFile(), [](const pb::TakeFile& f) { return f.name(); });
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("test: posecast.v1.TakeFile.bytes: not converted")))
      << Lines(result.problems);
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.TakeFile.name"))));
  EXPECT_EQ(result.converted, 1);
}

TEST(WireFieldsTest, AFieldTheConverterChecksCountsAsConverted) {
  WireSide side("test");
  side.FromProto(pb::TakeFile(), [](const pb::TakeFile& f) -> absl::StatusOr<std::string> {
    if (f.bytes() != 0) return absl::InvalidArgumentError("bytes must be 0");
    return f.name();
  });
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.TakeFile."))))
      << Lines(result.problems);
  EXPECT_EQ(result.converted, 2);
}

TEST(WireFieldsTest, ARoundTripThatLosesAFieldIsReported) {
  // A side with both directions registers ToProto(FromProto(m)): the message must come back.
  WireSide side("test");
  side.FromProto(pb::TakeFile(), [](const pb::TakeFile& f) {
    pb::TakeFile back;
    back.set_name(f.name());  // bytes lost on the way
    return back;
  });
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("test: posecast.v1.TakeFile.bytes: not converted")))
      << Lines(result.problems);
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.TakeFile.name"))));
}

TEST(WireFieldsTest, ASampleThatDoesNotConvertIsReported) {
  WireSide side("test");
  side.FromProto(pb::TakeFile(), [](const pb::TakeFile&) -> absl::StatusOr<int> {
    return absl::InvalidArgumentError("never");
  });
  EXPECT_THAT(Check(WireFile(), side).problems,
              Contains(AllOf(HasSubstr("FromProto(posecast.v1.TakeFile): the sample"),
                             HasSubstr("does not convert: INVALID_ARGUMENT: never"))));
}

TEST(WireFieldsTest, AListedFieldThatConvertsIsReported) {
  WireSide side("test");
  side.FromProto(pb::TakeFile(), From<TakeFile, pb::TakeFile>)
      .Unconverted("posecast.v1.TakeFile.bytes", "not needed");
  EXPECT_THAT(Check(WireFile(), side).problems,
              Contains(HasSubstr("posecast.v1.TakeFile.bytes: listed as unconverted "
                                 "(posecast.v1.TakeFile.bytes: not needed), but "
                                 "FromProto(posecast.v1.TakeFile) converts it")));
}

TEST(WireFieldsTest, APathListingCoversThatPathOnly) {
  // Both responses hold a CalibrationState; the converters below drop `calibrated` from both,
  // and only the import's path is listed.
  WireSide side("test");
  side.FromProto(pb::ImportCalibrationResponse(),
                 From<ImportedCalibration, pb::ImportCalibrationResponse>)
      .FromProto(pb::ExportCalibrationResponse(),
                 From<ExportedCalibration, pb::ExportCalibrationResponse>)
      .Unconverted("posecast.v1.ImportCalibrationResponse.calibration.calibrated", "always true");
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Not(Contains(HasSubstr("ImportCalibrationResponse.calibration.calibrated"))));
  EXPECT_THAT(result.problems,
              Contains(HasSubstr(
                  "posecast.v1.ExportCalibrationResponse.calibration.calibrated: not converted")));
}

TEST(WireFieldsTest, AMessageNoConverterReachesIsReported) {
  WireSide side("test");
  side.Unconverted("posecast.v1.TakeChunk.data", "streamed to disk");
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("test: posecast.v1.WatchStatsRequest: no converter reaches it "
                                 "and it is not listed (fields interval_ms, include_actors)")));
  // A message partly listed reports the fields that are not.
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.TakeChunk.offset: no converter reaches it")));
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.TakeChunk.data"))));
  // Messages without fields have nothing to convert.
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.ListActorsRequest"))));
}

TEST(WireFieldsTest, StaleListingsAreReported) {
  WireSide side("test");
  side.FromProto(pb::TakeFile(), From<TakeFile, pb::TakeFile>)
      .Unconverted("posecast.v1.TakeFile.colour", "no such field")
      .Unconverted("posecast.v1.TakeInfo.files.name", "no converter of TakeInfo here")
      .Unused("posecast.v1.TakeFile", "but FromProto(TakeFile) reaches it")
      .Unused("posecast.v1.NoSuchMessage", "typo");
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.TakeFile.colour: listed as unconverted, but names "
                                 "no field or path")));
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.TakeInfo.files.name: listed as unconverted, but "
                                 "covers nothing")));
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.TakeFile: listed as unused (but FromProto(TakeFile) "
                                 "reaches it), but a converter reaches it")));
  EXPECT_THAT(
      result.problems,
      Contains(HasSubstr("posecast.v1.NoSuchMessage: listed as unused, but is no message")));
}

TEST(WireFieldsTest, AToProtoFieldNoVariantChangesIsReported) {
  WireSide side("test");
  SubscribeOptions options;
  options.actor = "alice";
  side.ToProto(options,
               Variants<SubscribeOptions>{
                   {"actor", [](SubscribeOptions* o) { o->actor = "bob"; }},
                   {"queue", [](SubscribeOptions* o) { o->server_queue_size = 3; }},
                   // Not sent: the server sends transforms only when both are set.
                   {"client transforms", [](SubscribeOptions* o) { o->global_transforms = true; }},
               },
               [](const SubscribeOptions& o, pb::SubscribeRequest* out) { ToProto(o, out); });
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.SubscribeRequest.include_global_transforms: not "
                                 "converted (ToProto(posecast.v1.SubscribeRequest) (no variant "
                                 "changes it)")));
  EXPECT_THAT(result.problems,
              Contains(HasSubstr("posecast.v1.SubscribeRequest.wait_for_actor: not converted")));
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("SubscribeRequest.actor"))));
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("SubscribeRequest.queue_size"))));
}

TEST(WireFieldsTest, AFieldNoFilledInputSetsIsReported) {
  // ToProtoFills: a leaf is converted when some input's message sets it, here only the second's.
  WireSide side("test");
  side.ToProtoFills(std::vector<std::string>{"motion.bvh", "frames.csv"},
                    [](const std::string& name, pb::TakeFile* out) {
                      out->set_name(name);
                      if (name == "frames.csv") out->set_bytes(20);
                    });
  const CheckResult result = Check(WireFile(), side);
  EXPECT_THAT(result.problems, Not(Contains(HasSubstr("posecast.v1.TakeFile."))))
      << Lines(result.problems);
  EXPECT_EQ(result.converted, 2);

  // A leaf is judged per path: a nested file's bytes left unset are reported, even though the
  // take's own figures are set.
  WireSide dropped("test");
  dropped.ToProtoFills(std::vector<std::string>{"walk-1"},
                       [](const std::string& take, pb::TakeInfo* out) {
                         out->set_take(take);
                         out->set_frames(13);
                         out->add_files()->set_name("motion.bvh");
                       });
  const CheckResult lost = Check(WireFile(), dropped);
  EXPECT_THAT(lost.problems,
              Contains(HasSubstr("test: posecast.v1.TakeInfo.files.bytes: not converted "
                                 "(ToProto(posecast.v1.TakeInfo) (no input's message sets it)")))
      << Lines(lost.problems);
  EXPECT_THAT(lost.problems, Not(Contains(HasSubstr("posecast.v1.TakeInfo.files.name"))));
  EXPECT_THAT(lost.problems, Not(Contains(HasSubstr("posecast.v1.TakeInfo.frames:"))));
  EXPECT_THAT(lost.problems, Contains(HasSubstr("posecast.v1.TakeInfo.actor: not converted")));
}

}  // namespace
}  // namespace posecast::client::internal
