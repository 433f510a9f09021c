// The server's wire converters (posecast/server/wire_convert.h), enumerated on the shared wire
// harness (tests/common/wire_fields.h): every field of every posecast.v1 message is written or
// read by one of them or listed in ServerSide as deliberately unconverted, with the reason, and
// every response message of posecast.v1.PoseCast is made by one of them (or is listed with what
// makes it). The converters of rich values (skeletons, calibrations, stats) are registered with
// ToProtoFills on inputs whose every member is set, so a field added to the .proto without a
// converter line fails here. Values are checked where the conversion is more than a copy (units,
// enums, nesting); FromProto(SensorFrame) is checked against its refusals.
#include "posecast/server/wire_convert.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "google/protobuf/descriptor.h"
#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "tests/common/wire_fields.h"

namespace posecast::server {
namespace {

namespace pb = google::protobuf;

using wire_fields::Check;
using wire_fields::CheckResult;
using wire_fields::WireSide;

std::string Lines(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& line : lines) out += "\n  " + line;
  return out;
}

const Skeleton& DefaultSkeleton() {
  static const Skeleton* skeleton = new Skeleton(MakeDefaultSkeleton());
  return *skeleton;
}

const SensorLayout& DefaultLayout() {
  static const SensorLayout* layout =
      new SensorLayout(*SensorLayout::DefaultFor(DefaultSkeleton()));
  return *layout;
}

// The default layout with every sensor's offset turned a little, as a calibration leaves it
// (the default offsets have no rotation about x, y or z).
const SensorLayout& CalibratedLayout() {
  static const SensorLayout* layout = [] {
    std::array<SiteAttachment, kNumSensorSites> sites = DefaultLayout().sites();
    for (int s = 0; s < kNumSensorSites; ++s) {
      sites[s].offset.rotation = Eigen::Quaterniond(
          Eigen::AngleAxisd(0.1 * (s + 1), Eigen::Vector3d(1.0, 2.0, 3.0).normalized()));
    }
    return new SensorLayout(*SensorLayout::Create(DefaultSkeleton(), sites));
  }();
  return *layout;
}

// A calibrated body: the default skeleton and the calibrated layout, every figure set.
std::shared_ptr<const ActorBody> Body() {
  auto body = std::make_shared<ActorBody>();
  body->skeleton = DefaultSkeleton();
  body->layout = CalibratedLayout();
  body->calibrated_ns = 1'700'000'000'000'000'000;
  body->rms_position_error_m = 0.012;
  body->rms_orientation_error_rad = 0.034;
  body->file_text = "{\"calibration\": true}";
  return body;
}

ActorSnapshot Snapshot() {
  return ActorSnapshot{.name = "alice",
                       .publishers = 1,
                       .subscribers = 2,
                       .frames_received = 3,
                       .frames_rejected = 4,
                       .frames_dropped = 5,
                       .frames_synthesized = 6,
                       .last_sequence = 7,
                       .last_frame_ns = 8,
                       .created_ns = 9,
                       .calibrated = true,
                       .recording_take = "walk-1"};
}

TakeInfo Take() {
  TakeInfo info;
  info.take = "walk-1";
  info.actor = "alice";
  info.state = TakeState::kInterrupted;
  info.started_unix_ns = 11;
  info.stopped_unix_ns = 12;
  info.frames = 13;
  info.dropped = 14;
  info.frame_time_s = 0.025;
  info.end_reason = "the server stopped";
  info.calibrated = true;
  info.sensor_frames = 15;
  info.sensor_frames_dropped = 16;
  info.filled_frames = 17;
  info.timeline_breaks = 18;
  info.files = {{"motion.bvh", 19}, {"frames.csv", 20}};
  return info;
}

// A finished calibration with every figure set (two bones, six sensors, two observations).
FinishOutcome Finished() {
  FinishOutcome outcome;
  outcome.applied = true;
  synth::CalibrationResult& r = outcome.result;
  r.skeleton = DefaultSkeleton();
  r.layout = DefaultLayout();
  r.bone_names = {"lfemur", "rfemur"};
  r.bone_lengths_m = {0.41, 0.42};
  r.bone_length_sd_m = {0.01, 0.02};
  r.prior_lengths_m = {0.40, 0.43};
  r.bone_directions = {Eigen::Vector3d(0.1, -0.9, 0.2), Eigen::Vector3d(-0.1, -0.9, 0.2)};
  r.prior_directions = {Eigen::Vector3d(0.05, -1.0, 0.1), Eigen::Vector3d(-0.05, -1.0, -0.1)};
  r.bone_direction_change_deg = {3.0, 4.0};
  r.bone_direction_sd_deg = {0.5, 0.6};
  r.bone_observed = {true, false};
  r.directions_calibrated = true;
  for (int s = 0; s < kNumSensorSites; ++s) {
    synth::SensorCalibration& c = r.sensors[s];
    c.site = kAllSensorSites[s];
    c.joint = DefaultLayout().site(kAllSensorSites[s]).joint_name;
    c.offset.translation_m = Eigen::Vector3d(0.01 * (s + 1), 0.02, -0.03);
    c.offset.rotation = Eigen::Quaterniond(
        Eigen::AngleAxisd(0.1 * (s + 1), Eigen::Vector3d(1.0, 2.0, 3.0).normalized()));
    c.translation_sd_m = Eigen::Vector3d(0.001, 0.002, 0.003);
    c.rotation_sd_deg = 1.5;
  }
  r.observations.resize(2);
  r.observations[0].pose = 0;
  r.observations[1].pose = 1;
  r.observations[1].round = 1;
  r.position_residual_mm.assign(2, {1, 2, 3, 4, 5, 6});
  r.orientation_residual_deg.assign(2, {0.5, 1, 1.5, 2, 2.5, 3});
  r.rms_position_mm = 4.0;
  r.rms_orientation_deg = 2.0;
  r.converged = true;
  r.iterations = 12;
  r.termination = "function tolerance reached";
  r.solve_seconds = 0.25;
  r.warnings = {"pose 3 was held briefly"};
  return outcome;
}

// An actor with one frame superseded in its input queue (actor_frames_dropped 1).
std::shared_ptr<Actor> ActorWithADrop() {
  auto actor = std::make_shared<Actor>("alice", 1, /*input_queue_frames=*/1);
  PendingFrame pending;
  pending.sequence = 1;
  actor->Ingest(pending, 1);
  pending.sequence = 2;
  actor->Ingest(pending, 1);  // supersedes the first: one dropped
  return actor;
}

// ToProto(IngestResult, frame, received_ns)'s arguments.
struct Ack {
  Engine::IngestResult result;
  v1::SensorFrame frame;
  int64_t received_ns = 777;
};

Ack Ack42(Engine::IngestResult result) {
  Ack ack;
  ack.result = std::move(result);
  ack.frame.set_actor("alice");
  ack.frame.set_sequence(42);
  return ack;
}

Ack Rejected() {
  return Ack42({.reason = v1::REJECT_REASON_STALE_SEQUENCE,
                .message = "sequence 42 after 43",
                .actor = ActorWithADrop()});
}

Ack Accepted() {
  Engine::IngestResult ok;
  ok.actor = ActorWithADrop();
  return Ack42(std::move(ok));
}

Engine::Deleted Deleted() {
  return Engine::Deleted{.was_calibrated = true,
                         .calibration_json = "{}",
                         .subscribers_ended = 2,
                         .calibration_sessions_cancelled = 1};
}

CalibrationSessions::Started Started() {
  return {.session_id = "s-1",
          .poses = {{"t_pose", "arms out", {0.0, 1.0}}, {"a_pose", "arms down", {2.0, 3.0}}}};
}

CaptureOutcome Captured() {
  return CaptureOutcome{.pose_index = 3,
                        .round = 1,
                        .frames_used = 40,
                        .poses_captured = 4,
                        .poses_remaining = 4,
                        .holds_captured = 12,
                        .hold_s = 1.0};
}

Engine::Imported Imported() {
  return Engine::Imported{.was_calibrated = true,
                          .body = Body(),
                          .saved = absl::PermissionDeniedError("state/alice.json: read-only"),
                          .warnings = {"a calibration session of 'alice' ended"}};
}

// ToProto(StatsInterval, ServiceMetrics)'s arguments: two snapshots 2 s apart, every counter,
// gauge, reject kind and stage counted, one actor.
struct Stats {
  std::shared_ptr<ServiceMetrics> metrics = std::make_shared<ServiceMetrics>();
  StatsInterval interval;
};

Stats TwoSnapshots() {
  Stats s;
  ServiceMetrics& metrics = *s.metrics;
  metrics.actors.Set(1);
  metrics.subscribers.Set(2);
  metrics.workers.Set(3);
  metrics.frames_dropped.Add(4);
  metrics.frames_missed.Add(5);
  for (int k = 0; k <= static_cast<int>(RejectKind::kNotReady); ++k) metrics.rejects[k].Add(k + 1);
  s.interval.start_ns = 1'000'000'000;
  s.interval.serving = true;
  s.interval.actors = {Snapshot()};
  s.interval.previous = metrics.Snapshot(2'000'000'000);
  metrics.frames_in.Add(40);
  metrics.frames_out.Add(80);
  for (int i = 0; i < static_cast<int>(Stage::kCount); ++i) metrics.stages[i].Observe(0.001);
  s.interval.now = metrics.Snapshot(4'000'000'000);
  return s;
}

// A frame FromProto(SensorFrame) accepts: six tracking sites, the first DEGRADED (the next
// status, NOT_TRACKING, makes its readings invalid).
v1::SensorFrame GoodFrame() {
  v1::SensorFrame in;
  in.set_actor("alice");
  for (int s = 0; s < kNumSensorSites; ++s) {
    v1::SiteReading* r = in.add_sites();
    r->set_status(s == 0 ? v1::TRACKER_STATUS_DEGRADED : v1::TRACKER_STATUS_OK);
    r->set_position_valid(true);
    r->set_orientation_valid(true);
    r->mutable_position_m()->set_x(0.1 * s);
    r->mutable_position_m()->set_y(1.0);
    r->mutable_orientation()->set_w(1.0);
  }
  return in;
}

// The core frame FromProto(SensorFrame) makes, flattened (SensorFrame has no ==), or the reject.
absl::StatusOr<std::vector<double>> Ingested(const v1::SensorFrame& in) {
  SensorFrame out;
  std::string message;
  const v1::RejectReason reason = FromProto(in, 2'500'000'000, &out, &message);
  if (reason != v1::REJECT_REASON_UNSPECIFIED) {
    return absl::InvalidArgumentError(v1::RejectReason_Name(reason) + ": " + message);
  }
  std::vector<double> flat = {out.time_s};
  for (const SiteReading& r : out.sites) {
    flat.insert(flat.end(),
                {r.position_m.x(), r.position_m.y(), r.position_m.z(), r.orientation.w(),
                 r.orientation.x(), r.orientation.y(), r.orientation.z(),
                 r.position_valid ? 1.0 : 0.0, r.orientation_valid ? 1.0 : 0.0});
  }
  return flat;
}

RigidTransform Turned() {
  return RigidTransform{.rotation = Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5),
                        .translation_m = Eigen::Vector3d(1.5, -2.0, 0.25)};
}

TEST(WireConvertTest, GeometryInTheWiresUnits) {
  v1::Transform t;
  ToProto(Turned(), &t);
  EXPECT_EQ(t.rotation().w(), 0.5);
  EXPECT_EQ(t.rotation().y(), -0.5);
  EXPECT_EQ(t.translation_m().x(), 1.5);
  EXPECT_EQ(t.translation_m().z(), 0.25);
}

TEST(WireConvertTest, ASensorFrameIsConvertedOrRefusedNamingWhatIsWrong) {
  const v1::SensorFrame in = GoodFrame();
  SensorFrame out;
  std::string message;
  ASSERT_EQ(FromProto(in, 2'500'000'000, &out, &message), v1::REJECT_REASON_UNSPECIFIED) << message;
  EXPECT_DOUBLE_EQ(out.time_s, 2.5);
  EXPECT_DOUBLE_EQ(out.sites[3].position_m.x(), 0.3);
  EXPECT_TRUE(out.sites[3].position_valid);

  v1::SensorFrame five = in;
  five.mutable_sites()->RemoveLast();
  EXPECT_EQ(FromProto(five, 0, &out, &message), v1::REJECT_REASON_WRONG_SITE_COUNT);
  EXPECT_EQ(message, "expected 6 sites, got 5");
  v1::SensorFrame unnamed = in;
  unnamed.set_actor("");
  EXPECT_EQ(FromProto(unnamed, 0, &out, &message), v1::REJECT_REASON_INVALID_ACTOR_NAME);
  EXPECT_THAT(message, ::testing::HasSubstr("got 0 characters"));
  v1::SensorFrame skewed = in;
  skewed.mutable_sites(2)->mutable_orientation()->set_w(3.0);
  EXPECT_EQ(FromProto(skewed, 0, &out, &message), v1::REJECT_REASON_NON_UNIT_QUATERNION);
  v1::SensorFrame nan = in;
  nan.mutable_sites(1)->mutable_position_m()->set_z(std::nan(""));
  EXPECT_EQ(FromProto(nan, 0, &out, &message), v1::REJECT_REASON_NON_FINITE);
}

TEST(WireConvertTest, EveryFramesRejectReasonRoundTripsThroughItsMetricsKind) {
  for (int k = 0; k <= static_cast<int>(RejectKind::kNotReady); ++k) {
    const RejectKind kind = static_cast<RejectKind>(k);
    const v1::RejectReason reason = ToProto(kind);
    EXPECT_NE(reason, v1::REJECT_REASON_UNSPECIFIED) << RejectKindName(kind);
    EXPECT_EQ(FromProto(reason), kind) << RejectKindName(kind);
  }
  EXPECT_EQ(ToProto(RejectKind::kPermissionDenied), v1::REJECT_REASON_UNSPECIFIED);
  EXPECT_EQ(FromProto(v1::REJECT_REASON_UNSPECIFIED), RejectKind::kNotReady);
}

TEST(WireConvertTest, APublishAckCarriesTheFramesIdentityAndTheOutcome) {
  const Ack reject = Rejected();
  ASSERT_EQ(reject.result.actor->frames_dropped(), 1u);
  v1::PublishAck rejected;
  ToProto(reject.result, reject.frame, reject.received_ns, &rejected);
  EXPECT_FALSE(rejected.accepted());
  EXPECT_EQ(rejected.sequence(), 42u);
  EXPECT_EQ(rejected.t_received_ns(), 777);
  EXPECT_EQ(rejected.actor_frames_dropped(), 1u);
  v1::PublishAck accepted;
  const Ack ok = Accepted();
  ToProto(ok.result, ok.frame, ok.received_ns, &accepted);
  EXPECT_TRUE(accepted.accepted());
  EXPECT_EQ(accepted.reason(), v1::REJECT_REASON_UNSPECIFIED);
}

TEST(WireConvertTest, ActorsWithAndWithoutTheirSkeleton) {
  v1::ActorInfo info;
  ToProto(Snapshot(), &DefaultSkeleton(), &info);
  EXPECT_EQ(info.recording_take(), "walk-1");
  EXPECT_EQ(info.num_dofs(), DefaultSkeleton().num_dofs());
  v1::ActorInfo loading;
  ToProto(Snapshot(), nullptr, &loading);
  EXPECT_EQ(loading.skeleton_name(), "");
  EXPECT_EQ(loading.num_dofs(), 0);

  v1::DeleteActorResponse deleted;
  ToProto(Deleted(), &deleted);
  EXPECT_EQ(deleted.calibration_json(), "{}");
  EXPECT_EQ(deleted.subscribers_ended(), 2);
}

TEST(WireConvertTest, TheSkeletonOfACalibratedActorAndTheReference) {
  Actor alice("alice", 1);
  alice.SetBody(Body());
  v1::SkeletonInfo info;
  ToProto(&alice, DefaultSkeleton(), DefaultLayout(), &info);
  EXPECT_EQ(info.actor(), "alice");
  EXPECT_EQ(info.joints_size(), DefaultSkeleton().num_joints());
  EXPECT_EQ(info.dofs_size(), DefaultSkeleton().num_dofs());
  EXPECT_EQ(info.rest_pose_size(), DefaultSkeleton().num_dofs());
  EXPECT_EQ(info.sensor_layout().sites_size(), kNumSensorSites);
  EXPECT_EQ(info.sensor_layout().sites(0).site(), v1::SensorSite(1));
  EXPECT_TRUE(info.calibration().calibrated());
  EXPECT_EQ(info.calibration().calibrated_ns(), 1'700'000'000'000'000'000);

  v1::SkeletonInfo reference;
  ToProto(nullptr, DefaultSkeleton(), DefaultLayout(), &reference);
  EXPECT_EQ(reference.actor(), "");
  EXPECT_FALSE(reference.calibration().calibrated());
  EXPECT_EQ(reference.joints_size(), info.joints_size());
}

TEST(WireConvertTest, CalibrationResponses) {
  v1::StartCalibrationResponse started;
  ToProto(Started(), &started);
  ASSERT_EQ(started.poses_size(), 2);
  EXPECT_EQ(started.poses(1).index(), 1);
  EXPECT_EQ(started.poses(1).instructions(), "arms down");

  v1::CapturePoseResponse captured;
  ToProto(Captured(), &captured);
  EXPECT_EQ(captured.round(), 1u);

  v1::CalibrationResult result;
  ToProto(Finished(), &result);
  EXPECT_DOUBLE_EQ(result.rms_position_error_m(), 0.004);               // mm → m
  EXPECT_DOUBLE_EQ(result.rms_orientation_error_rad(), DegToRad(2.0));  // deg → rad
  EXPECT_DOUBLE_EQ(result.pose_residuals(1).position_residual_m(2), 0.003);
  EXPECT_EQ(result.pose_residuals(1).round(), 1u);
  EXPECT_EQ(result.sensor_layout().sites_size(), kNumSensorSites);
  EXPECT_EQ(result.message(),
            "converged after 12 iterations: function tolerance reached; applied to the actor");
  EXPECT_FALSE(result.pose_residuals(0).name().empty());

  v1::ResetCalibrationResponse reset;
  ToProto(true, &reset);

  v1::ImportCalibrationResponse imported;
  ToProto(Imported(), &imported);
  ASSERT_EQ(imported.warnings_size(), 2);
  EXPECT_THAT(imported.warnings(0), ::testing::HasSubstr("state/alice.json: read-only"));

  v1::ExportCalibrationResponse exported;
  ToProto(*Body(), &exported);
  EXPECT_EQ(exported.calibration_json(), "{\"calibration\": true}");
  v1::CalibrationState none;
  ToProto(static_cast<const ActorBody*>(nullptr), &none);
  EXPECT_FALSE(none.calibrated());
}

TEST(WireConvertTest, TakesAndTheirStates) {
  EXPECT_EQ(ToProto(TakeState::kRecording), v1::TAKE_RECORDING);
  EXPECT_EQ(ToProto(TakeState::kComplete), v1::TAKE_COMPLETE);
  EXPECT_EQ(ToProto(TakeState::kInterrupted), v1::TAKE_INTERRUPTED);
  v1::TakeInfo info;
  ToProto(Take(), &info);
  ASSERT_EQ(info.files_size(), 2);
  EXPECT_EQ(info.files(1).name(), "frames.csv");
  EXPECT_EQ(info.files(1).bytes(), 20u);
}

TEST(WireConvertTest, AStatsFigureFromTwoSnapshots) {
  const Stats figures = TwoSnapshots();
  v1::ServerStats stats;
  ToProto(figures.interval, *figures.metrics, &stats);
  EXPECT_DOUBLE_EQ(stats.uptime_s(), 3.0);
  EXPECT_DOUBLE_EQ(stats.interval_s(), 2.0);
  EXPECT_DOUBLE_EQ(stats.frames_in_per_s(), 20.0);
  EXPECT_DOUBLE_EQ(stats.frames_out_per_s(), 40.0);
  EXPECT_EQ(stats.frames_rejected(), 45u);  // 1 + 2 + … + 9
  ASSERT_EQ(stats.rejects_size(), 9);
  EXPECT_EQ(stats.rejects(8).reason(), v1::REJECT_REASON_NOT_READY);
  EXPECT_EQ(stats.rejects(8).count(), 9u);
  ASSERT_EQ(stats.stages_size(), static_cast<int>(Stage::kCount));
  EXPECT_EQ(stats.stages(0).stage(), "ingest");
  EXPECT_EQ(stats.stages(0).count(), 1u);
  EXPECT_EQ(stats.actor_stats(0).name(), "alice");
  // The per-actor figures carry no skeleton (they never did: the skeleton is GetSkeleton's).
  EXPECT_EQ(stats.actor_stats(0).skeleton_name(), "");
  EXPECT_EQ(stats.actor_stats(0).num_dofs(), 0);
}

// The server's side: every message converter of wire_convert.h on inputs whose every member is
// set (the enum converters are checked value by value above), and what the server leaves
// unconverted.
WireSide ServerSide() {
  // ToProto(Actor*, reference skeleton, reference layout)'s actor: its body.
  using Calibrated = std::shared_ptr<const ActorBody>;
  WireSide side("server");
  side.FromProto(GoodFrame(), Ingested)
      .ToProtoFills(std::vector<Eigen::Vector3d>{Turned().translation_m},
                    [](const Eigen::Vector3d& v, v1::Vec3* out) { ToProto(v, out); })
      .ToProtoFills(std::vector<Eigen::Quaterniond>{Turned().rotation},
                    [](const Eigen::Quaterniond& q, v1::Quat* out) { ToProto(q, out); })
      .ToProtoFills(std::vector<RigidTransform>{Turned()},
                    [](const RigidTransform& t, v1::Transform* out) { ToProto(t, out); })
      .ToProtoFills(
          std::vector<Ack>{Rejected(), Accepted()},
          [](const Ack& a, v1::PublishAck* out) { ToProto(a.result, a.frame, a.received_ns, out); })
      .ToProtoFills(
          std::vector<ActorSnapshot>{Snapshot()},
          [](const ActorSnapshot& a, v1::ActorInfo* out) { ToProto(a, &DefaultSkeleton(), out); })
      .ToProtoFills(std::vector<Engine::Deleted>{Deleted()},
                    [](const Engine::Deleted& d, v1::DeleteActorResponse* out) { ToProto(d, out); })
      .ToProtoFills(
          std::vector<Calibrated>{Body()},
          [](const Calibrated& body, v1::CalibrationState* out) { ToProto(body.get(), out); })
      .ToProtoFills(std::vector<Calibrated>{Body()},
                    [](const Calibrated& body, v1::SkeletonInfo* out) {
                      Actor alice("alice", 1);
                      alice.SetBody(body);
                      ToProto(&alice, DefaultSkeleton(), DefaultLayout(), out);
                    })
      .ToProtoFills(std::vector<CalibrationSessions::Started>{Started()},
                    [](const CalibrationSessions::Started& s, v1::StartCalibrationResponse* out) {
                      ToProto(s, out);
                    })
      .ToProtoFills(std::vector<CaptureOutcome>{Captured()},
                    [](const CaptureOutcome& c, v1::CapturePoseResponse* out) { ToProto(c, out); })
      .ToProtoFills(std::vector<FinishOutcome>{Finished()},
                    [](const FinishOutcome& f, v1::CalibrationResult* out) { ToProto(f, out); })
      .ToProtoFills(std::vector<bool>{true},
                    [](const bool& was, v1::ResetCalibrationResponse* out) { ToProto(was, out); })
      .ToProtoFills(
          std::vector<Engine::Imported>{Imported()},
          [](const Engine::Imported& i, v1::ImportCalibrationResponse* out) { ToProto(i, out); })
      .ToProtoFills(
          std::vector<Calibrated>{Body()},
          [](const Calibrated& body, v1::ExportCalibrationResponse* out) { ToProto(*body, out); })
      .ToProtoFills(std::vector<TakeFileInfo>{{"motion.bvh", 19}},
                    [](const TakeFileInfo& f, v1::TakeFile* out) { ToProto(f, out); })
      .ToProtoFills(std::vector<TakeInfo>{Take()},
                    [](const TakeInfo& t, v1::TakeInfo* out) { ToProto(t, out); })
      .ToProtoFills(std::vector<Stats>{TwoSnapshots()}, [](const Stats& s, v1::ServerStats* out) {
        ToProto(s.interval, *s.metrics, out);
      });

  side.Unconverted("posecast.v1.SensorFrame.actor",
                   "FromProto checks it (INVALID_ACTOR_NAME); Engine::Ingest finds the actor by it")
      .Unconverted("posecast.v1.SensorFrame.sequence",
                   "Engine::Ingest's per-actor sequence checks; the ack echoes it")
      .Unconverted("posecast.v1.SensorFrame.t_capture_ns",
                   "Engine::Ingest picks the capture time (received time when 0) and passes it "
                   "to FromProto")
      .Unconverted("posecast.v1.ServerStats.actor_stats.skeleton_name",
                   "the per-actor figures carry no skeleton (it is GetSkeleton's)")
      .Unconverted("posecast.v1.ServerStats.actor_stats.num_dofs",
                   "the per-actor figures carry no skeleton, as skeleton_name");

  for (const char* message : {"PoseFrame", "PoseStatus", "SolverStats", "StageTimestamps"}) {
    side.Unused(std::string("posecast.v1.") + message,
                "the engine encodes each SolvedFrame's PoseFrame once (engine.cc) and "
                "pose_wire.h adds the per-subscriber fields (pose_wire_test.cc)");
  }
  for (const char* message : {"ListActorsResponse", "ListTakesResponse", "DeleteTakeResponse"}) {
    side.Unused(std::string("posecast.v1.") + message,
                "a container the handler fills with the converter of its one field's message "
                "(EveryResponseOfTheServiceHasItsConverter checks it)");
  }
  side.Unused("posecast.v1.TakeChunk", "the bytes of a take's file (take_handler.cc)");
  for (const char* request :
       {"SubscribeRequest", "GetActorRequest", "CreateActorRequest", "DeleteActorRequest",
        "GetSkeletonRequest", "StartCalibrationRequest", "CapturePoseRequest",
        "FinishCalibrationRequest", "CancelCalibrationRequest", "ResetCalibrationRequest",
        "ImportCalibrationRequest", "ExportCalibrationRequest", "StartTakeRequest",
        "StopTakeRequest", "ListTakesRequest", "DownloadTakeRequest", "DeleteTakeRequest",
        "WatchStatsRequest"}) {
    side.Unused(std::string("posecast.v1.") + request,
                "a request: its RPC's handler reads the fields where it serves the call");
  }
  return side;
}

TEST(WireConvertTest, EveryFieldIsConvertedByTheServerOrListed) {
  const CheckResult result = Check(*v1::SensorFrame::descriptor()->file(), ServerSide());
  EXPECT_TRUE(result.problems.empty()) << Lines(result.problems);
  EXPECT_GT(result.converted, 200);  // the walk went through every converter's fields
}

// Every response message of the service is made by a converter above, or is one of these.
TEST(WireConvertTest, EveryResponseOfTheServiceHasItsConverter) {
  const std::set<std::string> by_converter = {"PublishAck",
                                              "ActorInfo",
                                              "DeleteActorResponse",
                                              "SkeletonInfo",
                                              "StartCalibrationResponse",
                                              "CapturePoseResponse",
                                              "CalibrationResult",
                                              "ResetCalibrationResponse",
                                              "ImportCalibrationResponse",
                                              "ExportCalibrationResponse",
                                              "TakeInfo",
                                              "ServerStats"};
  const std::map<std::string, std::string> otherwise = {
      {"PoseFrame", "the engine's SolvedFrame and pose_wire.h (the shared fan-out encoding)"},
      {"ListActorsResponse", "repeated ActorInfo"},
      {"ListTakesResponse", "repeated TakeInfo"},
      {"DeleteTakeResponse", "a TakeInfo"},
      {"CancelCalibrationResponse", "empty"},
      {"TakeChunk", "the bytes of a take's file (take_handler.cc)"}};
  const pb::ServiceDescriptor* service =
      v1::SensorFrame::descriptor()->file()->FindServiceByName("PoseCast");
  ASSERT_NE(service, nullptr);
  for (int m = 0; m < service->method_count(); ++m) {
    const std::string out = service->method(m)->output_type()->name();
    EXPECT_TRUE(by_converter.count(out) || otherwise.count(out))
        << service->method(m)->name() << " returns " << out << ", which no converter makes";
  }
  for (const auto& [name, what] : otherwise) {
    if (name == "PoseFrame" || name == "TakeChunk" || name == "CancelCalibrationResponse") continue;
    // The containers hold only converted messages.
    const pb::Descriptor* d = v1::SensorFrame::descriptor()->file()->FindMessageTypeByName(name);
    ASSERT_NE(d, nullptr) << name;
    ASSERT_EQ(d->field_count(), 1) << name << ": " << what;
    EXPECT_TRUE(by_converter.count(d->field(0)->message_type()->name())) << name;
  }
}

}  // namespace
}  // namespace posecast::server
