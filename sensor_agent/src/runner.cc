#include "posecast/agent/runner.h"

#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

constexpr auto kPollTimeout = std::chrono::milliseconds(100);

double Seconds(const timeval& tv) { return tv.tv_sec + tv.tv_usec * 1e-6; }

void FillCpu(RunReport* report) {
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) == 0) {
    report->cpu_user_s = Seconds(usage.ru_utime);
    report->cpu_system_s = Seconds(usage.ru_stime);
  }
}

}  // namespace

int64_t UnixNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

void RecorderTap::OnBytes(int64_t arrival_unix_ns, std::span<const uint8_t> bytes) {
  if (bytes.empty()) return;
  writer_->AppendChunk(arrival_unix_ns - start_unix_ns_, bytes).IgnoreError();
}

RunReport RunAgent(FrameSource& source, FrameSink& sink, RecordingWriter* recorder,
                   const RunOptions& options, RunControl& control) {
  RunReport report;
  report.source = source.Describe();
  const auto log = [&](const std::string& line) {
    if (options.log) options.log(line);
  };
  Boresight boresight(options.boresight);
  bool want_zero = options.zero_at_start;
  const bool record_frames = recorder != nullptr && recorder->kind() == RecordingKind::kFrames;
  const int64_t record_start_ns = UnixNowNs();
  const auto start = std::chrono::steady_clock::now();
  auto next_stats = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(options.stats_interval_s));
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  TrackedFrame frame;
  while (true) {
    if (control.stop.load()) {
      report.stop_reason = "signal";
      break;
    }
    if (options.duration_s > 0.0 && elapsed() >= options.duration_s) {
      report.stop_reason = "duration";
      break;
    }
    if (absl::Status fatal = sink.fatal_error(); !fatal.ok()) {
      report.status = fatal;
      report.stop_reason = "error";
      break;
    }
    if (control.rezero.exchange(false)) want_zero = true;
    absl::StatusOr<ReadResult> result = source.Next(kPollTimeout, &frame);
    if (!result.ok()) {
      report.status = result.status();
      report.stop_reason = "error";
      break;
    }
    if (*result == ReadResult::kEnd) {
      report.stop_reason = "end of source";
      break;
    }
    if (*result == ReadResult::kFrame) {
      ++report.frames_read;
      if (record_frames) {
        if (recorder->AppendFrame(UnixNowNs() - record_start_ns, frame).ok()) {
          ++report.frames_recorded;
        }
      }
      if (want_zero && boresight.Capture(frame)) {
        want_zero = false;
        ++report.boresight_captures;
        log(StrCat("boresight: zeroed on ", SensorSiteName(options.boresight.reference),
                   " at x=", boresight.origin_m().x(), " z=", boresight.origin_m().z(), " m"));
      }
      boresight.Apply(&frame);
      if (options.wait_for_room) {
        while (!sink.WaitForRoom(kPollTimeout) && !control.stop.load()) {
        }
      }
      sink.Submit(frame);
      if (options.max_frames > 0 && report.frames_read >= options.max_frames) {
        report.stop_reason = "frames";
        break;
      }
    }
    if (options.stats_interval_s > 0.0 && std::chrono::steady_clock::now() >= next_stats) {
      next_stats += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(options.stats_interval_s));
      report.elapsed_s = elapsed();
      report.uplink = sink.counters();
      report.source_counters = source.counters();
      FillCpu(&report);
      log(FormatStatsLine(report));
    }
  }
  report.elapsed_s = elapsed();  // the run itself; the shutdown's delivery grace is not in it
  sink.Shutdown(options.shutdown_grace);
  report.uplink = sink.counters();
  report.source_counters = source.counters();
  if (report.status.ok()) {
    if (absl::Status fatal = sink.fatal_error(); !fatal.ok()) report.status = fatal;
  }
  if (recorder != nullptr && !record_frames) report.frames_recorded = recorder->records();
  FillCpu(&report);
  return report;
}

std::string FormatStatsLine(const RunReport& r) {
  const UplinkCounters& u = r.uplink;
  const double rate = r.elapsed_s > 0 ? r.frames_read / r.elapsed_s : 0.0;
  std::string line = StrCat(
      "t=", absl::StrFormat("%.1f", r.elapsed_s), "s read=", r.frames_read, " (",
      absl::StrFormat("%.1f", rate), "/s) sent=", u.sent, " acked=", u.acked,
      " accepted=", u.accepted, " rejected=", u.rejected,
      " dropped_disconnected=", u.dropped_disconnected, " dropped_connected=", u.dropped_connected,
      " lost_in_flight=", u.lost_in_flight, " buffered=", u.buffered, " reconnects=", u.reconnects,
      u.connected ? " connected" : " DISCONNECTED");
  for (const auto& [name, value] : r.source_counters) StrAppend(&line, " ", name, "=", value);
  StrAppend(&line, " cpu=", absl::StrFormat("%.2f", r.cpu_user_s + r.cpu_system_s), "s");
  if (!u.last_reject.empty()) StrAppend(&line, " last_reject=\"", u.last_reject, "\"");
  return line;
}

std::string StatsJson(const RunReport& r) {
  const UplinkCounters& u = r.uplink;
  nlohmann::json uplink = {
      {"submitted", u.submitted},
      {"sent", u.sent},
      {"acked", u.acked},
      {"accepted", u.accepted},
      {"rejected", u.rejected},
      {"rejects_by_reason", u.rejects_by_reason},
      {"last_reject", u.last_reject},
      {"dropped_disconnected", u.dropped_disconnected},
      {"dropped_connected", u.dropped_connected},
      {"lost_in_flight", u.lost_in_flight},
      {"buffered", u.buffered},
      {"unsent_at_exit", u.unsent_at_exit},
      {"streams", u.streams},
      {"reconnects", u.reconnects},
      {"connect_attempts", u.connect_attempts},
      {"connected", u.connected},
      {"disconnected_s", u.disconnected_s},
      {"last_outage_s", u.last_outage_s},
      {"last_error", u.last_error},
  };
  nlohmann::json doc = {
      {"ok", r.status.ok()},
      {"error", r.status.ok() ? "" : std::string(r.status.message())},
      {"stop_reason", r.stop_reason},
      {"source", r.source},
      {"frames_read", r.frames_read},
      {"frames_recorded", r.frames_recorded},
      {"boresight_captures", r.boresight_captures},
      {"elapsed_s", r.elapsed_s},
      {"cpu_user_s", r.cpu_user_s},
      {"cpu_system_s", r.cpu_system_s},
      {"source_counters", r.source_counters},
      {"uplink", uplink},
  };
  return doc.dump(2) + "\n";
}

}  // namespace posecast::agent
