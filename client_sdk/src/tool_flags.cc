#include "tool_flags.h"

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <utility>

#include "absl/strings/str_format.h"
#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast::client {

ToolCommandLine::ToolCommandLine(std::string tool, std::string description, int usage_exit_code)
    : tool_(std::move(tool)),
      usage_exit_code_(usage_exit_code),
      app_(std::make_unique<CLI::App>(std::move(description), tool_)) {
  app_->get_formatter()->label("Usage", "usage");
  app_->get_formatter()->column_width(30);
  app_->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

std::optional<int> ToolCommandLine::Parse(const std::vector<std::string>& args, std::ostream& out,
                                          std::ostream& err) {
  std::string error;
  try {
    app_->parse(std::vector<std::string>(args.rbegin(), args.rend()));  // CLI11 pops the back
  } catch (const CLI::CallForHelp&) {
    out << app_->help();
    return 0;
  } catch (const CLI::ParseError& e) {
    // --help wins over a bad value too (CLI11 checks the values before it looks at --help).
    if (app_->get_help_ptr()->count() > 0) {
      out << app_->help();
      return 0;
    }
    error = e.what();
  }
  // An argument nobody takes is named first: it is likely why anything else went wrong.
  if (const std::vector<std::string> rest = app_->remaining(); !rest.empty()) {
    const std::string& arg = rest.front();
    error = arg.size() > 2 && arg.starts_with("--")
                ? StrCat("unknown flag ", arg.substr(0, arg.find('=')))
                : StrCat("unexpected argument '", arg, "'");
  }
  if (error.empty()) return std::nullopt;
  return UsageError(error, err);
}

int ToolCommandLine::UsageError(const std::string& message, std::ostream& err) const {
  err << tool_ << ": " << message << "\nRun '" << tool_ << " --help' for usage.\n";
  return usage_exit_code_;
}

CLI::Validator IntegerIn(int64_t min, int64_t max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        int64_t value = 0;
        const char* end = text.data() + text.size();
        auto [ptr, ec] = std::from_chars(text.data(), end, value);
        if (ec != std::errc() || ptr != end) return StrCat("expected an integer, got '", text, "'");
        if (value < min || value > max) {
          return StrCat("expected a value in [", min, ", ", max, "], got ", value);
        }
        text = StrCat(value);  // what CLI11 converts: decimal (it would read "010" as octal)
        return "";
      },
      StrCat("[", min, ", ", max, "]"));
}

CLI::Validator NumberIn(double min, double max) {
  return CLI::Validator(
      [min, max](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(value)) {
          return StrCat("expected a number, got '", text, "'");
        }
        if (value < min || value > max) {
          return StrCat("expected a value in [", min, ", ", max, "], got ", text);
        }
        text = absl::StrFormat("%a", value);  // exactly this value for CLI11's conversion
        return "";
      },
      StrCat("[", min, ", ", max, "]"));
}

void AddConnectionFlags(CLI::App& app, ConnectionFlags* flags, bool tls) {
  app.add_option("--server", flags->server, "posecast-server address")
      ->type_name("HOST:PORT")
      ->required();
  app.add_option("--token-file", flags->token_file, "bearer token (the first line of F)")
      ->type_name("F");
  if (!tls) return;
  app.add_option("--tls-ca", flags->tls_ca, "connect with TLS, verifying the server with this CA")
      ->type_name("F");
  app.add_option("--tls-server-name", flags->tls_server_name,
                 "name to check in the server certificate (with --tls-ca)")
      ->type_name("NAME");
}

absl::StatusOr<ClientOptions> ConnectionFromFlags(const ConnectionFlags& flags) {
  ClientOptions options;
  options.server = flags.server;
  if (flags.token_file) {
    // Checked now for a clear error; the client reads it again per call (a rotated token).
    absl::StatusOr<std::string> token = ReadTokenFile(*flags.token_file);
    if (!token.ok()) return token.status();
    options.token_file = *flags.token_file;
  }
  if (flags.tls_ca) {
    absl::StatusOr<std::string> pem = ReadFileBytes(*flags.tls_ca);
    if (!pem.ok()) return pem.status();
    options.tls.enabled = true;
    options.tls.root_ca_pem = *pem;
    options.tls.server_name_override = flags.tls_server_name;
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

int ToolFail(const std::string& tool, const std::string& message, int code) {
  std::cerr << tool << ": " << message << "\n";
  return code;
}

}  // namespace posecast::client
