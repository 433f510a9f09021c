// What the calibration tests of the service share: procedural subjects of varied proportions,
// the skeleton model learnt from them (the server's --skeleton-model), simulated calibration
// sessions as the proto, an offline calibration, and the calibration RPCs made easy.
// tests/server/calibration_server_fixture.h runs one posecast-server with that model per suite.
#ifndef POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
#define POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <future>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_file.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"
#include "tests/common/clock.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {

// The procedural default skeleton scaled by a random factor in [0.9, 1.1] and each bone by a
// further ±3 %, drawn from `seed`.
inline Skeleton ScaledDefaultSkeleton(uint32_t seed) {
  const Skeleton base = MakeDefaultSkeleton();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> scale(0.9, 1.1), bone(-0.03, 0.03);
  const double s = scale(rng);
  std::vector<double> lengths = *synth::BoneLengths(base);
  for (double& l : lengths) l *= s * (1.0 + bone(rng));
  return *synth::WithBoneLengths(base, lengths);
}

// Learns a skeleton model from ScaledDefaultSkeleton(100 … 119) and saves it at `path`.
inline absl::Status SaveProceduralSkeletonModel(const std::string& path) {
  std::vector<Skeleton> subjects;
  for (uint32_t i = 100; i < 120; ++i) subjects.push_back(ScaledDefaultSkeleton(i));
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Learn(subjects);
  if (!model.ok()) return model.status();
  return model->Save(path);
}

// A simulated calibration session (CalibrationSimulationOptions with `seed`) of
// ScaledDefaultSkeleton(seed), and its frames as `actor`'s SensorFrames (sequence 1, 2, …)
// captured from now on.
struct SimulatedStream {
  Skeleton truth;
  synth::SimulatedCalibration sim;
  std::vector<v1::SensorFrame> frames;
};
inline absl::StatusOr<SimulatedStream> SimulateCalibrationStream(const std::string& actor,
                                                                 uint32_t seed, int rounds = 1) {
  SimulatedStream out;
  out.truth = ScaledDefaultSkeleton(seed);
  synth::CalibrationSimulationOptions options;
  options.seed = seed;
  options.rounds = rounds;
  absl::StatusOr<synth::SimulatedCalibration> sim =
      synth::SimulateCalibrationSession(out.truth, options);
  if (!sim.ok()) return sim.status();
  out.sim = *std::move(sim);
  const int64_t t0 = NowUnixNs();
  for (size_t i = 0; i < out.sim.recording.frames.size(); ++i) {
    out.frames.push_back(SensorFrameToProto(actor, i + 1, t0, out.sim.recording.frames[i]));
  }
  return out;
}

// A calibration made offline from a simulated session (SimulateCalibrationStream(actor, seed)),
// and its calibration file as `posecast-db calibrate --json` writes it.
struct OfflineCalibration {
  SimulatedStream stream;
  synth::CalibrationResult result;
  std::string text;
};
inline absl::StatusOr<OfflineCalibration> CalibrateOffline(const synth::SkeletonModel& model,
                                                           const std::string& actor,
                                                           uint32_t seed) {
  OfflineCalibration out;
  absl::StatusOr<SimulatedStream> stream = SimulateCalibrationStream(actor, seed);
  if (!stream.ok()) return stream.status();
  out.stream = *std::move(stream);
  absl::StatusOr<synth::CalibrationResult> result =
      synth::CalibrateRecording(model, out.stream.sim.recording);
  if (!result.ok()) return result.status();
  out.result = *std::move(result);
  absl::StatusOr<std::string> text = synth::CalibrationFileText(out.result, model);
  if (!text.ok()) return text.status();
  out.text = *std::move(text);
  return out;
}

// Calls CapturePose for poses 0 … 7 of `session` (`rounds` times: round r's holds with round r)
// while a publisher streams `frames` (one every `period`): the first capture listens before the
// stream starts, each later one is issued as soon as the previous returns, i.e. during the
// previous hold or the transition after it. Stops at the first failed capture (its status and
// index in the sequence).
struct LiveCaptures {
  grpc::Status status;
  int failed_pose = -1;
  std::vector<v1::CapturePoseResponse> responses;
};
inline LiveCaptures CaptureLive(v1::PoseCast::Stub* stub, const std::string& session,
                                const std::vector<v1::SensorFrame>& frames,
                                std::chrono::milliseconds period, const std::string& token = "",
                                int rounds = 1) {
  auto capture = [&](int k, v1::CapturePoseResponse* response) {
    grpc::ClientContext context;
    Prepare(&context, token, std::chrono::seconds(60));
    v1::CapturePoseRequest request;
    request.set_session_id(session);
    request.set_pose_index(k % synth::kNumCalibrationPoses);
    request.set_round(static_cast<uint32_t>(k / synth::kNumCalibrationPoses));
    return stub->CapturePose(&context, request, response);
  };
  std::future<std::pair<grpc::Status, v1::CapturePoseResponse>> first =
      std::async(std::launch::async, [&] {
        v1::CapturePoseResponse response;
        grpc::Status status = capture(0, &response);
        return std::make_pair(status, response);
      });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::atomic<bool> stop{false};
  std::thread publisher_thread([&] { PublishPaced(stub, frames, period, token, &stop); });
  LiveCaptures out;
  auto [status0, response0] = first.get();
  out.status = status0;
  if (status0.ok()) out.responses.push_back(response0);
  for (int k = 1; out.status.ok() && k < rounds * synth::kNumCalibrationPoses; ++k) {
    v1::CapturePoseResponse response;
    out.status = capture(k, &response);
    if (out.status.ok()) out.responses.push_back(response);
  }
  if (!out.status.ok()) {
    out.failed_pose = static_cast<int>(out.responses.size());
    stop = true;
  }
  publisher_thread.join();
  return out;
}

// CreateActor and ImportCalibration against a server without tokens.
inline grpc::Status CreateActorRpc(v1::PoseCast::Stub* stub, const std::string& name) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::CreateActorRequest request;
  request.set_actor(name);
  v1::ActorInfo info;
  return stub->CreateActor(&context, request, &info);
}
inline grpc::Status ImportCalibrationRpc(v1::PoseCast::Stub* stub, const std::string& actor,
                                         const std::string& text,
                                         v1::ImportCalibrationResponse* response) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::ImportCalibrationRequest request;
  request.set_actor(actor);
  request.set_calibration_json(text);
  return stub->ImportCalibration(&context, request, response);
}

// GetSkeleton of `actor` ("" for the database's reference skeleton).
inline grpc::Status GetSkeletonInfo(v1::PoseCast::Stub* stub, const std::string& actor,
                                    v1::SkeletonInfo* info) {
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::GetSkeletonRequest request;
  request.set_actor(actor);
  return stub->GetSkeleton(&context, request, info);
}

// Subscribes to `actor` with global transforms, publishes the first 20 of `frames` (sequences
// from `first_sequence`, one every `period`) and returns the distance between the lfemur and
// ltibia joints in the first pose of those frames that comes back: the femur length the
// synthesiser used.
inline absl::StatusOr<double> SynthesisedFemurLength(v1::PoseCast::Stub* stub,
                                                     const std::string& actor,
                                                     const std::vector<v1::SensorFrame>& frames,
                                                     uint64_t first_sequence,
                                                     std::chrono::milliseconds period) {
  v1::SkeletonInfo info;
  if (grpc::Status s = GetSkeletonInfo(stub, actor, &info); !s.ok()) {
    return absl::UnknownError("GetSkeleton: " + s.error_message());
  }
  int femur = -1, tibia = -1;
  for (int j = 0; j < info.joints_size(); ++j) {
    if (info.joints(j).name() == "lfemur") femur = j;
    if (info.joints(j).name() == "ltibia") tibia = j;
  }
  if (femur < 0 || tibia < 0) return absl::NotFoundError("no lfemur / ltibia joint");
  grpc::ClientContext sub_context;
  Prepare(&sub_context, "", std::chrono::seconds(30));
  v1::SubscribeRequest sub;
  sub.set_actor(actor);
  sub.set_include_global_transforms(true);
  std::unique_ptr<grpc::ClientReader<v1::PoseFrame>> reader = stub->Subscribe(&sub_context, sub);
  std::thread more([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    Publisher publisher(stub);
    for (size_t i = 0; i < std::min<size_t>(20, frames.size()); ++i) {
      v1::PublishAck ack;
      v1::SensorFrame f = frames[i];
      f.set_sequence(first_sequence + i);
      if (!publisher.Send(f, &ack)) break;
      std::this_thread::sleep_for(period);
    }
    publisher.Finish();
  });
  // Poses of earlier frames (a backlog the worker was still synthesising on the old body when
  // the caller changed it — seen under ASan) are skipped: only this call's frames count.
  v1::PoseFrame pose;
  bool read = false;
  while ((read = reader->Read(&pose)) && pose.sequence() < first_sequence) {
  }
  sub_context.TryCancel();
  more.join();
  if (!read) return absl::UnavailableError("no pose arrived");
  if (pose.global_transforms_size() <= std::max(femur, tibia)) {
    return absl::DataLossError("the pose has no global transforms");
  }
  auto position = [&](int j) {
    const v1::Vec3& p = pose.global_transforms(j).translation_m();
    return Eigen::Vector3d(p.x(), p.y(), p.z());
  };
  return (position(tibia) - position(femur)).norm();
}

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_CALIBRATION_TEST_UTIL_H_
