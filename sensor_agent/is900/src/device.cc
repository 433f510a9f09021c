#include "posecast/is900/device.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/strings/escaping.h"
#include "posecast/core/str_cat.h"

namespace posecast::is900 {
namespace {

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct Step {
  int number;
  std::string_view command;
  std::string_view purpose;
};

constexpr Step kStop{1, "c", "stop continuous output"};
constexpr Step kStatus{2, "S", "read status"};
constexpr Step kEnable{3, "l<n>,1", "enable stations"};
constexpr Step kStates{4, "l*", "verify station states"};
constexpr Step kOutputList{5, "O<n>", "set output lists"};
constexpr Step kUnits{6, "u/U", "set units"};
constexpr Step kFormat{7, "f/F", "set output format"};
constexpr Step kMillis{8, "MT", "millisecond timestamps"};
constexpr Step kZero{9, "MZ", "zero the tracker clock"};
constexpr Step kVerify{10, "S", "verify format and units"};
constexpr Step kPoll{11, "P", "poll one record set"};
constexpr Step kContinuous{12, "C", "start continuous output"};

std::string Escaped(std::string_view s, size_t max = 80) {
  const std::string_view head = s.substr(0, max);
  return StrCat(absl::CEscape(absl::string_view(head.data(), head.size())),
                s.size() > max ? "…" : "");
}

std::string DurationText(absl::Duration d) { return absl::FormatDuration(d); }

}  // namespace

absl::Status DeviceOptions::Validate() const {
  if (stations.empty()) return absl::InvalidArgumentError("IS-900 options: no stations");
  std::array<bool, kMaxStations> seen{};
  for (int s : stations) {
    if (absl::Status st = ValidateStation(s); !st.ok()) {
      return absl::InvalidArgumentError(StrCat("IS-900 options: stations: ", st.message()));
    }
    if (seen[size_t(s - 1)]) {
      return absl::InvalidArgumentError(StrCat("IS-900 options: station ", s, " listed twice"));
    }
    seen[size_t(s - 1)] = true;
  }
  if (output_list.empty()) return absl::InvalidArgumentError("IS-900 options: empty output list");
  if (!output_list.Contains(OutputItem::kPosition) &&
      !output_list.Contains(OutputItem::kQuaternion) && !output_list.Contains(OutputItem::kEuler)) {
    return absl::InvalidArgumentError(StrCat("IS-900 options: output list ", output_list.ToString(),
                                             " has neither position nor orientation"));
  }
  if (reply_timeout <= absl::ZeroDuration() || quiet_period <= absl::ZeroDuration() ||
      drain_limit < quiet_period || silence_timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(
        "IS-900 options: reply_timeout, quiet_period and silence_timeout must be positive and "
        "drain_limit ≥ quiet_period");
  }
  if (!(same_cycle_time_s >= 0)) {
    return absl::InvalidArgumentError("IS-900 options: same_cycle_time_s must be ≥ 0");
  }
  if (min_tracking_status < 0 || min_tracking_status > 255) {
    return absl::InvalidArgumentError(
        StrCat("IS-900 options: min_tracking_status ", min_tracking_status, " not in 0..255"));
  }
  if (absl::Status s = clock.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(StrCat("IS-900 options: ", s.message()));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Is900Device>> Is900Device::Open(std::unique_ptr<Link> link,
                                                               const DeviceOptions& options,
                                                               HostClock host_clock) {
  if (link == nullptr) return absl::InvalidArgumentError("IS-900: no link");
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  absl::StatusOr<DecoderConfig> config = DecoderConfig::ForStations(
      options.stations, options.output_list, options.format, options.units);
  if (!config.ok()) return config.status();
  config->min_tracking_status = options.min_tracking_status;
  absl::StatusOr<Decoder> decoder = Decoder::Create(*config);
  if (!decoder.ok()) return decoder.status();
  if (!host_clock) host_clock = SteadyNowNs;
  std::unique_ptr<Is900Device> device(
      new Is900Device(std::move(link), options, *std::move(decoder), std::move(host_clock)));
  if (absl::Status s = device->Setup(); !s.ok()) return s;
  return device;
}

Is900Device::Is900Device(std::unique_ptr<Link> link, const DeviceOptions& options, Decoder decoder,
                         HostClock host_clock)
    : link_(std::move(link)),
      options_(options),
      decoder_(std::move(decoder)),
      host_clock_(std::move(host_clock)),
      clock_(options.clock) {
  for (int s : options_.stations) stations_[size_t(s - 1)].enabled = true;
}

absl::Status Is900Device::Send(std::string_view command) {
  report_.commands.emplace_back(command);
  return link_->Write(StrCat(command, "\r\n"));
}

absl::Status Is900Device::Setup() {
  std::string inbox;
  const std::string where = link_->Describe();
  auto fail = [&](const Step& step, const auto& what) {
    return absl::UnavailableError(StrCat("IS-900 setup step ", step.number, " (", step.command,
                                         ", ", step.purpose, ") on ", where, ": ", what));
  };
  auto send = [&](const Step& step, std::string_view command) -> absl::Status {
    if (absl::Status s = Send(command); !s.ok()) {
      return fail(step, StrCat("sending \"", command, "\" failed: ", s.message()));
    }
    return absl::OkStatus();
  };
  // Reads into `inbox` until `found` says the reply is complete, or the timeout.
  auto await = [&](const Step& step, absl::Duration timeout, auto found) -> absl::Status {
    const absl::Time deadline = absl::Now() + timeout;
    while (!found()) {
      const absl::Duration left = deadline - absl::Now();
      if (left <= absl::ZeroDuration()) {
        return absl::DeadlineExceededError("timeout");
      }
      absl::StatusOr<size_t> n = link_->Read(read_buffer_, left);
      if (!n.ok()) return fail(step, n.status().message());
      stats_.bytes_read += *n;
      inbox.append(reinterpret_cast<const char*>(read_buffer_.data()), *n);
    }
    return absl::OkStatus();
  };

  // 1: stop, then drain until quiet.
  if (absl::Status s = send(kStop, "c"); !s.ok()) return s;
  {
    const absl::Time limit = absl::Now() + options_.drain_limit;
    absl::Time last_byte = absl::Now();
    while (true) {
      const absl::Time now = absl::Now();
      if (now - last_byte >= options_.quiet_period) break;
      if (now >= limit) {
        return fail(kStop, StrCat("input did not pause for ", DurationText(options_.quiet_period),
                                  " within ", DurationText(options_.drain_limit), " (",
                                  report_.drained_bytes,
                                  " bytes read; wrong baud rate, or the tracker ignores c)"));
      }
      absl::StatusOr<size_t> n = link_->Read(
          read_buffer_, std::min(options_.quiet_period - (now - last_byte), limit - now));
      if (!n.ok()) return fail(kStop, n.status().message());
      if (*n > 0) {
        last_byte = absl::Now();
        report_.drained_bytes += *n;
        stats_.bytes_read += *n;
      }
    }
  }

  // 2: status.
  auto read_status = [&](const Step& step, StatusRecord* out) -> absl::Status {
    inbox.clear();
    if (absl::Status s = send(step, "S"); !s.ok()) return s;
    std::optional<StatusRecord> record;
    size_t end = 0;
    absl::Status s = await(step, options_.reply_timeout, [&] {
      record = FindStatusRecord(inbox, &end);
      return record.has_value();
    });
    if (absl::IsDeadlineExceeded(s)) {
      return fail(step, StrCat("no status record within ", DurationText(options_.reply_timeout),
                               " (", inbox.size(), " bytes received: \"", Escaped(inbox), "\")"));
    }
    if (!s.ok()) return s;
    inbox.erase(0, end);
    *out = *record;
    return absl::OkStatus();
  };
  if (absl::Status s = read_status(kStatus, &report_.initial_status); !s.ok()) return s;

  // 3, 4: stations.
  for (int st = 1; st <= kMaxStations; ++st) {
    const bool enabled = stations_[size_t(st - 1)].enabled;
    if (!enabled && !options_.disable_other_stations) continue;
    if (absl::Status s = send(kEnable, StrCat("l", st, enabled ? ",1" : ",0")); !s.ok()) return s;
  }
  {
    inbox.clear();
    if (absl::Status s = send(kStates, "l*"); !s.ok()) return s;
    std::optional<StationStates> states;
    size_t end = 0;
    absl::Status s = await(kStates, options_.reply_timeout, [&] {
      states = FindStationStates(inbox, &end);
      return states.has_value();
    });
    if (absl::IsDeadlineExceeded(s)) {
      return fail(kStates,
                  StrCat("no station-state reply within ", DurationText(options_.reply_timeout),
                         " (", inbox.size(), " bytes received: \"", Escaped(inbox), "\")"));
    }
    if (!s.ok()) return s;
    for (int st = 1; st <= kMaxStations; ++st) {
      const bool want = stations_[size_t(st - 1)].enabled;
      const bool have = (*states)[size_t(st - 1)];
      if (want && !have) return fail(kStates, StrCat("station ", st, " did not become enabled"));
      if (!want && have && options_.disable_other_stations) {
        return fail(kStates, StrCat("station ", st, " is still enabled"));
      }
    }
  }

  // 5–9: configuration (the tracker does not acknowledge these; steps 10 and 11 verify).
  for (int st : options_.stations) {
    std::string command = FormatOutputListCommand(st, options_.output_list);
    command.resize(command.size() - 2);  // Send() adds CR LF
    if (absl::Status s = send(kOutputList, command); !s.ok()) return s;
  }
  if (absl::Status s = send(kUnits, options_.units == Units::kCentimetres ? "u" : "U"); !s.ok()) {
    return s;
  }
  if (absl::Status s = send(kFormat, options_.format == Format::kBinary ? "f" : "F"); !s.ok()) {
    return s;
  }
  if (absl::Status s = send(kMillis, "MT"); !s.ok()) return s;
  if (absl::Status s = send(kZero, "MZ"); !s.ok()) return s;

  // 10: verify.
  if (absl::Status s = read_status(kVerify, &report_.final_status); !s.ok()) return s;
  if (report_.final_status.format() != options_.format ||
      report_.final_status.units() != options_.units) {
    return fail(kVerify, StrCat("the tracker reports ", FormatName(report_.final_status.format()),
                                " ", UnitsName(report_.final_status.units()), ", expected ",
                                FormatName(options_.format), " ", UnitsName(options_.units)));
  }

  // 11: poll one record set.
  {
    if (absl::Status s = send(kPoll, "P"); !s.ok()) return s;
    std::array<bool, kMaxStations> answered{};
    size_t count = 0;
    auto feed = [&](std::span<const uint8_t> bytes) {
      decoder_.Feed(bytes, [&](const StationRecord& r) {
        if (!answered[size_t(r.station - 1)]) ++count;
        answered[size_t(r.station - 1)] = true;
      });
    };
    feed(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(inbox.data()), inbox.size()));
    inbox.clear();
    const absl::Time deadline = absl::Now() + options_.reply_timeout;
    while (count < options_.stations.size()) {
      const absl::Duration left = deadline - absl::Now();
      if (left <= absl::ZeroDuration()) break;
      absl::StatusOr<size_t> n = link_->Read(read_buffer_, left);
      if (!n.ok()) return fail(kPoll, n.status().message());
      stats_.bytes_read += *n;
      feed(std::span<const uint8_t>(read_buffer_.data(), *n));
    }
    for (int st : options_.stations) {
      (answered[size_t(st - 1)] ? report_.polled_stations : report_.missing_stations).push_back(st);
    }
    if (count == 0) {
      return fail(kPoll, StrCat("no record decoded within ", DurationText(options_.reply_timeout),
                                " with output list ", options_.output_list.ToString(), " (",
                                FormatName(options_.format), "); ", decoder_.stats().bytes_in,
                                " bytes, ", decoder_.stats().bytes_skipped, " skipped"));
    }
  }

  // 12: stream.
  if (absl::Status s = send(kContinuous, "C"); !s.ok()) return s;
  clock_.Reset();
  streaming_since_ns_ = host_clock_();
  last_byte_ns_ = streaming_since_ns_;
  return absl::OkStatus();
}

absl::Status Is900Device::Stop() { return Send("c"); }

bool Is900Device::PendingComplete() const {
  bool any = false;
  for (int s = 0; s < kMaxStations; ++s) {
    const StationState& st = stations_[size_t(s)];
    if (!st.enabled) continue;
    if (pending_.stations[size_t(s)].fresh) {
      any = true;
    } else if (!st.silent) {
      return false;
    }
  }
  return any;
}

void Is900Device::CompletePending(int64_t now_ns) {
  CycleFrame& f = pending_;
  f.sequence = next_sequence_++;
  f.fresh_stations = 0;
  f.silent_stations = 0;
  int64_t last_arrival = 0;
  for (int s = 0; s < kMaxStations; ++s) {
    StationState& slot = f.stations[size_t(s)];
    const StationState& st = stations_[size_t(s)];
    if (slot.fresh) {
      ++f.fresh_stations;
      last_arrival = std::max(last_arrival, slot.arrival_ns);
      slot.silent = false;
    } else {
      slot = st;
      slot.fresh = false;
    }
    if (slot.silent) ++f.silent_stations;
  }
  f.arrival_ns = last_arrival != 0 ? last_arrival : now_ns;
  if (!f.has_tracker_time) f.capture_ns = f.arrival_ns;
  if (ready_count_ == kQueue) {
    ready_head_ = (ready_head_ + 1) % kQueue;
    --ready_count_;
    ++stats_.frames_dropped;
  }
  ready_[size_t((ready_head_ + ready_count_) % kQueue)] = f;
  ++ready_count_;
  ++stats_.frames;
  // Start the next frame.
  for (StationState& slot : pending_.stations) slot.fresh = false;
  pending_.has_tracker_time = false;
  pending_.tracker_time_s = 0;
  pending_any_ = false;
}

void Is900Device::OnRecord(const StationRecord& record, int64_t arrival_ns) {
  const size_t i = size_t(record.station - 1);
  StationState& st = stations_[i];
  if (!st.enabled) return;
  // A new cycle begins when this station already reported, when its timestamp belongs to
  // another cycle, or (without timestamps) when the station order wraps: the tracker sends the
  // stations of a cycle in ascending order.
  const bool timed = record.has_timestamp && record.timestamp_valid;
  bool boundary = pending_.stations[i].fresh;
  if (pending_any_ && timed && pending_.has_tracker_time) {
    boundary = boundary || std::abs(record.tracker_time_s - pending_.tracker_time_s) >
                               options_.same_cycle_time_s;
  } else if (pending_any_ && !timed) {
    boundary = boundary || record.station <= pending_last_station_;
  }
  if (boundary) CompletePending(arrival_ns);
  pending_last_station_ = record.station;
  st.record = record;
  st.arrival_ns = arrival_ns;
  st.ever_seen = true;
  st.silent = false;
  st.fresh = true;
  pending_.stations[i] = st;
  pending_any_ = true;
  if (!pending_.has_tracker_time && record.has_timestamp && record.timestamp_valid) {
    pending_.has_tracker_time = true;
    pending_.tracker_time_s = record.tracker_time_s;
    const double host_s = clock_.Update(record.tracker_time_s, double(arrival_ns) * 1e-9);
    pending_.capture_ns = int64_t(std::llround(host_s * 1e9));
  }
  if (PendingComplete()) CompletePending(arrival_ns);
}

void Is900Device::UpdateWatchdog(int64_t reference_ns) {
  const int64_t limit = absl::ToInt64Nanoseconds(options_.silence_timeout);
  for (StationState& st : stations_) {
    if (!st.enabled) continue;
    const int64_t last = st.ever_seen ? st.arrival_ns : streaming_since_ns_;
    st.silent = reference_ns - last > limit;
  }
  if (pending_any_ && PendingComplete()) CompletePending(reference_ns);
}

absl::Status Is900Device::ReadCycle(absl::Duration timeout, CycleFrame* frame) {
  const int64_t start_ns = host_clock_();
  const int64_t deadline_ns = start_ns + absl::ToInt64Nanoseconds(timeout);
  const absl::Duration tick = options_.silence_timeout / 4;
  while (true) {
    if (ready_count_ > 0) {
      *frame = ready_[size_t(ready_head_)];
      ready_head_ = (ready_head_ + 1) % kQueue;
      --ready_count_;
      return absl::OkStatus();
    }
    // Feed what was read earlier, a chunk at a time, before reading more.
    if (unfed_begin_ < unfed_end_) {
      while (unfed_begin_ < unfed_end_ && ready_count_ < kQueue / 2) {
        const size_t n = std::min(kFeedChunk, unfed_end_ - unfed_begin_);
        decoder_.Feed(std::span<const uint8_t>(read_buffer_.data() + unfed_begin_, n),
                      [&](const StationRecord& r) { OnRecord(r, unfed_arrival_ns_); });
        unfed_begin_ += n;
      }
      UpdateWatchdog(newest_arrival_ns_);
      continue;
    }
    const int64_t now = host_clock_();
    if (now >= deadline_ns) {
      return absl::DeadlineExceededError(StrCat(
          "IS-900 on ", link_->Describe(), ": no complete cycle within ", DurationText(timeout),
          "; last byte ", (now - last_byte_ns_) / 1000000, " ms ago"));
    }
    const absl::Duration wait = std::min(absl::Nanoseconds(deadline_ns - now), tick);
    absl::StatusOr<size_t> n = link_->Read(read_buffer_, wait);
    if (!n.ok()) return n.status();
    if (*n == 0) {
      UpdateWatchdog(host_clock_());  // the link is idle: judge silence against the clock
      continue;
    }
    const int64_t arrival = host_clock_();
    last_byte_ns_ = arrival;
    newest_arrival_ns_ = arrival;
    stats_.bytes_read += *n;
    unfed_begin_ = 0;
    unfed_end_ = *n;
    unfed_arrival_ns_ = arrival;
  }
}

}  // namespace posecast::is900
