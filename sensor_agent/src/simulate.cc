#include "posecast/agent/simulate.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/bvh.h"
#include "posecast/core/motion_database.h"
#include "posecast/core/procedural.h"
#include "posecast/core/resample.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace fs = std::filesystem;
namespace {

constexpr double kMaxRateHz = 1000.0;
constexpr double kAmcFps = 120.0;  // CMU AMC files are sampled at 120 Hz

std::string Lower(const std::string& s) { return absl::AsciiStrToLower(s); }

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// "02_01.amc.gz" → "02_01".
std::string MotionStem(const fs::path& path) {
  std::string name = path.filename().string();
  for (const char* ext : {".gz", ".amc", ".bvh", ".asf"}) {
    if (EndsWith(Lower(name), ext)) name.resize(name.size() - std::string(ext).size());
  }
  return name;
}

absl::StatusOr<std::string> FindAsf(const std::string& amc_path) {
  const fs::path amc(amc_path);
  const fs::path folder = amc.has_parent_path() ? amc.parent_path() : fs::path(".");
  const std::string stem = MotionStem(amc);
  std::vector<std::string> candidates = {stem};
  if (size_t u = stem.find('_'); u != std::string::npos) candidates.push_back(stem.substr(0, u));
  for (const std::string& c : candidates) {
    for (const char* ext : {".asf", ".asf.gz", ".ASF"}) {
      const fs::path p = folder / (c + ext);
      std::error_code ec;
      if (fs::is_regular_file(p, ec)) return p.string();
    }
  }
  std::vector<std::string> asfs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const std::string name = Lower(entry.path().filename().string());
    if (EndsWith(name, ".asf") || EndsWith(name, ".asf.gz")) asfs.push_back(entry.path().string());
  }
  if (asfs.size() == 1) return asfs.front();
  return absl::NotFoundError(StrCat(
      amc_path, ": no skeleton for this AMC (looked for ", absl::StrJoin(candidates, ".asf, "),
      ".asf in ", folder.string(), ", found ", asfs.size(), " other .asf files)"));
}

absl::StatusOr<Motion> BuiltinMotion(const std::string& label) {
  ProceduralOptions options;
  options.fps = kAmcFps;
  options.variations_per_behaviour = 1;
  std::vector<std::string> labels;
  for (LabelledMotion& m : GenerateDefaultMotions(options)) {
    if (m.label == label) {
      m.motion.name = StrCat("builtin:", label);
      return std::move(m.motion);
    }
    labels.push_back(m.label);
  }
  return absl::NotFoundError(StrCat("builtin:", label, ": no such procedural motion (expected ",
                                    absl::StrJoin(labels, ", "), ")"));
}

}  // namespace

absl::StatusOr<Motion> LoadAgentMotion(const std::string& spec) {
  if (spec.empty()) return BuiltinMotion("walk");
  if (spec.starts_with("builtin:")) return BuiltinMotion(spec.substr(8));
  std::error_code ec;
  const std::string lower = Lower(spec);
  if (fs::is_regular_file(spec, ec)) {
    if (EndsWith(lower, ".amc") || EndsWith(lower, ".amc.gz")) {
      absl::StatusOr<std::string> asf = FindAsf(spec);
      if (!asf.ok()) return asf.status();
      absl::StatusOr<Skeleton> skeleton = ReadAsf(*asf);
      if (!skeleton.ok()) return skeleton.status();
      return ReadAmc(spec, *skeleton, kAmcFps);
    }
    if (EndsWith(lower, ".bvh") || EndsWith(lower, ".bvh.gz")) return ReadBvh(spec);
    return absl::InvalidArgumentError(
        StrCat(spec, ": not a motion file (expected .amc, .bvh, optionally .gz, or DB:SEQUENCE)"));
  }
  const size_t colon = spec.rfind(':');
  if (colon != std::string::npos && colon > 0 && fs::is_regular_file(spec.substr(0, colon), ec)) {
    const std::string db_path = spec.substr(0, colon);
    const std::string name = spec.substr(colon + 1);
    absl::StatusOr<MotionDatabase> db = MotionDatabase::Open(db_path);
    if (!db.ok()) return db.status();
    const std::optional<int> s = db->FindSequence(name);
    if (!s) {
      std::vector<std::string> names;
      for (const SequenceInfo& info : db->sequences()) {
        if (names.size() < 8) names.push_back(info.name);
      }
      return absl::NotFoundError(StrCat(db_path, ": no sequence named '", name, "' (it has ",
                                        db->num_sequences(), ": ", absl::StrJoin(names, ", "),
                                        db->num_sequences() > 8 ? ", …)" : ")"));
    }
    return db->ExtractMotion(*s);
  }
  return absl::NotFoundError(
      StrCat(spec, ": no such file (expected a .amc/.bvh file, DB:SEQUENCE or builtin:LABEL)"));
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
                                                AgentFrame* frame) {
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
