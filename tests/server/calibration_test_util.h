// Fixtures of the calibration tests that run a real server: procedural subjects of varied
// proportions, the skeleton model learnt from them (the server's --skeleton-model), and a test
// fixture running one posecast-server with that model per test suite.
#ifndef POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
#define POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {

// The procedural default skeleton scaled by a random factor in [0.9, 1.1] and each bone by a
// further ±3 %, drawn from `seed`.
inline Skeleton ScaledDefaultSkeleton(uint32_t seed) {
  const Skeleton base = MakeDefaultSkeleton();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> scale(0.9, 1.1), bone(-0.03, 0.03);
  const double s = scale(rng);
  std::vector<double> lengths = *BoneLengths(base);
  for (double& l : lengths) l *= s * (1.0 + bone(rng));
  return *WithBoneLengths(base, lengths);
}

// Learns a skeleton model from ScaledDefaultSkeleton(100 … 119) and saves it at `path`.
inline absl::Status SaveProceduralSkeletonModel(const std::string& path) {
  std::vector<Skeleton> subjects;
  for (uint32_t i = 100; i < 120; ++i) subjects.push_back(ScaledDefaultSkeleton(i));
  absl::StatusOr<SkeletonModel> model = SkeletonModel::Learn(subjects);
  if (!model.ok()) return model.status();
  return model->Save(path);
}

// A simulated calibration session (CalibrationSimulationOptions with `seed`) of
// ScaledDefaultSkeleton(seed), and its frames as `actor`'s SensorFrames (sequence 1, 2, …)
// captured from now on.
struct SimulatedStream {
  Skeleton truth;
  SimulatedCalibration sim;
  std::vector<v1::SensorFrame> frames;
};
inline absl::StatusOr<SimulatedStream> SimulateCalibrationStream(const std::string& actor,
                                                                 uint32_t seed) {
  SimulatedStream out;
  out.truth = ScaledDefaultSkeleton(seed);
  CalibrationSimulationOptions options;
  options.seed = seed;
  absl::StatusOr<SimulatedCalibration> sim = SimulateCalibrationSession(out.truth, options);
  if (!sim.ok()) return sim.status();
  out.sim = *std::move(sim);
  const int64_t t0 = std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::system_clock::now().time_since_epoch())
                         .count();
  for (size_t i = 0; i < out.sim.recording.frames.size(); ++i) {
    out.frames.push_back(SensorFrameToProto(actor, i + 1, t0, out.sim.recording.frames[i]));
  }
  return out;
}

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

#endif  // POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
