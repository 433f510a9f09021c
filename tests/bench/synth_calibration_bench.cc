// BM_CalibrateSession: hold detection + matching + the LM solve for one simulated session (the
// issue's target: under a second). BM_DetectHolds: hold detection alone.
#include <benchmark/benchmark.h>

#include <vector>

#include "posecast/core/procedural.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"

namespace posecast::synth {
namespace {

Skeleton Scaled(double scale) {
  const Skeleton base = MakeDefaultSkeleton();
  std::vector<double> l = *BoneLengths(base);
  for (size_t b = 0; b < l.size(); ++b) l[b] *= scale * (1.0 + 0.01 * static_cast<double>(b % 5));
  return *WithBoneLengths(base, l);
}

struct Session {
  SkeletonModel model;
  CalibrationRecording recording;
};

const Session& GetSession() {
  static const Session* const kSession = [] {
    std::vector<Skeleton> subjects;
    for (int i = 0; i < 12; ++i) subjects.push_back(Scaled(0.9 + 0.02 * i));
    auto* s = new Session{*SkeletonModel::Learn(subjects), {}};
    s->recording = SimulateCalibrationSession(Scaled(1.04))->recording;
    return s;
  }();
  return *kSession;
}

void BM_CalibrateSession(benchmark::State& state) {
  const Session& s = GetSession();
  CalibrationOptions options;
  options.compute_uncertainty = state.range(0) != 0;
  for (auto _ : state) {
    absl::StatusOr<CalibrationResult> r = CalibrateRecording(s.model, s.recording, options);
    if (!r.ok()) state.SkipWithError(std::string(r.status().message()).c_str());
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_CalibrateSession)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_DetectHolds(benchmark::State& state) {
  const Session& s = GetSession();
  for (auto _ : state) {
    absl::StatusOr<std::vector<HeldStretch>> h = DetectHolds(s.recording);
    benchmark::DoNotOptimize(h);
  }
}
BENCHMARK(BM_DetectHolds)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace posecast::synth
