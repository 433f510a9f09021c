// BVH parsing and writing throughput on a real Bandai Namco file (walk, 30 fps).
#include <benchmark/benchmark.h>

#include <string>

#include "posecast/core/bvh.h"
#include "posecast/core/file_io.h"

namespace posecast {
namespace {

constexpr char kBandaiFile[] = "/bandai/data/dataset-1_walk_normal_001.bvh.gz";

// The decompressed file, read once; empty when the corpus is absent.
const std::string& BandaiText() {
  static const std::string* text = [] {
    absl::StatusOr<std::string> bytes =
        ReadFileBytes(std::string(POSECAST_SHARED_DATA) + kBandaiFile);
    return new std::string(bytes.ok() ? *bytes : std::string());
  }();
  return *text;
}

void BM_ParseBvh(benchmark::State& state) {
  const std::string& text = BandaiText();
  if (text.empty()) {
    state.SkipWithError("Bandai BVH not found under POSECAST_SHARED_DATA");
    return;
  }
  for (auto _ : state) {
    absl::StatusOr<Motion> motion = ParseBvh(text, "bandai.bvh");
    if (!motion.ok()) {
      state.SkipWithError(std::string(motion.status().message()).c_str());
      return;
    }
    benchmark::DoNotOptimize(motion->poses.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * text.size());
}
BENCHMARK(BM_ParseBvh)->Unit(benchmark::kMillisecond);

void BM_WriteBvh(benchmark::State& state) {
  const std::string& text = BandaiText();
  if (text.empty()) {
    state.SkipWithError("Bandai BVH not found under POSECAST_SHARED_DATA");
    return;
  }
  absl::StatusOr<Motion> motion = ParseBvh(text, "bandai.bvh");
  if (!motion.ok()) {
    state.SkipWithError(std::string(motion.status().message()).c_str());
    return;
  }
  size_t bytes = 0;
  for (auto _ : state) {
    const std::string written = WriteBvh(*motion);
    bytes = written.size();
    benchmark::DoNotOptimize(written.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * bytes);
}
BENCHMARK(BM_WriteBvh)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace posecast
