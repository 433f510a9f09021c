#include "posecast/agent/simulate.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "posecast/core/motion_input.h"
#include "posecast/core/resample.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

constexpr double kMaxRateHz = 1000.0;

}  // namespace

absl::StatusOr<Motion> LoadAgentMotion(const std::string& spec) {
  SkeletonCache skeletons;
  return LoadMotionSpec(spec.empty() ? "builtin:walk" : spec, &skeletons, MotionLoadOptions{});
}

absl::StatusOr<SignalOptions> ParseNoiseSpec(const std::string& spec) {
  SignalOptions options;
  if (spec.empty() || spec == "default") return options;
  if (spec == "none") {
    options.position_noise_m = 0.0;
    options.orientation_noise_deg = 0.0;
    return options;
  }
  for (absl::string_view item : absl::StrSplit(spec, ',', absl::SkipEmpty())) {
    const size_t eq = item.find('=');
    const std::string key(item.substr(0, eq));
    if (eq == absl::string_view::npos) {
      return absl::InvalidArgumentError(
          StrCat("--noise: expected key=value, got '", std::string(item), "'"));
    }
    const absl::string_view value = item.substr(eq + 1);
    double v = 0.0;
    if (!absl::SimpleAtod(value, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(
          StrCat("--noise: ", key, ": expected a number, got '", std::string(value), "'"));
    }
    if (key == "pos") {
      options.position_noise_m = v;
    } else if (key == "ori") {
      options.orientation_noise_deg = v;
    } else if (key == "outliers") {
      options.outlier_fraction = v;
    } else if (key == "outlier_min") {
      options.outlier_min_m = v;
    } else if (key == "outlier_max") {
      options.outlier_max_m = v;
    } else if (key == "dropouts") {
      options.dropout_fraction = v;
    } else if (key == "dropout_frames") {
      options.dropout_mean_frames = static_cast<int>(v);
    } else if (key == "seed") {
      if (v < 0) return absl::InvalidArgumentError("--noise: seed must be >= 0");
      options.seed = static_cast<uint64_t>(v);
    } else {
      return absl::InvalidArgumentError(
          StrCat("--noise: unknown key '", key,
                 "' (expected pos, ori, outliers, outlier_min, outlier_max, dropouts, "
                 "dropout_frames, seed, or the words none/default)"));
    }
  }
  return options;
}

absl::StatusOr<std::unique_ptr<SimulateSource>> SimulateSource::Create(
    Motion motion, const SimulateOptions& options) {
  if (!(options.rate_hz > 0.0) || options.rate_hz > kMaxRateHz) {
    return absl::InvalidArgumentError(
        StrCat("simulate: rate must be in (0, ", kMaxRateHz, "] Hz, got ", options.rate_hz));
  }
  if (motion.num_frames() == 0) {
    return absl::InvalidArgumentError(StrCat("simulate: motion '", motion.name, "' has no frames"));
  }
  if (std::abs(motion.fps - options.rate_hz) > 1e-9) {
    const std::string name = motion.name;
    absl::StatusOr<Motion> resampled = Resample(motion, options.rate_hz);
    if (!resampled.ok()) return resampled.status();
    motion = *std::move(resampled);
    motion.name = name;
  }
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(motion.skeleton);
  if (!layout.ok()) {
    return absl::InvalidArgumentError(
        StrCat("simulate: motion '", motion.name,
               "': no default sensor layout: ", layout.status().message()));
  }
  auto source = std::unique_ptr<SimulateSource>(
      new SimulateSource(std::move(motion), *std::move(layout), options));
  absl::StatusOr<std::vector<SensorFrame>> signals =
      SynthesizeSignals(source->motion_, source->layout_, options.signals);
  if (!signals.ok()) return signals.status();
  source->signals_ = *std::move(signals);
  source->start_unix_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(
                               std::chrono::system_clock::now().time_since_epoch())
                               .count();
  source->start_steady_ = std::chrono::steady_clock::now();
  return source;
}

absl::StatusOr<ReadResult> SimulateSource::Next(std::chrono::milliseconds timeout,
                                                TrackedFrame* frame) {
  if (next_ == signals_.size()) {
    if (!options_.loop) return ReadResult::kEnd;
    SignalOptions pass = options_.signals;
    pass.seed += passes_;
    absl::StatusOr<std::vector<SensorFrame>> signals = SynthesizeSignals(motion_, layout_, pass);
    if (!signals.ok()) return signals.status();
    signals_ = *std::move(signals);
    ++passes_;
    next_ = 0;
  }
  const double period_s = 1.0 / options_.rate_hz;
  const auto offset = std::chrono::nanoseconds(
      static_cast<int64_t>(std::llround(static_cast<double>(emitted_) * period_s * 1e9)));
  if (options_.realtime) {
    const auto due = start_steady_ + offset;
    const auto now = std::chrono::steady_clock::now();
    if (due > now + timeout) {
      std::this_thread::sleep_for(timeout);
      return ReadResult::kTimeout;
    }
    std::this_thread::sleep_until(due);
  }
  const SensorFrame& s = signals_[next_++];
  frame->t_capture_ns = start_unix_ns_ + offset.count();
  for (int i = 0; i < kNumSensorSites; ++i) {
    frame->sites[i] = s.sites[i];
    const bool valid = s.sites[i].position_valid || s.sites[i].orientation_valid;
    frame->status[i] = valid ? TrackerStatus::kOk : TrackerStatus::kNotTracking;
  }
  ++emitted_;
  return ReadResult::kFrame;
}

std::string SimulateSource::Describe() const {
  return StrCat("simulate '", motion_.name, "' (", signals_.size(), " frames) at ",
                options_.rate_hz, " Hz", options_.loop ? ", looping" : "");
}

SourceCounters SimulateSource::counters() const {
  return {{"simulated_frames", emitted_}, {"passes", passes_}};
}

}  // namespace posecast::agent
