// posecast-db generate: the procedural default database.
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "absl/strings/str_format.h"
#include "flags.h"
#include "posecast/core/file_io.h"
#include "posecast/core/procedural.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {
namespace {

const CommandSpec& GenerateSpec() {
  static const CommandSpec* const kSpec = new CommandSpec{
      "generate",
      "Usage: posecast-db generate --out DB [--fps 40] [--seconds S] [--variations N] [--seed N]\n"
      "\n"
      "Writes the procedural default database: synthetic (subject \"synthetic\"), deterministic\n"
      "cyclic walk, run, boxing, golf and basketball motions on a CMU-topology skeleton\n"
      "(62 DOFs), each behaviour in N variations of speed, amplitude and heading. It is not\n"
      "motion capture; it lets the service run without downloaded data.\n"
      "\n"
      "Options:\n"
      "  --out DB          database file to write (required)\n"
      "  --fps N           frame rate (default 40)\n"
      "  --seconds S       length of each sequence in seconds (default 12)\n"
      "  --variations N    variations per behaviour (default 4)\n"
      "  --seed N          random seed (default 1); the same options give identical files\n"
      "  --json            print the summary as JSON\n"
      "  --help            show this help\n"
      "\n"
      "Example:\n"
      "  posecast-db generate --out default.pcdb --variations 6\n",
      {{"out"}, {"fps"}, {"seconds"}, {"variations"}, {"seed"}, {"json", false}},
      0,
      0,
      ""};
  return *kSpec;
}

}  // namespace

int RunGenerate(const Args& args, std::ostream& out, std::ostream& err) {
  const CommandSpec& spec = GenerateSpec();
  int exit_code = kExitOk;
  std::optional<ParsedFlags> flags = ParseCommandLine(spec, args, {"out"}, out, err, &exit_code);
  if (!flags) return exit_code;
  ProceduralOptions options;
  if (auto v = flags->Value("fps")) {
    std::optional<double> n = ParseNumber(*v);
    if (!n || *n <= 0 || *n > 10000) {
      return UsageError(spec, "--fps expects a positive number up to 10000, got '" + *v + "'", err);
    }
    options.fps = *n;
  }
  if (auto v = flags->Value("seconds")) {
    std::optional<double> n = ParseNumber(*v);
    if (!n || *n <= 0 || *n > 36000) {
      return UsageError(spec, "--seconds expects a positive number up to 36000, got '" + *v + "'",
                        err);
    }
    options.seconds_per_sequence = *n;
  }
  if (auto v = flags->Value("variations")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 1 || *n > 1000) {
      return UsageError(spec, "--variations expects an integer from 1 to 1000, got '" + *v + "'",
                        err);
    }
    options.variations_per_behaviour = static_cast<int>(*n);
  }
  if (auto v = flags->Value("seed")) {
    std::optional<long long> n = ParseInteger(*v);
    if (!n || *n < 0) {
      return UsageError(spec, "--seed expects a non-negative integer, got '" + *v + "'", err);
    }
    options.seed = static_cast<uint64_t>(*n);
  }
  const std::string out_path = *flags->Value("out");
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  if (!builder.ok()) return Failure(spec, builder.status(), err);
  absl::StatusOr<std::string> bytes = builder->Serialize();
  if (!bytes.ok()) return Failure(spec, bytes.status(), err);
  if (absl::Status s = WriteFileBytes(out_path, *bytes); !s.ok()) {
    return Failure(spec, s, err);
  }
  if (flags->Has("json")) {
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
