// posecast-db generate: the procedural default database.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "absl/strings/str_format.h"
#include "command_line.h"
#include "posecast/core/file_io.h"
#include "posecast/core/procedural.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
int RunGenerate(const Args& args, std::ostream& out, std::ostream& err) {
  CommandLine line(
      "generate",
      "Writes the procedural default database: synthetic (subject \"synthetic\"), deterministic\n"
      "cyclic walk, run, boxing, golf and basketball motions on a CMU-topology skeleton\n"
      "(62 DOFs), each behaviour in N variations of speed, amplitude and heading. It is not\n"
      "motion capture; it lets the service run without downloaded data. The same options give\n"
      "identical files.\n",
      "Example:\n  posecast-db generate --out default.pcdb --variations 6\n");
  CLI::App& app = line.app();
  std::string out_path;
  ProceduralOptions options;
  bool json = false;
  app.add_option("--out", out_path, "database file to write")->type_name("DB")->required();
  app.add_option("--fps", options.fps, "frame rate")
      ->type_name("N")
      ->transform(PositiveNumber(10000))
      ->capture_default_str();
  app.add_option("--seconds", options.seconds_per_sequence, "length of each sequence in seconds")
      ->type_name("S")
      ->transform(PositiveNumber(36000))
      ->capture_default_str();
  app.add_option("--variations", options.variations_per_behaviour, "variations per behaviour")
      ->type_name("N")
      ->transform(IntegerFrom(1, 1000))
      ->capture_default_str();
  app.add_option("--seed", options.seed, "random seed")
      ->type_name("N")
      ->transform(NonNegativeInteger())
      ->capture_default_str();
  app.add_flag("--json", json, "print the summary as JSON")->disable_flag_override();
  if (std::optional<int> done = line.Parse(args, out, err)) return *done;
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  if (!builder.ok()) return line.Failure(builder.status(), err);
  absl::StatusOr<std::string> bytes = builder->Serialize();
  if (!bytes.ok()) return line.Failure(bytes.status(), err);
  if (absl::Status s = WriteFileBytes(out_path, *bytes); !s.ok()) {
    return line.Failure(s, err);
  }
  if (json) {
    nlohmann::ordered_json j;
    j["out"] = out_path;
    j["sequences"] = builder->num_sequences();
    j["frames"] = builder->num_frames();
    j["fps"] = options.fps;
    j["seed"] = options.seed;
    out << j.dump(2) << "\n";
  } else {
    out << absl::StrFormat(
        "wrote %s: %d synthetic sequences (walk, run, boxing, golf, basketball), %d frames at "
        "%g fps, seed %d\n",
        out_path, builder->num_sequences(), builder->num_frames(), options.fps, options.seed);
  }
  return kExitOk;
}

}  // namespace posecast::dbtools
