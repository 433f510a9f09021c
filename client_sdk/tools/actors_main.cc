// posecast-actors: lists, creates and deletes a server's actors (docs/service.md, "Actors").
// Deleting a calibrated actor needs --export FILE (its calibration is written there first) or
// --discard-calibration, so that no calibration is lost by accident.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "posecast/client/client.h"
#include "posecast/core/file_io.h"
#include "tool_flags.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT

int Fail(const std::string& message, int code = kToolExitFailed) {
  return ToolFail("posecast-actors", message, code);
}

// The flags of 'list' and 'delete'.
struct ActorFlags {
  std::optional<std::string> json;
  std::optional<std::string> export_path;
  bool discard_calibration = false;
};

std::string Age(int64_t then_ns, int64_t now_ns) {
  if (then_ns == 0) return "never";
  return absl::StrFormat("%.1f s ago", std::max<int64_t>(0, now_ns - then_ns) * 1e-9);
}

int List(Client& client, const ActorFlags& flags) {
  absl::StatusOr<std::vector<ActorInfo>> actors = client.ListActors();
  if (!actors.ok()) return Fail(actors.status().ToString());
  const int64_t now_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
  std::printf("%-20s %10s %11s %12s %9s %14s %10s  %s\n", "actor", "publishers", "subscribers",
              "synthesised", "dropped", "last frame", "calibrated", "recording");
  nlohmann::ordered_json json = nlohmann::ordered_json::array();
  for (const ActorInfo& a : *actors) {
    std::printf("%-20s %10d %11d %12llu %9llu %14s %10s  %s\n", a.name.c_str(), a.publishers,
                a.subscribers, static_cast<unsigned long long>(a.frames_synthesized),
                static_cast<unsigned long long>(a.frames_dropped),
                Age(a.last_frame_ns, now_ns).c_str(), a.calibrated ? "yes" : "no",
                a.recording_take.empty() ? "-" : a.recording_take.c_str());
    json.push_back({{"name", a.name},
                    {"publishers", a.publishers},
                    {"subscribers", a.subscribers},
                    {"frames_received", a.frames_received},
                    {"frames_rejected", a.frames_rejected},
                    {"frames_dropped", a.frames_dropped},
                    {"frames_synthesized", a.frames_synthesized},
                    {"last_sequence", a.last_sequence},
                    {"last_frame_ns", a.last_frame_ns},
                    {"created_ns", a.created_ns},
                    {"calibrated", a.calibrated},
                    {"recording_take", a.recording_take}});
  }
  std::printf("%zu actor(s)\n", actors->size());
  if (flags.json) {
    if (absl::Status s = WriteFileBytes(*flags.json, json.dump(2) + "\n"); !s.ok()) {
      return Fail(std::string(s.message()));
    }
  }
  return 0;
}

int Delete(Client& client, const std::string& actor, const ActorFlags& flags) {
  const std::string export_path = flags.export_path.value_or("");
  absl::StatusOr<ActorInfo> info = client.GetActor(actor);
  if (!info.ok()) return Fail(info.status().ToString());
  bool exported = false;
  if (info->calibrated) {
    if (export_path.empty() && !flags.discard_calibration) {
      return Fail("actor '" + actor +
                  "' is calibrated; pass --export FILE to keep its calibration or "
                  "--discard-calibration to delete it too (nothing was deleted)");
    }
    if (!export_path.empty()) {
      // Kept before anything is deleted, so that a file that cannot be written loses nothing.
      absl::StatusOr<ExportedCalibration> calibration = client.ExportCalibration(actor);
      if (!calibration.ok()) return Fail(calibration.status().ToString());
      if (absl::Status s = WriteFileBytes(export_path, calibration->calibration_json); !s.ok()) {
        return Fail(std::string(s.message()) + " (nothing was deleted)");
      }
      exported = true;
    }
  }
  absl::StatusOr<DeletedActor> deleted = client.DeleteActor(actor);
  if (!deleted.ok()) return Fail(deleted.status().ToString());
  if (!export_path.empty() && !deleted->calibration_json.empty()) {
    // The calibration the server held when it deleted the actor (one applied since the export
    // replaces the file).
    if (absl::Status s = WriteFileBytes(export_path, deleted->calibration_json); !s.ok()) {
      return Fail("actor '" + actor + "' was deleted but its calibration could not be written: " +
                  std::string(s.message()));
    }
    exported = true;
  }
  std::printf("actor '%s' deleted: %d subscription(s) ended, %d calibration session(s) cancelled",
              actor.c_str(), deleted->subscribers_ended, deleted->calibration_sessions_cancelled);
  if (exported) {
    std::printf("; its calibration is in %s\n", export_path.c_str());
  } else {
    std::printf(deleted->was_calibrated ? "; its calibration was discarded\n" : "\n");
  }
  return 0;
}

int Run(const std::vector<std::string>& args) {
  ToolCommandLine line(
      "posecast-actors",
      "Lists, creates and deletes a server's actors:\n"
      "  posecast-actors --server HOST:PORT ... list [--json FILE]\n"
      "  posecast-actors ... create NAME\n"
      "  posecast-actors ... delete NAME [--export FILE | "
      "--discard-calibration]\n"
      "list prints every actor (publishers, subscribers, frames, age of its last frame, whether\n"
      "it is calibrated). create and delete need the admin token. delete ends the actor's\n"
      "subscriptions and frees its name; it refuses while the actor's agent still publishes. A\n"
      "calibrated actor's calibration is written to FILE first (--export; import it again with\n"
      "posecast-calibrate --import) or deleted with it (--discard-calibration); without either,\n"
      "a calibrated actor is not deleted.\n"
      "Exit: 0 done, 1 failed (the message says why), 2 usage.\n");
  CLI::App& app = line.app();
  ConnectionFlags connection;
  std::vector<std::string> words;  // the command and its operand
  ActorFlags flags;
  AddConnectionFlags(app, &connection);
  app.add_option("COMMAND", words, "list | create NAME | delete NAME")->type_name("");
  app.add_option("--json", flags.json, "list: also write the actors as JSON")->type_name("FILE");
  app.add_option("--export", flags.export_path, "delete: write its calibration to FILE first")
      ->type_name("FILE");
  app.add_flag("--discard-calibration", flags.discard_calibration,
               "delete: delete its calibration too")
      ->disable_flag_override();
  if (std::optional<int> done = line.Parse(args)) return *done;
  const std::string command = words.empty() ? "" : words[0];
  const size_t want_words = command == "list" ? 1 : 2;
  if ((command != "list" && command != "create" && command != "delete") ||
      words.size() != want_words) {
    return line.UsageError("expected 'list', 'create NAME' or 'delete NAME'");
  }
  if (command != "list" && flags.json) return line.UsageError("--json is for 'list'");
  if (command != "delete" && (flags.export_path || flags.discard_calibration)) {
    return line.UsageError("--export and --discard-calibration are for 'delete'");
  }
  if (flags.export_path && flags.discard_calibration) {
    return line.UsageError("give --export or --discard-calibration, not both");
  }

  absl::StatusOr<ClientOptions> options = ConnectionFromFlags(connection);
  if (!options.ok()) return Fail(std::string(options.status().message()));
  auto client = Client::Connect(*options);
  if (!client.ok()) return Fail(client.status().ToString());
  if (command == "list") return List(**client, flags);
  if (command == "create") {
    absl::StatusOr<ActorInfo> created = (*client)->CreateActor(words[1]);
    if (!created.ok()) return Fail(created.status().ToString());
    std::printf("actor '%s' created\n", created->name.c_str());
    return 0;
  }
  return Delete(**client, words[1], flags);
}

}  // namespace

int main(int argc, char** argv) { return Run(std::vector<std::string>(argv + 1, argv + argc)); }
