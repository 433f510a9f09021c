// A small command-line parser for the posecast-db subcommands: `--name value`, `--name=value`,
// boolean `--name`, `--help`, positional arguments, and `--` to end the flags. Failures are
// usage errors whose message names the offending flag or argument.
#ifndef POSECAST_DATABASE_TOOLS_FLAGS_H_
#define POSECAST_DATABASE_TOOLS_FLAGS_H_

#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"

namespace posecast::dbtools {

struct FlagSpec {
  std::string name;  // without the leading "--"
  bool takes_value = true;
};

struct CommandSpec {
  std::string name;   // e.g. "import"
  std::string usage;  // the full --help text
  std::vector<FlagSpec> flags;
  int min_positional = 0;
  int max_positional = 0;       // -1: unlimited
  std::string positional_name;  // for "missing argument DB"
};

struct ParsedFlags {
  bool help = false;
  std::map<std::string, std::string, std::less<>> values;  // value flags (last one wins)
  std::map<std::string, bool, std::less<>> switches;       // boolean flags given
  std::vector<std::string> positional;

  bool Has(std::string_view name) const {
    return values.count(name) > 0 || switches.count(name) > 0;
  }
  std::optional<std::string> Value(std::string_view name) const {
    auto it = values.find(name);
    if (it == values.end()) return std::nullopt;
    return it->second;
  }
};

// Parses `args`. On a usage error returns nullopt with the message in *error.
std::optional<ParsedFlags> ParseFlags(const CommandSpec& spec, const std::vector<std::string>& args,
                                      std::string* error);

// Prints "posecast-db <command>: <message>" and the --help hint to `err`; returns kExitUsage.
int UsageError(const CommandSpec& spec, std::string_view message, std::ostream& err);
// Prints "posecast-db <command>: <message>" to `err`; returns kExitFailure.
int Failure(const CommandSpec& spec, std::string_view message, std::ostream& err);
int Failure(const CommandSpec& spec, const absl::Status& status, std::ostream& err);

// Parses the whole of `text` as a number; nullopt otherwise.
std::optional<double> ParseNumber(std::string_view text);
std::optional<long long> ParseInteger(std::string_view text);

// Parse + --help handling + required-flag checks shared by every command. Returns the parsed
// flags, or nullopt with *exit_code set (0 after printing --help, 2 after a usage error).
std::optional<ParsedFlags> ParseCommandLine(const CommandSpec& spec,
                                            const std::vector<std::string>& args,
                                            const std::vector<std::string>& required_flags,
                                            std::ostream& out, std::ostream& err, int* exit_code);

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_FLAGS_H_
