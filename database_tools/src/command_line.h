// The posecast-db subcommands' command lines, on CLI11. Each command defines its flags and
// positional arguments once on a CommandLine — that one definition is the parser, the defaults
// and the --help text — and checks values with the validators below, whose failures name the
// flag and what it expects ("--fps: expects a positive number, got '-4'"). Flags take
// `--name value` or `--name=value`, `--` ends them, and a flag given twice keeps its last value.
// Usage errors exit kExitUsage, --help kExitOk (commands.h).
#ifndef POSECAST_DATABASE_TOOLS_COMMAND_LINE_H_
#define POSECAST_DATABASE_TOOLS_COMMAND_LINE_H_

#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {

class CommandLine {
 public:
  // `description` opens the --help text, `example` (e.g. "Example:\n  posecast-db info x.pcdb\n")
  // closes it.
  CommandLine(std::string command, std::string description, std::string example = "");

  // Where the command defines its flags and positional arguments.
  CLI::App& app() { return app_; }

  // Parses `args` (without the program and command names). nullopt: run the command. Otherwise
  // the command is done, with that exit code: --help printed the help on `out` (kExitOk), or a
  // usage error was printed on `err` (kExitUsage) — an argument nobody takes is named first
  // ("unknown flag '--x'", "unexpected argument 'y'").
  std::optional<int> Parse(const Args& args, std::ostream& out, std::ostream& err);

  // Whether `flag` (e.g. "--json") was given.
  bool Has(const std::string& flag) const { return app_.count(flag) > 0; }

  // Prints "posecast-db COMMAND: message" and the --help hint on `err`; returns kExitUsage.
  int UsageError(std::string_view message, std::ostream& err) const;
  // Prints "posecast-db COMMAND: message" on `err`; returns kExitFailure.
  int Failure(std::string_view message, std::ostream& err) const;
  int Failure(const absl::Status& status, std::ostream& err) const;

 private:
  std::string command_;
  CLI::App app_;
};

// A number flag (finite): `ok` says which values it takes; any other is reported as
// "--flag: expects <expectation>, got 'TEXT'". Apply with ->transform(): the value is rewritten
// exactly as read, so that the flag gets the double strtod reads.
CLI::Validator Number(std::string expectation, std::function<bool(double)> ok);
// "a positive number" / "a positive number up to MAX".
CLI::Validator PositiveNumber(std::optional<double> max = std::nullopt);
// "a number in [MIN, MAX]".
CLI::Validator NumberIn(double min, double max);
// An integer flag (decimal), likewise.
CLI::Validator Integer(std::string expectation, std::function<bool(long long)> ok);
// "an integer from MIN to MAX".
CLI::Validator IntegerFrom(long long min, long long max);
// "a non-negative integer".
CLI::Validator NonNegativeInteger();

}  // namespace posecast::dbtools

#endif  // POSECAST_DATABASE_TOOLS_COMMAND_LINE_H_
