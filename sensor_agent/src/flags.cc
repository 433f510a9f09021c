#include "posecast/agent/flags.h"

#include <cmath>

#include "absl/strings/numbers.h"
#include "posecast/core/str_cat.h"

namespace posecast::agent {

absl::StatusOr<Flags> Flags::Parse(const std::vector<std::string>& args,
                                   const std::vector<FlagSpec>& specs) {
  std::map<std::string, const FlagSpec*> by_name;
  for (const FlagSpec& s : specs) by_name[s.name] = &s;
  Flags flags;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--help" || arg == "-h") return absl::NotFoundError("help requested");
    if (!arg.starts_with("--")) {
      return absl::InvalidArgumentError(StrCat("unexpected argument '", arg, "'"));
    }
    std::string name = arg.substr(2);
    std::string value;
    bool inline_value = false;
    if (size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      inline_value = true;
    }
    const auto it = by_name.find(name);
    if (it == by_name.end()) {
      return absl::InvalidArgumentError(StrCat("unknown flag --", name, " (see --help)"));
    }
    if (flags.values_.count(name)) {
      return absl::InvalidArgumentError(StrCat("--", name, " given twice"));
    }
    if (it->second->value_name.empty()) {
      if (inline_value) return absl::InvalidArgumentError(StrCat("--", name, " takes no value"));
    } else if (!inline_value) {
      if (i + 1 >= args.size()) {
        return absl::InvalidArgumentError(
            StrCat("--", name, " needs a value (", it->second->value_name, ")"));
      }
      value = args[++i];
    }
    flags.values_[name] = value;
  }
  return flags;
}

std::string Flags::Get(const std::string& name, const std::string& fallback) const {
  const auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

absl::StatusOr<int64_t> Flags::GetInt(const std::string& name, int64_t fallback, int64_t min,
                                      int64_t max) const {
  if (!Has(name)) return fallback;
  int64_t v = 0;
  if (!absl::SimpleAtoi(Get(name), &v)) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected an integer, got '", Get(name), "'"));
  }
  if (v < min || v > max) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": ", v, " is outside [", min, ", ", max, "]"));
  }
  return v;
}

absl::StatusOr<int64_t> Flags::GetHexOrInt(const std::string& name, int64_t min,
                                           int64_t max) const {
  const std::string text = Get(name);
  int64_t v = 0;
  bool ok = false;
  if (text.starts_with("0x") || text.starts_with("0X")) {
    ok = absl::SimpleHexAtoi(text.substr(2), &v);
  } else {
    ok = absl::SimpleAtoi(text, &v);
  }
  if (!ok || text.empty()) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected a number like 0x1234, got '", text, "'"));
  }
  if (v < min || v > max) {
    return absl::InvalidArgumentError(StrCat("--", name, ": ", text, " is out of range"));
  }
  return v;
}

absl::StatusOr<double> Flags::GetDouble(const std::string& name, double fallback, double min,
                                        double max) const {
  if (!Has(name)) return fallback;
  double v = 0.0;
  if (!absl::SimpleAtod(Get(name), &v) || !std::isfinite(v)) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected a number, got '", Get(name), "'"));
  }
  if (v < min || v > max) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": ", v, " is outside [", min, ", ", max, "]"));
  }
  return v;
}

absl::Status Flags::Require(const std::vector<std::string>& names) const {
  for (const std::string& n : names) {
    if (!Has(n)) return absl::InvalidArgumentError(StrCat("--", n, " is required"));
  }
  return absl::OkStatus();
}

std::string FlagsHelp(const std::string& synopsis, const std::string& description,
                      const std::vector<FlagSpec>& specs) {
  std::string out = StrCat("usage: ", synopsis, "\n\n", description, "\n\nflags:\n");
  size_t width = 0;
  for (const FlagSpec& s : specs) {
    width = std::max(width, s.name.size() + (s.value_name.empty() ? 0 : s.value_name.size() + 1));
  }
  for (const FlagSpec& s : specs) {
    std::string left = StrCat("--", s.name);
    if (!s.value_name.empty()) StrAppend(&left, " ", s.value_name);
    left.resize(width + 4, ' ');
    StrAppend(&out, "  ", left, s.help, "\n");
  }
  return out;
}

}  // namespace posecast::agent
