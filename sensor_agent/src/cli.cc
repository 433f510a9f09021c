#include "posecast/agent/cli.h"

#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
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
#include "posecast/agent/hid_source.h"
#include "posecast/agent/is900_replay.h"
#include "posecast/agent/is900_source.h"
#include "posecast/agent/reopening_source.h"
#include "posecast/agent/replay.h"
#include "posecast/agent/simulate.h"
#include "posecast/agent/simulate_is900.h"
#include "posecast/agent/uplink.h"
#include "posecast/agent/vmc_source.h"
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

// Every flag's value. A subcommand defines the flags it takes on its CLI::App, bound to these
// fields, with its own defaults; std::optional fields tell a flag left out.
struct AgentFlags {
  // The uplink (DefineUplinkFlags).
  std::string server;
  std::string actor;
  std::optional<std::string> token_file;
  bool tls = false;
  std::optional<std::string> tls_ca, tls_cert, tls_key;
  std::string tls_server_name;
  int64_t buffer_frames = 64;
  int64_t reconnect_max_ms = 5000;
  std::optional<std::string> record;
  double duration_s = 0.0;
  int64_t frames = 0;
  double stats_interval_s = 5.0;
  std::optional<std::string> stats_json;
  bool zero = false;
  std::optional<std::string> zero_site;
  // A live tracker's link (DefineLinkFlags).
  int64_t link_retry_max_ms = 5000;
  int64_t link_idle_ms = 3000;
  bool wait_for_device = false;
  // The sources.
  std::optional<std::string> device, tcp, map, tracker_origin, motion;
  int64_t baud = 0;
  std::string units = "cm";
  std::string format = "binary";
  int64_t silence_ms = 250;
  int64_t vid = 0, pid = 0, report_id = 1;
  std::string path;
  bool unnumbered = false, arrival_time = false;
  double rate_hz = 0.0;
  bool loop = false;
  std::string noise = "default";
  std::string file;
  bool realtime = false;
  std::string link;
  std::string faults;
  int64_t seed = 1;
  bool once = false;
  std::string listen;  // vmc
  int64_t stale_ms = 0;
};

struct Subcommand {
  std::string name;
  std::string description;
  bool uplink = true;  // takes the UPLINK flags and runs the agent loop
  // Defines the subcommand's own flags on `app`, bound to `flags` (and sets their defaults).
  std::function<void(CLI::App&, AgentFlags*)> define;
  std::function<SourceOrError(const AgentFlags&, const SourceContext&)> make_source;
  // For subcommands without an uplink (simulate-is900): the whole command.
  std::function<int(const AgentFlags&, std::ostream&, std::ostream&, RunControl&)> run;
};

// Checks of a flag's value; CLI11 reports a failure as "--flag: <message>". They also rewrite the
// value as they read it, so that the flag gets exactly that (applied with ->transform).
CLI::Validator IntegerIn(int64_t min, int64_t max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        int64_t v = 0;
        if (!absl::SimpleAtoi(text, &v)) return StrCat("expected an integer, got '", text, "'");
        if (v < min || v > max) return StrCat(v, " is outside [", min, ", ", max, "]");
        text = StrCat(v);  // what CLI11 converts: decimal (it would read "010" as octal)
        return "";
      },
      StrCat("[", min, ", ", max, "]"));
}

CLI::Validator NumberIn(double min, double max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        double v = 0.0;
        if (!absl::SimpleAtod(text, &v) || !std::isfinite(v)) {
          return StrCat("expected a number, got '", text, "'");
        }
        if (v < min || v > max) return StrCat(v, " is outside [", min, ", ", max, "]");
        text = absl::StrFormat("%a", v);  // exactly this value for CLI11's conversion
        return "";
      },
      StrCat("[", min, ", ", max, "]"));
}

// Also 0x… hexadecimal (USB ids); rewrites the value in decimal for the bound integer.
CLI::Validator HexOrIntegerIn(int64_t min, int64_t max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        int64_t v = 0;
        const bool ok = text.starts_with("0x") || text.starts_with("0X")
                            ? absl::SimpleHexAtoi(text.substr(2), &v)
                            : absl::SimpleAtoi(text, &v);
        if (!ok || text.empty()) return StrCat("expected a number like 0x1234, got '", text, "'");
        if (v < min || v > max) return StrCat(text, " is out of range");
        text = StrCat(v);
        return "";
      },
      "");
}

// A flag without a value, given once at most (as every agent flag).
CLI::Option* AddSwitch(CLI::App& app, const std::string& name, bool& value,
                       const std::string& help) {
  return app.add_flag(name, value, help)
      ->disable_flag_override()
      ->multi_option_policy(CLI::MultiOptionPolicy::Throw);
}

void DefineUplinkFlags(CLI::App& app, AgentFlags* f) {
  const std::string group = "Uplink";
  app.add_option("--server", f->server, "posecast-server to publish to")
      ->type_name("HOST:PORT")
      ->required()
      ->group(group);
  app.add_option("--actor", f->actor, "actor (performer) the frames belong to")
      ->type_name("NAME")
      ->required()
      ->group(group);
  app.add_option("--token-file", f->token_file, "bearer token for the actor (first line of FILE)")
      ->type_name("FILE")
      ->group(group);
  AddSwitch(app, "--tls", f->tls, "connect with TLS (system roots unless --tls-ca)")->group(group);
  app.add_option("--tls-ca", f->tls_ca, "PEM roots to verify the server with (implies --tls)")
      ->type_name("FILE")
      ->group(group);
  app.add_option("--tls-cert", f->tls_cert, "PEM client certificate (mutual TLS; with --tls-key)")
      ->type_name("FILE")
      ->group(group);
  app.add_option("--tls-key", f->tls_key, "PEM client key")->type_name("FILE")->group(group);
  app.add_option("--tls-server-name", f->tls_server_name, "name to check in the server certificate")
      ->type_name("NAME")
      ->group(group);
  app.add_option("--buffer-frames", f->buffer_frames, "newest frames kept while disconnected")
      ->type_name("N")
      ->transform(IntegerIn(1, 1 << 20))
      ->capture_default_str()
      ->group(group);
  app.add_option("--reconnect-max-ms", f->reconnect_max_ms,
                 "longest reconnect backoff (it starts at 100)")
      ->type_name("MS")
      ->transform(IntegerIn(100, 600000))
      ->capture_default_str()
      ->group(group);
  app.add_option("--record", f->record, "save what was read (raw bytes for IS-900, else frames)")
      ->type_name("FILE")
      ->group(group);
  app.add_option("--duration", f->duration_s, "stop after S seconds (0: never)")
      ->type_name("S")
      ->transform(NumberIn(0.0, 1e9))
      ->group(group);
  app.add_option("--frames", f->frames, "stop after N frames read (0: never)")
      ->type_name("N")
      ->transform(IntegerIn(0, INT64_MAX))
      ->group(group);
  app.add_option("--stats-interval", f->stats_interval_s,
                 "print the counters every S seconds (0: never)")
      ->type_name("S")
      ->transform(NumberIn(0.0, 86400.0))
      ->capture_default_str()
      ->group(group);
  app.add_option("--stats-json", f->stats_json, "write the final counters as JSON at exit")
      ->type_name("FILE")
      ->group(group);
  AddSwitch(app, "--zero", f->zero,
            "boresight at start: zero the heading and floor position\n(SIGUSR1: again)")
      ->group(group);
  app.add_option("--zero-site", f->zero_site, "reference site of the boresight (default torso)")
      ->type_name("SITE")
      ->group(group);
}

void DefineTrackerOriginFlag(CLI::App& app, AgentFlags* f) {
  app.add_option("--tracker-origin", f->tracker_origin,
                 "the tracker origin in the server frame, metres (e.g. 0,3.0,0 for a\n"
                 "ceiling reference 3 m up; default 0,0,0)")
      ->type_name("X,Y,Z");
}

void DefineMapFlag(CLI::App& app, AgentFlags* f, const std::string& help) {
  app.add_option("--map", f->map, help)->type_name("FILE");
}

constexpr char kDefaultMapHelp[] =
    "station -> site map (default 1 head, 2 torso, 3 left_hand,\n"
    "4 right_hand, 5 left_ankle, 6 right_ankle)";

// A live tracker's link: lost and opened again with backoff (OpenLive).
void DefineLinkFlags(CLI::App& app, AgentFlags* f) {
  const std::string group = "Tracker link";
  app.add_option("--link-retry-max-ms", f->link_retry_max_ms,
                 "when the tracker link is lost, open it again (setup included) with\n"
                 "backoff from 250 ms up to MS (0: exit 1 instead)")
      ->type_name("MS")
      ->transform(IntegerIn(0, 600000))
      ->capture_default_str()
      ->group(group);
  app.add_option("--link-idle-ms", f->link_idle_ms,
                 "a link that delivers no frame for MS counts as lost (0: never)")
      ->type_name("MS")
      ->transform(IntegerIn(0, 3600000))
      ->capture_default_str()
      ->group(group);
  AddSwitch(app, "--wait-for-device", f->wait_for_device,
            "at start, wait for a tracker that is not there yet (the same\n"
            "backoff) instead of exiting 1")
      ->group(group);
}

void DefineIs900Flags(CLI::App& app, AgentFlags* f) {
  f->baud = 115200;
  app.add_option("--device", f->device,
                 "serial device, e.g. /dev/ttyUSB0 (or a simulate-is900 --link)")
      ->type_name("PATH");
  app.add_option("--baud", f->baud, "serial rate (0: probe 115200 … 9600)")
      ->type_name("N")
      ->transform(IntegerIn(0, 4000000))
      ->capture_default_str();
  app.add_option("--tcp", f->tcp, "a serial-to-Ethernet bridge carrying the same byte stream")
      ->type_name("HOST:PORT");
  DefineMapFlag(app, f, kDefaultMapHelp);
  app.add_option("--units", f->units, "tracker position units to configure")
      ->type_name("cm|inches")
      ->capture_default_str();
  app.add_option("--format", f->format, "record format to configure")
      ->type_name("binary|ascii")
      ->capture_default_str();
  DefineTrackerOriginFlag(app, f);
  app.add_option("--silence-ms", f->silence_ms, "a station with no record for this long is silent")
      ->type_name("MS")
      ->transform(IntegerIn(10, 60000))
      ->capture_default_str();
  DefineLinkFlags(app, f);
}

void DefineHidFlags(CLI::App& app, AgentFlags* f) {
  app.add_option("--vid", f->vid, "USB vendor id")
      ->type_name("0xVVVV")
      ->required()
      ->transform(HexOrIntegerIn(0, 0xffff));
  app.add_option("--pid", f->pid, "USB product id")
      ->type_name("0xPPPP")
      ->required()
      ->transform(HexOrIntegerIn(0, 0xffff));
  app.add_option("--path", f->path,
                 "this hidraw device path when several match (default: the first)")
      ->type_name("P");
  app.add_option("--report-id", f->report_id, "report id of the tracker reports")
      ->type_name("N")
      ->transform(HexOrIntegerIn(0, 255))
      ->capture_default_str();
  AddSwitch(app, "--unnumbered", f->unnumbered,
            "the device does not number its reports (no report id byte)");
  AddSwitch(app, "--arrival-time", f->arrival_time,
            "capture time = report arrival (default: the report's device time\n"
            "mapped to host time; use for devices whose report time is not a\n"
            "running clock)");
  DefineMapFlag(app, f, kDefaultMapHelp);
  DefineTrackerOriginFlag(app, f);
  DefineLinkFlags(app, f);
}

void DefineMotionFlag(CLI::App& app, AgentFlags* f, const std::string& help) {
  app.add_option("--motion", f->motion, help)->type_name("SPEC");
}

void DefineSimulateFlags(CLI::App& app, AgentFlags* f) {
  f->rate_hz = 40.0;
  DefineMotionFlag(app, f,
                   "a .amc (NN.asf next to it), a .bvh, DB:SEQUENCE, or\n"
                   "builtin:walk|run|boxing|golf|basketball (default builtin:walk)");
  app.add_option("--rate", f->rate_hz, "frames per second")
      ->type_name("HZ")
      ->transform(NumberIn(0.001, 1000.0))
      ->capture_default_str();
  AddSwitch(app, "--loop", f->loop, "start again at the end (next noise seed each pass)");
  app.add_option("--noise", f->noise,
                 "none | default | pos=M,ori=DEG,outliers=F,outlier_min=M,\n"
                 "outlier_max=M,dropouts=F,dropout_frames=N,seed=N")
      ->type_name("SPEC")
      ->capture_default_str();
}

void DefineReplayFlags(CLI::App& app, AgentFlags* f) {
  app.add_option("--file", f->file, "the recording")->type_name("REC")->required();
  AddSwitch(app, "--realtime", f->realtime, "replay at the recorded pace");
  DefineMapFlag(app, f, "station map for a raw IS-900 recording (default: the recorded one)");
}

void DefineVmcFlags(CLI::App& app, AgentFlags* f) {
  const VmcSourceOptions defaults;
  f->listen = defaults.listen;
  f->stale_ms = defaults.stale_after.count();
  app.add_option("--map", f->map,
                 "serial -> site map: '<serial> <site>' per line, '#' comments\n"
                 "(e.g. 'LHR-1A2B3C4D torso')")
      ->type_name("FILE")
      ->required();
  app.add_option("--listen", f->listen,
                 "UDP address to receive VMC on (whoever can send to it drives\n"
                 "the actor: keep it on loopback or firewalled)")
      ->type_name("HOST:PORT")
      ->capture_default_str();
  app.add_option("--stale-ms", f->stale_ms,
                 "a site whose tracker was not heard for MS is sent invalid\n(DISCONNECTED)")
      ->type_name("MS")
      ->transform(IntegerIn(1, 60000))
      ->capture_default_str();
}

void DefineSimulateIs900Flags(CLI::App& app, AgentFlags* f) {
  f->rate_hz = 60.0;
  app.add_option("--link", f->link, "symlink to create to the pty (a stale symlink is replaced)")
      ->type_name("PATH")
      ->required();
  DefineMotionFlag(app, f, "as for simulate (default builtin:walk)");
  app.add_option("--rate", f->rate_hz, "record sets per second")
      ->type_name("HZ")
      ->transform(NumberIn(1.0, 1000.0))
      ->capture_default_str();
  app.add_option("--baud", f->baud, "also pace the bytes like a serial line at N baud (0: unpaced)")
      ->type_name("N")
      ->transform(IntegerIn(0, 4000000));
  app.add_option("--faults", f->faults,
                 "garbage[=P], split[=P], lost (station 5 from 2 s for 3 s), silent\n"
                 "(station 3 from 2 s for 3 s), lost|silent:STATION:START_S:DURATION_S")
      ->type_name("LIST");
  app.add_option("--seed", f->seed, "fault randomness")
      ->type_name("N")
      ->transform(IntegerIn(0, INT64_MAX))
      ->capture_default_str();
  AddSwitch(app, "--once", f->once, "stop at the end of the motion instead of looping");
  DefineTrackerOriginFlag(app, f);
  app.add_option("--duration", f->duration_s, "stop after S seconds (0: never)")
      ->type_name("S")
      ->transform(NumberIn(0.0, 1e9));
  app.add_option("--stats-json", f->stats_json, "write the emulator's counters as JSON at exit")
      ->type_name("FILE");
}

void DefineFileFlag(CLI::App& app, AgentFlags* f, const std::string& help) {
  app.add_option("--file", f->file, help)->type_name("REC")->required();
}

SourceOrError UsageError(absl::Status s) { return {nullptr, std::move(s), true}; }
SourceOrError RuntimeError(absl::Status s) { return {nullptr, std::move(s), false}; }

SourceOrError MakeSimulate(const AgentFlags& flags, const SourceContext&) {
  SimulateOptions options;
  options.rate_hz = flags.rate_hz;
  options.loop = flags.loop;
  absl::StatusOr<SignalOptions> noise = ParseNoiseSpec(flags.noise);
  if (!noise.ok()) return UsageError(noise.status());
  options.signals = *noise;
  absl::StatusOr<Motion> motion = LoadAgentMotion(flags.motion.value_or(""));
  if (!motion.ok()) return RuntimeError(motion.status());
  auto source = SimulateSource::Create(*std::move(motion), options);
  if (!source.ok()) {
    return source.status().code() == absl::StatusCode::kInvalidArgument && !flags.motion
               ? UsageError(source.status())
               : RuntimeError(source.status());
  }
  return {*std::move(source), absl::OkStatus(), false};
}

SourceOrError MakeReplay(const AgentFlags& flags, const SourceContext&) {
  absl::StatusOr<Recording> recording = ReadRecording(flags.file);
  if (!recording.ok()) return RuntimeError(recording.status());
  if (recording->header.kind == RecordingKind::kRawBytes) {
    auto raw = MakeIs900ReplaySource(*std::move(recording), flags.realtime, flags.map.value_or(""));
    if (!raw.ok()) return RuntimeError(raw.status());
    return {*std::move(raw), absl::OkStatus(), false};
  }
  auto source = ReplayFrameSource::Create(*std::move(recording), flags.realtime);
  if (!source.ok()) return RuntimeError(source.status());
  return {*std::move(source), absl::OkStatus(), false};
}

SourceOrError MakeVmc(const AgentFlags& flags, const SourceContext&) {
  // The map names the file and line; the flag is named too, so that the error says where to look.
  absl::StatusOr<VmcTrackerMap> map = VmcTrackerMap::Read(*flags.map);
  if (!map.ok()) {
    return RuntimeError(
        absl::Status(map.status().code(), StrCat("--map: ", map.status().message())));
  }
  VmcSourceOptions options;
  options.listen = flags.listen;
  options.stale_after = std::chrono::milliseconds(flags.stale_ms);
  auto source = VmcSource::Open(*std::move(map), options);
  if (!source.ok()) {
    // A --listen that does not parse or resolve is a usage error; one that cannot bind is not.
    return source.status().code() == absl::StatusCode::kInvalidArgument
               ? UsageError(source.status())
               : RuntimeError(source.status());
  }
  return {*std::move(source), absl::OkStatus(), false};
}

absl::StatusOr<is900::TrackerFrame> TrackerOrigin(const AgentFlags& flags) {
  is900::TrackerFrame frame;
  if (!flags.tracker_origin) return frame;
  std::vector<std::string> parts = absl::StrSplit(*flags.tracker_origin, ',');
  if (parts.size() != 3 || !absl::SimpleAtod(parts[0], &frame.origin_server_m.x()) ||
      !absl::SimpleAtod(parts[1], &frame.origin_server_m.y()) ||
      !absl::SimpleAtod(parts[2], &frame.origin_server_m.z()) ||
      !frame.origin_server_m.allFinite()) {
    return absl::InvalidArgumentError(
        StrCat("--tracker-origin: expected X,Y,Z in metres, got '", *flags.tracker_origin, "'"));
  }
  return frame;
}

// Opens a live tracker source with `open(options)`, wrapped so that it survives losing its link
// (DefineLinkFlags). The flags are checked before the device is touched.
template <typename Options, typename Source>
SourceOrError OpenLive(const AgentFlags& flags, const SourceContext& context,
                       const Options& options,
                       absl::StatusOr<std::unique_ptr<Source>> (*open)(const Options&)) {
  ReopenOptions reopen;
  reopen.max_backoff = std::chrono::milliseconds(flags.link_retry_max_ms);
  reopen.initial_backoff = std::min(reopen.initial_backoff, reopen.max_backoff);
  reopen.idle_limit = std::chrono::milliseconds(flags.link_idle_ms);
  reopen.log = context.log;
  if (flags.wait_for_device && reopen.max_backoff.count() == 0) {
    return UsageError(absl::InvalidArgumentError(
        "--wait-for-device needs --link-retry-max-ms above 0 (the backoff it waits with)"));
  }
  ReopeningSource::Opener opener = MakeOpener(open, options);
  ReopenOptions first_open = reopen;
  if (!flags.wait_for_device) first_open.max_backoff = std::chrono::milliseconds(0);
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

absl::StatusOr<StationMap> MapFromFlags(const AgentFlags& flags) {
  if (!flags.map) return StationMap::Default();
  return StationMap::Read(*flags.map);
}

SourceOrError MakeIs900(const AgentFlags& flags, const SourceContext& context) {
  Is900SourceOptions o;
  if (flags.device.has_value() == flags.tcp.has_value()) {
    return UsageError(absl::InvalidArgumentError("give exactly one of --device and --tcp"));
  }
  o.device = flags.device.value_or("");
  o.tcp = flags.tcp.value_or("");
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  if (!frame.ok()) return UsageError(frame.status());
  o.baud = static_cast<int>(flags.baud);
  o.silence_timeout = absl::Milliseconds(flags.silence_ms);
  o.frame = *frame;
  if (flags.units != "cm" && flags.units != "inches") {
    return UsageError(absl::InvalidArgumentError(
        StrCat("--units: expected cm or inches, got '", flags.units, "'")));
  }
  o.units = flags.units == "cm" ? is900::Units::kCentimetres : is900::Units::kInches;
  if (flags.format != "binary" && flags.format != "ascii") {
    return UsageError(absl::InvalidArgumentError(
        StrCat("--format: expected binary or ascii, got '", flags.format, "'")));
  }
  o.format = flags.format == "binary" ? is900::Format::kBinary : is900::Format::kAscii;
  absl::StatusOr<StationMap> map = MapFromFlags(flags);
  if (!map.ok()) return RuntimeError(map.status());
  o.map = *map;
  return OpenLive(flags, context, o, &Is900Source::Open);
}

SourceOrError MakeHid(const AgentFlags& flags, const SourceContext& context) {
  HidSourceOptions o;
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  if (!frame.ok()) return UsageError(frame.status());
  o.vendor_id = static_cast<uint16_t>(flags.vid);
  o.product_id = static_cast<uint16_t>(flags.pid);
  o.path = flags.path;
  o.format.numbered = !flags.unnumbered;
  o.format.report_id = static_cast<uint8_t>(flags.report_id);
  o.device_time = !flags.arrival_time;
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

int RunSimulateIs900(const AgentFlags& flags, std::ostream& out, std::ostream& err,
                     RunControl& control) {
  const auto fail = [&](int code, const absl::Status& s) {
    err << "posecast-agent simulate-is900: " << s.message() << "\n";
    return code;
  };
  absl::StatusOr<is900::FaultOptions> faults = ParseFaultSpec(flags.faults);
  absl::StatusOr<is900::TrackerFrame> frame = TrackerOrigin(flags);
  for (const absl::Status& s : {faults.status(), frame.status()}) {
    if (!s.ok()) return fail(kExitUsage, s);
  }
  const double rate = flags.rate_hz;
  absl::StatusOr<Motion> motion = LoadAgentMotion(flags.motion.value_or(""));
  if (!motion.ok()) return fail(kExitRuntimeError, motion.status());
  absl::StatusOr<is900::PoseSource> poses =
      is900::MakeMotionPoseSource(*motion, *frame, /*loop=*/!flags.once);
  if (!poses.ok()) return fail(kExitRuntimeError, poses.status());
  is900::SimulatorOptions options;
  options.link_path = flags.link;
  options.emulator.rate_hz = rate;
  options.emulator.baud = static_cast<int>(flags.baud);
  options.emulator.seed = static_cast<uint64_t>(flags.seed);
  options.emulator.faults = *faults;
  if (absl::Status s = options.emulator.Validate(); !s.ok()) return fail(kExitUsage, s);
  options.on_ready = [&](const std::string& path) {
    err << "posecast-agent simulate-is900: serving '" << motion->name << "' at " << rate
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
      if (control.stop || (flags.duration_s > 0 && elapsed >= flags.duration_s)) stop = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  absl::Status status = is900::RunSimulatedIs900(options, *std::move(poses), &stop);
  done = true;
  watcher.join();
  out << "posecast-agent simulate-is900: stopped: " << (stats.is_null() ? "{}" : stats.dump())
      << std::endl;
  if (flags.stats_json) {
    std::ofstream json(*flags.stats_json, std::ios::binary | std::ios::trunc);
    json << (stats.is_null() ? nlohmann::json::object() : stats).dump(2) << "\n";
  }
  if (!status.ok()) return fail(kExitRuntimeError, status);
  return kExitOk;
}

// Makes a recording the agent (or a server's take) could not end readable again.
int RunRepair(const AgentFlags& flags, std::ostream& out, std::ostream& err, RunControl&) {
  const std::string& path = flags.file;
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
int RunInfo(const AgentFlags& flags, std::ostream& out, std::ostream& err, RunControl&) {
  absl::StatusOr<Recording> rec = ReadRecording(flags.file);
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
  out << flags.file << ": version " << rec->version << ", "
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
  static const std::vector<Subcommand>* commands = new std::vector<Subcommand>{
      {"is900",
       "Reads an InterSense IS-900 over a serial port (raw 8N1, --device) or a TCP byte stream\n"
       "(--tcp): runs the setup sequence for the mapped stations (output list 2,11,21,40,1),\n"
       "decodes the records, maps stations to sites and converts the tracker frame (X forward,\n"
       "Y right, Z down) to the server frame (metres, Y up). --record saves the raw bytes with\n"
       "arrival times. A lost link (adapter unplugged, tracker power-cycled) is opened and set\n"
       "up again with backoff.\n",
       true, DefineIs900Flags, MakeIs900, nullptr},
      {"hid",
       "Reads an InterSense-style USB tracker through hidapi (hidraw). The report layout is\n"
       "posecast's own (docs/agent.md: one station per report, 0.1 mm positions, Q14\n"
       "quaternion, tracker frame). A device that goes away is opened again with backoff.\n",
       true, DefineHidFlags, MakeHid, nullptr},
      {"simulate",
       "Drives the six sites from a motion through the sensor model (IS-900-like noise) and\n"
       "publishes them. Without --motion: the embedded procedural walk.\n",
       true, DefineSimulateFlags, MakeSimulate, nullptr},
      {"vmc",
       "Receives VMC tracker input over UDP (/VMC/Ext/Hmd/Pos, /VMC/Ext/Con/Pos,\n"
       "/VMC/Ext/Tra/Pos: serial, position, rotation x y z w, Unity axes) from a SteamVR/VMC\n"
       "tracker app, maps serials to sites (--map), converts Unity's axes to the server frame\n"
       "(sign flips) and publishes the frames. A bundle is one frame; messages sent one by one\n"
       "make a frame when a serial repeats. --record saves the frames. UDP carries no token\n"
       "(docs/bridges.md).\n",
       true, DefineVmcFlags, MakeVmc, nullptr},
      {"replay",
       "Publishes a recording made with --record: decoded frames, or raw IS-900 bytes decoded\n"
       "again chunk by chunk as they arrived. As fast as possible unless --realtime.\n",
       true, DefineReplayFlags, MakeReplay, nullptr},
      {"simulate-is900",
       "Serves a simulated IS-900 on a pseudo-terminal (raw on both ends) with a symlink at\n"
       "PATH, its stations 1-6 driven by a motion through the sensor model. Point\n"
       "`posecast-agent is900 --device PATH` at it. Runs until SIGINT/SIGTERM or --duration.\n",
       false, DefineSimulateIs900Flags, nullptr, RunSimulateIs900},
      {"repair",
       "Makes a recording whose writer was killed readable: keeps every complete record up to\n"
       "the first one that does not read (a torn or damaged record and what follows are cut)\n"
       "and writes the end record. Works on --record files and on a take's sensors.pcrec. A\n"
       "complete recording is left as it is.\n",
       false,
       [](CLI::App& app, AgentFlags* f) {
         DefineFileFlag(app, f, "the recording (rewritten in place)");
       },
       nullptr, RunRepair},
      {"info",
       "Prints what a recording holds: its kind, start, metadata, frames (or chunks),\n"
       "duration and rate, and how often each site was valid.\n",
       false, [](CLI::App& app, AgentFlags* f) { DefineFileFlag(app, f, "the recording"); },
       nullptr, RunInfo},
  };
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

absl::StatusOr<UplinkOptions> UplinkFromFlags(const AgentFlags& flags, bool* usage) {
  UplinkOptions o;
  o.server = flags.server;
  o.actor = flags.actor;
  o.buffer_frames = static_cast<size_t>(flags.buffer_frames);
  o.backoff.max_delay = std::chrono::milliseconds(flags.reconnect_max_ms);
  if (flags.token_file) {
    absl::StatusOr<std::string> token = client::ReadTokenFile(*flags.token_file);
    if (!token.ok()) return token.status();
    o.token = *token;
    o.token_file = *flags.token_file;  // read again per stream: a rotated token
  }
  o.tls.enabled = flags.tls || flags.tls_ca || flags.tls_cert;
  for (auto [path, out] : {std::pair{&flags.tls_ca, &o.tls.root_ca_pem},
                           std::pair{&flags.tls_cert, &o.tls.client_cert_pem},
                           std::pair{&flags.tls_key, &o.tls.client_key_pem}}) {
    if (!*path) continue;
    absl::StatusOr<std::string> pem = ReadFileBytes(**path);
    if (!pem.ok()) return pem.status();
    *out = *pem;
  }
  o.tls.server_name_override = flags.tls_server_name;
  if (flags.tls_cert.has_value() != flags.tls_key.has_value()) {
    *usage = true;
    return absl::InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  if (absl::Status s = o.Validate(); !s.ok()) {
    *usage = true;
    return s;
  }
  return o;
}

int RunWithUplink(const Subcommand& command, const AgentFlags& flags, std::ostream& out,
                  std::ostream& err, RunControl& control) {
  const auto fail = [&](int code, const absl::Status& s) {
    err << "posecast-agent " << command.name << ": " << s.message() << "\n";
    if (code == kExitUsage) err << "(see posecast-agent " << command.name << " --help)\n";
    return code;
  };
  RunOptions run;
  run.duration_s = flags.duration_s;
  run.max_frames = static_cast<uint64_t>(flags.frames);
  run.stats_interval_s = flags.stats_interval_s;
  run.zero_at_start = flags.zero;
  // A replay as fast as possible is not live data: pace it to the link instead of dropping.
  run.wait_for_room = command.name == "replay" && !flags.realtime;
  if (flags.zero_site) {
    std::optional<SensorSite> site = ParseSensorSite(*flags.zero_site);
    if (!site) {
      return fail(kExitUsage, absl::InvalidArgumentError(
                                  StrCat("--zero-site: unknown site '", *flags.zero_site, "'")));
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
  if (flags.record) {
    RecordingHeader header;
    header.kind = source.supports_raw_tap() ? RecordingKind::kRawBytes : RecordingKind::kFrames;
    header.start_unix_ns = UnixNowNs();
    header.metadata = source.RecordingMetadata();
    header.metadata["source"] =
        header.metadata.count("source") ? header.metadata["source"] : command.name;
    header.metadata["actor"] = uplink_options->actor;
    auto writer = RecordingWriter::Create(*flags.record, header);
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
  if (flags.stats_json) {
    std::ofstream json(*flags.stats_json, std::ios::binary | std::ios::trunc);
    json << StatsJson(report);
    if (!json) {
      err << "posecast-agent: cannot write " << *flags.stats_json << "\n";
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
  // The subcommand's command line, defined once: its parser, defaults and --help.
  AgentFlags flags;
  CLI::App app(command->description, "posecast-agent " + command->name);
  app.get_formatter()->label("Usage", "usage");
  app.get_formatter()->column_width(30);
  command->define(app, &flags);
  if (command->uplink) DefineUplinkFlags(app, &flags);
  std::string error;
  try {
    app.parse(std::vector<std::string>(args.rbegin(), args.rend() - 1));  // CLI11 pops the back
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    // --help wins over a bad value too (CLI11 checks the values before it looks at --help).
    if (app.get_help_ptr()->count() > 0) {
      out << app.help();
      return kExitOk;
    }
    error = e.what();
  }
  // An argument nobody takes is named first: it is likely why anything else went wrong.
  if (const std::vector<std::string> rest = app.remaining(); !rest.empty()) {
    error = rest.front().starts_with("--") && rest.front().size() > 2
                ? StrCat("unknown flag ", rest.front().substr(0, rest.front().find('=')))
                : StrCat("unexpected argument '", rest.front(), "'");
  }
  if (!error.empty()) {
    err << "posecast-agent " << command->name << ": " << error << "\n(see posecast-agent "
        << command->name << " --help)\n";
    return kExitUsage;
  }
  if (!command->uplink) return command->run(flags, out, err, control);
  return RunWithUplink(*command, flags, out, err, control);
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
