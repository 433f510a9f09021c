// The browser tests' side channel to the server, through the SDK (never through the gateway):
//
//   web_test_helper truth --server S --actor A --seconds N --out FILE [--token-file F]
//       subscribes with the server's global transforms and writes one JSON line per pose:
//       {"seq": N, "joints": [[x, y, z], …]} — the truth the page's rendered joints are held to.
//   web_test_helper perform --server S --actor A [--seed N] [--follow 1] [--token-file F]
//       publishes a simulated performer holding the eight calibration poses
//       (synth::SimulateCalibrationSession of a scaled default skeleton), at its 40 fps: once
//       through; with --follow 1 as a person follows a guide — it holds pose k (playing its held
//       frames forth and back) until a line on standard input names the next pose to go to
//       (the pose the page now asks for), and stops at "end" or the end of input.
//   web_test_helper create --server S --actor A [--token-file F]     CreateActor (admin)
//   web_test_helper skeleton --server S --actor A [--token-file F]
//       prints {"calibrated": …, "lengths": {"joint": metres from its parent, …}} of
//       GetSkeleton(A) (end sites too).
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/core/procedural.h"
#include "posecast/synth/calibration.h"
#include "posecast/synth/calibration_simulation.h"
#include "posecast/synth/skeleton_model.h"

namespace {

using namespace posecast;          // NOLINT
using namespace posecast::client;  // NOLINT

int Fail(const std::string& message) {
  std::cerr << "web_test_helper: " << message << "\n";
  return 1;
}

// The procedural default skeleton scaled by a factor in [0.9, 1.1] and each bone by ±3 %
// (as tests/server's calibration fixtures make their performers).
Skeleton ScaledDefaultSkeleton(uint32_t seed) {
  const Skeleton base = MakeDefaultSkeleton();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> scale(0.9, 1.1), bone(-0.03, 0.03);
  const double s = scale(rng);
  std::vector<double> lengths = *synth::BoneLengths(base);
  for (double& l : lengths) l *= s * (1.0 + bone(rng));
  return *synth::WithBoneLengths(base, lengths);
}

int Truth(Client& client, const std::string& actor, double seconds, const std::string& out) {
  std::ofstream file(out);
  if (!file) return Fail("cannot write " + out);
  SubscribeOptions options;
  options.actor = actor;
  options.global_transforms = true;
  options.server_global_transforms = true;
  options.pull_queue_capacity = 4096;
  absl::StatusOr<std::unique_ptr<Subscription>> sub = client.SubscribePull(options);
  if (!sub.ok()) return Fail(sub.status().ToString());
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  int n = 0;
  while (std::chrono::steady_clock::now() < end) {
    std::optional<Pose> pose = (*sub)->Pop(std::chrono::milliseconds(100));
    if (!pose) continue;
    nlohmann::json joints = nlohmann::json::array();
    for (const RigidTransform& t : pose->global_joints) {
      joints.push_back({t.translation_m.x(), t.translation_m.y(), t.translation_m.z()});
    }
    file << nlohmann::json{{"seq", pose->sequence}, {"joints", joints}}.dump() << "\n";
    file.flush();
    ++n;
  }
  std::cerr << "web_test_helper: " << n << " poses of '" << actor << "' written to " << out << "\n";
  return n > 0 ? 0 : Fail("no pose arrived");
}

int Perform(Client& client, const std::string& actor, uint32_t seed, bool follow) {
  synth::CalibrationSimulationOptions options;
  options.seed = seed;
  absl::StatusOr<synth::SimulatedCalibration> sim =
      synth::SimulateCalibrationSession(ScaledDefaultSkeleton(seed), options);
  if (!sim.ok()) return Fail(sim.status().ToString());
  absl::StatusOr<std::unique_ptr<Publisher>> publisher = client.Publish(actor);
  if (!publisher.ok()) return Fail(publisher.status().ToString());
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / options.fps));
  auto next = std::chrono::steady_clock::now();
  uint64_t sequence = 1;
  const std::vector<SensorFrame>& frames = sim->recording.frames;
  auto send = [&](size_t i) {
    std::this_thread::sleep_until(next);
    next += period;
    return (*publisher)->Send(frames[i], sequence++, NowUnixNs());
  };
  if (!follow) {
    for (size_t i = 0; i < frames.size(); ++i) {
      if (absl::Status s = send(i); !s.ok()) return Fail(s.ToString());
    }
  } else {
    // The session's layout (synth/src/calibration_simulation.cc): pose k held for H frames from
    // k·(H + T), then T transition frames to pose k + 1.
    const int hold = static_cast<int>(std::lround(options.hold_s * options.fps));
    const int transition = static_cast<int>(std::lround(options.transition_s * options.fps));
    // The pose the guide asks for; -1: the end. Shared with a reader left running if a send fails.
    auto wanted_ptr = std::make_shared<std::atomic<int>>(0);
    std::atomic<int>& wanted = *wanted_ptr;
    std::thread([wanted_ptr] {
      std::string line;
      while (std::getline(std::cin, line)) {
        if (line == "end") break;
        if (!line.empty()) *wanted_ptr = std::atoi(line.c_str());
      }
      *wanted_ptr = -1;
    }).detach();
    int pose = 0;
    size_t i = 0;
    int step = 1;
    while (wanted >= 0) {
      const size_t first = static_cast<size_t>(pose) * (hold + transition);
      const size_t last = first + hold - 1;
      if (wanted > pose && pose + 1 < synth::kNumCalibrationPoses && i >= first) {
        // Move on at once, as a person does when the guide shows the next pose: from wherever
        // in the hold (its frames differ only by the sway) into the transition. Finishing the
        // hold first would show the next capture up to a whole hold of the previous pose.
        for (i = last + 1; i <= last + transition; ++i) {
          if (absl::Status s = send(i); !s.ok()) return Fail(s.ToString());
        }
        ++pose;
        step = 1;
        continue;
      }
      if (absl::Status s = send(i); !s.ok()) return Fail(s.ToString());
      if (i >= last) step = -1;
      if (i <= first) step = 1;
      i += step;
    }
  }
  absl::Status finished = (*publisher)->Finish();
  PublisherStats stats = (*publisher)->stats();
  std::cerr << "web_test_helper: performed " << sim->recording.frames.size() << " frames, "
            << stats.accepted << " accepted, " << stats.rejected << " rejected\n";
  return finished.ok() ? 0 : Fail(finished.ToString());
}

int PrintSkeleton(Client& client, const std::string& actor) {
  absl::StatusOr<ActorSkeleton> s = client.GetSkeleton(actor);
  if (!s.ok()) return Fail(s.status().ToString());
  nlohmann::json lengths = nlohmann::json::object();
  // Each joint's distance from its parent (the parent bone's length), and the end sites'.
  for (int j = 1; j < s->skeleton.num_joints(); ++j) {
    lengths[s->skeleton.joint(j).name] = s->skeleton.joint(j).offset_m.norm();
  }
  for (int e = 0; e < s->skeleton.num_end_sites(); ++e) {
    lengths[s->skeleton.end_site(e).name] = s->skeleton.end_site(e).offset_m.norm();
  }
  std::cout << nlohmann::json{{"calibrated", s->calibrated}, {"lengths", lengths}}.dump() << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return Fail("usage: web_test_helper truth|perform|create|skeleton --server S …");
  const std::string command = argv[1];
  std::map<std::string, std::string> flags;
  for (int i = 2; i + 1 < argc; i += 2) flags[argv[i]] = argv[i + 1];
  auto flag = [&](const std::string& name, const std::string& fallback = "") {
    auto it = flags.find(name);
    return it == flags.end() ? fallback : it->second;
  };
  ClientOptions options;
  options.server = flag("--server");
  options.token_file = flag("--token-file");
  const std::string actor = flag("--actor");
  if (options.server.empty() || actor.empty()) return Fail("--server and --actor are needed");
  absl::StatusOr<std::unique_ptr<Client>> client = Client::Connect(options);
  if (!client.ok()) return Fail(client.status().ToString());
  if (command == "truth") {
    return Truth(**client, actor, std::stod(flag("--seconds", "10")), flag("--out", "truth.jsonl"));
  }
  if (command == "perform") {
    return Perform(**client, actor, static_cast<uint32_t>(std::stoul(flag("--seed", "7"))),
                   flag("--follow", "0") == "1");
  }
  if (command == "create") {
    absl::StatusOr<ActorInfo> created = (*client)->CreateActor(actor);
    return created.ok() ? 0 : Fail(created.status().ToString());
  }
  if (command == "skeleton") return PrintSkeleton(**client, actor);
  return Fail("unknown command '" + command + "'");
}
