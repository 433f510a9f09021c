// A minimal game client: connect, fetch the actor's skeleton, subscribe with a pull queue, and
// once per rendered frame take the newest pose and pose the avatar's bones. Copy this file to
// start an engine integration; build it against an installed SDK with the CMakeLists.txt next
// to it (find_package(posecast_client)).
//
//   posecast-example-game-client 127.0.0.1:50051 alice [frames]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <thread>

#include "posecast/client/client.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s HOST:PORT ACTOR [FRAMES]\n", argv[0]);
    return 2;
  }
  const int frames_to_render = argc > 3 ? std::atoi(argv[3]) : 200;

  posecast::client::ClientOptions options;
  options.server = argv[1];
  if (const char* token = std::getenv("POSECAST_TOKEN")) options.token = token;
  auto client = posecast::client::Client::Connect(options);
  if (!client.ok()) {
    std::fprintf(stderr, "connect: %s\n", client.status().ToString().c_str());
    return 1;
  }

  // The skeleton tells the engine which bone each DOF and each global transform belongs to.
  auto skeleton = (*client)->GetSkeleton(argv[2]);
  if (!skeleton.ok()) skeleton = (*client)->GetSkeleton("");  // actor not live yet
  if (!skeleton.ok()) {
    std::fprintf(stderr, "skeleton: %s\n", skeleton.status().ToString().c_str());
    return 1;
  }
  std::printf("skeleton %s: %d joints, %d DOFs\n", skeleton->skeleton.name().c_str(),
              skeleton->skeleton.num_joints(), skeleton->skeleton.num_dofs());

  posecast::client::SubscribeOptions subscribe;
  subscribe.actor = argv[2];
  subscribe.global_transforms = true;  // computed on the client from the skeleton (core FK)
  subscribe.pull_queue_capacity = 8;   // a renderer only wants the newest poses
  auto subscription = (*client)->SubscribePull(subscribe);
  if (!subscription.ok()) {
    std::fprintf(stderr, "subscribe: %s\n", subscription.status().ToString().c_str());
    return 1;
  }

  // The game loop: 60 rendered frames per second, poses arrive at the tracker rate (~40 Hz).
  std::optional<posecast::client::Pose> current;
  int rendered = 0;
  while (rendered < frames_to_render) {
    const auto frame_start = std::chrono::steady_clock::now();
    // Drain the queue: keep only the newest pose for this frame.
    while (auto pose = (*subscription)->Pop(std::chrono::milliseconds(0)))
      current = std::move(pose);
    if (current.has_value() && !current->global_joints.empty()) {
      // Here an engine would write each bone's world transform; we print the head's height.
      const auto head = skeleton->skeleton.FindJoint("head");
      const auto& t = current->global_joints[head.value_or(0)];
      if (rendered % 30 == 0) {
        std::printf("frame %d: pose #%llu, head at y=%.3f m, latency %.2f ms%s\n", rendered,
                    static_cast<unsigned long long>(current->sequence), t.translation_m.y(),
                    current->latency_s * 1e3, current->status.prior_only ? " (prior only)" : "");
      }
    }
    ++rendered;
    std::this_thread::sleep_until(frame_start + std::chrono::microseconds(16667));
  }
  const auto stats = (*subscription)->stats();
  std::printf("received %llu poses, missed %llu, reconnects %d\n",
              static_cast<unsigned long long>(stats.poses),
              static_cast<unsigned long long>(stats.server_missed), stats.reconnects);
  return 0;
}
