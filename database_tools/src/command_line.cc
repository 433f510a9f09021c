#include "command_line.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "posecast/core/str_cat.h"

namespace posecast::dbtools {

CommandLine::CommandLine(std::string command, std::string description, std::string example)
    : command_(std::move(command)), app_(std::move(description), "posecast-db " + command_) {
  app_.footer(std::move(example));
  app_.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

std::optional<int> CommandLine::Parse(const Args& args, std::ostream& out, std::ostream& err) {
  std::string error;
  try {
    app_.parse(Args(args.rbegin(), args.rend()));  // CLI11 takes the arguments from the back
  } catch (const CLI::CallForHelp&) {
    out << app_.help();
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    // --help wins over a bad value too (CLI11 checks the values before it looks at --help).
    if (app_.get_help_ptr()->count() > 0) {
      out << app_.help();
      return kExitOk;
    }
    error = e.what();
  }
  // An argument nobody takes is named first: it is likely why anything else went wrong. ("--",
  // which ends the flags, is among them.)
  for (const std::string& arg : app_.remaining()) {
    if (arg == "--") continue;
    error = arg.size() > 1 && arg[0] == '-'
                ? StrCat("unknown flag '", arg.substr(0, arg.find('=')), "'")
                : StrCat("unexpected argument '", arg, "'");
    break;
  }
  if (error.empty()) return std::nullopt;
  return UsageError(error, err);
}

int CommandLine::UsageError(std::string_view message, std::ostream& err) const {
  err << "posecast-db " << command_ << ": " << message << "\n"
      << "Run 'posecast-db " << command_ << " --help' for usage.\n";
  return kExitUsage;
}

int CommandLine::Failure(std::string_view message, std::ostream& err) const {
  err << "posecast-db " << command_ << ": " << message << "\n";
  return kExitFailure;
}

int CommandLine::Failure(const absl::Status& status, std::ostream& err) const {
  return Failure(std::string_view(status.message().data(), status.message().size()), err);
}

CLI::Validator Number(std::string expectation, std::function<bool(double)> ok) {
  return CLI::Validator(
      [expectation, ok](std::string& text) -> std::string {
        char* end = nullptr;
        errno = 0;
        const double value = std::strtod(text.c_str(), &end);
        if (text.empty() || errno != 0 || end != text.c_str() + text.size() ||
            !std::isfinite(value) || !ok(value)) {
          return StrCat("expects ", expectation, ", got '", text, "'");
        }
        text = absl::StrFormat("%a", value);  // exact: CLI11 converts with strtold
        return "";
      },
      "");
}

CLI::Validator PositiveNumber(std::optional<double> max) {
  if (!max) return Number("a positive number", [](double v) { return v > 0; });
  return Number(absl::StrFormat("a positive number up to %g", *max),
                [max = *max](double v) { return v > 0 && v <= max; });
}

CLI::Validator NumberIn(double min, double max) {
  return Number(absl::StrFormat("a number in [%g, %g]", min, max),
                [min, max](double v) { return v >= min && v <= max; });
}

CLI::Validator Integer(std::string expectation, std::function<bool(long long)> ok) {
  return CLI::Validator(
      [expectation, ok](std::string& text) -> std::string {
        char* end = nullptr;
        errno = 0;
        const long long value = std::strtoll(text.c_str(), &end, 10);
        if (text.empty() || errno != 0 || end != text.c_str() + text.size() || !ok(value)) {
          return StrCat("expects ", expectation, ", got '", text, "'");
        }
        text = StrCat(value);  // decimal: CLI11 would read "010" as octal
        return "";
      },
      "");
}

CLI::Validator IntegerFrom(long long min, long long max) {
  return Integer(StrCat("an integer from ", min, " to ", max),
                 [min, max](long long v) { return v >= min && v <= max; });
}

CLI::Validator NonNegativeInteger() {
  return Integer("a non-negative integer", [](long long v) { return v >= 0; });
}

}  // namespace posecast::dbtools
