#include "flags.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "posecast/dbtools/commands.h"

namespace posecast::dbtools {

std::optional<ParsedFlags> ParseFlags(const CommandSpec& spec, const std::vector<std::string>& args,
                                      std::string* error) {
  ParsedFlags parsed;
  bool flags_done = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (flags_done || arg.size() < 2 || arg[0] != '-') {
      parsed.positional.push_back(arg);
      continue;
    }
    if (arg == "--") {
      flags_done = true;
      continue;
    }
    if (arg == "--help" || arg == "-h") {
      parsed.help = true;
      continue;
    }
    if (arg.rfind("--", 0) != 0) {
      *error = absl::StrCat("unknown flag '", arg, "'");
      return std::nullopt;
    }
    std::string name = arg.substr(2);
    std::optional<std::string> inline_value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name.resize(eq);
    }
    const FlagSpec* flag = nullptr;
    for (const FlagSpec& f : spec.flags) {
      if (f.name == name) flag = &f;
    }
    if (flag == nullptr) {
      *error = absl::StrCat("unknown flag '--", name, "'");
      return std::nullopt;
    }
    if (!flag->takes_value) {
      if (inline_value) {
        *error = absl::StrCat("flag '--", name, "' takes no value");
        return std::nullopt;
      }
      parsed.switches[name] = true;
      continue;
    }
    if (inline_value) {
      parsed.values[name] = *inline_value;
    } else if (i + 1 < args.size()) {
      parsed.values[name] = args[++i];
    } else {
      *error = absl::StrCat("flag '--", name, "' needs a value");
      return std::nullopt;
    }
  }
  if (parsed.help) return parsed;
  const int n = static_cast<int>(parsed.positional.size());
  if (n < spec.min_positional) {
    *error = absl::StrCat("missing argument ", spec.positional_name);
    return std::nullopt;
  }
  if (spec.max_positional >= 0 && n > spec.max_positional) {
    *error = absl::StrCat("unexpected argument '", parsed.positional[spec.max_positional], "'");
    return std::nullopt;
  }
  return parsed;
}

int UsageError(const CommandSpec& spec, std::string_view message, std::ostream& err) {
  err << "posecast-db " << spec.name << ": " << message << "\n"
      << "Run 'posecast-db " << spec.name << " --help' for usage.\n";
  return kExitUsage;
}

int Failure(const CommandSpec& spec, std::string_view message, std::ostream& err) {
  err << "posecast-db " << spec.name << ": " << message << "\n";
  return kExitFailure;
}

int Failure(const CommandSpec& spec, const absl::Status& status, std::ostream& err) {
  return Failure(spec, std::string_view(status.message().data(), status.message().size()), err);
}

std::optional<double> ParseNumber(std::string_view text) {
  if (text.empty()) return std::nullopt;
  const std::string copy(text);
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(copy.c_str(), &end);
  if (errno != 0 || end != copy.c_str() + copy.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

std::optional<long long> ParseInteger(std::string_view text) {
  if (text.empty()) return std::nullopt;
  const std::string copy(text);
  char* end = nullptr;
  errno = 0;
  const long long value = std::strtoll(copy.c_str(), &end, 10);
  if (errno != 0 || end != copy.c_str() + copy.size()) return std::nullopt;
  return value;
}

std::optional<ParsedFlags> ParseCommandLine(const CommandSpec& spec,
                                            const std::vector<std::string>& args,
                                            const std::vector<std::string>& required_flags,
                                            std::ostream& out, std::ostream& err, int* exit_code) {
  std::string error;
  std::optional<ParsedFlags> parsed = ParseFlags(spec, args, &error);
  if (!parsed) {
    *exit_code = UsageError(spec, error, err);
    return std::nullopt;
  }
  if (parsed->help) {
    out << spec.usage;
    *exit_code = kExitOk;
    return std::nullopt;
  }
  for (const std::string& name : required_flags) {
    if (!parsed->Has(name)) {
      *exit_code = UsageError(spec, absl::StrCat("missing required flag --", name), err);
      return std::nullopt;
    }
  }
  return parsed;
}

}  // namespace posecast::dbtools
