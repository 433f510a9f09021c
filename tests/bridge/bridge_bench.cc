// The bridge's per-pose work without the sockets: the humanoid solve, the VMC bundle, the
// VRChat messages and the BVH stream line, for the procedural walk on the default skeleton
// (CMU topology, 62 DOFs, 32 humanoid bones). docs/performance.md, "posecast-bridge".
#include <benchmark/benchmark.h>

#include <optional>
#include <string>

#include "posecast/bridge/humanoid.h"
#include "posecast/bridge/vmc.h"
#include "posecast/core/bvh.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/procedural.h"

namespace posecast::bridge {
namespace {

struct Fixture {
  Motion walk = *GenerateDefaultMotion("walk");
  HumanoidRig rig = *HumanoidRig::Create(walk.skeleton, CmuHumanoidMap());
  HumanoidPose pose = rig.MakePose();
  GlobalPose global{walk.skeleton};
};

void BM_HumanoidSolve(benchmark::State& state) {
  Fixture f;
  int frame = 0;
  for (auto _ : state) {
    ForwardKinematics(f.walk.skeleton, f.walk.frame(frame), &f.global);
    benchmark::DoNotOptimize(f.rig.Solve(f.global.joints, &f.pose));
    frame = (frame + 1) % f.walk.num_frames();
  }
}
BENCHMARK(BM_HumanoidSolve);

void BM_VmcBundle(benchmark::State& state) {
  Fixture f;
  ForwardKinematics(f.walk.skeleton, f.walk.frame(0), &f.global);
  f.rig.Solve(f.global.joints, &f.pose);
  OscWriter bundle;
  for (auto _ : state) {
    WriteVmcBundle(f.rig, f.pose, 1.0f, &bundle);
    benchmark::DoNotOptimize(bundle.bytes().data());
  }
  state.counters["bytes"] = static_cast<double>(bundle.size());
}
BENCHMARK(BM_VmcBundle);

void BM_VrchatMessages(benchmark::State& state) {
  Fixture f;
  ForwardKinematics(f.walk.skeleton, f.walk.frame(0), &f.global);
  f.rig.Solve(f.global.joints, &f.pose);
  VrchatWriter writer = *VrchatWriter::Create(f.rig, DefaultVrchatTrackers());
  for (auto _ : state) {
    writer.Write(f.pose);
    benchmark::DoNotOptimize(writer.messages().data());
  }
}
BENCHMARK(BM_VrchatMessages);

void BM_BvhStreamLine(benchmark::State& state) {
  Fixture f;
  BvhWriter writer(f.walk.skeleton);
  std::string line;
  int frame = 0;
  for (auto _ : state) {
    line.clear();
    writer.AppendFrame(f.walk.frame(frame), &line);
    benchmark::DoNotOptimize(line.data());
    frame = (frame + 1) % f.walk.num_frames();
  }
}
BENCHMARK(BM_BvhStreamLine);

}  // namespace
}  // namespace posecast::bridge

BENCHMARK_MAIN();
