// The simulate source: a motion (AMC with its NN.asf next to it, BVH, `DB:sequence` of a
// posecast database file, or the embedded procedural default) drives the six sites through
// core's sensor model (SensorLayout::DefaultFor, SynthesizeSignals: IS-900-like noise, optional
// outliers and dropouts) at a chosen rate, optionally looping. Frames are in the server frame
// (the motion's world: metres, Y up). Sites in a dropout are invalid with status NOT_TRACKING.
#ifndef POSECAST_AGENT_SIMULATE_H_
#define POSECAST_AGENT_SIMULATE_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"
#include "posecast/core/motion.h"
#include "posecast/core/sensor_signals.h"

namespace posecast::agent {

// Loads the motion named by `spec`: "" → the procedural default walk; "builtin:LABEL" → the
// procedural default of that behaviour (walk, run, boxing, golf, basketball); a .amc[.gz] (its
// skeleton: the .asf of the same stem, else the stem before '_' (CMU 02_01.amc → 02.asf), else
// the only .asf in the folder); a .bvh[.gz] (centimetres); or "DB:SEQUENCE" (a database file
// and one of its sequences). Errors name the spec and what was expected.
absl::StatusOr<Motion> LoadAgentMotion(const std::string& spec);

// "none" (no noise), "default" (SignalOptions{}), or comma-separated key=value overrides of the
// defaults: pos=σ metres, ori=σ degrees, outliers=fraction, outlier_min=m, outlier_max=m,
// dropouts=fraction, dropout_frames=n, seed=n. Errors name the key.
absl::StatusOr<SignalOptions> ParseNoiseSpec(const std::string& spec);

struct SimulateOptions {
  double rate_hz = 40.0;
  bool loop = false;     // start again at the end (each pass with the next noise seed)
  bool realtime = true;  // pace frames at rate_hz; false: as fast as Next() is called
  SignalOptions signals;
};

class SimulateSource : public FrameSource {
 public:
  // Resamples the motion to rate_hz and synthesises the first pass. Fails when the rate is not
  // in (0, 1000], the motion is empty, or its skeleton lacks the default sensor joints.
  static absl::StatusOr<std::unique_ptr<SimulateSource>> Create(Motion motion,
                                                                const SimulateOptions& options);

  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override;
  SourceCounters counters() const override;

  // The frames of the current pass (server frame, time_s from its start), for tests.
  const std::vector<SensorFrame>& pass_frames() const { return signals_; }
  const Motion& motion() const { return motion_; }
  const SensorLayout& layout() const { return layout_; }

 private:
  SimulateSource(Motion motion, SensorLayout layout, const SimulateOptions& options)
      : motion_(std::move(motion)), layout_(std::move(layout)), options_(options) {}

  Motion motion_;
  SensorLayout layout_;
  SimulateOptions options_;
  std::vector<SensorFrame> signals_;
  size_t next_ = 0;
  uint64_t emitted_ = 0;
  uint64_t passes_ = 1;
  int64_t start_unix_ns_ = 0;
  std::chrono::steady_clock::time_point start_steady_;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_SIMULATE_H_
