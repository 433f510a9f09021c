// A Node client (@grpc/grpc-js + @grpc/proto-loader, i.e. protobufjs, on nothing but proto/)
// against the real posecast-server: every pose it decodes carries all five stage stamps, the
// skeleton's DOF count and the solver stats, equal to what the C++ SDK decoded from its own
// subscription to the same poses (protobufjs keeps the last occurrence of a repeated submessage
// instead of merging: server/include/posecast/server/pose_wire.h).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "posecast/client/client.h"
#include "tests/client/client_test_util.h"

namespace posecast {
namespace {

using client::testing::ChildProcess;
using client::testing::ReadFile;
using client::testing::ServerProcess;
using client::testing::TempDir;
using client::testing::WaitFor;
using std::chrono::milliseconds;
using std::chrono::seconds;

int64_t Stamp(const nlohmann::json& t, const char* name) {
  return std::stoll(t.at(name).get<std::string>());
}

TEST(NodeClient, DecodesEveryStageStampTheDofCountAndTheSolverStats) {
  TempDir dir;
  ServerProcess server;
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;
  client::ClientOptions options;
  options.server = server.address();
  options.connect_timeout = seconds(10);
  auto connected = client::Client::Connect(options);
  ASSERT_TRUE(connected.ok()) << connected.status();
  client::Client& c = **connected;
  ASSERT_TRUE(c.CreateActor("ann").ok());
  absl::StatusOr<client::ActorSkeleton> skeleton = c.GetSkeleton("ann");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  const int num_dofs = skeleton->skeleton.num_dofs();

  std::mutex mu;
  std::map<uint64_t, client::Pose> sdk;  // what the C++ SDK decoded, by sequence
  client::SubscribeOptions sub_options;
  sub_options.actor = "ann";
  sub_options.server_queue_size = 1024;
  auto sub = c.Subscribe(sub_options, [&](const client::Pose& pose) {
    std::lock_guard lock(mu);
    sdk[pose.sequence] = pose;
  });
  ASSERT_TRUE(sub.ok()) << sub.status();

  constexpr int kPoses = 30;
  ChildProcess node({POSECAST_NODE, POSECAST_NODE_DIR "/subscribe_client.js", "--server",
                     server.address(), "--proto-dir", POSECAST_PROTO_DIR, "--actor", "ann",
                     "--count", std::to_string(kPoses), "--out", dir.File("poses.jsonl")},
                    dir.File("node.log"));
  ASSERT_TRUE(WaitFor([&] { return c.GetActor("ann")->subscribers == 2; }, seconds(30)))
      << "the Node client did not subscribe (" POSECAST_NODE
         "; scripts/setup.sh installs node and the npm packages):\n"
      << ReadFile(dir.File("node.log"));
  {
    auto publisher = c.Publish("ann");
    ASSERT_TRUE(publisher.ok()) << publisher.status();
    const auto& walk = client::testing::SimulatedWalk();
    auto next = std::chrono::steady_clock::now();
    for (uint64_t i = 0; i < 3 * kPoses; ++i) {
      ASSERT_TRUE((*publisher)->Send(walk[i % walk.size()], i + 1, client::NowUnixNs()).ok());
      next += milliseconds(25);
      std::this_thread::sleep_until(next);
    }
    EXPECT_TRUE((*publisher)->WaitForAcks(3 * kPoses, seconds(20)));
    EXPECT_TRUE((*publisher)->Finish().ok());
  }
  ASSERT_EQ(node.Wait(seconds(60)), 0) << ReadFile(dir.File("node.log"));
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard lock(mu);
        return sdk.size() >= static_cast<size_t>(kPoses);
      },
      seconds(30)));

  std::istringstream lines(ReadFile(dir.File("poses.jsonl")));
  int checked = 0;
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json pose = nlohmann::json::parse(line);
    const uint64_t sequence = std::stoull(pose.at("sequence").get<std::string>());
    std::lock_guard lock(mu);
    const auto it = sdk.find(sequence);
    ASSERT_NE(it, sdk.end()) << "the C++ SDK did not receive sequence " << sequence;
    const client::Pose& want = it->second;
    const nlohmann::json& t = pose.at("timestamps");
    // The four shared stamps are the pose's; sent_ns is this subscriber's own write.
    EXPECT_EQ(Stamp(t, "capture_ns"), want.times.capture_ns) << sequence;
    EXPECT_EQ(Stamp(t, "received_ns"), want.times.received_ns) << sequence;
    EXPECT_EQ(Stamp(t, "dequeued_ns"), want.times.dequeued_ns) << sequence;
    EXPECT_EQ(Stamp(t, "solved_ns"), want.times.solved_ns) << sequence;
    EXPECT_GE(Stamp(t, "sent_ns"), want.times.solved_ns) << sequence;
    EXPECT_GT(want.times.capture_ns, 0);
    EXPECT_EQ(pose.at("dof_count").get<int>(), num_dofs);
    ASSERT_EQ(want.dof_values.size(), static_cast<size_t>(num_dofs));
    EXPECT_EQ(pose.at("dof_first").get<double>(), want.dof_values.front()) << sequence;
    EXPECT_EQ(pose.at("dof_last").get<double>(), want.dof_values.back()) << sequence;
    EXPECT_EQ(pose.at("sites_valid").get<int>(), want.status.sites_valid) << sequence;
    const nlohmann::json& solver = pose.at("solver");
    EXPECT_EQ(solver.at("iterations").get<int>(), want.status.solver_iterations) << sequence;
    EXPECT_GT(want.status.solver_iterations, 0) << sequence;
    EXPECT_EQ(solver.at("final_cost").get<double>(), want.status.solver_final_cost) << sequence;
    EXPECT_EQ(solver.at("converged").get<bool>(), want.status.solver_converged) << sequence;
    EXPECT_EQ(pose.at("synth_total_s").get<double>(), want.status.synth_total_s) << sequence;
    ++checked;
  }
  EXPECT_EQ(checked, kPoses);
}

}  // namespace
}  // namespace posecast
