// BM_LocalModel/<model>/<K>: one LocalModel::Fit at the real-time sizes (inputs: 3 frames × 62
// DOFs, outputs: 62 DOFs), K neighbours of motion-like data (a few latent trajectories + noise).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cstdlib>
#include <random>

#include "posecast/synth/local_model.h"

namespace posecast::synth {
namespace {

constexpr int kDofs = 62;
constexpr int kFrames = 3;
constexpr int kLatent = 10;

Eigen::MatrixXd Gaussian(int rows, int cols, std::mt19937* rng, double sigma) {
  std::normal_distribution<double> normal(0.0, sigma);
  Eigen::MatrixXd m(rows, cols);
  for (int j = 0; j < cols; ++j) {
    for (int i = 0; i < rows; ++i) m(i, j) = normal(*rng);
  }
  return m;
}

void BM_LocalModel(benchmark::State& state, LocalModelKind kind) {
  const int k = static_cast<int>(state.range(0));
  std::mt19937 rng(42);
  const Eigen::MatrixXd mix = Gaussian(kLatent, kDofs, &rng, 0.3);
  Eigen::MatrixXd x(k, kFrames * kDofs), y(k, kDofs);
  for (int i = 0; i < k; ++i) {
    const Eigen::VectorXd latent = Gaussian(kLatent, 1, &rng, 1.0);
    const Eigen::VectorXd velocity = Gaussian(kLatent, 1, &rng, 0.05);
    for (int f = 0; f < kFrames; ++f) {
      x.row(i).segment(f * kDofs, kDofs) = (latent - (f + 1) * velocity).transpose() * mix;
    }
    y.row(i) = latent.transpose() * mix;
  }
  x += Gaussian(k, kFrames * kDofs, &rng, 0.002);
  y += Gaussian(k, kDofs, &rng, 0.002);
  const Eigen::VectorXd query = x.row(0).transpose() + Gaussian(kFrames * kDofs, 1, &rng, 0.01);
  const Eigen::VectorXd previous = query.head(kDofs);

  auto model = CreateLocalModel(kind, k, kFrames * kDofs, kDofs, LocalModelOptions{});
  if (!model.ok()) {
    state.SkipWithError(std::string(model.status().message()).c_str());
    return;
  }
  Prior prior(kDofs);
  for (auto _ : state) {
    (*model)->Fit(x, y, query, previous, &prior);
    benchmark::DoNotOptimize(prior.mean.data());
    benchmark::ClobberMemory();
  }
  state.SetLabel(std::string(LocalModelName(kind)));
}

BENCHMARK_CAPTURE(BM_LocalModel, ours, LocalModelKind::kOurs)
    ->Arg(20)
    ->Arg(40)
    ->Arg(80)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LocalModel, paper, LocalModelKind::kPaper)
    ->Arg(20)
    ->Arg(40)
    ->Arg(80)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LocalModel, lpcr, LocalModelKind::kLpcr)
    ->Arg(20)
    ->Arg(40)
    ->Arg(80)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LocalModel, lpca, LocalModelKind::kLpca)
    ->Arg(20)
    ->Arg(40)
    ->Arg(80)
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_LocalModel, ik, LocalModelKind::kIk)
    ->Arg(20)
    ->Arg(40)
    ->Arg(80)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posecast::synth
