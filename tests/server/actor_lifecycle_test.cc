// An actor's end, against the real posecast-server process: DeleteActor refuses while the
// actor's agent publishes and changes nothing then; once it is quiet, the deletion ends the
// actor's subscriptions (after the poses already queued for them) with NOT_FOUND, cancels its
// calibration session (a capture in flight says why), removes its state file and hands its
// calibration back, frees its name and its place under --max-actors, and leaves the other actors
// streaming; a restart does not bring it back. An import replaces an idle calibration session
// and waits for a busy one. posecast-actors lists, creates and deletes actors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <future>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "posecast/core/file_io.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

grpc::Status Create(v1::PoseCast::Stub* stub, const std::string& name) {
  return CreateActorRpc(stub, name);
}

grpc::Status Delete(v1::PoseCast::Stub* stub, const std::string& name,
                    v1::DeleteActorResponse* response) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::DeleteActorRequest request;
  request.set_actor(name);
  return stub->DeleteActor(&context, request, response);
}

grpc::Status Get(v1::PoseCast::Stub* stub, const std::string& name, v1::ActorInfo* info) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::GetActorRequest request;
  request.set_actor(name);
  return stub->GetActor(&context, request, info);
}

std::vector<std::string> ActorNames(v1::PoseCast::Stub* stub) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::ListActorsResponse response;
  std::vector<std::string> names;
  if (!stub->ListActors(&context, v1::ListActorsRequest(), &response).ok()) return {"(failed)"};
  for (const v1::ActorInfo& a : response.actors()) names.push_back(a.name());
  return names;
}

grpc::Status Import(v1::PoseCast::Stub* stub, const std::string& actor, const std::string& text,
                    v1::ImportCalibrationResponse* response) {
  return ImportCalibrationRpc(stub, actor, text, response);
}

std::string StartSession(v1::PoseCast::Stub* stub, const std::string& actor) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::StartCalibrationRequest request;
  request.set_actor(actor);
  v1::StartCalibrationResponse response;
  grpc::Status s = stub->StartCalibration(&context, request, &response);
  return s.ok() ? response.session_id() : "(failed: " + s.error_message() + ")";
}

// CapturePose of pose 1 on its own thread (it waits up to `timeout_ms` for a hold).
std::future<grpc::Status> CaptureAsync(v1::PoseCast::Stub* stub, const std::string& session,
                                       uint32_t timeout_ms) {
  return std::async(std::launch::async, [stub, session, timeout_ms] {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::CapturePoseRequest request;
    request.set_session_id(session);
    request.set_pose_index(0);
    request.set_timeout_ms(timeout_ms);
    v1::CapturePoseResponse response;
    return stub->CapturePose(&context, request, &response);
  });
}

// The capture of CaptureAsync reaches the server well within this on loopback. (No probe can
// tell: a second CapturePose would claim the session itself when it came first.) The tests check
// the capture's own status at the end, so one that was not running yet fails them loudly.
constexpr auto kCaptureArrives = std::chrono::milliseconds(500);

bool WaitNoPublishers(v1::PoseCast::Stub* stub, const std::string& actor) {
  for (int i = 0; i < 500; ++i) {
    v1::ActorInfo info;
    if (Get(stub, actor, &info).ok() && info.publishers() == 0) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

class ActorLifecycleTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(SaveProceduralSkeletonModel(dir_.File("model.skm")).ok());
    absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir_.File("model.skm"));
    ASSERT_TRUE(model.ok()) << model.status();
    absl::StatusOr<OfflineCalibration> made = CalibrateOffline(*model, "erin", 21);
    ASSERT_TRUE(made.ok()) << made.status();
    offline_ = *std::move(made);
  }
  std::vector<std::string> Args(std::vector<std::string> extra = {}) const {
    std::vector<std::string> args = {"--skeleton-model", dir_.File("model.skm"), "--workers", "1",
                                     "--state-dir",      dir_.File("state")};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
  std::string StateFile(const std::string& actor) const {
    return dir_.File("state") + "/calibrations/" + actor + ".json";
  }

  TempDir dir_;
  OfflineCalibration offline_;
};

TEST_F(ActorLifecycleTest, DeletingAnActorEndsItsStreamsAndFreesItsPlace) {
  std::string deleted_calibration;
  {
    ServerProcess server(Args({"--max-actors", "2"}));
    ASSERT_TRUE(server.started());
    ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
        << server.log();
    auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
    ASSERT_TRUE(Create(stub.get(), "erin").ok());
    ASSERT_TRUE(Create(stub.get(), "gail").ok());
    grpc::Status s = Create(stub.get(), "hank");
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_EQ(s.error_message(), "the server already has the maximum of 2 actors");
    v1::ImportCalibrationResponse imported;
    ASSERT_TRUE(Import(stub.get(), "erin", offline_.text, &imported).ok()) << server.log();
    ASSERT_TRUE(std::filesystem::exists(StateFile("erin")));
    const std::string erin_file = *ReadFileBytes(StateFile("erin"));

    // Two subscribers of erin, one of gail; erin's agent streams five frames.
    v1::SubscribeRequest request;
    request.set_actor("erin");
    Subscriber erin_a(stub.get(), request), erin_b(stub.get(), request);
    request.set_actor("gail");
    Subscriber gail(stub.get(), request);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // subscribed before frame 1
    {
      Publisher publisher(stub.get());
      for (const v1::SensorFrame& f : SimulatedFrames("erin", 5)) {
        v1::PublishAck ack;
        ASSERT_TRUE(publisher.Send(f, &ack));
        ASSERT_TRUE(ack.accepted()) << ack.message();
      }
      ASSERT_TRUE(erin_a.WaitFor(5));
      ASSERT_TRUE(erin_b.WaitFor(5));

      // While the agent streams, the deletion is refused and nothing changes.
      v1::DeleteActorResponse response;
      s = Delete(stub.get(), "erin", &response);
      EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
      EXPECT_EQ(s.error_message(),
                "actor 'erin' has 1 Publish stream(s) open; stop its sensor agent first (its next "
                "frame would create the actor again)");
      v1::ActorInfo info;
      EXPECT_TRUE(Get(stub.get(), "erin", &info).ok());
      EXPECT_TRUE(info.calibrated());
      EXPECT_EQ(*ReadFileBytes(StateFile("erin")), erin_file);
      EXPECT_EQ(publisher.Finish().error_code(), grpc::StatusCode::OK);
    }
    ASSERT_TRUE(WaitNoPublishers(stub.get(), "erin"));

    // A calibration session is open with a capture waiting for a hold.
    const std::string session = StartSession(stub.get(), "erin");
    std::future<grpc::Status> capture = CaptureAsync(stub.get(), session, 60000);
    std::this_thread::sleep_for(kCaptureArrives);

    v1::DeleteActorResponse response;
    s = Delete(stub.get(), "erin", &response);
    ASSERT_TRUE(s.ok()) << s.error_message() << server.log();
    EXPECT_TRUE(response.was_calibrated());
    EXPECT_EQ(response.calibration_json(), erin_file);
    EXPECT_EQ(response.subscribers_ended(), 2);
    EXPECT_EQ(response.calibration_sessions_cancelled(), 1);
    deleted_calibration = response.calibration_json();

    // Its subscribers got every pose, then NOT_FOUND; gail's goes on.
    for (Subscriber* sub : {&erin_a, &erin_b}) {
      s = sub->WaitEnd(std::chrono::seconds(10));
      EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
      EXPECT_EQ(s.error_message(), "actor 'erin' was deleted");
      std::vector<uint64_t> sequences;
      for (const Subscriber::Received& r : sub->received()) sequences.push_back(r.sequence);
      EXPECT_THAT(sequences, ElementsAre(1, 2, 3, 4, 5));
    }
    EXPECT_EQ(gail.WaitEnd(std::chrono::milliseconds(300)).error_code(),
              grpc::StatusCode::DEADLINE_EXCEEDED);  // still open
    s = capture.get();
    EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED);
    EXPECT_EQ(s.error_message(), "pose 1 't_pose' not captured: calibration session '" + session +
                                     "' ended: actor 'erin' was deleted");

    // Gone everywhere; the name and the place are free.
    v1::ActorInfo info;
    s = Get(stub.get(), "erin", &info);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_THAT(ActorNames(stub.get()), ElementsAre("gail"));
    EXPECT_FALSE(std::filesystem::exists(StateFile("erin")));
    s = Delete(stub.get(), "erin", &response);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(s.error_message(), "no actor named 'erin'");
    const std::string metrics = HttpGet(server.metrics_port(), "/metrics");
    EXPECT_EQ(MetricValue(metrics, "posecast_actors"), 1);
    EXPECT_EQ(MetricValue(metrics, "posecast_max_actors"), 2);
    EXPECT_EQ(MetricValue(metrics, "posecast_actor_frames_in_total{actor=\"erin\"}"), -1);
    EXPECT_EQ(MetricValue(metrics, "posecast_actor_frames_in_total{actor=\"gail\"}"), 0);
    ASSERT_TRUE(Create(stub.get(), "hank").ok());
    EXPECT_EQ(Create(stub.get(), "erin").error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);

    // The calibration it handed back is a file the server takes again.
    ASSERT_TRUE(Import(stub.get(), "hank", deleted_calibration, &imported).ok());
    EXPECT_TRUE(imported.calibration().calibrated());
    gail.Close();
    EXPECT_EQ(server.Stop(), 0) << server.log();
    EXPECT_THAT(server.log(), HasSubstr("actor 'erin' deleted (2 subscriber(s) ended, calibration "
                                        "file removed)"));
  }

  // A restart brings hank's calibration back, and not erin.
  ServerProcess server(Args());
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  EXPECT_THAT(ActorNames(stub.get()), ElementsAre("hank"));
  v1::ActorInfo hank;
  ASSERT_TRUE(Get(stub.get(), "hank", &hank).ok());
  EXPECT_TRUE(hank.calibrated());
}

TEST_F(ActorLifecycleTest, AnImportReplacesAnIdleSessionAndWaitsForABusyOne) {
  ServerProcess server(Args());
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  ASSERT_TRUE(Create(stub.get(), "erin").ok());

  // A capture running: the import is refused, the actor stays uncalibrated.
  const std::string busy = StartSession(stub.get(), "erin");
  std::future<grpc::Status> capture = CaptureAsync(stub.get(), busy, 60000);
  std::this_thread::sleep_for(kCaptureArrives);
  v1::ImportCalibrationResponse imported;
  grpc::Status s = Import(stub.get(), "erin", offline_.text, &imported);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(s.error_message(), "actor 'erin' has calibration session '" + busy +
                                   "' with a capture or solve running; wait for it or cancel the "
                                   "session before importing");
  v1::ActorInfo info;
  ASSERT_TRUE(Get(stub.get(), "erin", &info).ok());
  EXPECT_FALSE(info.calibrated());
  EXPECT_FALSE(std::filesystem::exists(StateFile("erin")));

  // Idle (the capture cancelled, the session open): the import ends it and says so.
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::CancelCalibrationRequest cancel;
    cancel.set_session_id(busy);
    v1::CancelCalibrationResponse cancelled;
    ASSERT_TRUE(stub->CancelCalibration(&context, cancel, &cancelled).ok());
  }
  EXPECT_EQ(capture.get().error_code(), grpc::StatusCode::CANCELLED);
  const std::string idle = StartSession(stub.get(), "erin");
  s = Import(stub.get(), "erin", offline_.text, &imported);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_THAT(imported.warnings(),
              ElementsAre("calibration session '" + idle +
                          "' (0 of 8 poses captured) was ended: the imported calibration "
                          "replaces it"));
  ASSERT_TRUE(Get(stub.get(), "erin", &info).ok());
  EXPECT_TRUE(info.calibrated());
  s = CaptureAsync(stub.get(), idle, 100).get();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_THAT(s.error_message(), HasSubstr("no calibration session '" + idle + "'"));
}

TEST_F(ActorLifecycleTest, PosecastActorsListsCreatesAndDeletes) {
  ServerProcess server(Args({"--no-auto-create"}));
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(WaitServing(InsecureChannel(server.address()).get(), std::chrono::seconds(60)))
      << server.log();
  auto stub = v1::PoseCast::NewStub(InsecureChannel(server.address()));
  const std::string log = dir_.File("actors.log");
  auto run = [&](std::vector<std::string> words) {
    std::vector<std::string> args = {POSECAST_ACTORS_BIN, "--server", server.address()};
    args.insert(args.end(), words.begin(), words.end());
    return WaitExit(SpawnProcess(args, log), std::chrono::seconds(20));
  };

  ASSERT_EQ(run({"create", "erin"}), 0) << ReadFile(log);
  EXPECT_EQ(ReadFile(log), "actor 'erin' created\n");
  EXPECT_EQ(run({"create", "erin"}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("ALREADY_EXISTS: CreateActor('erin'): actor 'erin' already "
                                       "exists"));
  ASSERT_EQ(run({"create", "gail"}), 0) << ReadFile(log);
  v1::ImportCalibrationResponse imported;
  ASSERT_TRUE(Import(stub.get(), "erin", offline_.text, &imported).ok());
  {
    Publisher publisher(stub.get());
    for (const v1::SensorFrame& f : SimulatedFrames("gail", 3)) {
      v1::PublishAck ack;
      ASSERT_TRUE(publisher.Send(f, &ack));
    }
    publisher.Finish();
  }

  const std::string json = dir_.File("actors.json");
  ASSERT_EQ(run({"list", "--json", json}), 0) << ReadFile(log);
  const std::string listed = ReadFile(log);
  EXPECT_THAT(listed, HasSubstr("2 actor(s)\n"));
  const nlohmann::json actors = nlohmann::json::parse(ReadFile(json));
  ASSERT_EQ(actors.size(), 2u);
  EXPECT_EQ(actors[0]["name"], "erin");
  EXPECT_EQ(actors[0]["calibrated"], true);
  EXPECT_EQ(actors[0]["last_frame_ns"], 0);
  EXPECT_EQ(actors[1]["name"], "gail");
  EXPECT_EQ(actors[1]["frames_received"], 3);
  EXPECT_GT(actors[1]["last_frame_ns"].get<int64_t>(), 0);
  EXPECT_THAT(listed, ::testing::ContainsRegex("erin +0 +0 +0 +0 +never +yes"));

  // A calibrated actor is deleted only with --export or --discard-calibration.
  EXPECT_EQ(run({"delete", "erin"}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("actor 'erin' is calibrated; pass --export FILE to keep its "
                                       "calibration or --discard-calibration to delete it too "
                                       "(nothing was deleted)"));
  EXPECT_TRUE(std::filesystem::exists(StateFile("erin")));
  const std::string kept = dir_.File("erin-kept.json");
  EXPECT_EQ(run({"delete", "erin", "--export", dir_.File("no/such/dir/erin.json")}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("(nothing was deleted)"));
  EXPECT_TRUE(std::filesystem::exists(StateFile("erin")));
  const std::string erin_file = *ReadFileBytes(StateFile("erin"));
  ASSERT_EQ(run({"delete", "erin", "--export", kept}), 0) << ReadFile(log);
  EXPECT_EQ(ReadFile(log),
            "actor 'erin' deleted: 0 subscription(s) ended, 0 calibration session(s) cancelled; "
            "its calibration is in " +
                kept + "\n");
  EXPECT_EQ(ReadFile(kept), erin_file);
  EXPECT_FALSE(std::filesystem::exists(StateFile("erin")));
  ASSERT_EQ(run({"delete", "gail"}), 0) << ReadFile(log);
  EXPECT_EQ(ReadFile(log),
            "actor 'gail' deleted: 0 subscription(s) ended, 0 calibration session(s) cancelled\n");
  EXPECT_THAT(ActorNames(stub.get()), ::testing::IsEmpty());
  EXPECT_EQ(run({"delete", "gail"}), 1);
  EXPECT_THAT(ReadFile(log), HasSubstr("NOT_FOUND: GetActor('gail'): no actor named 'gail'"));

  // Usage errors.
  EXPECT_EQ(run({"remove", "gail"}), 2);
  EXPECT_THAT(ReadFile(log), HasSubstr("expected 'list', 'create NAME' or 'delete NAME'"));
  EXPECT_EQ(run({"delete"}), 2);
  EXPECT_EQ(run({"create", "x", "--export", kept}), 2);
  EXPECT_THAT(ReadFile(log), HasSubstr("--export and --discard-calibration are for 'delete'"));
  EXPECT_EQ(run({"delete", "x", "--export", kept, "--discard-calibration"}), 2);
}

}  // namespace
}  // namespace posecast::testing
