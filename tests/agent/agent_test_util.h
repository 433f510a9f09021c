// Helpers for the agent's end-to-end tests (e2e_test): read posecast-agent's --stats-json, count
// an actor's poses through the client SDK. Child processes and waiting are tests/common's,
// brought into this namespace.
#ifndef POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_
#define POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_

#include <atomic>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "posecast/client/client.h"
#include "tests/common/process.h"
#include "tests/common/wait.h"

namespace posecast::agent::testing {

using posecast::testing::ChildProcess;
using posecast::testing::RunProcess;
using posecast::testing::WaitFor;

// The JSON in `path`; a null value when the file is missing or empty, a discarded value when it
// is not JSON.
nlohmann::json ReadJson(const std::string& path);

// Counts the poses an actor's subscribers get (SDK subscription, reconnects by itself).
class PoseCounter {
 public:
  PoseCounter(const std::string& server, const std::string& actor);
  ~PoseCounter();
  uint64_t count() const { return count_; }
  // Waits until count() ≥ n.
  bool WaitFor(uint64_t n, std::chrono::milliseconds timeout) const;
  bool ok() const { return subscription_ != nullptr; }

 private:
  std::unique_ptr<client::Client> client_;
  std::unique_ptr<client::Subscription> subscription_;
  std::atomic<uint64_t> count_{0};
};

}  // namespace posecast::agent::testing

#endif  // POSECAST_TESTS_AGENT_AGENT_TEST_UTIL_H_
