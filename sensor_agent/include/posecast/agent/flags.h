// The command-line parser of posecast-agent's subcommands: "--name value" or "--name=value" and
// switches, declared once with their help text so that --help is generated from the same table
// the parser checks. Unknown flags, missing values, repeated flags and malformed numbers are
// errors naming the flag (exit code 2 in the CLI).
#ifndef POSECAST_AGENT_FLAGS_H_
#define POSECAST_AGENT_FLAGS_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace posecast::agent {

struct FlagSpec {
  std::string name;        // without "--"
  std::string value_name;  // e.g. "HOST:PORT"; empty: a switch
  std::string help;
};

class Flags {
 public:
  // A "--help"/"-h" anywhere gives NotFound (the caller prints FlagsHelp and exits 0).
  static absl::StatusOr<Flags> Parse(const std::vector<std::string>& args,
                                     const std::vector<FlagSpec>& specs);

  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::string Get(const std::string& name, const std::string& fallback = "") const;
  absl::StatusOr<int64_t> GetInt(const std::string& name, int64_t fallback, int64_t min,
                                 int64_t max) const;
  // Accepts 0x… hexadecimal too (USB ids).
  absl::StatusOr<int64_t> GetHexOrInt(const std::string& name, int64_t min, int64_t max) const;
  absl::StatusOr<double> GetDouble(const std::string& name, double fallback, double min,
                                   double max) const;
  // Fails naming the first missing flag.
  absl::Status Require(const std::vector<std::string>& names) const;

 private:
  std::map<std::string, std::string> values_;
};

// "usage: <synopsis>\n\n<description>\n\nflags:\n  --name VALUE  help…"
std::string FlagsHelp(const std::string& synopsis, const std::string& description,
                      const std::vector<FlagSpec>& specs);

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_FLAGS_H_
