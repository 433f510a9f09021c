// Who may calibrate which actor, with tokens enforced by the real service and engine in the test
// process (InProcessServer, service_fixture.h; the procedural skeleton model, no auto-created
// actors):
// the admin token and a publish token of that actor (or "*") may start, capture, finish, cancel
// and reset (and import; export as GetSkeleton); a viewer, another actor's publisher, an unknown
// token and no token may not, each with its own gRPC status and message.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_test_util.h"
#include "tests/server/service_fixture.h"

namespace posecast::testing {
namespace {

using ::testing::HasSubstr;

constexpr char kAdmin[] = "calib-admin-token-0123456789";
constexpr char kViewer[] = "calib-viewer-token-0123456789";
constexpr char kAlice[] = "calib-alice-publish-token-01";
constexpr char kBob[] = "calib-bob-publish-token-0123";
constexpr char kAny[] = "calib-any-publish-token-0123";
constexpr char kUnknown[] = "not-a-known-token-0123456789";

class CalibrationTokensTest : public ::testing::Test {
 public:  // the calls are taken by member pointer in the tests
  // One server for the suite, as posecast-server --skeleton-model MODEL --workers 1
  // --no-auto-create --tokens FILE.
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_TRUE(SaveProceduralSkeletonModel(dir_->File("model.skm")).ok());
    InProcessServerOptions options;
    options.tokens = std::string("admin ") + kAdmin + "\nviewer " + kViewer + "\npublish " +
                     kAlice + " alice\npublish " + kBob + " bob\npublish " + kAny + " *\n";
    options.engine.skeleton_model_path = dir_->File("model.skm");
    options.engine.auto_create_actors = false;
    server_ = new InProcessServer(std::move(options));
  }
  static void TearDownTestSuite() {
    delete server_;
    delete dir_;
    server_ = nullptr;
    dir_ = nullptr;
  }
  void SetUp() override {
    ASSERT_TRUE(server_ != nullptr && server_->ok());
    stub_ = server_->Stub();
    for (const char* actor : {"alice", "bob"}) CreateActor(actor, kAdmin);
  }
  // Creates `name` with `token`; an existing actor is fine.
  void CreateActor(const std::string& name, const std::string& token) {
    grpc::ClientContext context;
    Prepare(&context, token);
    v1::CreateActorRequest request;
    request.set_actor(name);
    v1::ActorInfo info;
    const grpc::Status s = stub_->CreateActor(&context, request, &info);
    ASSERT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::ALREADY_EXISTS) << s.error_message();
  }

  // token nullptr: no authorization metadata at all.
  grpc::Status Start(const char* token, const std::string& actor, std::string* session = nullptr) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::StartCalibrationRequest request;
    request.set_actor(actor);
    v1::StartCalibrationResponse response;
    grpc::Status s = stub_->StartCalibration(&context, request, &response);
    if (session != nullptr) *session = response.session_id();
    return s;
  }
  grpc::Status Capture(const char* token, const std::string& session) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::CapturePoseRequest request;
    request.set_session_id(session);
    request.set_pose_index(0);
    request.set_timeout_ms(200);
    v1::CapturePoseResponse response;
    return stub_->CapturePose(&context, request, &response);
  }
  grpc::Status Finish(const char* token, const std::string& session) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::FinishCalibrationRequest request;
    request.set_session_id(session);
    request.set_apply(false);
    v1::CalibrationResult result;
    return stub_->FinishCalibration(&context, request, &result);
  }
  grpc::Status Cancel(const char* token, const std::string& session) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::CancelCalibrationRequest request;
    request.set_session_id(session);
    v1::CancelCalibrationResponse response;
    return stub_->CancelCalibration(&context, request, &response);
  }
  grpc::Status Reset(const char* token, const std::string& actor) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::ResetCalibrationRequest request;
    request.set_actor(actor);
    v1::ResetCalibrationResponse response;
    return stub_->ResetCalibration(&context, request, &response);
  }
  grpc::Status Import(const char* token, const std::string& actor) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::ImportCalibrationRequest request;
    request.set_actor(actor);
    request.set_calibration_json("{}");  // refused as a file, but only once the caller may
    v1::ImportCalibrationResponse response;
    return stub_->ImportCalibration(&context, request, &response);
  }
  grpc::Status Delete(const char* token, const std::string& actor) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::DeleteActorRequest request;
    request.set_actor(actor);
    v1::DeleteActorResponse response;
    return stub_->DeleteActor(&context, request, &response);
  }
  grpc::Status Export(const char* token, const std::string& actor) {
    grpc::ClientContext context;
    if (token != nullptr) Prepare(&context, token);
    v1::ExportCalibrationRequest request;
    request.set_actor(actor);
    v1::ExportCalibrationResponse response;
    return stub_->ExportCalibration(&context, request, &response);
  }

  inline static TempDir* dir_ = nullptr;
  inline static InProcessServer* server_ = nullptr;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

TEST_F(CalibrationTokensTest, StartNeedsTheAdminOrTheActorsPublishToken) {
  grpc::Status s = Start(nullptr, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_THAT(s.error_message(), HasSubstr("missing 'authorization: Bearer <token>'"));
  s = Start(kUnknown, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(s.error_message(), "unknown token");
  s = Start(kViewer, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "calibration needs the admin or a publish token");
  s = Start(kBob, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "this token may not calibrate actor 'alice'");

  std::string session;
  ASSERT_TRUE(Start(kAlice, "alice", &session).ok());
  EXPECT_FALSE(session.empty());
  EXPECT_TRUE(Cancel(kAlice, session).ok());
  ASSERT_TRUE(Start(kAdmin, "alice", &session).ok());
  EXPECT_TRUE(Cancel(kAdmin, session).ok());
  ASSERT_TRUE(Start(kAny, "bob", &session).ok());  // publish "*"
  EXPECT_TRUE(Cancel(kAny, session).ok());
  // Authorised, but no such actor: NOT_FOUND (authorisation comes first: bob's token on a
  // missing actor is refused as for any other actor).
  s = Start(kAdmin, "carol");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Start(kBob, "carol").error_code(), grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(CalibrationTokensTest, ASessionIsOnlyUsableByThoseWhoMayCalibrateItsActor) {
  std::string session;
  ASSERT_TRUE(Start(kAlice, "alice", &session).ok());
  // Strangers: each call refused before it reaches the session.
  using Call = grpc::Status (CalibrationTokensTest::*)(const char*, const std::string&);
  for (Call call :
       std::vector<Call>{&CalibrationTokensTest::Capture, &CalibrationTokensTest::Finish,
                         &CalibrationTokensTest::Cancel}) {
    grpc::Status s = (this->*call)(nullptr, session);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
    s = (this->*call)(kUnknown, session);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED) << s.error_message();
    s = (this->*call)(kViewer, session);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(s.error_message(), "calibration needs the admin or a publish token");
    s = (this->*call)(kBob, session);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(s.error_message(), "this token may not calibrate actor 'alice'");
  }
  // The owner and the admin get through to the session itself: nothing streamed, no poses.
  grpc::Status s = Capture(kAlice, session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("no frames arrived from actor 'alice'"));
  s = Finish(kAdmin, session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(s.error_message(), HasSubstr("missing pose 1 't_pose'"));
  s = Finish(kAny, session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  // The refused cancels above left the session open: the admin may cancel it, then it is gone.
  EXPECT_TRUE(Cancel(kAdmin, session).ok());
  s = Cancel(kAlice, session);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  s = Capture(kAdmin, "no-such-session");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  // A viewer learns nothing about sessions: refused even for an unknown one.
  EXPECT_EQ(Capture(kViewer, "no-such-session").error_code(), grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(CalibrationTokensTest, ResetNeedsTheAdminOrTheActorsPublishToken) {
  grpc::Status s = Reset(nullptr, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Reset(kUnknown, "alice").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  s = Reset(kViewer, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "calibration needs the admin or a publish token");
  s = Reset(kBob, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "this token may not calibrate actor 'alice'");
  EXPECT_TRUE(Reset(kAlice, "alice").ok());
  EXPECT_TRUE(Reset(kAdmin, "alice").ok());
  EXPECT_TRUE(Reset(kAny, "bob").ok());
  EXPECT_EQ(Reset(kAdmin, "carol").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Reset(kBob, "carol").error_code(), grpc::StatusCode::PERMISSION_DENIED);
}

TEST_F(CalibrationTokensTest, OnlyTheAdminDeletesActors) {
  CreateActor("dora", kAdmin);
  grpc::Status s = Delete(nullptr, "dora");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(s.error_message(), "missing 'authorization: Bearer <token>' metadata");
  s = Delete(kUnknown, "dora");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(s.error_message(), "unknown token");
  // Not even a publish token of that actor or of every actor.
  for (const char* token : {kViewer, kAny}) {
    s = Delete(token, "dora");
    EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED) << token;
    EXPECT_EQ(s.error_message(), "deleting actors needs the admin token") << token;
  }
  s = Delete(kAlice, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "deleting actors needs the admin token");
  EXPECT_EQ(Delete(kAdmin, "carol").error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(Delete(kAdmin, "dora").ok());
  s = Delete(kAdmin, "dora");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(s.error_message(), "no actor named 'dora'");
}

TEST_F(CalibrationTokensTest, ImportAsCalibrationExportAsGetSkeleton) {
  EXPECT_EQ(Import(nullptr, "alice").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::Status s = Import(kViewer, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "calibration needs the admin or a publish token");
  s = Import(kBob, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "this token may not calibrate actor 'alice'");
  for (const char* token : {kAlice, kAdmin, kAny}) {
    s = Import(token, "alice");
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << token;
    EXPECT_THAT(s.error_message(), HasSubstr("the imported calibration: expected a string "
                                             "\"skeleton_asf\""))
        << token;
  }
  EXPECT_EQ(Export(nullptr, "alice").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  s = Export(kBob, "alice");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(s.error_message(), "this token may not read actor 'alice'");
  for (const char* token : {kViewer, kAlice, kAdmin}) {
    s = Export(token, "alice");
    EXPECT_EQ(s.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << token;
    EXPECT_EQ(s.error_message(), "actor 'alice' is not calibrated") << token;
  }
  EXPECT_EQ(Export(kAdmin, "carol").error_code(), grpc::StatusCode::NOT_FOUND);
}

}  // namespace
}  // namespace posecast::testing
