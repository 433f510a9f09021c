// posecast-web: the live web viewer (docs/web.md). Parses the flags, runs the gateway until
// SIGINT or SIGTERM.
#include <pthread.h>

#include <csignal>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/web/gateway.h"

int main(int argc, char** argv) {
  using namespace posecast::client::web;  // NOLINT
  absl::StatusOr<GatewayOptions> options =
      ParseGatewayFlags(std::vector<std::string>(argv + 1, argv + argc));
  if (!options.ok()) {
    if (options.status().code() == absl::StatusCode::kCancelled) {
      std::cout << options.status().message();
      return 0;
    }
    std::cerr << "posecast-web: " << options.status().message() << "\n";
    return 2;
  }
  // Signals go to a thread of their own (blocked everywhere else), which stops the gateway.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  absl::StatusOr<std::unique_ptr<Gateway>> gateway = Gateway::Create(*options);
  if (!gateway.ok()) {
    std::cerr << "posecast-web: " << gateway.status().message() << "\n";
    return 1;
  }
  std::thread signals([&] {
    int signal = 0;
    sigwait(&set, &signal);
    (*gateway)->Stop();
  });
  signals.detach();
  absl::Status run = (*gateway)->Run();
  if (!run.ok()) {
    std::cerr << "posecast-web: " << run.message() << "\n";
    return 1;
  }
  return 0;
}
