#include "tests/agent/agent_test_util.h"

#include "tests/common/files.h"

namespace posecast::agent::testing {

nlohmann::json ReadJson(const std::string& path) {
  const std::string text = posecast::testing::ReadFile(path);
  if (text.empty()) return nlohmann::json();
  return nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
}

PoseCounter::PoseCounter(const std::string& server, const std::string& actor) {
  client::ClientOptions options;
  options.server = server;
  options.connect_timeout = std::chrono::seconds(20);
  options.reconnect.initial_delay = std::chrono::milliseconds(50);
  options.reconnect.max_delay = std::chrono::milliseconds(300);
  auto c = client::Client::Connect(options);
  if (!c.ok()) return;
  client_ = *std::move(c);
  client::SubscribeOptions sub;
  sub.actor = actor;
  sub.wait_for_actor = true;
  auto s = client_->Subscribe(sub, [this](const client::Pose&) { ++count_; });
  if (s.ok()) subscription_ = *std::move(s);
}

PoseCounter::~PoseCounter() {
  if (subscription_) subscription_->Stop();
}

bool PoseCounter::WaitFor(uint64_t n, std::chrono::milliseconds timeout) const {
  return posecast::testing::WaitFor([&] { return count_.load() >= n; }, timeout);
}

}  // namespace posecast::agent::testing
