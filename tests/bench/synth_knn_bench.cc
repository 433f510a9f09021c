// KNN query cost at the size the synthesiser runs with: ~31,000 window rows of 3 × 62 values
// (all CMU motions at 40 fps, history m = 3), k = 40. Uses the real CMU windows when the shared
// corpus is present (about 10 s to import), otherwise random rows of the same shape with a
// decaying spectrum. Also the window-database build for the procedural default database.
#include <benchmark/benchmark.h>

#include <Eigen/QR>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"
#include "posecast/core/resample.h"
#include "posecast/core/sensor_model.h"
#include "posecast/synth/knn.h"
#include "posecast/synth/window_database.h"

namespace posecast::synth {
namespace {

constexpr int kK = 40;
constexpr int kHistory = 3;
constexpr int kNumQueries = 256;
constexpr int kRandomRows = 31000;
constexpr int kRandomDims = kHistory * 62;

struct Problem {
  KnnIndex::RowMatrix rows;
  std::vector<std::vector<double>> queries;
  std::string source;
};

std::vector<std::string> SplitTabs(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t tab = line.find('\t', start);
    fields.push_back(line.substr(start, tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return fields;
}

// All CMU AMC motions of the shared corpus at 40 fps, or nullopt when the corpus is absent.
std::optional<MotionDatabase> LoadCmuDatabase() {
  const std::filesystem::path dir = POSECAST_SHARED_DATA;
  std::ifstream manifest(dir / "MANIFEST.tsv");
  if (!manifest) return std::nullopt;
  std::map<std::string, Skeleton> skeletons;
  MotionDatabaseBuilder builder;
  std::string line;
  std::getline(manifest, line);  // header
  int skipped = 0;
  while (std::getline(manifest, line)) {
    const std::vector<std::string> f = SplitTabs(line);
    if (f.size() < 4 || f[1].rfind("AMC", 0) != 0) continue;
    const std::filesystem::path amc = dir / f[0];
    const std::string subject_dir = amc.parent_path().filename().string();
    const std::string asf = (amc.parent_path() / (subject_dir + ".asf")).string();
    auto it = skeletons.find(asf);
    if (it == skeletons.end()) {
      absl::StatusOr<Skeleton> skeleton = ReadAsf(asf);
      if (!skeleton.ok()) {
        ++skipped;
        continue;
      }
      it = skeletons.emplace(asf, *std::move(skeleton)).first;
    }
    absl::StatusOr<Motion> motion = ReadAmc(amc.string(), it->second);
    if (!motion.ok()) {
      ++skipped;
      continue;
    }
    absl::StatusOr<Motion> resampled = Resample(*motion, 40.0);
    if (!resampled.ok() || !builder.Add(*resampled, f[3], f[2], f[0]).ok()) ++skipped;
  }
  if (builder.num_sequences() == 0) return std::nullopt;
  if (skipped > 0) std::fprintf(stderr, "synth_knn_bench: skipped %d CMU files\n", skipped);
  absl::StatusOr<std::string> bytes = builder.Serialize();
  if (!bytes.ok()) return std::nullopt;
  absl::StatusOr<MotionDatabase> db = MotionDatabase::FromBytes(*std::move(bytes), "cmu");
  if (!db.ok()) return std::nullopt;
  return *std::move(db);
}

Problem MakeProblem() {
  Problem problem;
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  const auto start = std::chrono::steady_clock::now();
  if (std::optional<MotionDatabase> db = LoadCmuDatabase()) {
    absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(db->skeleton());
    if (layout.ok()) {
      WindowOptions options;
      options.history = kHistory;
      absl::StatusOr<WindowDatabase> windows = WindowDatabase::Build(*db, *layout, options);
      if (windows.ok()) {
        problem.rows = windows->inputs();
        problem.source = "cmu";
        // Queries near real windows, as the run-time history is (noise ~0.5 degree, 5 mm).
        std::uniform_int_distribution<int> pick(0, static_cast<int>(problem.rows.rows()) - 1);
        for (int q = 0; q < kNumQueries; ++q) {
          const auto row = problem.rows.row(pick(rng));
          std::vector<double> query(row.data(), row.data() + row.size());
          for (double& v : query) v += 0.008 * normal(rng);
          problem.queries.push_back(std::move(query));
        }
      }
    }
  }
  if (problem.source.empty()) {
    // Same shape, intrinsic dimension of a few tens (like motion windows).
    const int n = kRandomRows + kNumQueries;
    Eigen::MatrixXd g(kRandomDims, kRandomDims);
    for (int i = 0; i < g.size(); ++i) g.data()[i] = normal(rng);
    const Eigen::MatrixXd basis = Eigen::HouseholderQR<Eigen::MatrixXd>(g).householderQ();
    KnnIndex::RowMatrix all(n, kRandomDims);
    Eigen::VectorXd z(kRandomDims);
    for (int r = 0; r < n; ++r) {
      for (int j = 0; j < kRandomDims; ++j) z[j] = std::exp(-j / 12.0) * normal(rng);
      all.row(r) = (basis * z).transpose().cast<float>();
    }
    problem.rows = all.topRows(kRandomRows);
    for (int q = 0; q < kNumQueries; ++q) {
      const auto row = all.row(kRandomRows + q);
      problem.queries.emplace_back(row.data(), row.data() + row.size());
    }
    problem.source = "random";
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fprintf(stderr, "synth_knn_bench: %s rows %ld x %ld, prepared in %.1f s\n",
               problem.source.c_str(), static_cast<long>(problem.rows.rows()),
               static_cast<long>(problem.rows.cols()), seconds);
  return problem;
}

const Problem& GetProblem() {
  static const Problem* problem = new Problem(MakeProblem());
  return *problem;
}

// Recall@k of `index` against exact search over the same reduced space.
double Recall(const KnnIndex& index, const KnnIndex& exact) {
  KnnWorkspace ws(index, kK), exact_ws(exact, kK);
  std::vector<int> rows(kK), exact_rows(kK);
  std::vector<float> dist(kK), exact_dist(kK);
  int hits = 0, total = 0;
  for (const std::vector<double>& query : GetProblem().queries) {
    const int found = index.Search(query, kK, &ws, rows, dist);
    const int exact_found = exact.Search(query, kK, &exact_ws, exact_rows, exact_dist);
    const std::set<int> truth(exact_rows.begin(), exact_rows.begin() + exact_found);
    for (int i = 0; i < found; ++i) hits += static_cast<int>(truth.count(rows[i]));
    total += exact_found;
  }
  return static_cast<double>(hits) / total;
}

void BM_KnnQuery(benchmark::State& state, KnnOptions options) {
  const Problem& problem = GetProblem();
  absl::StatusOr<KnnIndex> index = KnnIndex::Build(problem.rows, options);
  if (!index.ok()) {
    state.SkipWithError(std::string(index.status().message()).c_str());
    return;
  }
  KnnWorkspace workspace(*index, kK);
  std::vector<int> rows(kK);
  std::vector<float> dist(kK);
  size_t q = 0;
  for (auto _ : state) {
    const int found = index->Search(problem.queries[q], kK, &workspace, rows, dist);
    benchmark::DoNotOptimize(found);
    benchmark::DoNotOptimize(rows.data());
    q = (q + 1) % problem.queries.size();
  }
  // Against exact search in the full (unreduced) space: what PCA and FLANN lose together.
  KnnOptions exact_options;
  exact_options.pca_dims = 0;
  absl::StatusOr<KnnIndex> exact = KnnIndex::Build(problem.rows, exact_options);
  if (exact.ok()) state.counters["recall_vs_exact"] = Recall(*index, *exact);
  if (options.backend == KnnBackend::kFlann) {
    // Against brute force in the same reduced space: what FLANN alone loses.
    KnnOptions brute_options = options;
    brute_options.backend = KnnBackend::kBruteForce;
    absl::StatusOr<KnnIndex> brute = KnnIndex::Build(problem.rows, brute_options);
    if (brute.ok()) state.counters["recall_vs_brute"] = Recall(*index, *brute);
  }
  state.counters["rows"] = static_cast<double>(problem.rows.rows());
  state.counters["reduced_dims"] = index->reduced_dims();
  state.SetLabel(problem.source);
}

void BM_WindowDatabaseBuild(benchmark::State& state) {
  absl::StatusOr<MotionDatabase> db = BuildDefaultDatabase();
  if (!db.ok()) {
    state.SkipWithError(std::string(db.status().message()).c_str());
    return;
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(db->skeleton());
  if (!layout.ok()) {
    state.SkipWithError(std::string(layout.status().message()).c_str());
    return;
  }
  WindowOptions options;
  options.history = static_cast<int>(state.range(0));
  int windows = 0;
  for (auto _ : state) {
    absl::StatusOr<WindowDatabase> built = WindowDatabase::Build(*db, *layout, options);
    if (!built.ok()) {
      state.SkipWithError(std::string(built.status().message()).c_str());
      return;
    }
    windows = built->num_windows();
    benchmark::DoNotOptimize(built->inputs().data());
  }
  state.counters["frames"] = static_cast<double>(db->num_frames());
  state.counters["windows"] = windows;
  state.counters["frames_per_s"] = benchmark::Counter(
      static_cast<double>(db->num_frames()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_WindowDatabaseBuild)->Arg(3)->Unit(benchmark::kMillisecond);

void BM_KnnIndexBuild(benchmark::State& state, KnnOptions options) {
  const Problem& problem = GetProblem();
  for (auto _ : state) {
    absl::StatusOr<KnnIndex> index = KnnIndex::Build(problem.rows, options);
    benchmark::DoNotOptimize(index.ok());
  }
  state.SetLabel(problem.source);
}

[[maybe_unused]] const bool kRegistered = [] {
  for (const int pca : {16, 32, 64, 0}) {
    KnnOptions options;
    options.backend = KnnBackend::kBruteForce;
    options.pca_dims = pca;
    benchmark::RegisterBenchmark(("BM_KnnQuery/brute/" + std::to_string(pca)).c_str(), BM_KnnQuery,
                                 options)
        ->Unit(benchmark::kMicrosecond);
  }
  for (const int pca : {16, 32}) {
    for (const int checks : {32, 128, 512}) {
      KnnOptions options;
      options.backend = KnnBackend::kFlann;
      options.pca_dims = pca;
      options.flann_checks = checks;
      benchmark::RegisterBenchmark(
          ("BM_KnnQuery/flann/" + std::to_string(pca) + "/checks:" + std::to_string(checks))
              .c_str(),
          BM_KnnQuery, options)
          ->Unit(benchmark::kMicrosecond);
    }
  }
  for (const KnnBackend backend : {KnnBackend::kBruteForce, KnnBackend::kFlann}) {
    KnnOptions options;
    options.backend = backend;
    benchmark::RegisterBenchmark(
        ("BM_KnnIndexBuild/" + std::string(KnnBackendName(backend)) + "/32").c_str(),
        BM_KnnIndexBuild, options)
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3);
  }
  return true;
}();

}  // namespace
}  // namespace posecast::synth
