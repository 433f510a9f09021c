#include "tool_flags.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast::client {

absl::StatusOr<ToolFlags> ToolFlags::Parse(const std::vector<std::string>& args,
                                           const std::set<std::string>& valued,
                                           const std::set<std::string>& switches) {
  ToolFlags flags;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.rfind("--", 0) != 0 || arg.size() == 2) {
      return absl::InvalidArgumentError(StrCat("unexpected argument '", arg, "'"));
    }
    std::string name = arg.substr(2);
    std::optional<std::string> value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (switches.count(name) > 0) {
      if (value.has_value()) {
        return absl::InvalidArgumentError(StrCat("--", name, " takes no value"));
      }
      flags.values_[name] = "true";
      continue;
    }
    if (valued.count(name) == 0) {
      return absl::InvalidArgumentError(StrCat("unknown flag --", name));
    }
    if (!value.has_value()) {
      if (i + 1 >= args.size()) {
        return absl::InvalidArgumentError(StrCat("--", name, " needs a value"));
      }
      value = args[++i];
    }
    flags.values_[name] = *value;
  }
  return flags;
}

std::string ToolFlags::GetString(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

absl::StatusOr<int64_t> ToolFlags::GetInt(const std::string& name, int64_t fallback, int64_t min,
                                          int64_t max) const {
  auto it = values_.find(name);
  if (it == values_.end()) return fallback;
  const std::string& text = it->second;
  int64_t value = 0;
  auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size()) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected an integer, got '", text, "'"));
  }
  if (value < min || value > max) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected a value in [", min, ", ", max, "], got ", value));
  }
  return value;
}

absl::StatusOr<double> ToolFlags::GetDouble(const std::string& name, double fallback, double min,
                                            double max) const {
  auto it = values_.find(name);
  if (it == values_.end()) return fallback;
  const std::string& text = it->second;
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(value)) {
    return absl::InvalidArgumentError(StrCat("--", name, ": expected a number, got '", text, "'"));
  }
  if (value < min || value > max) {
    return absl::InvalidArgumentError(
        StrCat("--", name, ": expected a value in [", min, ", ", max, "], got ", text));
  }
  return value;
}

absl::Status ToolFlags::Require(const std::vector<std::string>& names) const {
  for (const std::string& name : names) {
    if (!Has(name)) return absl::InvalidArgumentError(StrCat("--", name, " is required"));
  }
  return absl::OkStatus();
}

absl::StatusOr<ClientOptions> ConnectionFromFlags(const ToolFlags& flags) {
  ClientOptions options;
  options.server = flags.GetString("server");
  if (flags.Has("token-file")) {
    // Checked now for a clear error; the client reads it again per call (a rotated token).
    absl::StatusOr<std::string> token = ReadTokenFile(flags.GetString("token-file"));
    if (!token.ok()) return token.status();
    options.token_file = flags.GetString("token-file");
  }
  if (flags.Has("tls-ca")) {
    absl::StatusOr<std::string> pem = ReadFileBytes(flags.GetString("tls-ca"));
    if (!pem.ok()) return pem.status();
    options.tls.enabled = true;
    options.tls.root_ca_pem = *pem;
    options.tls.server_name_override = flags.GetString("tls-server-name");
  }
  return options;
}

bool IsLoopbackTarget(const std::string& target) {
  const size_t colon = target.rfind(':');
  if (colon == std::string::npos) return false;
  const std::string host = target.substr(0, colon);
  return host == "127.0.0.1" || host == "localhost" || host == "[::1]" || host == "::1" ||
         host.rfind("127.", 0) == 0;
}

void SplitWordsAndFlags(const std::vector<std::string>& args, const std::set<std::string>& valued,
                        std::vector<std::string>* words, std::vector<std::string>* flags) {
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i].rfind("--", 0) == 0) {
      flags->push_back(args[i]);
      if (valued.count(args[i].substr(2)) > 0 && i + 1 < args.size()) flags->push_back(args[++i]);
    } else {
      words->push_back(args[i]);
    }
  }
}

int ToolFail(const std::string& tool, const std::string& message, int code) {
  std::cerr << tool << ": " << message << "\n";
  return code;
}

std::optional<SubcommandLine> ParseSubcommandLine(const std::string& tool,
                                                  const std::vector<std::string>& args,
                                                  const std::set<std::string>& valued,
                                                  std::set<std::string> switches,
                                                  const std::string& usage, int* exit_code) {
  std::vector<std::string> words;
  std::vector<std::string> rest;
  SplitWordsAndFlags(args, valued, &words, &rest);
  switches.insert("help");
  absl::StatusOr<ToolFlags> flags = ToolFlags::Parse(rest, valued, switches);
  absl::Status problem = flags.ok() ? absl::OkStatus() : flags.status();
  if (flags.ok() && flags->Has("help")) {
    std::cout << usage;
    *exit_code = 0;
    return std::nullopt;
  }
  if (problem.ok()) problem = flags->Require({"server"});
  if (!problem.ok()) {
    *exit_code = ToolFail(tool, std::string(problem.message()) + "\n" + usage, kToolExitUsage);
    return std::nullopt;
  }
  return SubcommandLine{std::move(words), *std::move(flags)};
}

}  // namespace posecast::client
