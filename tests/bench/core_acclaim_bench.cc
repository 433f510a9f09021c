// Parsing throughput of the Acclaim readers on real CMU files (skipped without the corpus).
#include <benchmark/benchmark.h>

#include <string>

#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/file_io.h"

namespace posecast {
namespace {

const std::string kSubject02 = std::string(POSECAST_SHARED_DATA) + "/cmu/subjects/02/";

void BM_ParseAsf(benchmark::State& state) {
  absl::StatusOr<std::string> text = ReadFileBytes(kSubject02 + "02.asf");
  if (!text.ok()) {
    state.SkipWithError(
        "real mocap corpus not found (POSECAST_SHARED_DATA/cmu/subjects/02/02.asf)");
    return;
  }
  for (auto _ : state) {
    absl::StatusOr<Skeleton> skeleton = ParseAsf(*text, "02.asf");
    benchmark::DoNotOptimize(skeleton);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(text->size()));
}
BENCHMARK(BM_ParseAsf);

void BM_ParseAmc(benchmark::State& state) {
  absl::StatusOr<std::string> asf = ReadFileBytes(kSubject02 + "02.asf");
  absl::StatusOr<std::string> amc = ReadFileBytes(kSubject02 + "02_05.amc.gz");
  if (!asf.ok() || !amc.ok()) {
    state.SkipWithError("real mocap corpus not found (POSECAST_SHARED_DATA/cmu/subjects/02)");
    return;
  }
  absl::StatusOr<Skeleton> skeleton = ParseAsf(*asf, "02.asf");
  if (!skeleton.ok()) {
    state.SkipWithError("02.asf does not parse");
    return;
  }
  int frames = 0;
  for (auto _ : state) {
    absl::StatusOr<Motion> motion = ParseAmc(*amc, *skeleton, "02_05.amc");
    frames = motion.ok() ? motion->num_frames() : -1;
    benchmark::DoNotOptimize(motion);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(amc->size()));
  state.counters["frames"] = frames;
}
BENCHMARK(BM_ParseAmc)->Unit(benchmark::kMillisecond);

void BM_WriteAmc(benchmark::State& state) {
  absl::StatusOr<Skeleton> skeleton = ReadAsf(kSubject02 + "02.asf");
  if (!skeleton.ok()) {
    state.SkipWithError("real mocap corpus not found (POSECAST_SHARED_DATA/cmu/subjects/02)");
    return;
  }
  absl::StatusOr<Motion> motion = ReadAmc(kSubject02 + "02_05.amc.gz", *skeleton);
  if (!motion.ok()) {
    state.SkipWithError("02_05.amc.gz does not parse");
    return;
  }
  size_t bytes = 0;
  for (auto _ : state) {
    absl::StatusOr<std::string> text = WriteAmc(*motion);
    bytes = text.ok() ? text->size() : 0;
    benchmark::DoNotOptimize(text);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(bytes));
}
BENCHMARK(BM_WriteAmc)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace posecast
