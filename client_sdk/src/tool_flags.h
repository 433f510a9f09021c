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

// For tools with subcommands (posecast-actors, posecast-takes): splits `args` into the
// positional words (the command and its operands) and the flags ("--name", followed by its value
// when `valued` has the name), in order.
void SplitWordsAndFlags(const std::vector<std::string>& args, const std::set<std::string>& valued,
                        std::vector<std::string>* words, std::vector<std::string>* flags);

// The connection the tools' common flags describe: --server, --token-file (the token's file),
// --tls-ca (TLS with that root CA) and --tls-server-name. Fails naming an unreadable file.
absl::StatusOr<ClientOptions> ConnectionFromFlags(const ToolFlags& flags);

// "HOST:PORT" whose host is 127.0.0.1, ::1 / [::1] or localhost.
bool IsLoopbackTarget(const std::string& target);

}  // namespace posecast::client

#endif  // POSECAST_CLIENT_SRC_TOOL_FLAGS_H_
