// posecast-takes: starts, stops, lists and downloads the takes a server records (posecast-server
// --takes-dir, docs/service.md "Takes").
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/time/time.h"
#include "posecast/client/client.h"
#include "posecast/core/file_io.h"
#include "tool_flags.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT

int Fail(const std::string& message, int code = kToolExitFailed) {
  return ToolFail("posecast-takes", message, code);
}

// The flags of 'start', 'list' and 'download'.
struct TakeFlags {
  std::string name;  // empty: the server names the take
  std::optional<std::string> json;
  std::string out = ".";
  std::optional<std::string> file;
  bool no_resume = false;
};

std::string When(int64_t unix_ns) {
  if (unix_ns == 0) return "-";
  return absl::FormatTime("%Y-%m-%d %H:%M:%S", absl::FromUnixNanos(unix_ns), absl::UTCTimeZone());
}

std::string State(const TakeInfo& t) { return std::string(TakeStateName(t.state)); }

// The BVH's length: its frames (poses and interpolated ones) a frame time apart.
double Seconds(const TakeInfo& t) {
  const uint64_t frames = t.frames + t.filled_frames;
  return frames > 1 ? static_cast<double>(frames - 1) * t.frame_time_s : 0.0;
}

// ", 3 missing filled" / ", 1 gap over 10 s" when the BVH's timeline needed either.
std::string Gaps(const TakeInfo& t) {
  std::string out;
  if (t.filled_frames > 0) out += absl::StrFormat(", %llu missing filled", t.filled_frames);
  if (t.timeline_breaks > 0) {
    out += absl::StrFormat(", %llu gap%s over 10 s", t.timeline_breaks,
                           t.timeline_breaks == 1 ? "" : "s");
  }
  return out;
}

void Print(const TakeInfo& t) {
  std::printf(
      "take '%s' of actor '%s': %s, %llu poses (%.1f s at %.1f Hz%s), %llu dropped, %llu sensor "
      "frames (%llu dropped)%s%s\n",
      t.take.c_str(), t.actor.c_str(), State(t).c_str(), static_cast<unsigned long long>(t.frames),
      Seconds(t), t.frame_time_s > 0 ? 1.0 / t.frame_time_s : 0.0, Gaps(t).c_str(),
      static_cast<unsigned long long>(t.dropped), static_cast<unsigned long long>(t.sensor_frames),
      static_cast<unsigned long long>(t.sensor_frames_dropped),
      t.end_reason.empty() ? "" : ", ended: ", t.end_reason.c_str());
}

int List(Client& client, const std::string& actor, const TakeFlags& flags) {
  absl::StatusOr<std::vector<TakeInfo>> takes = client.ListTakes(actor);
  if (!takes.ok()) return Fail(takes.status().ToString());
  std::printf("%-40s %-16s %-12s %-19s %8s %8s %8s %8s\n", "take", "actor", "state",
              "started (UTC)", "poses", "seconds", "dropped", "sensors");
  nlohmann::ordered_json json = nlohmann::ordered_json::array();
  for (const TakeInfo& t : *takes) {
    std::printf("%-40s %-16s %-12s %-19s %8llu %8.1f %8llu %8llu\n", t.take.c_str(),
                t.actor.c_str(), State(t).c_str(), When(t.started_unix_ns).c_str(),
                static_cast<unsigned long long>(t.frames), Seconds(t),
                static_cast<unsigned long long>(t.dropped),
                static_cast<unsigned long long>(t.sensor_frames));
    nlohmann::ordered_json files = nlohmann::ordered_json::object();
    for (const TakeFile& f : t.files) files[f.name] = f.bytes;
    json.push_back({{"take", t.take},
                    {"actor", t.actor},
                    {"state", State(t)},
                    {"started_unix_ns", t.started_unix_ns},
                    {"stopped_unix_ns", t.stopped_unix_ns},
                    {"frames", t.frames},
                    {"dropped", t.dropped},
                    {"frame_time_s", t.frame_time_s},
                    {"end_reason", t.end_reason},
                    {"calibrated", t.calibrated},
                    {"sensor_frames", t.sensor_frames},
                    {"sensor_frames_dropped", t.sensor_frames_dropped},
                    {"filled_frames", t.filled_frames},
                    {"timeline_breaks", t.timeline_breaks},
                    {"files", files}});
  }
  std::printf("%zu take(s)\n", takes->size());
  if (flags.json) {
    if (absl::Status s = WriteFileBytes(*flags.json, json.dump(2) + "\n"); !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  return 0;
}

int Download(Client& client, const std::string& take, const TakeFlags& flags) {
  std::vector<std::string> files;
  if (flags.file) {
    files.push_back(*flags.file);
  } else {
    absl::StatusOr<std::vector<TakeInfo>> takes = client.ListTakes();
    if (!takes.ok()) return Fail(takes.status().ToString());
    for (const TakeInfo& t : *takes) {
      if (t.take != take) continue;
      for (const TakeFile& f : t.files) files.push_back(f.name);
    }
    if (files.empty()) return Fail("no take named '" + take + "'");
  }
  const std::filesystem::path folder = std::filesystem::path(flags.out) / take;
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return Fail("cannot create " + folder.string() + ": " + ec.message());
  for (const std::string& file : files) {
    const std::string path = (folder / file).string();
    TakeDownloadOptions options;
    options.resume = !flags.no_resume;
    absl::StatusOr<TakeDownload> done = client.DownloadTake(take, file, path, options);
    if (!done.ok()) return Fail(done.status().ToString());
    std::string how;
    if (done->resumed_at > 0) {
      how += ", resumed at byte " + std::to_string(done->resumed_at);
    }
    if (done->attempts > 1) how += ", " + std::to_string(done->attempts) + " streams";
    std::printf("%s (%llu bytes%s)\n", path.c_str(), static_cast<unsigned long long>(done->bytes),
                how.c_str());
  }
  return 0;
}

int Run(const std::vector<std::string>& args) {
  ToolCommandLine line(
      "posecast-takes",
      "Starts, stops, lists, downloads and deletes the takes a server records:\n"
      "  posecast-takes --server HOST:PORT ... start ACTOR [--name TAKE]\n"
      "  posecast-takes ... stop TAKE\n"
      "  posecast-takes ... list [ACTOR] [--json FILE]\n"
      "  posecast-takes ... download TAKE [--out DIR] [--file NAME] "
      "[--no-resume]\n"
      "  posecast-takes ... delete TAKE\n"
      "start records every pose the actor's synthesis makes, on the server, until stop (which\n"
      "waits until all of them are written and prints the take). list prints the takes, newest\n"
      "first. download writes an ended take's files (motion.bvh, frames.csv, sensors.pcrec,\n"
      "take.json, calibration.json) to DIR/TAKE/, or only --file NAME; a dropped connection\n"
      "continues where it stopped, and a FILE.part an interrupted download left is resumed\n"
      "(--no-resume: start again). delete removes an ended take from the server. start, stop\n"
      "and delete need the admin or the actor's publish token; list and download a viewer's.\n"
      "Exit: 0 done, 1 failed (the message says why), 2 usage.\n");
  CLI::App& app = line.app();
  ConnectionFlags connection;
  std::vector<std::string> words;  // the command and its operands
  TakeFlags flags;
  AddConnectionFlags(app, &connection);
  app.add_option("COMMAND", words,
                 "start ACTOR | stop TAKE | list [ACTOR] | download TAKE | delete TAKE")
      ->type_name("");
  app.add_option("--name", flags.name, "start: the take's name (default: ACTOR_YYYYMMDDTHHMMSSZ)")
      ->type_name("TAKE");
  app.add_option("--json", flags.json, "list: also write the takes as JSON")->type_name("FILE");
  app.add_option("--out", flags.out, "download: into DIR/TAKE/")
      ->type_name("DIR")
      ->capture_default_str();
  app.add_option("--file", flags.file, "download: only this file of the take")->type_name("NAME");
  app.add_flag("--no-resume", flags.no_resume, "download: start a FILE.part left over again")
      ->disable_flag_override();
  if (std::optional<int> done = line.Parse(args)) return *done;
  const std::string command = words.empty() ? "" : words[0];
  const bool known = command == "start" || command == "stop" || command == "list" ||
                     command == "download" || command == "delete";
  const bool operands_ok =
      command == "list" ? words.size() <= 2 : words.size() == 2;  // list takes an optional ACTOR
  if (!known || !operands_ok) {
    return line.UsageError(
        "expected 'start ACTOR', 'stop TAKE', 'list [ACTOR]', 'download TAKE' or "
        "'delete TAKE'");
  }
  const std::vector<std::pair<std::string, std::string>> only = {{"--name", "start"},
                                                                 {"--json", "list"},
                                                                 {"--out", "download"},
                                                                 {"--file", "download"},
                                                                 {"--no-resume", "download"}};
  for (const auto& [flag, for_command] : only) {
    if (line.Has(flag) && command != for_command) {
      return line.UsageError(flag + " is for '" + for_command + "'");
    }
  }

  absl::StatusOr<ClientOptions> options = ConnectionFromFlags(connection);
  if (!options.ok()) return Fail(std::string(options.status().message()));
  auto client = Client::Connect(*options);
  if (!client.ok()) return Fail(client.status().ToString());
  if (command == "list") return List(**client, words.size() == 2 ? words[1] : "", flags);
  if (command == "download") return Download(**client, words[1], flags);
  absl::StatusOr<TakeInfo> take = command == "start"  ? (*client)->StartTake(words[1], flags.name)
                                  : command == "stop" ? (*client)->StopTake(words[1])
                                                      : (*client)->DeleteTake(words[1]);
  if (!take.ok()) return Fail(take.status().ToString());
  if (command == "delete") std::printf("deleted: ");
  Print(*take);
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Run(std::vector<std::string>(argv + 1, argv + argc)); }
