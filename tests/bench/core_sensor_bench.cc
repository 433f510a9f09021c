// BM_PredictSites / BM_PredictSitesWithJacobians: one evaluation of the six-site sensor model
// (with its 6 × (3+3) × 62 Jacobians) per iteration on a 62-DOF CMU skeleton: the real 02.asf
// when the corpus is present, else a hand-built skeleton with the same topology and DOFs.
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "posecast/core/asf.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/skeleton.h"

namespace posecast {
namespace {

Skeleton HandBuiltCmuSkeleton() {
  struct J {
    const char* name;
    int parent;
    Eigen::Vector3d offset;
    std::vector<DofType> dofs;
  };
  using enum DofType;
  const std::vector<DofType> xyz = {kRx, kRy, kRz};
  const std::vector<J> joints = {
      {"root", -1, {0, 0, 0}, {kTx, kTy, kTz, kRx, kRy, kRz}},
      {"lhipjoint", 0, {0, 0, 0}, {}},
      {"lfemur", 1, {0.09, -0.08, 0.03}, xyz},
      {"ltibia", 2, {0.0, -0.42, 0.0}, {kRx}},
      {"lfoot", 3, {0.0, -0.41, 0.0}, {kRx, kRz}},
      {"ltoes", 4, {0.0, -0.03, 0.13}, {kRx}},
      {"rhipjoint", 0, {0, 0, 0}, {}},
      {"rfemur", 6, {-0.09, -0.08, 0.03}, xyz},
      {"rtibia", 7, {0.0, -0.42, 0.0}, {kRx}},
      {"rfoot", 8, {0.0, -0.41, 0.0}, {kRx, kRz}},
      {"rtoes", 9, {0.0, -0.03, 0.13}, {kRx}},
      {"lowerback", 0, {0, 0, 0}, xyz},
      {"upperback", 11, {0.0, 0.11, -0.01}, xyz},
      {"thorax", 12, {0.0, 0.11, 0.0}, xyz},
      {"lowerneck", 13, {0.0, 0.12, 0.0}, xyz},
      {"upperneck", 14, {0.0, 0.08, 0.02}, xyz},
      {"head", 15, {0.0, 0.08, 0.0}, xyz},
      {"lclavicle", 13, {0.0, 0.12, 0.0}, {kRy, kRz}},
      {"lhumerus", 17, {0.17, 0.03, 0.0}, xyz},
      {"lradius", 18, {0.28, 0.0, 0.0}, {kRx}},
      {"lwrist", 19, {0.2, 0.0, 0.0}, {kRy}},
      {"lhand", 20, {0.01, 0.0, 0.0}, {kRx, kRz}},
      {"lfingers", 21, {0.08, 0.0, 0.01}, {kRx}},
      {"lthumb", 21, {0.08, 0.0, 0.01}, {kRx, kRz}},
      {"rclavicle", 13, {0.0, 0.12, 0.0}, {kRy, kRz}},
      {"rhumerus", 24, {-0.17, 0.03, 0.0}, xyz},
      {"rradius", 25, {-0.28, 0.0, 0.0}, {kRx}},
      {"rwrist", 26, {-0.2, 0.0, 0.0}, {kRy}},
      {"rhand", 27, {-0.01, 0.0, 0.0}, {kRx, kRz}},
      {"rfingers", 28, {-0.08, 0.0, 0.01}, {kRx}},
      {"rthumb", 28, {-0.08, 0.0, 0.01}, {kRx, kRz}},
  };
  RawSkeleton raw;
  raw.name = "cmu_like";
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> unit(-0.3, 0.3);
  for (const J& j : joints) {
    RawJoint joint;
    joint.name = j.name;
    joint.parent = j.parent;
    joint.offset_m = j.offset;
    joint.pre_rotation = Eigen::Quaterniond(1.0, unit(rng), unit(rng), unit(rng)).normalized();
    for (DofType t : j.dofs) joint.dofs.push_back({t});
    raw.joints.push_back(std::move(joint));
  }
  raw.end_sites = {{"head_end", 16, {0.0, 0.17, 0.02}}};
  return *BuildSkeleton(std::move(raw));
}

Skeleton BenchSkeleton(benchmark::State& state) {
  auto real = ReadAsf(std::string(POSECAST_SHARED_DATA) + "/cmu/subjects/02/02.asf");
  if (real.ok()) {
    state.SetLabel("cmu 02.asf");
    return *std::move(real);
  }
  state.SetLabel("hand-built CMU-like");
  return HandBuiltCmuSkeleton();
}

std::vector<double> BenchPose(const Skeleton& skeleton) {
  std::vector<double> pose = skeleton.RestPose();
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> angle(-0.8, 0.8);
  for (int d = 0; d < skeleton.num_dofs(); ++d) {
    if (IsRotation(skeleton.dofs()[d].type)) pose[d] = angle(rng);
  }
  return pose;
}

void BM_PredictSites(benchmark::State& state) {
  const Skeleton skeleton = BenchSkeleton(state);
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  SensorModelWorkspace workspace(skeleton);
  SensorFrame frame;
  std::vector<double> pose = BenchPose(skeleton);
  for (auto _ : state) {
    PredictSites(skeleton, layout, pose, &workspace, &frame);
    benchmark::DoNotOptimize(frame.sites[0].position_m);
    pose[4] += 1e-9;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["dofs"] = skeleton.num_dofs();
}
BENCHMARK(BM_PredictSites);

void BM_PredictSitesWithJacobians(benchmark::State& state) {
  const Skeleton skeleton = BenchSkeleton(state);
  const SensorLayout layout = *SensorLayout::DefaultFor(skeleton);
  SensorModelWorkspace workspace(skeleton);
  SiteJacobians jacobians(skeleton.num_dofs());
  SensorFrame frame;
  std::vector<double> pose = BenchPose(skeleton);
  for (auto _ : state) {
    PredictSitesWithJacobians(skeleton, layout, pose, &workspace, &frame, &jacobians);
    benchmark::DoNotOptimize(jacobians.position[0].data());
    benchmark::DoNotOptimize(jacobians.angular[5].data());
    pose[4] += 1e-9;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["dofs"] = skeleton.num_dofs();
}
BENCHMARK(BM_PredictSitesWithJacobians);

void BM_OrientationResidual(benchmark::State& state) {
  const Eigen::Quaterniond a(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  Eigen::Quaterniond b(Eigen::AngleAxisd(0.9, Eigen::Vector3d(-1, 2, 0).normalized()));
  for (auto _ : state) {
    benchmark::DoNotOptimize(OrientationResidual(a, b));
    b.w() += 1e-12;
  }
}
BENCHMARK(BM_OrientationResidual);

}  // namespace
}  // namespace posecast
