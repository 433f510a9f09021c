// BM_SynthesizerStep: the whole per-frame pipeline (KNN + local model + LM solve) on one core.
// With the corpus present the database is all of CMU at 40 fps (the evaluation database) and the
// signals come from a held-out walk; otherwise the procedural default database.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/procedural.h"
#include "posecast/core/resample.h"
#include "posecast/core/sensor_signals.h"
#include "posecast/synth/synthesizer.h"

namespace posecast::synth {
namespace {

namespace fs = std::filesystem;

// All CMU AMC files at 40 fps, or the procedural database when the corpus is absent.
const MotionDatabase& Database() {
  static const MotionDatabase* const db = [] {
    MotionDatabaseBuilder builder;
    const fs::path root = fs::path(POSECAST_SHARED_DATA) / "cmu" / "subjects";
    std::error_code ec;
    if (fs::exists(root, ec)) {
      std::vector<fs::path> folders;
      for (const auto& entry : fs::directory_iterator(root)) folders.push_back(entry.path());
      std::sort(folders.begin(), folders.end());
      for (const fs::path& folder : folders) {
        const fs::path asf = folder / (folder.filename().string() + ".asf");
        auto skeleton = ReadAsf(asf.string());
        if (!skeleton.ok()) continue;
        std::vector<fs::path> amcs;
        for (const auto& entry : fs::directory_iterator(folder)) {
          if (entry.path().string().find(".amc") != std::string::npos) amcs.push_back(entry);
        }
        std::sort(amcs.begin(), amcs.end());
        for (const fs::path& amc : amcs) {
          auto motion = ReadAmc(amc.string(), *skeleton);
          if (!motion.ok()) continue;
          auto resampled = Resample(*motion, 40.0);
          if (resampled.ok()) builder.Add(*resampled, "", folder.filename().string()).IgnoreError();
        }
      }
    }
    if (builder.num_sequences() == 0) return new MotionDatabase(*BuildDefaultDatabase());
    return new MotionDatabase(*MotionDatabase::FromBytes(*builder.Serialize()));
  }();
  return *db;
}

void BM_SynthesizerStep(benchmark::State& state) {
  const MotionDatabase& db = Database();
  const auto method = static_cast<LocalModelKind>(state.range(0));
  SynthesisOptions options;
  options.model = method;
  options.k = static_cast<int>(state.range(1));
  const int test_sequence = db.num_sequences() / 2;
  const int excluded[] = {test_sequence};
  auto layout = SensorLayout::DefaultFor(db.skeleton());
  auto model = SynthesisModel::Build(db, *layout, options, excluded);
  if (!model.ok()) {
    state.SkipWithError(std::string(model.status().message()).c_str());
    return;
  }
  const Motion truth = db.ExtractMotion(test_sequence);
  auto truth_layout = SensorLayout::DefaultFor(truth.skeleton);
  auto signals = SynthesizeSignals(truth, *truth_layout, SignalOptions{});
  auto synthesizer = Synthesizer::Create(*model, truth.skeleton, *truth_layout);
  std::vector<double> pose(truth.num_dofs());
  int f = 0;
  double knn = 0, local = 0, solve = 0;
  for (auto _ : state) {
    const StepStats stats = (*synthesizer)->Step((*signals)[f], pose);
    knn += stats.knn_s;
    local += stats.model_s;
    solve += stats.solve_s;
    benchmark::DoNotOptimize(pose.data());
    f = (f + 1) % truth.num_frames();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["db_poses"] = static_cast<double>(db.num_frames());
  state.counters["knn_us"] = 1e6 * knn / state.iterations();
  state.counters["model_us"] = 1e6 * local / state.iterations();
  state.counters["solve_us"] = 1e6 * solve / state.iterations();
}
BENCHMARK(BM_SynthesizerStep)
    ->ArgNames({"method", "k"})
    // k 0: the method's default (DefaultK: ours 60, the others 40); ours also at 40.
    ->Args({static_cast<int>(LocalModelKind::kOurs), 0})
    ->Args({static_cast<int>(LocalModelKind::kOurs), 40})
    ->Args({static_cast<int>(LocalModelKind::kPaper), 0})
    ->Args({static_cast<int>(LocalModelKind::kLpcr), 0})
    ->Args({static_cast<int>(LocalModelKind::kLpca), 0})
    ->Args({static_cast<int>(LocalModelKind::kIk), 0})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace posecast::synth
