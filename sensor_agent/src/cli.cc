#include "posecast/agent/cli.h"

#include <signal.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "posecast/agent/flags.h"
#include "posecast/agent/hid_source.h"
#include "posecast/agent/is900_replay.h"
#include "posecast/agent/is900_source.h"
#include "posecast/agent/reopening_source.h"
#include "posecast/agent/replay.h"
#include "posecast/agent/simulate.h"
#include "posecast/agent/simulate_is900.h"
#include "posecast/agent/uplink.h"
#include "posecast/client/client.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"
#include "posecast/is900/simulator.h"

namespace posecast::agent {
namespace {

// A source, or why not: `usage` marks errors in the flags themselves (exit 2).
struct SourceOrError {
  std::unique_ptr<FrameSource> source;
  absl::Status status;
  bool usage = false;
  bool stopped = false;  // a signal came while it waited for the device (--wait-for-device)
};

// What a source is made with: `log` takes notices while the agent runs (e.g. a lost tracker
// link); `stop` is set by SIGINT/SIGTERM.
struct SourceContext {
  std::function<void(const std::string&)> log;
  const std::atomic<bool>* stop = nullptr;
};

struct Subcommand {
  std::string name;
  std::string synopsis;
  std::string description;
  std::vector<FlagSpec> flags;  // the subcommand's own
  bool uplink = true;           // takes the UPLINK flags and runs the agent loop
  std::vector<std::string> required;
  std::function<SourceOrError(const Flags&, const SourceContext&)> make_source;
  // For subcommands without an uplink (simulate-is900): the whole command.
  std::function<int(const Flags&, std::ostream&, std::ostream&, RunControl&)> run;
};

const std::vector<FlagSpec>& UplinkFlags() {
  static const std::vector<FlagSpec> flags = {
      {"server", "HOST:PORT", "posecast-server to publish to (required)"},
      {"actor", "NAME", "actor (performer) the frames belong to (required)"},
      {"token-file", "FILE", "bearer token for the actor (first line of FILE)"},
      {"tls", "", "connect with TLS (system roots unless --tls-ca)"},
      {"tls-ca", "FILE", "PEM roots to verify the server with (implies --tls)"},
      {"tls-cert", "FILE", "PEM client certificate (mutual TLS; with --tls-key)"},
      {"tls-key", "FILE", "PEM client key"},
      {"tls-server-name", "NAME", "name to check in the server certificate"},
      {"buffer-frames", "N", "newest frames kept while disconnected (default 64)"},
      {"reconnect-max-ms", "MS", "longest reconnect backoff (default 5000; starts at 100)"},
      {"record", "FILE", "save what was read (raw bytes for IS-900, else frames)"},
      {"duration", "S", "stop after S seconds"},
      {"frames", "N", "stop after N frames read"},
      {"stats-interval", "S", "print the counters every S seconds (default 5; 0: never)"},
      {"stats-json", "FILE", "write the final counters as JSON at exit"},
      {"zero", "", "boresight at start: zero the heading and floor position (SIGUSR1: again)"},
      {"zero-site", "SITE", "reference site of the boresight (default torso)"},
  };
  return flags;
}

std::vector<FlagSpec> AllFlags(const Subcommand& c) {
  std::vector<FlagSpec> all = c.flags;
  if (c.uplink) all.insert(all.end(), UplinkFlags().begin(), UplinkFlags().end());
  return all;
}

SourceOrError UsageError(absl::Status s) { return {nullptr, std::move(s), true}; }
SourceOrError RuntimeError(absl::Status s) { return {nullptr, std::move(s), false}; }

SourceOrError MakeSimulate(const Flags& flags, const SourceContext&) {
  SimulateOptions options;
  absl::StatusOr<double> rate = flags.GetDouble("rate", 40.0, 0.001, 1000.0);
  if (!rate.ok()) return UsageError(rate.status());
  options.rate_hz = *rate;
  options.loop = flags.Has("loop");
  absl::StatusOr<SignalOptions> noise = ParseNoiseSpec(flags.Get("noise", "default"));
  if (!noise.ok()) return UsageError(noise.status());
  options.signals = *noise;
  absl::StatusOr<Motion> motion = LoadAgentMotion(flags.Get("motion"));
  if (!motion.ok()) return RuntimeError(motion.status());
  auto source = SimulateSource::Create(*std::move(motion), options);
  if (!source.ok()) {
    return source.status().code() == absl::StatusCode::kInvalidArgument && !flags.Has("motion")
               ? UsageError(source.status())
               : RuntimeError(source.status());
  }
  return {*std::move(source), absl::OkStatus(), false};
}

SourceOrError MakeReplay(const Flags& flags, const SourceContext&) {
  absl::StatusOr<Recording> recording = ReadRecording(flags.Get("file"));
  if (!recording.ok()) return RuntimeError(recording.status());
  const bool realtime = flags.Has("realtime");
  if (recording->header.kind == RecordingKind::kRawBytes) {
    auto raw = MakeIs900ReplaySource(*std::move(recording), realtime, flags.Get("map"));
    if (!raw.ok()) return RuntimeError(raw.status());
    return {*std::move(raw), absl::OkStatus(), false};
  }
  auto source = ReplayFrameSource::Create(*std::move(recording), realtime);
  if (!source.ok()) return RuntimeError(source.status());
  return {*std::move(source), absl::OkStatus(), false};
}

absl::StatusOr<is900::TrackerFrame> TrackerOrigin(const Flags& flags) {
  is900::TrackerFrame frame;
  if (!flags.Has("tracker-origin")) return frame;
  std::vector<std::string> parts = absl::StrSplit(flags.Get("tracker-origin"), ',');
  if (parts.size() != 3 || !absl::SimpleAtod(parts[0], &frame.origin_server_m.x()) ||
      !absl::SimpleAtod(parts[1], &frame.origin_server_m.y()) ||
      !absl::SimpleAtod(parts[2], &frame.origin_server_m.z()) ||
      !frame.origin_server_m.allFinite()) {
    return absl::InvalidArgumentError(StrCat("--tracker-origin: expected X,Y,Z in metres, got '",
                                             flags.Get("tracker-origin"), "'"));
  }
  return frame;
}

const FlagSpec kTrackerOriginFlag = {
    "tracker-origin", "X,Y,Z",
    "the tracker origin in the server frame, metres (e.g. 0,3.0,0 for a ceiling reference 3 m "
    "up; default 0,0,0)"};
const FlagSpec kMapFlag = {"map", "FILE",
                           "station -> site map (default 1 head, 2 torso, 3 left_hand, "
                           "4 right_hand, 5 left_ankle, 6 right_ankle)"};

const std::vector<FlagSpec>& LinkFlags() {
  static const std::vector<FlagSpec> flags = {
      {"link-retry-max-ms", "MS",
       "when the tracker link is lost, open it again (setup included) with backoff from 250 ms "
       "up to MS (default 5000; 0: exit 1 instead)"},
      {"link-idle-ms", "MS",
       "a link that delivers no frame for MS counts as lost (default 3000; 0: never)"},
      {"wait-for-device", "",
       "at start, wait for a tracker that is not there yet (the same backoff) instead of "
       "exiting 1"},
  };
  return flags;
}

std::vector<FlagSpec> WithLinkFlags(std::vector<FlagSpec> flags) {
  flags.insert(flags.end(), LinkFlags().begin(), LinkFlags().end());
  return flags;
}

// Opens a live tracker source with `open(options)`, wrapped so that it survives losing its link
// (LinkFlags). The flags are checked before the device is touched.
template <typename Options, typename Source>
SourceOrError OpenLive(const Flags& flags, const SourceContext& context, const Options& options,
                       absl::StatusOr<std::unique_ptr<Source>> (*open)(const Options&)) {
  absl::StatusOr<int64_t> retry_max = flags.GetInt("link-retry-max-ms", 5000, 0, 600000);
  absl::StatusOr<int64_t> idle = flags.GetInt("link-idle-ms", 3000, 0, 3600000);
  for (const absl::Status& s : {retry_max.status(), idle.status()}) {
    if (!s.ok()) return UsageError(s);
  }
  ReopenOptions reopen;
  reopen.max_backoff = std::chrono::milliseconds(*retry_max);
  reopen.initial_backoff = std::min(reopen.initial_backoff, reopen.max_backoff);
  reopen.idle_limit = std::chrono::milliseconds(*idle);
  reopen.log = context.log;
  if (flags.Has("wait-for-device") && reopen.max_backoff.count() == 0) {
    return UsageError(absl::InvalidArgumentError(
        "--wait-for-device needs --link-retry-max-ms above 0 (the backoff it waits with)"));
  }
  ReopeningSource::Opener opener = MakeOpener(open, options);
  ReopenOptions first_open = reopen;
  if (!flags.Has("wait-for-device")) first_open.max_backoff = std::chrono::milliseconds(0);
  absl::StatusOr<std::unique_ptr<FrameSource>> first =
      OpenWhenPresent(opener, first_open, *context.stop);
  if (!first.ok()) {
    SourceOrError failed = RuntimeError(first.status());
    failed.stopped = first.status().code() == absl::StatusCode::kCancelled;
    return failed;
  }
  return {std::make_unique<ReopeningSource>(*std::move(first), std::move(opener), reopen),
          absl::OkStatus(), false};
}

absl::StatusOr<StationMap> MapFromFlags(const Flags& flags) {
  if (!flags.Has("map")) return StationMap::Default();
  return StationMap::Read(flags.Get("map"));
}

SourceOrError MakeIs900(const Flags& flags, const SourceContext& context) {
  Is900SourceOptions o;
  if (flags.Has("device") == flags.Has("tcp")) {
    return UsageError(absl::InvalidArgumentError("give exactly one of --device and --tcp"));
  }
  o.device = flags.Get("device");
  o.tcp = flags.Get("tcp");
  absl::StatusOr<int64_t> baud = flags.GetInt("baud", 115200, 0, 4000000);
  absl::StatusOr<int64_t> silence = flags.GetInt("silence-ms", 250, 10, 60000);
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  for (const absl::Status& s : {baud.status(), silence.status(), frame.status()}) {
    if (!s.ok()) return UsageError(s);
  }
  o.baud = static_cast<int>(*baud);
  o.silence_timeout = absl::Milliseconds(*silence);
  o.frame = *frame;
  const std::string units = flags.Get("units", "cm");
  if (units != "cm" && units != "inches") {
    return UsageError(
        absl::InvalidArgumentError(StrCat("--units: expected cm or inches, got '", units, "'")));
  }
  o.units = units == "cm" ? is900::Units::kCentimetres : is900::Units::kInches;
  const std::string format = flags.Get("format", "binary");
  if (format != "binary" && format != "ascii") {
    return UsageError(absl::InvalidArgumentError(
        StrCat("--format: expected binary or ascii, got '", format, "'")));
  }
  o.format = format == "binary" ? is900::Format::kBinary : is900::Format::kAscii;
  absl::StatusOr<StationMap> map = MapFromFlags(flags);
  if (!map.ok()) return RuntimeError(map.status());
  o.map = *map;
  return OpenLive(flags, context, o, &Is900Source::Open);
}

SourceOrError MakeHid(const Flags& flags, const SourceContext& context) {
  HidSourceOptions o;
  absl::StatusOr<int64_t> vid = flags.GetHexOrInt("vid", 0, 0xffff);
  absl::StatusOr<int64_t> pid = flags.GetHexOrInt("pid", 0, 0xffff);
  absl::StatusOr<int64_t> report_id =
      flags.Has("report-id") ? flags.GetHexOrInt("report-id", 0, 255) : absl::StatusOr<int64_t>(1);
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  for (const absl::Status& s : {vid.status(), pid.status(), report_id.status(), frame.status()}) {
    if (!s.ok()) return UsageError(s);
  }
  o.vendor_id = static_cast<uint16_t>(*vid);
  o.product_id = static_cast<uint16_t>(*pid);
  o.path = flags.Get("path");
  o.format.numbered = !flags.Has("unnumbered");
  o.format.report_id = static_cast<uint8_t>(*report_id);
  o.device_time = !flags.Has("arrival-time");
  absl::StatusOr<StationMap> map = MapFromFlags(flags);
  if (!map.ok()) return RuntimeError(map.status());
  o.map = *map;
  o.to_server = [frame = *frame](Eigen::Vector3d* p, Eigen::Quaterniond* q) {
    const is900::Pose server = is900::TrackerToServer({*p, *q}, frame);
    *p = server.position_m;
    *q = server.orientation;
  };
  return OpenLive(flags, context, o, &HidSource::Open);
}

int RunSimulateIs900(const Flags& flags, std::ostream& out, std::ostream& err,
                     RunControl& control) {
  const auto fail = [&](int code, const absl::Status& s) {
    err << "posecast-agent simulate-is900: " << s.message() << "\n";
    return code;
  };
  absl::StatusOr<double> rate = flags.GetDouble("rate", 60.0, 1.0, 1000.0);
  absl::StatusOr<double> duration = flags.GetDouble("duration", 0.0, 0.0, 1e9);
  absl::StatusOr<int64_t> baud = flags.GetInt("baud", 0, 0, 4000000);
  absl::StatusOr<int64_t> seed = flags.GetInt("seed", 1, 0, INT64_MAX);
  absl::StatusOr<is900::FaultOptions> faults = ParseFaultSpec(flags.Get("faults"));
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  for (const absl::Status& s : {rate.status(), duration.status(), baud.status(), seed.status(),
                                faults.status(), frame.status()}) {
    if (!s.ok()) return fail(kExitUsage, s);
  }
  absl::StatusOr<Motion> motion = LoadAgentMotion(flags.Get("motion"));
  if (!motion.ok()) return fail(kExitRuntimeError, motion.status());
  absl::StatusOr<is900::PoseSource> poses =
      is900::MakeMotionPoseSource(*motion, *frame, /*loop=*/!flags.Has("once"));
  if (!poses.ok()) return fail(kExitRuntimeError, poses.status());
  is900::SimulatorOptions options;
  options.link_path = flags.Get("link");
  options.emulator.rate_hz = *rate;
  options.emulator.baud = static_cast<int>(*baud);
  options.emulator.seed = static_cast<uint64_t>(*seed);
  options.emulator.faults = *faults;
  if (absl::Status s = options.emulator.Validate(); !s.ok()) return fail(kExitUsage, s);
  options.on_ready = [&](const std::string& path) {
    err << "posecast-agent simulate-is900: serving '" << motion->name << "' at " << *rate
        << " Hz on " << path << std::endl;
  };
  nlohmann::json stats;
  options.on_finish = [&](const is900::Is900Emulator& e) {
    const is900::EmulatorStats& st = e.stats();
    stats = {{"cycles", st.cycles.load()},
             {"records", st.records.load()},
             {"bytes_sent", st.bytes_sent.load()},
             {"bytes_dropped", st.bytes_dropped.load()},
             {"garbage_bytes", st.garbage_bytes.load()},
             {"split_cycles", st.split_cycles.load()},
             {"lost_records", st.lost_records.load()},
             {"silenced_records", st.silenced_records.load()},
             {"commands", st.commands.load()},
             {"unknown_commands", st.unknown_commands.load()},
             {"forbidden_commands", st.forbidden_commands.load()}};
  };
  // The emulator watches one flag; a small thread folds the signal and --duration into it.
  std::atomic<bool> stop{false};
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    const auto start = std::chrono::steady_clock::now();
    while (!done) {
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (control.stop || (*duration > 0 && elapsed >= *duration)) stop = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  absl::Status status = is900::RunSimulatedIs900(options, *std::move(poses), &stop);
  done = true;
  watcher.join();
  out << "posecast-agent simulate-is900: stopped: " << (stats.is_null() ? "{}" : stats.dump())
      << std::endl;
  if (flags.Has("stats-json")) {
    std::ofstream json(flags.Get("stats-json"), std::ios::binary | std::ios::trunc);
    json << (stats.is_null() ? nlohmann::json::object() : stats).dump(2) << "\n";
  }
  if (!status.ok()) return fail(kExitRuntimeError, status);
  return kExitOk;
}

// Makes a recording the agent (or a server's take) could not end readable again.
int RunRepair(const Flags& flags, std::ostream& out, std::ostream& err, RunControl&) {
  const std::string path = flags.Get("file");
  absl::StatusOr<RecordingRepair> repair = RepairRecording(path);
  if (!repair.ok()) {
    err << "posecast-agent repair: " << repair.status().message() << "\n";
    return kExitRuntimeError;
  }
  if (repair->was_complete) {
    out << "posecast-agent repair: " << path << " is complete (" << repair->records
        << " records); nothing to do" << std::endl;
    return kExitOk;
  }
  out << "posecast-agent repair: " << path << ": " << repair->problem << "\n"
      << "posecast-agent repair: kept " << repair->records << " records, cut " << repair->bytes_cut
      << " bytes, wrote the end record" << std::endl;
  return kExitOk;
}

// What a recording holds, for a look before replaying it (a take's sensors.pcrec, --record).
int RunInfo(const Flags& flags, std::ostream& out, std::ostream& err, RunControl&) {
  absl::StatusOr<Recording> rec = ReadRecording(flags.Get("file"));
  if (!rec.ok()) {
    err << "posecast-agent info: " << rec.status().message() << "\n";
    return kExitRuntimeError;
  }
  const bool frames = rec->header.kind == RecordingKind::kFrames;
  const size_t records = frames ? rec->frames.size() : rec->chunks.size();
  const int64_t span_ns = records == 0 ? 0
                          : frames     ? rec->frames.back().t_ns - rec->frames.front().t_ns
                                       : rec->chunks.back().t_ns - rec->chunks.front().t_ns;
  const double seconds = static_cast<double>(span_ns) * 1e-9;
  out << flags.Get("file") << ": version " << rec->version << ", "
      << (frames ? "decoded frames" : "raw tracker bytes") << ", started "
      << absl::FormatTime("%Y-%m-%d %H:%M:%E3S UTC", absl::FromUnixNanos(rec->header.start_unix_ns),
                          absl::UTCTimeZone())
      << "\n";
  for (const auto& [key, value] : rec->header.metadata) out << "  " << key << "=" << value << "\n";
  if (!frames) {
    out << rec->chunks.size() << " chunks, " << rec->bytes.size() << " bytes over "
        << absl::StrFormat("%.3f", seconds) << " s\n";
    return kExitOk;
  }
  out << rec->frames.size() << " frames over " << absl::StrFormat("%.3f", seconds) << " s";
  if (rec->frames.size() > 1 && span_ns > 0) {
    out << absl::StrFormat(" (%.2f Hz)", static_cast<double>(rec->frames.size() - 1) / seconds);
  }
  out << "\n";
  for (int s = 0; s < kNumSensorSites; ++s) {
    size_t position = 0, orientation = 0;
    for (const RecordedFrame& f : rec->frames) {
      position += f.frame.sites[s].position_valid ? 1 : 0;
      orientation += f.frame.sites[s].orientation_valid ? 1 : 0;
    }
    const double n = std::max<double>(1.0, static_cast<double>(rec->frames.size()));
    out << absl::StrFormat("  %-12s position valid %5.1f %%, orientation valid %5.1f %%\n",
                           std::string(SensorSiteName(static_cast<SensorSite>(s))),
                           100.0 * static_cast<double>(position) / n,
                           100.0 * static_cast<double>(orientation) / n);
  }
  return kExitOk;
}

const std::vector<Subcommand>& Subcommands() {
  static const std::vector<Subcommand>* commands = [] {
    auto* c = new std::vector<Subcommand>;
    c->push_back(Subcommand{
        "is900",
        "posecast-agent is900 --device PATH [--baud 115200] | --tcp HOST:PORT [--map FILE] "
        "--server HOST:PORT --actor NAME [...]",
        "Reads an InterSense IS-900 over a serial port (raw 8N1) or a TCP byte stream: runs the\n"
        "setup sequence for the mapped stations (output list 2,11,21,40,1), decodes the records,\n"
        "maps stations to sites and converts the tracker frame (X forward, Y right, Z down) to\n"
        "the server frame (metres, Y up). --record saves the raw bytes with arrival times. A lost\n"
        "link (adapter unplugged, tracker power-cycled) is opened and set up again with backoff.",
        WithLinkFlags(
            {{"device", "PATH", "serial device, e.g. /dev/ttyUSB0 (or a simulate-is900 --link)"},
             {"baud", "N", "serial rate (default 115200; 0: probe 115200 … 9600)"},
             {"tcp", "HOST:PORT", "a serial-to-Ethernet bridge carrying the same byte stream"},
             kMapFlag,
             {"units", "cm|inches", "tracker position units to configure (default cm)"},
             {"format", "binary|ascii", "record format to configure (default binary)"},
             kTrackerOriginFlag,
             {"silence-ms", "MS",
              "a station with no record for this long is silent (default 250)"}}),
        true,
        {},
        MakeIs900,
        nullptr});
    c->push_back(Subcommand{
        "hid",
        "posecast-agent hid --vid 0xVVVV --pid 0xPPPP [--path P] [--map FILE] --server HOST:PORT "
        "--actor NAME [...]",
        "Reads an InterSense-style USB tracker through hidapi (hidraw). The report layout is\n"
        "posecast's own (docs/agent.md: one station per report, 0.1 mm positions, Q14\n"
        "quaternion, tracker frame). A device that goes away is opened again with backoff.",
        WithLinkFlags(
            {{"vid", "0xVVVV", "USB vendor id (required)"},
             {"pid", "0xPPPP", "USB product id (required)"},
             {"path", "P", "this hidraw device path when several match (default: the first)"},
             {"report-id", "N", "report id of the tracker reports (default 1)"},
             {"unnumbered", "", "the device does not number its reports (no report id byte)"},
             {"arrival-time", "",
              "capture time = report arrival (default: the report's device time mapped to host "
              "time; use for devices whose report time is not a running clock)"},
             kMapFlag,
             kTrackerOriginFlag}),
        true,
        {"vid", "pid"},
        MakeHid,
        nullptr});
    c->push_back(Subcommand{
        "simulate",
        "posecast-agent simulate [--motion FILE|DB:SEQ|builtin:LABEL] [--rate HZ] [--loop] "
        "[--noise SPEC] --server HOST:PORT --actor NAME [...]",
        "Drives the six sites from a motion through the sensor model (IS-900-like noise) and\n"
        "publishes them. Without --motion: the embedded procedural walk.",
        {{"motion", "SPEC",
          "a .amc (NN.asf next to it), a .bvh, DB:SEQUENCE, or builtin:walk|run|boxing|golf|"
          "basketball (default builtin:walk)"},
         {"rate", "HZ", "frames per second (default 40)"},
         {"loop", "", "start again at the end (next noise seed each pass)"},
         {"noise", "SPEC",
          "none | default | pos=M,ori=DEG,outliers=F,outlier_min=M,outlier_max=M,dropouts=F,"
          "dropout_frames=N,seed=N"}},
        true,
        {},
        MakeSimulate,
        nullptr});
    c->push_back(Subcommand{
        "replay",
        "posecast-agent replay --file REC [--realtime] [--map FILE] --server HOST:PORT "
        "--actor NAME [...]",
        "Publishes a recording made with --record: decoded frames, or raw IS-900 bytes decoded\n"
        "again chunk by chunk as they arrived. As fast as possible unless --realtime.",
        {{"file", "REC", "the recording (required)"},
         {"realtime", "", "replay at the recorded pace"},
         {"map", "FILE", "station map for a raw IS-900 recording (default: the recorded one)"}},
        true,
        {"file"},
        MakeReplay,
        nullptr});
    c->push_back(Subcommand{
        "simulate-is900",
        "posecast-agent simulate-is900 --link PATH [--motion SPEC] [--rate HZ] "
        "[--faults garbage,split,lost,silent]",
        "Serves a simulated IS-900 on a pseudo-terminal (raw on both ends) with a symlink at\n"
        "PATH, its stations 1-6 driven by a motion through the sensor model. Point\n"
        "`posecast-agent is900 --device PATH` at it. Runs until SIGINT/SIGTERM or --duration.",
        {{"link", "PATH", "symlink to create to the pty (required; a stale symlink is replaced)"},
         {"motion", "SPEC", "as for simulate (default builtin:walk)"},
         {"rate", "HZ", "record sets per second (default 60)"},
         {"baud", "N", "also pace the bytes like a serial line at N baud (default: unpaced)"},
         {"faults", "LIST",
          "garbage[=P], split[=P], lost (station 5 from 2 s for 3 s), silent (station 3 from 2 s "
          "for 3 s), lost|silent:STATION:START_S:DURATION_S"},
         {"seed", "N", "fault randomness (default 1)"},
         {"once", "", "stop at the end of the motion instead of looping"},
         kTrackerOriginFlag,
         {"duration", "S", "stop after S seconds"},
         {"stats-json", "FILE", "write the emulator's counters as JSON at exit"}},
        false,
        {"link"},
        nullptr,
        RunSimulateIs900});
    c->push_back(Subcommand{
        "repair",
        "posecast-agent repair --file REC",
        "Makes a recording whose writer was killed readable: keeps every complete record up to\n"
        "the first one that does not read (a torn or damaged record and what follows are cut)\n"
        "and writes the end record. Works on --record files and on a take's sensors.pcrec. A\n"
        "complete recording is left as it is.",
        {{"file", "REC", "the recording (required; rewritten in place)"}},
        false,
        {"file"},
        nullptr,
        RunRepair});
    c->push_back(Subcommand{"info",
                            "posecast-agent info --file REC",
                            "Prints what a recording holds: its kind, start, metadata, frames "
                            "(or chunks),\nduration and rate, and how often each site was "
                            "valid.",
                            {{"file", "REC", "the recording (required)"}},
                            false,
                            {"file"},
                            nullptr,
                            RunInfo});
    return c;
  }();
  return *commands;
}

std::string Overview() {
  std::string out =
      "usage: posecast-agent <command> [flags]   (posecast-agent <command> --help)\n\n"
      "Reads six body-worn trackers and publishes their frames to posecast-server.\n\n"
      "commands:\n";
  for (const Subcommand& c : Subcommands()) StrAppend(&out, "  ", c.name, "\n");
  out += "\nexit codes: 0 ok, 1 runtime error, 2 usage error\n";
  return out;
}

absl::StatusOr<UplinkOptions> UplinkFromFlags(const Flags& flags, bool* usage) {
  UplinkOptions o;
  o.server = flags.Get("server");
  o.actor = flags.Get("actor");
  absl::StatusOr<int64_t> buffer = flags.GetInt("buffer-frames", 64, 1, 1 << 20);
  absl::StatusOr<int64_t> max_ms = flags.GetInt("reconnect-max-ms", 5000, 100, 600000);
  if (!buffer.ok() || !max_ms.ok()) {
    *usage = true;
    return !buffer.ok() ? buffer.status() : max_ms.status();
  }
  o.buffer_frames = static_cast<size_t>(*buffer);
  o.backoff.max_delay = std::chrono::milliseconds(*max_ms);
  if (flags.Has("token-file")) {
    absl::StatusOr<std::string> token = client::ReadTokenFile(flags.Get("token-file"));
    if (!token.ok()) return token.status();
    o.token = *token;
    o.token_file = flags.Get("token-file");  // read again per stream: a rotated token
  }
  o.tls.enabled = flags.Has("tls") || flags.Has("tls-ca") || flags.Has("tls-cert");
  const auto read = [&](const std::string& flag, std::string* out) -> absl::Status {
    if (!flags.Has(flag)) return absl::OkStatus();
    absl::StatusOr<std::string> pem = ReadFileBytes(flags.Get(flag));
    if (!pem.ok()) return pem.status();
    *out = *pem;
    return absl::OkStatus();
  };
  for (auto [flag, out] :
       {std::pair{"tls-ca", &o.tls.root_ca_pem}, std::pair{"tls-cert", &o.tls.client_cert_pem},
        std::pair{"tls-key", &o.tls.client_key_pem}}) {
    if (absl::Status s = read(flag, out); !s.ok()) return s;
  }
  o.tls.server_name_override = flags.Get("tls-server-name");
  if (flags.Has("tls-cert") != flags.Has("tls-key")) {
    *usage = true;
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  if (absl::Status s = o.Validate(); !s.ok()) {
    *usage = true;
    return s;
  }
  return o;
}

int RunWithUplink(const Subcommand& command, const Flags& flags, std::ostream& out,
                  std::ostream& err, RunControl& control) {
  const auto fail = [&](int code, const absl::Status& s) {
    err << "posecast-agent " << command.name << ": " << s.message() << "\n";
    if (code == kExitUsage) err << "(see posecast-agent " << command.name << " --help)\n";
    return code;
  };
  RunOptions run;
  absl::StatusOr<double> duration = flags.GetDouble("duration", 0.0, 0.0, 1e9);
  absl::StatusOr<int64_t> frames = flags.GetInt("frames", 0, 0, INT64_MAX);
  absl::StatusOr<double> interval = flags.GetDouble("stats-interval", 5.0, 0.0, 86400.0);
  for (const absl::Status& s : {duration.status(), frames.status(), interval.status()}) {
    if (!s.ok()) return fail(kExitUsage, s);
  }
  run.duration_s = *duration;
  run.max_frames = static_cast<uint64_t>(*frames);
  run.stats_interval_s = *interval;
  run.zero_at_start = flags.Has("zero");
  // A replay as fast as possible is not live data: pace it to the link instead of dropping.
  run.wait_for_room = command.name == "replay" && !flags.Has("realtime");
  if (flags.Has("zero-site")) {
    std::optional<SensorSite> site = ParseSensorSite(flags.Get("zero-site"));
    if (!site) {
      return fail(kExitUsage, absl::InvalidArgumentError(StrCat("--zero-site: unknown site '",
                                                                flags.Get("zero-site"), "'")));
    }
    run.boresight.reference = *site;
  }
  run.log = [&err](const std::string& line) { err << "posecast-agent: " << line << std::endl; };

  bool usage = false;
  absl::StatusOr<UplinkOptions> uplink_options = UplinkFromFlags(flags, &usage);
  if (!uplink_options.ok()) {
    return fail(usage ? kExitUsage : kExitRuntimeError, uplink_options.status());
  }
  SourceOrError made = command.make_source(flags, SourceContext{run.log, &control.stop});
  if (made.stopped) {
    out << "posecast-agent: stopped (signal): " << made.status.message() << std::endl;
    return kExitOk;
  }
  if (!made.status.ok()) return fail(made.usage ? kExitUsage : kExitRuntimeError, made.status);
  FrameSource& source = *made.source;

  std::unique_ptr<RecordingWriter> recorder;
  std::unique_ptr<RecorderTap> tap;
  if (flags.Has("record")) {
    RecordingHeader header;
    header.kind = source.supports_raw_tap() ? RecordingKind::kRawBytes : RecordingKind::kFrames;
    header.start_unix_ns = UnixNowNs();
    header.metadata = source.RecordingMetadata();
    header.metadata["source"] =
        header.metadata.count("source") ? header.metadata["source"] : command.name;
    header.metadata["actor"] = uplink_options->actor;
    auto writer = RecordingWriter::Create(flags.Get("record"), header);
    if (!writer.ok()) return fail(kExitRuntimeError, writer.status());
    recorder = *std::move(writer);
    if (source.supports_raw_tap()) {
      tap = std::make_unique<RecorderTap>(recorder.get(), header.start_unix_ns);
      source.SetRawTap(tap.get());
    }
  }
  absl::StatusOr<std::unique_ptr<Uplink>> uplink = Uplink::Start(*uplink_options);
  if (!uplink.ok()) return fail(kExitUsage, uplink.status());
  run.log(StrCat(source.Describe(), " → ", uplink_options->server, " as '", uplink_options->actor,
                 "'"));
  RunReport report = RunAgent(source, **uplink, recorder.get(), run, control);
  source.SetRawTap(nullptr);
  if (recorder != nullptr) {
    if (absl::Status s = recorder->Close(); !s.ok() && report.status.ok()) report.status = s;
  }
  if (!report.status.ok()) report.stop_reason = "error";
  out << "posecast-agent: stopped (" << report.stop_reason << "): " << FormatStatsLine(report)
      << std::endl;
  if (flags.Has("stats-json")) {
    std::ofstream json(flags.Get("stats-json"), std::ios::binary | std::ios::trunc);
    json << StatsJson(report);
    if (!json) {
      err << "posecast-agent: cannot write " << flags.Get("stats-json") << "\n";
      return kExitRuntimeError;
    }
  }
  if (!report.status.ok()) return fail(kExitRuntimeError, report.status);
  return kExitOk;
}

std::atomic<RunControl*> g_control{nullptr};

void OnStopSignal(int) {
  if (RunControl* c = g_control.load()) c->stop.store(true);
}
void OnRezeroSignal(int) {
  if (RunControl* c = g_control.load()) c->rezero.store(true);
}

}  // namespace

int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err,
           RunControl& control) {
  if (args.empty()) {
    err << Overview();
    return kExitUsage;
  }
  if (args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    out << Overview();
    return kExitOk;
  }
  const Subcommand* command = nullptr;
  for (const Subcommand& c : Subcommands()) {
    if (c.name == args[0]) command = &c;
  }
  if (command == nullptr) {
    err << "posecast-agent: unknown command '" << args[0] << "'\n\n" << Overview();
    return kExitUsage;
  }
  const std::vector<FlagSpec> specs = AllFlags(*command);
  absl::StatusOr<Flags> flags =
      Flags::Parse(std::vector<std::string>(args.begin() + 1, args.end()), specs);
  if (!flags.ok()) {
    if (flags.status().code() == absl::StatusCode::kNotFound) {
      out << FlagsHelp(command->synopsis, command->description, specs);
      return kExitOk;
    }
    err << "posecast-agent " << command->name << ": " << flags.status().message()
        << "\n(see posecast-agent " << command->name << " --help)\n";
    return kExitUsage;
  }
  std::vector<std::string> required = command->required;
  if (command->uplink) {
    required.push_back("server");
    required.push_back("actor");
  }
  if (absl::Status s = flags->Require(required); !s.ok()) {
    err << "posecast-agent " << command->name << ": " << s.message() << "\n(see posecast-agent "
        << command->name << " --help)\n";
    return kExitUsage;
  }
  if (!command->uplink) return command->run(*flags, out, err, control);
  return RunWithUplink(*command, *flags, out, err, control);
}

int AgentMain(int argc, char** argv) {
  static RunControl control;
  g_control.store(&control);
  struct sigaction stop {};
  stop.sa_handler = OnStopSignal;
  sigemptyset(&stop.sa_mask);
  sigaction(SIGINT, &stop, nullptr);
  sigaction(SIGTERM, &stop, nullptr);
  struct sigaction rezero {};
  rezero.sa_handler = OnRezeroSignal;
  sigemptyset(&rezero.sa_mask);
  sigaction(SIGUSR1, &rezero, nullptr);
  signal(SIGPIPE, SIG_IGN);
  std::vector<std::string> args(argv + 1, argv + argc);
  return RunCli(args, std::cout, std::cerr, control);
}

}  // namespace posecast::agent
