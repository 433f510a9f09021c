// BM_SolveFrame/<backend>: one MAP solve on the default 62-DOF skeleton, six sites with
// position and orientation, IS-900-like sensor noise, a diagonal prior, start 0.1 rad from the
// truth on every rotation DOF (2.5 cm on the root translation).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cstdlib>
#include <iostream>
#include <random>
#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/core/rotation.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/canonical.h"
#include "posecast/synth/features.h"
#include "posecast/synth/local_model.h"
#include "posecast/synth/solver.h"

namespace posecast::synth {
namespace {

struct Problem {
  Skeleton canonical;
  SensorLayout layout;
  std::vector<double> start;
  SensorFrame targets;
  Prior prior;
  HeadingFrame reference{0.8, 1.2, -0.4};
};

Problem MakeProblem() {
  absl::StatusOr<PoseConverter> converter = PoseConverter::Create(MakeDefaultSkeleton());
  if (!converter.ok()) {
    std::cerr << converter.status() << "\n";
    std::abort();
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(converter->canonical());
  if (!layout.ok()) {
    std::cerr << layout.status() << "\n";
    std::abort();
  }
  Problem p{converter->canonical(), *layout, {}, {}, {}, {}};
  const int n = p.canonical.num_dofs();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> normal;
  std::bernoulli_distribution sign;
  std::vector<double> truth(n);
  for (int d = 0; d < n; ++d) {
    truth[d] = IsRotation(p.canonical.dofs()[d].type) ? 0.5 * unit(rng) : 0.2 * unit(rng);
  }
  truth[kRootTy] = 0.95;
  p.start = truth;
  for (int d = 0; d < n; ++d) {
    const double offset = IsRotation(p.canonical.dofs()[d].type) ? 0.1 : 0.025;
    p.start[d] += sign(rng) ? offset : -offset;
  }
  std::vector<double> canonical(n);
  Denormalize(truth, p.reference, canonical);
  SensorModelWorkspace workspace(p.canonical);
  PredictSites(p.canonical, p.layout, canonical, &workspace, &p.targets);
  for (SiteReading& site : p.targets.sites) {
    site.position_m += 0.003 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d w =
        DegToRad(0.5) * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    site.orientation =
        (site.orientation * Eigen::Quaterniond(Eigen::AngleAxisd(w.norm(), w.normalized())))
            .normalized();
  }
  p.prior.mean.resize(n);
  for (int d = 0; d < n; ++d) p.prior.mean[d] = truth[d] + 0.03 * normal(rng);
  p.prior.inv_sigma = Eigen::VectorXd::Constant(n, 1.0 / 0.1);
  p.prior.sqrt_info = Eigen::MatrixXd::Zero(n, n);
  p.prior.sqrt_info_rows = 0;
  return p;
}

void BM_SolveFrame(benchmark::State& state, SolverBackend backend) {
  const Problem p = MakeProblem();
  SolverOptions options;
  options.backend = backend;
  PoseSolver solver(p.canonical, p.layout, options);
  SolverInput input;
  input.targets = &p.targets;
  input.prior = &p.prior;
  input.reference = p.reference;
  std::vector<double> pose = p.start;
  int64_t iterations = 0;
  double final_cost = 0.0;
  for (auto _ : state) {
    std::copy(p.start.begin(), p.start.end(), pose.begin());
    const SolverStats stats = solver.Solve(input, pose);
    iterations += stats.iterations;
    final_cost = stats.final_cost;
    benchmark::DoNotOptimize(pose.data());
  }
  state.counters["lm_iterations"] =
      benchmark::Counter(static_cast<double>(iterations), benchmark::Counter::kAvgIterations);
  state.counters["final_cost"] = final_cost;
  state.counters["dofs"] = p.canonical.num_dofs();
}

BENCHMARK_CAPTURE(BM_SolveFrame, dense, SolverBackend::kDense)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SolveFrame, ceres, SolverBackend::kCeres)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posecast::synth
