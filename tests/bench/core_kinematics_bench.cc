// BM_ForwardKinematics: one full-body FK per iteration on a CMU skeleton (62 DOFs, 31 joints)
// when the corpus is present, else on a 31-joint random skeleton.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"
#include "posecast/core/skeleton.h"

namespace posecast {
namespace {

Skeleton ChainSkeleton(int num_joints) {
  RawSkeleton raw;
  raw.name = "bench";
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int j = 0; j < num_joints; ++j) {
    RawJoint joint;
    joint.name = "j" + std::to_string(j);
    joint.parent = j == 0 ? -1 : (j - 1) / 2;
    joint.offset_m = Eigen::Vector3d(unit(rng), unit(rng), unit(rng)) * 0.2;
    joint.pre_rotation = Eigen::Quaterniond(1, unit(rng), unit(rng), unit(rng)).normalized();
    if (j == 0) {
      joint.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
                    {DofType::kRx}, {DofType::kRy}, {DofType::kRz}};
    } else {
      joint.dofs = {{DofType::kRx}, {DofType::kRy}};
    }
    raw.joints.push_back(joint);
  }
  return *BuildSkeleton(raw);
}

void BM_ForwardKinematics(benchmark::State& state) {
  const Skeleton skeleton = ChainSkeleton(static_cast<int>(state.range(0)));
  GlobalPose out(skeleton);
  std::vector<double> pose(skeleton.num_dofs());
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> angle(-1.0, 1.0);
  for (double& v : pose) v = angle(rng);
  for (auto _ : state) {
    ForwardKinematics(skeleton, pose, &out);
    benchmark::DoNotOptimize(out.joints.back().translation_m);
    pose[3] += 1e-9;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["joints"] = skeleton.num_joints();
  state.counters["dofs"] = skeleton.num_dofs();
}
BENCHMARK(BM_ForwardKinematics)->Arg(31)->Arg(64);

void BM_EulerToQuaternion(benchmark::State& state) {
  Eigen::Vector3d angles(0.3, -0.2, 1.1);
  for (auto _ : state) {
    benchmark::DoNotOptimize(EulerToQuaternion(EulerOrder::kZYX, angles));
    angles[0] += 1e-9;
  }
}
BENCHMARK(BM_EulerToQuaternion);

}  // namespace
}  // namespace posecast
