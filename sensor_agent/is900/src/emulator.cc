#include "posecast/is900/emulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "absl/strings/numbers.h"
#include "posecast/core/str_cat.h"
#include "posecast/is900/encoder.h"
#include "posecast/is900/status_record.h"

namespace posecast::is900 {
namespace {

constexpr size_t kMaxCommandChars = 256;

bool ParseDouble(std::string_view s, double* v) {
  return absl::SimpleAtod(absl::string_view(s.data(), s.size()), v);
}
bool ParseInt(std::string_view s, int* v) {
  return absl::SimpleAtoi(absl::string_view(s.data(), s.size()), v);
}

}  // namespace

absl::StatusOr<StationFault> ParseStationFault(std::string_view spec) {
  std::vector<std::string_view> parts;
  size_t start = 0;
  while (true) {
    const size_t colon = spec.find(':', start);
    parts.push_back(
        spec.substr(start, colon == std::string_view::npos ? spec.npos : colon - start));
    if (colon == std::string_view::npos) break;
    start = colon + 1;
  }
  auto bad = [&](std::string_view why) {
    return absl::InvalidArgumentError(StrCat("station fault \"", spec, "\": ", why,
                                             " (expected lost|silent:<station>:<start_s>:"
                                             "<duration_s>)"));
  };
  if (parts.size() != 4) return bad("wrong number of fields");
  StationFault fault;
  if (parts[0] == "lost") {
    fault.kind = StationFault::Kind::kLost;
  } else if (parts[0] == "silent") {
    fault.kind = StationFault::Kind::kSilent;
  } else {
    return bad(StrCat("unknown kind \"", parts[0], "\""));
  }
  if (!ParseInt(parts[1], &fault.station) || !ValidateStation(fault.station).ok()) {
    return bad(StrCat("station \"", parts[1], "\" is not 1..12"));
  }
  if (!ParseDouble(parts[2], &fault.start_s) || !(fault.start_s >= 0)) {
    return bad(StrCat("start \"", parts[2], "\" is not a time ≥ 0"));
  }
  if (!ParseDouble(parts[3], &fault.duration_s) || !(fault.duration_s > 0)) {
    return bad(StrCat("duration \"", parts[3], "\" is not a time > 0"));
  }
  return fault;
}

absl::Status EmulatorOptions::Validate() const {
  if (!(rate_hz > 0 && rate_hz <= 1000)) {
    return absl::InvalidArgumentError(StrCat("emulator: rate_hz ", rate_hz, " not in (0, 1000]"));
  }
  if (baud < 0) return absl::InvalidArgumentError(StrCat("emulator: baud ", baud, " < 0"));
  if (!(faults.garbage_probability >= 0 && faults.garbage_probability <= 1) ||
      !(faults.split_probability >= 0 && faults.split_probability <= 1)) {
    return absl::InvalidArgumentError("emulator: fault probabilities must be in [0, 1]");
  }
  if (faults.garbage_max_bytes < 1 || faults.split_max_pieces < 2) {
    return absl::InvalidArgumentError(
        "emulator: garbage_max_bytes must be ≥ 1 and split_max_pieces ≥ 2");
  }
  for (const StationFault& f : faults.station_faults) {
    if (!ValidateStation(f.station).ok() || !(f.start_s >= 0) || !(f.duration_s > 0)) {
      return absl::InvalidArgumentError(StrCat("emulator: station fault on station ", f.station,
                                               " at ", f.start_s, " s for ", f.duration_s,
                                               " s is invalid"));
    }
  }
  if (!std::isfinite(initial_clock_s) || !std::isfinite(clock_drift_ppm)) {
    return absl::InvalidArgumentError("emulator: clock settings must be finite");
  }
  return absl::OkStatus();
}

// Writes to the link, counting bytes a full peer did not take; remembers hard errors.
struct Is900Emulator::Writer {
  Link* link;
  EmulatorStats* stats;
  absl::Status error;
  void Write(std::span<const uint8_t> bytes) {
    if (!error.ok() || bytes.empty()) return;
    absl::Status s = link->Write(bytes);
    if (s.ok()) {
      stats->bytes_sent += bytes.size();
    } else if (absl::IsDeadlineExceeded(s)) {
      stats->bytes_dropped += bytes.size();
    } else {
      error = s;
    }
  }
  void Write(std::string_view text) {
    Write(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
  }
};

Is900Emulator::Is900Emulator(const EmulatorOptions& options, PoseSource source)
    : options_(options), source_(std::move(source)), rng_(options.seed) {
  for (int s = 0; s < kMaxStations; ++s) {
    enabled_[size_t(s)] = s < 6;
    lists_[size_t(s)] = OutputList::Default();
  }
  clock_base_s_ = options_.initial_clock_s;
}

double Is900Emulator::TrackerTime(double stream_time_s) const {
  double t =
      clock_base_s_ + (stream_time_s - clock_origin_s_) * (1.0 + options_.clock_drift_ppm * 1e-6);
  if (millisecond_timestamps_) t = std::round(t * 1000.0) / 1000.0;
  return double(float(t));  // what the wire carries
}

void Is900Emulator::AppendCycle(bool poll, Writer* out, std::vector<uint8_t>* bytes) {
  CycleInfo info;
  info.cycle = cycle_;
  info.stream_time_s = now_s_;
  info.tracker_time_s = TrackerTime(now_s_);
  StationPoses poses{};
  if (!source_(info, &poses)) {
    source_ended_ = true;
    return;
  }
  ++cycle_;
  ++stats_.cycles;
  const FaultOptions& faults = options_.faults;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  int garbage_before = -1;
  if (!poll && u01(rng_) < faults.garbage_probability) garbage_before = int(rng_() % kMaxStations);
  std::array<uint8_t, 512> record;
  for (int s = 1; s <= kMaxStations; ++s) {
    if (s - 1 == garbage_before) {
      const int n = 1 + int(rng_() % uint64_t(faults.garbage_max_bytes));
      for (int k = 0; k < n; ++k) bytes->push_back(uint8_t(rng_()));
      stats_.garbage_bytes += uint64_t(n);
    }
    const StationPose& pose = poses[size_t(s - 1)];
    if (!enabled_[size_t(s - 1)] || !pose.present) continue;
    StationSample sample;
    sample.station = s;
    sample.position_m = pose.position_m;
    sample.orientation = pose.orientation;
    sample.tracker_time_s = info.tracker_time_s;
    sample.buttons = pose.buttons;
    sample.tracking_status = pose.tracking_status;
    bool silent = false;
    for (const StationFault& f : faults.station_faults) {
      if (f.station != s || now_s_ < f.start_s || now_s_ >= f.start_s + f.duration_s) continue;
      if (f.kind == StationFault::Kind::kSilent) silent = true;
      if (f.kind == StationFault::Kind::kLost) sample.tracking_status = 0;
    }
    if (silent) {
      ++stats_.silenced_records;
      continue;
    }
    if (sample.tracking_status == 0) ++stats_.lost_records;
    const size_t n = EncodeRecord(sample, lists_[size_t(s - 1)], format_, units_, record);
    if (n == 0) continue;  // not representable (ASCII overflow): the tracker would not send it
    bytes->insert(bytes->end(), record.begin(), record.begin() + long(n));
    ++stats_.records;
  }
  if (!poll && bytes->size() > 1 && u01(rng_) < faults.split_probability) {
    ++stats_.split_cycles;
    const int pieces = 2 + int(rng_() % uint64_t(faults.split_max_pieces - 1));
    std::vector<size_t> cuts;
    for (int i = 1; i < pieces; ++i) cuts.push_back(1 + rng_() % (bytes->size() - 1));
    std::sort(cuts.begin(), cuts.end());
    size_t at = 0;
    for (size_t cut : cuts) {
      out->Write(std::span<const uint8_t>(bytes->data() + at, cut - at));
      at = cut;
      std::this_thread::sleep_for(std::chrono::microseconds(200 + rng_() % 1500));
    }
    out->Write(std::span<const uint8_t>(bytes->data() + at, bytes->size() - at));
  } else {
    out->Write(*bytes);
  }
}

void Is900Emulator::HandleCommand(std::string_view command, Writer* out) {
  command_log_.emplace_back(command);
  ++stats_.commands;
  for (const std::string& ignored : options_.faults.ignored_commands) {
    if (command == ignored) return;
  }
  if (!command.empty() && command[0] == 'W') {
    ++stats_.forbidden_commands;
    return;
  }
  if (command == "c") {
    continuous_ = false;
  } else if (command == "C") {
    continuous_ = true;
  } else if (command == "P") {
    std::vector<uint8_t> bytes;
    AppendCycle(true, out, &bytes);
  } else if (command == "S") {
    StatusRecord status;
    status.station_char = '1';
    status.flags = uint16_t((format_ == Format::kBinary ? kStatusFlagBinary : 0) |
                            (units_ == Units::kCentimetres ? kStatusFlagCentimetres : 0) |
                            (continuous_ ? kStatusFlagContinuous : 0));
    status.firmware_version = options_.firmware_version;
    status.identification = options_.identification;
    out->Write(FormatStatusRecord(status, options_.later_firmware));
  } else if (command == "l*") {
    out->Write(FormatStationStates(enabled_));
  } else if (command.size() >= 4 && command[0] == 'l') {
    const size_t comma = command.find(',');
    int station = 0;
    const std::string_view value =
        comma == std::string_view::npos ? std::string_view() : command.substr(comma + 1);
    if (comma == std::string_view::npos || !ParseInt(command.substr(1, comma - 1), &station) ||
        !ValidateStation(station).ok() || (value != "0" && value != "1")) {
      ++stats_.unknown_commands;
      return;
    }
    enabled_[size_t(station - 1)] = value == "1";
  } else if (!command.empty() && command[0] == 'O') {
    absl::StatusOr<OutputListCommand> parsed = ParseOutputListCommand(command);
    if (!parsed.ok()) {
      ++stats_.unknown_commands;
      return;
    }
    lists_[size_t(parsed->station - 1)] = parsed->list;
  } else if (command == "u") {
    units_ = Units::kCentimetres;
  } else if (command == "U") {
    units_ = Units::kInches;
  } else if (command == "f") {
    format_ = Format::kBinary;
  } else if (command == "F") {
    format_ = Format::kAscii;
  } else if (command == "MT") {
    millisecond_timestamps_ = true;
  } else if (command == "MZ") {
    clock_base_s_ = 0.0;
    clock_origin_s_ = now_s_;
  } else {
    ++stats_.unknown_commands;
  }
}

void Is900Emulator::HandleInput(std::span<const uint8_t> bytes, Writer* out) {
  for (uint8_t b : bytes) {
    if (b == 0x0B) {  // ^K
      command_log_.emplace_back("^K");
      ++stats_.commands;
      ++stats_.forbidden_commands;
      continue;
    }
    if (b == '\r' || b == '\n') {
      if (!line_.empty()) HandleCommand(line_, out);
      line_.clear();
      continue;
    }
    if (line_.size() < kMaxCommandChars) {
      line_.push_back(char(b));
    }
  }
}

absl::Status Is900Emulator::Run(Link* link, const std::atomic<bool>* stop) {
  if (absl::Status s = options_.Validate(); !s.ok()) return s;
  Writer out{link, &stats_, absl::OkStatus()};
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const double period = 1.0 / options_.rate_hz;
  double next_cycle = 0.0;
  double line_free = 0.0;
  std::array<uint8_t, 1024> buffer;
  std::vector<uint8_t> bytes;
  bytes.reserve(4096);
  while (stop == nullptr || !stop->load()) {
    now_s_ = elapsed();
    if (continuous_ && now_s_ >= next_cycle) {
      bytes.clear();
      AppendCycle(false, &out, &bytes);
      if (source_ended_) return absl::OkStatus();
      next_cycle += period;
      if (next_cycle < now_s_) next_cycle = now_s_ + period;  // fell behind: skip, don't burst
      if (options_.baud > 0) {
        line_free = std::max(line_free, now_s_) + double(bytes.size()) * 10.0 / options_.baud;
        next_cycle = std::max(next_cycle, line_free);
      }
    }
    if (!out.error.ok()) return out.error;
    if (source_ended_) return absl::OkStatus();
    const double wait_s = continuous_ ? std::clamp(next_cycle - elapsed(), 0.0, 0.05) : 0.05;
    absl::StatusOr<size_t> n = link->Read(buffer, absl::Seconds(wait_s));
    if (!n.ok()) return n.status();
    now_s_ = elapsed();
    HandleInput(std::span<const uint8_t>(buffer.data(), *n), &out);
    if (!out.error.ok()) return out.error;
  }
  return absl::OkStatus();
}

}  // namespace posecast::is900
