// The SDK tools' command lines, on CLI11: each tool defines its flags once on a ToolCommandLine
// (that one definition is the parser, the defaults and the --help text) and takes the connection
// flags every tool shares from AddConnectionFlags. Unknown flags, missing values and malformed
// numbers are usage errors that name the flag, so a typo never silently changes what a benchmark
// measured. A flag given twice keeps its last value.
#ifndef POSECAST_CLIENT_SRC_TOOL_FLAGS_H_
#define POSECAST_CLIENT_SRC_TOOL_FLAGS_H_

#include <CLI/CLI.hpp>
#include <cstdint>
#include <iostream>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/client/client.h"

namespace posecast::client {

// The tools' exit codes: done, failed (the message says why), usage.
inline constexpr int kToolExitFailed = 1;
inline constexpr int kToolExitUsage = 2;
// Prints "TOOL: message" on stderr and returns `code`.
int ToolFail(const std::string& tool, const std::string& message, int code = kToolExitFailed);

class ToolCommandLine {
 public:
  // `description` opens the --help text. `usage_exit_code` is what a usage error exits with
  // (posecast-sub and posecast-bench: 1, their 2 meaning something else).
  ToolCommandLine(std::string tool, std::string description, int usage_exit_code = kToolExitUsage);

  // Where the tool defines its flags and positional arguments.
  CLI::App& app() { return *app_; }

  // Parses `args` (without the program name). nullopt: run the tool. Otherwise the tool is done,
  // with that exit code: --help printed the help on `out` (0), or a usage error was printed on
  // `err` ("TOOL: unknown flag --x", "TOOL: --count: expected an integer, got 'x'", …).
  std::optional<int> Parse(const std::vector<std::string>& args, std::ostream& out = std::cout,
                           std::ostream& err = std::cerr);

  // Whether `flag` (e.g. "--count") was given.
  bool Has(const std::string& flag) const { return app_->count(flag) > 0; }

  // A usage error the tool finds itself (flags that do not go together): prints "TOOL: message"
  // and the --help hint on `err`, returns the usage exit code.
  int UsageError(const std::string& message, std::ostream& err = std::cerr) const;

 private:
  std::string tool_;
  int usage_exit_code_;
  std::unique_ptr<CLI::App> app_;
};

// Checks for a flag's value, reported by CLI11 as "--flag: expected an integer, got '12x'" /
// "--flag: expected a value in [0, 100], got 500" (NumberIn: finite numbers). Apply them with
// ->transform(): they rewrite the value as they read it, so that the flag gets exactly that.
CLI::Validator IntegerIn(int64_t min, int64_t max);
CLI::Validator NumberIn(double min, double max);

// The connection flags: --server (required) and --token-file (the token's file), and with `tls`
// --tls-ca (TLS with that root CA) and --tls-server-name.
struct ConnectionFlags {
  std::string server;
  std::optional<std::string> token_file;
  std::optional<std::string> tls_ca;
  std::string tls_server_name;
};
void AddConnectionFlags(CLI::App& app, ConnectionFlags* flags, bool tls = true);

// The connection those flags describe. Fails naming an unreadable file.
absl::StatusOr<ClientOptions> ConnectionFromFlags(const ConnectionFlags& flags);

// "HOST:PORT" whose host is 127.0.0.1, ::1 / [::1] or localhost.
bool IsLoopbackTarget(const std::string& target);

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_TOOL_FLAGS_H_
