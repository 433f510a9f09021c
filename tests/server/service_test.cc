// PoseCastService in-process (InProcessServer: the real service and engine on loopback gRPC):
// each resource handler's main path and its refusals end to end through the wire, and the
// Authorizer's table checked through the wire for a sample of RPCs and callers (its every
// cell is checked on its own in authorizer_test.cc), with the refusals counted in the metrics.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "posecast/server/metrics.h"
#include "tests/server/server_test_util.h"
#include "tests/server/service_fixture.h"

namespace posecast::testing {
namespace {

using server::RejectKind;
using ::testing::HasSubstr;

constexpr char kAdmin[] = "admin-token-0123456789";
constexpr char kViewer[] = "viewer-token-0123456789";
constexpr char kAlice[] = "alice-token-0123456789";  // publish alice
constexpr char kBob[] = "bob-token-0123456789";      // publish bob

constexpr char kTokens[] =
    "admin   admin-token-0123456789\n"
    "viewer  viewer-token-0123456789\n"
    "publish alice-token-0123456789 alice\n"
    "publish bob-token-0123456789 bob\n";

InProcessServerOptions WithTokens(bool takes = true) {
  InProcessServerOptions options;
  options.tokens = kTokens;
  options.takes = takes;
  return options;
}

// One unary call with a deadline; the status, the response in *out.
template <typename Request, typename Response, typename Method>
grpc::Status Call(v1::PoseCast::Stub* stub, Method method, const Request& request, Response* out) {
  grpc::ClientContext context;
  SetDeadline(&context);
  return (stub->*method)(&context, request, out);
}

grpc::Status CreateActor(v1::PoseCast::Stub* stub, const std::string& name,
                         v1::ActorInfo* out = nullptr) {
  v1::CreateActorRequest request;
  request.set_actor(name);
  v1::ActorInfo info;
  return Call(stub, &v1::PoseCast::Stub::CreateActor, request, out ? out : &info);
}

grpc::Status GetActor(v1::PoseCast::Stub* stub, const std::string& name) {
  v1::GetActorRequest request;
  request.set_actor(name);
  v1::ActorInfo info;
  return Call(stub, &v1::PoseCast::Stub::GetActor, request, &info);
}

grpc::Status ListActors(v1::PoseCast::Stub* stub, v1::ListActorsResponse* out = nullptr) {
  v1::ListActorsResponse response;
  return Call(stub, &v1::PoseCast::Stub::ListActors, v1::ListActorsRequest(),
              out ? out : &response);
}

grpc::Status GetSkeleton(v1::PoseCast::Stub* stub, const std::string& actor,
                         v1::SkeletonInfo* out = nullptr) {
  v1::GetSkeletonRequest request;
  request.set_actor(actor);
  v1::SkeletonInfo info;
  return Call(stub, &v1::PoseCast::Stub::GetSkeleton, request, out ? out : &info);
}

grpc::Status StartTake(v1::PoseCast::Stub* stub, const std::string& actor, const std::string& name,
                       v1::TakeInfo* out = nullptr) {
  v1::StartTakeRequest request;
  request.set_actor(actor);
  request.set_name(name);
  v1::TakeInfo info;
  return Call(stub, &v1::PoseCast::Stub::StartTake, request, out ? out : &info);
}

grpc::Status StopTake(v1::PoseCast::Stub* stub, const std::string& take,
                      v1::TakeInfo* out = nullptr) {
  v1::StopTakeRequest request;
  request.set_take(take);
  v1::TakeInfo info;
  return Call(stub, &v1::PoseCast::Stub::StopTake, request, out ? out : &info);
}

grpc::Status ListTakes(v1::PoseCast::Stub* stub, const std::string& actor,
                       v1::ListTakesResponse* out = nullptr) {
  v1::ListTakesRequest request;
  request.set_actor(actor);
  v1::ListTakesResponse response;
  return Call(stub, &v1::PoseCast::Stub::ListTakes, request, out ? out : &response);
}

grpc::Status DeleteTake(v1::PoseCast::Stub* stub, const std::string& take) {
  v1::DeleteTakeRequest request;
  request.set_take(take);
  v1::DeleteTakeResponse response;
  return Call(stub, &v1::PoseCast::Stub::DeleteTake, request, &response);
}

// The whole file, or the stream's status.
grpc::Status Download(v1::PoseCast::Stub* stub, const std::string& take, const std::string& file,
                      std::string* bytes) {
  v1::DownloadTakeRequest request;
  request.set_take(take);
  request.set_file(file);
  grpc::ClientContext context;
  SetDeadline(&context);
  std::unique_ptr<grpc::ClientReader<v1::TakeChunk>> reader = stub->DownloadTake(&context, request);
  v1::TakeChunk chunk;
  while (reader->Read(&chunk)) {
    EXPECT_EQ(chunk.offset(), bytes->size());
    bytes->append(chunk.data());
  }
  return reader->Finish();
}

// The first figure of a WatchStats stream, or the stream's status.
grpc::Status FirstStats(v1::PoseCast::Stub* stub, v1::ServerStats* stats) {
  v1::WatchStatsRequest request;
  request.set_interval_ms(100);
  request.set_include_actors(true);
  grpc::ClientContext context;
  SetDeadline(&context);
  std::unique_ptr<grpc::ClientReader<v1::ServerStats>> reader = stub->WatchStats(&context, request);
  if (reader->Read(stats)) {
    context.TryCancel();
    reader->Finish();
    return grpc::Status::OK;
  }
  return reader->Finish();
}

void ExpectDenied(const grpc::Status& status, const std::string& message) {
  EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED) << status.error_message();
  EXPECT_EQ(status.error_message(), message);
}

// ---------------------------------------------------------------------------------------------

TEST(ServiceAuthenticationTest, NoMalformedOrUnknownTokensAreRefusedAndCounted) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  grpc::Status none = ListActors(server.Stub().get());
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(none.error_message(), "missing 'authorization: Bearer <token>' metadata");
  grpc::Status malformed = ListActors(server.StubWithAuthorization("Basic dXNlcjpwYXNz").get());
  EXPECT_EQ(malformed.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(malformed.error_message(), "expected 'authorization: Bearer <token>'");
  grpc::Status unknown = GetSkeleton(server.Stub("not-a-token-of-this-server").get(), "");
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(unknown.error_message(), "unknown token");
  EXPECT_EQ(server.rejects(RejectKind::kUnauthenticated), 3u);
  EXPECT_EQ(server.rejects(RejectKind::kPermissionDenied), 0u);
  EXPECT_TRUE(ListActors(server.Stub(kViewer).get()).ok());
}

TEST(ServiceAuthenticationTest, WithoutTokensEveryCallerMayCallEveryResource) {
  InProcessServerOptions options;
  options.takes = true;
  InProcessServer server(options);
  ASSERT_TRUE(server.ok());
  auto stub = server.Stub();
  EXPECT_TRUE(CreateActor(stub.get(), "alice").ok());
  EXPECT_TRUE(GetActor(stub.get(), "alice").ok());
  EXPECT_TRUE(GetSkeleton(stub.get(), "alice").ok());
  v1::TakeInfo take;
  ASSERT_TRUE(StartTake(stub.get(), "alice", "walk", &take).ok());
  EXPECT_TRUE(StopTake(stub.get(), take.take()).ok());
  v1::ServerStats stats;
  EXPECT_TRUE(FirstStats(stub.get(), &stats).ok());
  for (const server::Counter& c : server.metrics().rejects) EXPECT_EQ(c.value(), 0u);
}

// ---------------------------------------------------------------------------------------------
// Actors

TEST(ServiceActorsTest, CreateListGetDeleteAndTheirRefusals) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto admin = server.Stub(kAdmin);
  auto viewer = server.Stub(kViewer);
  auto alice = server.Stub(kAlice);
  auto bob = server.Stub(kBob);

  ExpectDenied(CreateActor(viewer.get(), "alice"), "creating actors needs the admin token");
  ExpectDenied(CreateActor(alice.get(), "alice"), "creating actors needs the admin token");
  v1::ActorInfo created;
  ASSERT_TRUE(CreateActor(admin.get(), "alice", &created).ok());
  EXPECT_EQ(created.name(), "alice");
  EXPECT_EQ(created.skeleton_name(), server.engine().skeleton().name());
  EXPECT_EQ(created.num_dofs(), server.engine().skeleton().num_dofs());
  EXPECT_FALSE(created.calibrated());
  grpc::Status again = CreateActor(admin.get(), "alice");
  EXPECT_EQ(again.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(again.error_message(), "actor 'alice' already exists");
  EXPECT_EQ(CreateActor(admin.get(), "no spaces").error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_TRUE(CreateActor(admin.get(), "bob").ok());

  v1::ListActorsResponse listed;
  ASSERT_TRUE(ListActors(viewer.get(), &listed).ok());
  ASSERT_EQ(listed.actors_size(), 2);
  EXPECT_EQ(listed.actors(0).name(), "alice");
  EXPECT_EQ(listed.actors(1).name(), "bob");
  ExpectDenied(ListActors(alice.get()), "listing actors needs a viewer or admin token");

  EXPECT_TRUE(GetActor(alice.get(), "alice").ok());
  EXPECT_TRUE(GetActor(viewer.get(), "bob").ok());
  ExpectDenied(GetActor(bob.get(), "alice"), "this token may not read actor 'alice'");
  grpc::Status missing = GetActor(viewer.get(), "zed");
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error_message(), "no actor named 'zed'");

  v1::DeleteActorRequest del;
  del.set_actor("bob");
  v1::DeleteActorResponse deleted;
  ExpectDenied(Call(bob.get(), &v1::PoseCast::Stub::DeleteActor, del, &deleted),
               "deleting actors needs the admin token");
  ASSERT_TRUE(Call(admin.get(), &v1::PoseCast::Stub::DeleteActor, del, &deleted).ok());
  EXPECT_FALSE(deleted.was_calibrated());
  EXPECT_EQ(deleted.subscribers_ended(), 0);
  grpc::Status gone = Call(admin.get(), &v1::PoseCast::Stub::DeleteActor, del, &deleted);
  EXPECT_EQ(gone.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(gone.error_message(), "no actor named 'bob'");
  // Two creates, a list, a read and a delete refused.
  EXPECT_EQ(server.rejects(RejectKind::kPermissionDenied), 5u);
}

TEST(ServiceActorsTest, WhileTheDatabaseLoadsTheRoleIsCheckedFirstThenUnavailable) {
  InProcessServerOptions options = WithTokens(false);
  options.load = false;
  InProcessServer server(options);
  ASSERT_TRUE(server.ok());
  auto admin = server.Stub(kAdmin);
  ExpectDenied(CreateActor(server.Stub(kViewer).get(), "alice"),
               "creating actors needs the admin token");
  for (const grpc::Status& s : {CreateActor(admin.get(), "alice"), GetSkeleton(admin.get(), "")}) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE);
    EXPECT_EQ(s.error_message(), "the database is still loading");
  }
  ASSERT_TRUE(server.Load().ok());
  EXPECT_TRUE(CreateActor(admin.get(), "alice").ok());
}

// ---------------------------------------------------------------------------------------------
// Streams

TEST(ServiceStreamsTest, PublishedFramesReachASubscriberAndAFrameOutOfScopeEndsTheStream) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto stub = server.Stub();  // the helpers send their own token
  v1::SubscribeRequest request;
  request.set_actor("alice");
  request.set_wait_for_actor(true);
  Subscriber subscriber(stub.get(), request, kViewer);

  const std::vector<v1::SensorFrame> frames = SimulatedFrames("alice", 5);
  Publisher publisher(stub.get(), kAlice);
  for (const v1::SensorFrame& f : frames) {
    v1::PublishAck ack;
    ASSERT_TRUE(publisher.Send(f, &ack));
    EXPECT_TRUE(ack.accepted()) << ack.message();
    EXPECT_EQ(ack.actor(), "alice");
    EXPECT_EQ(ack.sequence(), f.sequence());
  }
  EXPECT_TRUE(subscriber.WaitFor(frames.back().sequence()));
  EXPECT_EQ(subscriber.received().back().dofs, server.engine().skeleton().num_dofs());

  v1::SensorFrame bobs = SimulatedFrames("bob", 1).front();
  v1::PublishAck ack;
  EXPECT_FALSE(publisher.Send(bobs, &ack));
  ExpectDenied(publisher.Finish(), "this token may not publish actor 'bob'");
  EXPECT_EQ(server.rejects(RejectKind::kPermissionDenied), 1u);
}

TEST(ServiceStreamsTest, StreamsAreRefusedForTheWrongRoleOrAnUnknownActor) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto stub = server.Stub();
  Publisher viewer(stub.get(), kViewer);
  ExpectDenied(viewer.Finish(), "a viewer token may not publish");

  v1::SubscribeRequest request;
  request.set_actor("alice");
  Subscriber publisher(stub.get(), request, kAlice);
  ExpectDenied(publisher.WaitEnd(std::chrono::seconds(10)),
               "subscribing needs a viewer or admin token");
  Subscriber unknown(stub.get(), request, kViewer);
  grpc::Status missing = unknown.WaitEnd(std::chrono::seconds(10));
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error_message(), "no actor named 'alice'");
}

TEST(ServiceStreamsTest, AReloadEndsTheStreamsOfRevokedTokensAtTheirNextFrame) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto stub = server.Stub();
  ASSERT_TRUE(CreateActor(server.Stub(kAdmin).get(), "alice").ok());
  v1::SubscribeRequest request;
  request.set_actor("alice");
  Subscriber subscriber(stub.get(), request, kViewer);
  const std::vector<v1::SensorFrame> frames = SimulatedFrames("alice", 6);
  Publisher publisher(stub.get(), kAlice);
  v1::PublishAck ack;
  ASSERT_TRUE(publisher.Send(frames[0], &ack));
  ASSERT_TRUE(subscriber.WaitFor(frames[0].sequence()));

  // The viewer's token is removed; alice's now publishes bob only.
  ASSERT_TRUE(server
                  .ReloadTokens("admin   admin-token-0123456789\n"
                                "publish alice-token-0123456789 bob\n")
                  .ok());
  EXPECT_FALSE(publisher.Send(frames[1], &ack));
  ExpectDenied(publisher.Finish(), "this token may not publish actor 'alice'");
  // The subscriber's next pose comes from another publisher (the admin's).
  Publisher admin(stub.get(), kAdmin);
  for (size_t i = 1; i < frames.size(); ++i) ASSERT_TRUE(admin.Send(frames[i], &ack));
  grpc::Status ended = subscriber.WaitEnd(std::chrono::seconds(20));
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(ended.error_message(), "the token was revoked (the server reloaded its tokens file)");
  EXPECT_TRUE(admin.Finish().ok());
}

// ---------------------------------------------------------------------------------------------
// Skeleton and calibration

TEST(ServiceCalibrationTest, SkeletonsAndCalibrationRefusals) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto admin = server.Stub(kAdmin);
  auto viewer = server.Stub(kViewer);
  auto alice = server.Stub(kAlice);
  auto bob = server.Stub(kBob);

  v1::SkeletonInfo reference;
  ASSERT_TRUE(GetSkeleton(bob.get(), "", &reference).ok());  // every token reads the reference
  EXPECT_EQ(reference.name(), server.engine().skeleton().name());
  EXPECT_EQ(reference.joints_size(), server.engine().skeleton().num_joints());
  EXPECT_EQ(reference.dofs_size(), server.engine().skeleton().num_dofs());
  EXPECT_EQ(reference.sensor_layout().sites_size(), 6);
  EXPECT_FALSE(reference.calibration().calibrated());
  grpc::Status missing = GetSkeleton(alice.get(), "alice");
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(missing.error_message(), "no actor named 'alice'");
  ASSERT_TRUE(CreateActor(admin.get(), "alice").ok());
  v1::SkeletonInfo of_alice;
  ASSERT_TRUE(GetSkeleton(alice.get(), "alice", &of_alice).ok());
  EXPECT_EQ(of_alice.actor(), "alice");
  ExpectDenied(GetSkeleton(bob.get(), "alice"), "this token may not read actor 'alice'");

  v1::StartCalibrationRequest start;
  start.set_actor("alice");
  v1::StartCalibrationResponse started;
  ExpectDenied(Call(viewer.get(), &v1::PoseCast::Stub::StartCalibration, start, &started),
               "calibration needs the admin or a publish token");
  ExpectDenied(Call(bob.get(), &v1::PoseCast::Stub::StartCalibration, start, &started),
               "this token may not calibrate actor 'alice'");
  grpc::Status s = Call(alice.get(), &v1::PoseCast::Stub::StartCalibration, start, &started);
  if (server.engine().skeleton_model() == nullptr) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(s.error_message(), HasSubstr("calibration is unavailable: "));
  } else {
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_FALSE(started.session_id().empty());
    EXPECT_EQ(started.poses_size(), 8);
  }

  // A session's RPCs: a viewer is refused before the session is looked up.
  v1::CapturePoseRequest capture;
  capture.set_session_id("no-such-session");
  v1::CapturePoseResponse captured;
  ExpectDenied(Call(viewer.get(), &v1::PoseCast::Stub::CapturePose, capture, &captured),
               "calibration needs the admin or a publish token");
  EXPECT_EQ(Call(alice.get(), &v1::PoseCast::Stub::CapturePose, capture, &captured).error_code(),
            grpc::StatusCode::NOT_FOUND);
  v1::CancelCalibrationRequest cancel;
  cancel.set_session_id("no-such-session");
  v1::CancelCalibrationResponse cancelled;
  EXPECT_EQ(
      Call(admin.get(), &v1::PoseCast::Stub::CancelCalibration, cancel, &cancelled).error_code(),
      grpc::StatusCode::NOT_FOUND);

  v1::ResetCalibrationRequest reset;
  reset.set_actor("alice");
  v1::ResetCalibrationResponse was;
  ASSERT_TRUE(Call(alice.get(), &v1::PoseCast::Stub::ResetCalibration, reset, &was).ok());
  EXPECT_FALSE(was.was_calibrated());
  v1::ImportCalibrationRequest import;
  import.set_actor("alice");
  import.set_calibration_json("not json");
  v1::ImportCalibrationResponse imported;
  EXPECT_EQ(
      Call(alice.get(), &v1::PoseCast::Stub::ImportCalibration, import, &imported).error_code(),
      grpc::StatusCode::INVALID_ARGUMENT);
  ExpectDenied(Call(bob.get(), &v1::PoseCast::Stub::ImportCalibration, import, &imported),
               "this token may not calibrate actor 'alice'");
  v1::ExportCalibrationRequest export_request;
  export_request.set_actor("alice");
  v1::ExportCalibrationResponse exported;
  grpc::Status uncalibrated =
      Call(viewer.get(), &v1::PoseCast::Stub::ExportCalibration, export_request, &exported);
  EXPECT_EQ(uncalibrated.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(uncalibrated.error_message(), "actor 'alice' is not calibrated");
  ExpectDenied(Call(bob.get(), &v1::PoseCast::Stub::ExportCalibration, export_request, &exported),
               "this token may not read actor 'alice'");
}

// ---------------------------------------------------------------------------------------------
// Takes

TEST(ServiceTakesTest, RecordListDownloadDeleteAndTheirRefusals) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  auto admin = server.Stub(kAdmin);
  auto viewer = server.Stub(kViewer);
  auto alice = server.Stub(kAlice);
  auto bob = server.Stub(kBob);

  ExpectDenied(StartTake(viewer.get(), "alice", "walk"),
               "recording takes needs the admin or a publish token");
  ExpectDenied(StartTake(bob.get(), "alice", "walk"), "this token may not record actor 'alice'");
  grpc::Status no_actor = StartTake(alice.get(), "alice", "walk");
  EXPECT_EQ(no_actor.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(no_actor.error_message(), "no actor named 'alice'");
  ASSERT_TRUE(CreateActor(admin.get(), "alice").ok());
  v1::TakeInfo take;
  ASSERT_TRUE(StartTake(alice.get(), "alice", "walk", &take).ok());
  EXPECT_EQ(take.actor(), "alice");
  EXPECT_EQ(take.state(), v1::TAKE_RECORDING);

  v1::ListTakesResponse listed;
  ASSERT_TRUE(ListTakes(viewer.get(), "", &listed).ok());
  ASSERT_EQ(listed.takes_size(), 1);
  EXPECT_EQ(listed.takes(0).take(), take.take());
  ASSERT_TRUE(ListTakes(bob.get(), "", &listed).ok());
  EXPECT_EQ(listed.takes_size(), 0) << "bob's token sees none of alice's takes";
  ExpectDenied(ListTakes(bob.get(), "alice"), "this token may not read actor 'alice'");

  // A take named by the request is looked up before the role: an unknown take is NOT_FOUND
  // even for a viewer, a known one refused.
  EXPECT_EQ(StopTake(viewer.get(), "no-such-take").error_code(), grpc::StatusCode::NOT_FOUND);
  ExpectDenied(StopTake(viewer.get(), take.take()),
               "recording takes needs the admin or a publish token");
  ExpectDenied(StopTake(bob.get(), take.take()), "this token may not record actor 'alice'");
  v1::TakeInfo stopped;
  ASSERT_TRUE(StopTake(alice.get(), take.take(), &stopped).ok());
  EXPECT_EQ(stopped.state(), v1::TAKE_COMPLETE);
  ASSERT_GT(stopped.files_size(), 0);

  const v1::TakeFile& file = stopped.files(0);
  std::string bytes;
  ExpectDenied(Download(bob.get(), take.take(), file.name(), &bytes),
               "this token may not read actor 'alice'");
  ASSERT_TRUE(Download(viewer.get(), take.take(), file.name(), &bytes).ok());
  EXPECT_EQ(bytes.size(), file.bytes());
  EXPECT_EQ(bytes, ReadFile(server.takes_dir() + "/" + take.take() + "/" + file.name()));
  std::string none;
  EXPECT_EQ(Download(viewer.get(), take.take(), "no-such-file", &none).error_code(),
            grpc::StatusCode::NOT_FOUND);

  ExpectDenied(DeleteTake(viewer.get(), take.take()),
               "recording takes needs the admin or a publish token");
  EXPECT_TRUE(DeleteTake(alice.get(), take.take()).ok());
  EXPECT_EQ(DeleteTake(alice.get(), take.take()).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(server.rejects(RejectKind::kPermissionDenied), 7u);
}

TEST(ServiceTakesTest, WithoutATakeStoreEveryTakeRpcIsAFailedPrecondition) {
  InProcessServer server(WithTokens(/*takes=*/false));
  ASSERT_TRUE(server.ok());
  auto alice = server.Stub(kAlice);
  const std::string why = "this server records no takes (start it with --takes-dir DIR)";
  std::string bytes;
  for (const grpc::Status& s :
       {StartTake(alice.get(), "alice", "walk"), StopTake(alice.get(), "walk"),
        ListTakes(alice.get(), ""), DeleteTake(alice.get(), "walk"),
        Download(alice.get(), "walk", "motion.bvh", &bytes)}) {
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_EQ(s.error_message(), why);
  }
  // The take's role comes after its lookup, so even a viewer hears that there are no takes.
  EXPECT_EQ(StopTake(server.Stub(kViewer).get(), "walk").error_message(), why);
}

// ---------------------------------------------------------------------------------------------
// Stats

TEST(ServiceStatsTest, AViewerWatchesStatsAPublisherMayNot) {
  InProcessServer server(WithTokens());
  ASSERT_TRUE(server.ok());
  ASSERT_TRUE(CreateActor(server.Stub(kAdmin).get(), "alice").ok());
  v1::ServerStats stats;
  ASSERT_TRUE(FirstStats(server.Stub(kViewer).get(), &stats).ok());
  EXPECT_TRUE(stats.serving());
  EXPECT_EQ(stats.actors(), 1);
  ASSERT_EQ(stats.actor_stats_size(), 1);
  EXPECT_EQ(stats.actor_stats(0).name(), "alice");
  EXPECT_EQ(stats.rejects_size(), 9);
  EXPECT_EQ(stats.stages_size(), static_cast<int>(server::Stage::kCount));
  ExpectDenied(FirstStats(server.Stub(kAlice).get(), &stats),
               "watching stats needs a viewer or admin token");
}

}  // namespace
}  // namespace posecast::testing
