// A small command-line parser for the SDK's tools: "--name value" or "--name=value", plus
// boolean switches. Unknown flags, missing values and malformed numbers are errors that name
// the flag, so a typo never silently changes what a benchmark measured.
#ifndef POSECAST_CLIENT_SRC_TOOL_FLAGS_H_
#define POSECAST_CLIENT_SRC_TOOL_FLAGS_H_

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/client/client.h"

namespace posecast::client {

class ToolFlags {
 public:
  // `valued`: flags that take a value; `switches`: flags that do not. Names without "--".
  static absl::StatusOr<ToolFlags> Parse(const std::vector<std::string>& args,
                                         const std::set<std::string>& valued,
                                         const std::set<std::string>& switches);

  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::string GetString(const std::string& name, const std::string& fallback = "") const;
  // Fail naming the flag when the value is not a number / is outside [min, max].
  absl::StatusOr<int64_t> GetInt(const std::string& name, int64_t fallback, int64_t min,
                                 int64_t max) const;
  absl::StatusOr<double> GetDouble(const std::string& name, double fallback, double min,
                                   double max) const;
  absl::Status Require(const std::vector<std::string>& names) const;

 private:
  std::map<std::string, std::string> values_;
};

// The tools' exit codes: done, failed (the message says why), usage.
inline constexpr int kToolExitFailed = 1;
inline constexpr int kToolExitUsage = 2;
// Prints "TOOL: message" on stderr and returns `code`.
int ToolFail(const std::string& tool, const std::string& message, int code = kToolExitFailed);

// For tools with subcommands (posecast-actors, posecast-takes): splits `args` into the
// positional words (the command and its operands) and the flags ("--name", followed by its value
// when `valued` has the name), in order.
void SplitWordsAndFlags(const std::vector<std::string>& args, const std::set<std::string>& valued,
                        std::vector<std::string>* words, std::vector<std::string>* flags);

// A subcommand tool's command line: its words and its flags, with --server required. nullopt
// when the tool is done: --help printed `usage` on stdout (*exit_code 0), or a usage error was
// printed on stderr with `usage` (*exit_code kToolExitUsage).
struct SubcommandLine {
  std::vector<std::string> words;
  ToolFlags flags;
};
std::optional<SubcommandLine> ParseSubcommandLine(const std::string& tool,
                                                  const std::vector<std::string>& args,
                                                  const std::set<std::string>& valued,
                                                  std::set<std::string> switches,
                                                  const std::string& usage, int* exit_code);

// The connection the tools' common flags describe: --server, --token-file (the token's file),
// --tls-ca (TLS with that root CA) and --tls-server-name. Fails naming an unreadable file.
absl::StatusOr<ClientOptions> ConnectionFromFlags(const ToolFlags& flags);

// "HOST:PORT" whose host is 127.0.0.1, ::1 / [::1] or localhost.
bool IsLoopbackTarget(const std::string& target);

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_TOOL_FLAGS_H_
