// The calibration tests' server fixture (e2e_test): one real posecast-server per test suite,
// started with the skeleton model learnt from the procedural subjects of
// tests/server/calibration_test_util.h.
#ifndef POSECAST_TESTS_SERVER_CALIBRATION_SERVER_FIXTURE_H_
#define POSECAST_TESTS_SERVER_CALIBRATION_SERVER_FIXTURE_H_

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "posecast/v1/posecast.grpc.pb.h"
#include "tests/common/files.h"
#include "tests/server/calibration_test_util.h"
#include "tests/server/server_process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {

// One posecast-server per test suite with the procedural skeleton model. A suite calls
// StartServer(flags, tokens) from its SetUpTestSuite and StopServer() from TearDownTestSuite;
// SetUp fails the test when the server did not come up and opens stub_.
class CalibrationServerFixture : public ::testing::Test {
 protected:
  // `extra_args` are appended to --skeleton-model MODEL --workers 1; a non-empty `tokens` (the
  // tokens file's text) is written next to the model and enforced with --tokens.
  static void StartServer(std::vector<std::string> extra_args = {},
                          const std::string& tokens = "") {
    dir_ = new TempDir();
    ASSERT_TRUE(SaveProceduralSkeletonModel(dir_->File("model.skm")).ok());
    std::vector<std::string> args = {"--skeleton-model", dir_->File("model.skm"), "--workers", "1"};
    if (!tokens.empty()) {
      WriteFile(dir_->File("tokens"), tokens);
      args.push_back("--tokens");
      args.push_back(dir_->File("tokens"));
    }
    args.insert(args.end(), extra_args.begin(), extra_args.end());
    server_ = new ServerProcess(args);
    if (!server_->started()) return;
    serving_ = WaitServing(InsecureChannel(server_->address()).get(), std::chrono::seconds(60));
  }
  static void StopServer() {
    delete server_;
    delete dir_;
    server_ = nullptr;
    dir_ = nullptr;
    serving_ = false;
  }
  void SetUp() override {
    ASSERT_TRUE(server_ != nullptr && server_->started());
    ASSERT_TRUE(serving_) << server_->log();
    stub_ = v1::PoseCast::NewStub(InsecureChannel(server_->address()));
  }
  // Creates `name` (with `token` when the server enforces tokens); an existing actor is fine.
  void CreateActor(const std::string& name, const std::string& token = "") {
    grpc::ClientContext context;
    Prepare(&context, token);
    v1::CreateActorRequest request;
    request.set_actor(name);
    v1::ActorInfo info;
    const grpc::Status s = stub_->CreateActor(&context, request, &info);
    ASSERT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::ALREADY_EXISTS) << s.error_message();
  }

  inline static TempDir* dir_ = nullptr;
  inline static ServerProcess* server_ = nullptr;
  inline static bool serving_ = false;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_CALIBRATION_SERVER_FIXTURE_H_
