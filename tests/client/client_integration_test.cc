// The SDK, its C API and its tools against the real posecast-server process on loopback.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "posecast/client/client.h"
#include "posecast/client/posecast_c.h"
#include "posecast/core/bvh.h"
#include "tests/client/client_test_util.h"

namespace posecast::client {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;
using testing::ServerProcess;
using testing::WaitFor;

std::unique_ptr<Client> ConnectTo(const std::string& address, const std::string& token = "") {
  ClientOptions options;
  options.server = address;
  options.token = token;
  options.connect_timeout = seconds(10);
  options.reconnect.initial_delay = milliseconds(50);
  options.reconnect.max_delay = milliseconds(500);
  auto client = Client::Connect(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? *std::move(client) : nullptr;
}

// Publishes the simulated walk at about `rate_hz` from a background thread until stopped.
class BackgroundPublisher {
 public:
  BackgroundPublisher(Client* client, std::string actor, double rate_hz = 100.0,
                      std::string* error = nullptr)
      : thread_([this, client, actor = std::move(actor), rate_hz] {
          auto publisher = client->Publish(actor);
          if (!publisher.ok()) return;
          const auto& frames = testing::SimulatedWalk();
          const auto period = std::chrono::duration<double>(1.0 / rate_hz);
          auto next = std::chrono::steady_clock::now();
          for (uint64_t i = 0; !stop_; ++i) {
            if (!(*publisher)->Send(frames[i % frames.size()], i + 1, NowUnixNs()).ok()) break;
            sent_ = i + 1;
            next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
            std::this_thread::sleep_until(next);
          }
          (*publisher)->WaitForAcks(sent_, seconds(5));
          stats_ = (*publisher)->stats();
          (*publisher)->Finish().IgnoreError();
        }) {}
  ~BackgroundPublisher() { Stop(); }
  PublisherStats Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    return stats_;
  }
  uint64_t sent() const { return sent_; }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> sent_{0};
  PublisherStats stats_;
  std::thread thread_;
};

class ClientIntegrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess();
    std::string error;
    if (!server_->Start(&error)) {
      delete server_;
      server_ = nullptr;
      FAIL() << error;
    }
  }
  static void TearDownTestSuite() {
    delete server_;
    server_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(server_, nullptr) << "posecast-server did not start"; }
  static ServerProcess* server_;
};
ServerProcess* ClientIntegrationTest::server_ = nullptr;

TEST_F(ClientIntegrationTest, ConnectFailsFastOnAnUnusedPort) {
  ClientOptions options;
  options.server = "127.0.0.1:1";
  options.connect_timeout = milliseconds(300);
  auto client = Client::Connect(options);
  EXPECT_EQ(client.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(client.status().message(), HasSubstr("cannot reach posecast server at 127.0.0.1:1"));
}

TEST_F(ClientIntegrationTest, ReferenceSkeletonBuildsWithCoreAndMatchesTheDefault) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  auto skeleton = client->GetSkeleton("");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  EXPECT_EQ(skeleton->skeleton.num_joints(), 31);
  EXPECT_EQ(skeleton->skeleton.num_dofs(), 62);
  EXPECT_EQ(static_cast<int>(skeleton->rest_pose.size()), 62);
  EXPECT_TRUE(skeleton->skeleton.FindJoint("head").has_value());
  EXPECT_EQ(skeleton->actor, "");
}

TEST_F(ClientIntegrationTest, UnknownActorIsNotFound) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  EXPECT_EQ(client->GetActor("nobody-here").status().code(), absl::StatusCode::kNotFound);
  SubscribeOptions options;
  options.actor = "nobody-here";
  options.wait_for_actor = false;
  auto sub = client->Subscribe(options, [](const Pose&) {});
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(WaitFor([&] { return (*sub)->stats().finished; }, seconds(10)));
  EXPECT_EQ((*sub)->stats().last_error.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ((*sub)->stats().reconnects, 0);  // a permanent error is not retried
}

TEST_F(ClientIntegrationTest, ADeletedActorEndsItsSubscriptionsForGood) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  absl::StatusOr<ActorInfo> created = client->CreateActor("del-ann");
  ASSERT_TRUE(created.ok()) << created.status();
  EXPECT_EQ(created->name, "del-ann");
  EXPECT_GT(created->created_ns, 0);
  EXPECT_EQ(created->last_frame_ns, 0);
  absl::Status again = client->CreateActor("del-ann").status();
  EXPECT_EQ(again.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(again.message(), "CreateActor('del-ann'): actor 'del-ann' already exists");
  std::atomic<int> poses{0};
  SubscribeOptions options;
  options.actor = "del-ann";
  auto sub = client->Subscribe(options, [&](const Pose&) { ++poses; });
  ASSERT_TRUE(sub.ok()) << sub.status();
  {
    BackgroundPublisher publisher(client.get(), "del-ann");
    ASSERT_TRUE(WaitFor([&] { return poses >= 10; }, seconds(30))) << server_->log();
    absl::Status refused = client->DeleteActor("del-ann").status();
    EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_THAT(std::string(refused.message()), HasSubstr("stop its sensor agent first"));
  }
  ASSERT_TRUE(WaitFor([&] { return client->GetActor("del-ann")->publishers == 0; }, seconds(10)));
  absl::StatusOr<ActorInfo> info = client->GetActor("del-ann");
  ASSERT_TRUE(info.ok());
  EXPECT_GT(info->last_frame_ns, info->created_ns);

  absl::StatusOr<DeletedActor> deleted = client->DeleteActor("del-ann");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_FALSE(deleted->was_calibrated);
  EXPECT_EQ(deleted->calibration_json, "");
  EXPECT_EQ(deleted->subscribers_ended, 1);
  // The subscription ends with the reason and is not retried (the actor is gone, not away).
  ASSERT_TRUE(WaitFor([&] { return (*sub)->stats().finished; }, seconds(10)));
  EXPECT_EQ((*sub)->stats().last_error.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string((*sub)->stats().last_error.message()),
              HasSubstr("actor 'del-ann' was deleted"));
  EXPECT_EQ((*sub)->stats().reconnects, 0);
  EXPECT_EQ(client->GetActor("del-ann").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(client->DeleteActor("del-ann").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(ClientIntegrationTest, CallbackReceivesPosesInOrderWithClientSideGlobalTransforms) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  std::mutex mu;
  std::vector<Pose> poses;
  SubscribeOptions options;
  options.actor = "cb-alice";
  options.global_transforms = true;
  auto sub = client->Subscribe(options, [&](const Pose& pose) {
    std::lock_guard<std::mutex> lock(mu);
    poses.push_back(pose);
  });
  ASSERT_TRUE(sub.ok()) << sub.status();
  BackgroundPublisher publisher(client.get(), "cb-alice");
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(mu);
        return poses.size() >= 40;
      },
      seconds(30)))
      << server_->log();
  const PublisherStats published = publisher.Stop();
  EXPECT_EQ(published.rejected, 0u) << published.last_reject;
  // Wait for the tail, then check the whole stream.
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard<std::mutex> lock(mu);
        return !poses.empty() && poses.back().sequence == published.sent;
      },
      seconds(10)));
  (*sub)->Stop();
  auto skeleton = client->GetSkeleton("cb-alice");
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  GlobalPose reference(skeleton->skeleton);
  for (size_t i = 0; i < poses.size(); ++i) {
    const Pose& p = poses[i];
    if (i > 0) {
      ASSERT_GT(p.sequence, poses[i - 1].sequence) << "out of order at " << i;
    }
    EXPECT_EQ(p.actor, "cb-alice");
    EXPECT_EQ(p.missed, 0u);
    ASSERT_EQ(static_cast<int>(p.dof_values.size()), skeleton->skeleton.num_dofs());
    ASSERT_EQ(static_cast<int>(p.global_joints.size()), skeleton->skeleton.num_joints());
    EXPECT_FALSE(p.global_joints_from_server);
    EXPECT_GT(p.times.capture_ns, 0);
    EXPECT_GE(p.times.received_ns, p.times.capture_ns);
    EXPECT_GE(p.times.solved_ns, p.times.received_ns);
    EXPECT_GE(p.times.sent_ns, p.times.solved_ns);
    EXPECT_GE(p.times.client_received_ns, p.times.sent_ns);
    EXPECT_GT(p.latency_s, 0.0);
    ASSERT_TRUE(
        ForwardKinematics(skeleton->skeleton, std::span<const double>(p.dof_values), &reference));
    EXPECT_LT((p.global_joints[5].translation_m - reference.joints[5].translation_m).norm(), 1e-12);
    // The root transform the server sends is the root joint's global frame.
    EXPECT_LT((p.root.translation_m - reference.joints[0].translation_m).norm(), 1e-6);
  }
  const SubscriptionStats stats = (*sub)->stats();
  EXPECT_EQ(stats.poses, poses.size());
  EXPECT_EQ(stats.server_missed, 0u);
  EXPECT_EQ(stats.fk_failures, 0u);
  EXPECT_TRUE(stats.finished);
}

TEST_F(ClientIntegrationTest, ServerSentGlobalTransformsAgreeWithClientFk) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  SubscribeOptions options;
  options.actor = "srv-global";
  options.global_transforms = true;
  options.server_global_transforms = true;
  auto sub = client->SubscribePull(options);
  ASSERT_TRUE(sub.ok());
  BackgroundPublisher publisher(client.get(), "srv-global");
  std::optional<Pose> pose = (*sub)->Pop(seconds(30));
  ASSERT_TRUE(pose.has_value()) << server_->log();
  publisher.Stop();
  EXPECT_TRUE(pose->global_joints_from_server);
  auto skeleton = client->GetSkeleton("srv-global");
  ASSERT_TRUE(skeleton.ok());
  GlobalPose fk(skeleton->skeleton);
  ASSERT_TRUE(
      ForwardKinematics(skeleton->skeleton, std::span<const double>(pose->dof_values), &fk));
  ASSERT_EQ(pose->global_joints.size(), fk.joints.size());
  for (size_t j = 0; j < fk.joints.size(); ++j) {
    EXPECT_LT((pose->global_joints[j].translation_m - fk.joints[j].translation_m).norm(), 1e-6);
  }
}

TEST_F(ClientIntegrationTest, PullQueueDeliversAndDropsOldestWhenFull) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  SubscribeOptions options;
  options.actor = "pull-bob";
  options.pull_queue_capacity = 4;
  auto sub = client->SubscribePull(options);
  ASSERT_TRUE(sub.ok());
  EXPECT_FALSE((*sub)->Pop(milliseconds(20)).has_value());  // nothing published yet
  BackgroundPublisher publisher(client.get(), "pull-bob");
  std::optional<Pose> first = (*sub)->Pop(seconds(30));
  ASSERT_TRUE(first.has_value()) << server_->log();
  // Not popping while poses arrive: the queue keeps only the newest four.
  ASSERT_TRUE(WaitFor([&] { return (*sub)->stats().pull_dropped >= 5; }, seconds(20)));
  const PublisherStats published = publisher.Stop();
  // Let the last frames through synthesis and fan-out.
  uint64_t seen = 0;
  WaitFor(
      [&] {
        const uint64_t now = (*sub)->stats().poses;
        const bool settled = now == seen;
        seen = now;
        return settled;
      },
      seconds(5));
  std::this_thread::sleep_for(milliseconds(200));
  std::vector<uint64_t> sequences;
  while (auto p = (*sub)->Pop(milliseconds(50))) sequences.push_back(p->sequence);
  ASSERT_EQ(sequences.size(), 4u);
  for (size_t i = 1; i < sequences.size(); ++i) EXPECT_GT(sequences[i], sequences[i - 1]);
  EXPECT_EQ(sequences.back(), published.sent);
  EXPECT_GT(sequences.front(), first->sequence);
}

TEST_F(ClientIntegrationTest, SubscribeRejectsBadOptions) {
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  SubscribeOptions options;
  EXPECT_THAT(client->Subscribe(options, [](const Pose&) {}).status().message(),
              HasSubstr("actor is empty"));
  options.actor = "x";
  EXPECT_THAT(client->Subscribe(options, nullptr).status().message(),
              HasSubstr("callback is empty"));
  options.pull_queue_capacity = 0;
  EXPECT_THAT(client->SubscribePull(options).status().message(),
              HasSubstr("pull_queue_capacity must be > 0"));
}

TEST(ClientReconnectTest, SubscriptionResumesAfterServerRestart) {
  ServerProcess server;
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;
  auto client = ConnectTo(server.address());
  ASSERT_NE(client, nullptr);
  std::atomic<int> disconnects{0};
  SubscribeOptions options;
  options.actor = "phoenix";
  options.global_transforms = true;
  options.on_disconnect = [&](const absl::Status&) { ++disconnects; };
  auto sub = client->SubscribePull(options);
  ASSERT_TRUE(sub.ok());
  {
    BackgroundPublisher publisher(client.get(), "phoenix");
    ASSERT_TRUE((*sub)->Pop(seconds(30)).has_value()) << server.log();
  }
  server.Kill();
  ASSERT_TRUE(WaitFor([&] { return disconnects.load() >= 1; }, seconds(10)));
  while ((*sub)->Pop(milliseconds(0)).has_value()) {
  }
  ASSERT_TRUE(server.Start(&error)) << error;  // same port
  // The SDK rejoins by itself; a new agent publishes to the restarted server.
  auto publisher_client = ConnectTo(server.address());
  ASSERT_NE(publisher_client, nullptr);
  BackgroundPublisher publisher(publisher_client.get(), "phoenix");
  std::optional<Pose> pose = (*sub)->Pop(seconds(30));
  ASSERT_TRUE(pose.has_value()) << "no pose after the restart\n" << server.log();
  EXPECT_EQ(pose->actor, "phoenix");
  EXPECT_EQ(pose->global_joints.size(), 31u);
  const SubscriptionStats stats = (*sub)->stats();
  EXPECT_GE(stats.reconnects, 1);
  EXPECT_FALSE(stats.finished);
  EXPECT_TRUE(stats.connected);
  publisher.Stop();
}

TEST(ClientAuthTest, TokensAreSentAndMissingOnesFinishTheSubscription) {
  testing::TempDir dir;
  const std::string admin = "admin-token-0123456789";
  const std::string viewer = "viewer-token-0123456789";
  testing::WriteFile(dir.File("tokens"), "admin " + admin + "\nviewer " + viewer + "\n");
  ServerProcess server({"--tokens", dir.File("tokens")});
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;

  auto anonymous = ConnectTo(server.address());
  ASSERT_NE(anonymous, nullptr);
  EXPECT_EQ(anonymous->ListActors().status().code(), absl::StatusCode::kUnauthenticated);
  SubscribeOptions options;
  options.actor = "guarded";
  auto denied = anonymous->SubscribePull(options);
  ASSERT_TRUE(denied.ok());
  EXPECT_FALSE((*denied)->Pop(seconds(10)).has_value());
  EXPECT_TRUE((*denied)->stats().finished);
  EXPECT_EQ((*denied)->stats().last_error.code(), absl::StatusCode::kUnauthenticated);

  auto wrong = ConnectTo(server.address(), "not-a-valid-token-at-all");
  ASSERT_NE(wrong, nullptr);
  EXPECT_EQ(wrong->ListActors().status().code(), absl::StatusCode::kUnauthenticated);

  auto viewing = ConnectTo(server.address(), viewer);
  auto publishing = ConnectTo(server.address(), admin);
  ASSERT_NE(viewing, nullptr);
  ASSERT_NE(publishing, nullptr);
  EXPECT_TRUE(viewing->ListActors().ok());
  auto sub = viewing->SubscribePull(options);
  ASSERT_TRUE(sub.ok());
  BackgroundPublisher publisher(publishing.get(), "guarded");
  EXPECT_TRUE((*sub)->Pop(seconds(30)).has_value()) << server.log();
}

// ---- the C API against the server ----------------------------------------------------------

struct CCounter {
  std::atomic<int> poses{0};
  std::atomic<int> bad{0};
};

void CountPose(const posecast_pose* pose, void* user) {
  auto* c = static_cast<CCounter*>(user);
  if (pose->num_dofs != 62 || pose->dof_values == nullptr || pose->num_global_joints != 31)
    ++c->bad;
  ++c->poses;
}

TEST_F(ClientIntegrationTest, CApiListSkeletonSubscribeAndPop) {
  posecast_client_options options;
  posecast_client_options_init(&options);
  const std::string address = server_->address();
  options.server = address.c_str();
  posecast_client* client = nullptr;
  ASSERT_EQ(posecast_connect(&options, &client), POSECAST_OK) << posecast_last_error();

  posecast_skeleton* skeleton = nullptr;
  ASSERT_EQ(posecast_get_skeleton(client, nullptr, &skeleton), POSECAST_OK);
  EXPECT_EQ(posecast_skeleton_num_joints(skeleton), 31);
  EXPECT_EQ(posecast_skeleton_num_dofs(skeleton), 62);
  EXPECT_STREQ(posecast_skeleton_joint_name(skeleton, 0), "root");
  EXPECT_EQ(posecast_skeleton_joint_parent(skeleton, 0), -1);
  EXPECT_EQ(posecast_skeleton_joint_name(skeleton, 31), nullptr);
  EXPECT_STREQ(posecast_skeleton_dof_name(skeleton, 0), "root.tx");
  std::vector<double> rest(62, 0.0);
  std::vector<posecast_transform> globals(31);
  EXPECT_EQ(posecast_skeleton_forward_kinematics(skeleton, rest.data(), 61, globals.data(), 31),
            POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("expected 62 DOF values, got 61"));
  EXPECT_EQ(posecast_skeleton_forward_kinematics(skeleton, rest.data(), 62, globals.data(), 30),
            POSECAST_ERROR_OUT_OF_RANGE);
  EXPECT_EQ(posecast_skeleton_forward_kinematics(skeleton, rest.data(), 62, globals.data(), 31),
            POSECAST_OK);
  EXPECT_NEAR(globals[0].rotation.w, 1.0, 1e-12);
  posecast_skeleton_destroy(skeleton);

  EXPECT_EQ(posecast_get_skeleton(client, "no-such-actor", &skeleton), POSECAST_ERROR_NOT_FOUND);
  EXPECT_EQ(skeleton, nullptr);

  posecast_subscribe_options so;
  posecast_subscribe_options_init(&so);
  posecast_subscription* sub = nullptr;
  EXPECT_EQ(posecast_subscribe_pull(client, &so, &sub), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("options.actor is empty"));
  so.actor = "c-api";
  so.pull_queue_capacity = 0;
  EXPECT_EQ(posecast_subscribe_pull(client, &so, &sub), POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("pull_queue_capacity must be > 0, got 0"));
  EXPECT_EQ(posecast_subscribe(client, &so, nullptr, nullptr, &sub),
            POSECAST_ERROR_INVALID_ARGUMENT);
  posecast_subscribe_options_init(&so);
  so.actor = "c-api";
  so.global_transforms = 1;

  CCounter counter;
  posecast_subscription* callback_sub = nullptr;
  ASSERT_EQ(posecast_subscribe(client, &so, CountPose, &counter, &callback_sub), POSECAST_OK);
  posecast_pose pose;
  EXPECT_EQ(posecast_subscription_pop(callback_sub, 0, &pose), POSECAST_ERROR_WRONG_MODE);
  ASSERT_EQ(posecast_subscribe_pull(client, &so, &sub), POSECAST_OK);
  EXPECT_EQ(posecast_subscription_pop(sub, 10, &pose), POSECAST_ERROR_TIMEOUT);
  EXPECT_THAT(posecast_last_error(), HasSubstr("no pose within 10 ms"));

  auto cpp_client = ConnectTo(address);
  ASSERT_NE(cpp_client, nullptr);
  BackgroundPublisher publisher(cpp_client.get(), "c-api");
  ASSERT_EQ(posecast_subscription_pop(sub, 30000, &pose), POSECAST_OK) << posecast_last_error();
  EXPECT_STREQ(pose.actor, "c-api");
  EXPECT_EQ(pose.num_dofs, 62);
  EXPECT_EQ(pose.num_global_joints, 31);
  EXPECT_GT(pose.latency_s, 0.0);
  EXPECT_GT(pose.capture_ns, 0);
  EXPECT_EQ(posecast_subscription_wait_connected(sub, 1000), POSECAST_OK);
  ASSERT_TRUE(WaitFor([&] { return counter.poses.load() >= 5; }, seconds(30)));
  posecast_subscription_destroy(callback_sub);  // no callback after this returns
  const int after_destroy = counter.poses.load();
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(counter.poses.load(), after_destroy);
  EXPECT_EQ(counter.bad.load(), 0);
  posecast_subscription_stats stats;
  ASSERT_EQ(posecast_subscription_stats_get(sub, &stats), POSECAST_OK);
  EXPECT_GE(stats.poses, 1u);
  EXPECT_EQ(stats.finished, 0);

  posecast_actor_list* list = nullptr;
  ASSERT_EQ(posecast_list_actors(client, &list), POSECAST_OK);
  bool found = false;
  for (int i = 0; i < posecast_actor_list_size(list); ++i) {
    found |= std::string(posecast_actor_list_name(list, i)) == "c-api";
  }
  EXPECT_TRUE(found);
  EXPECT_EQ(posecast_actor_list_name(list, posecast_actor_list_size(list)), nullptr);
  posecast_actor_list_destroy(list);
  publisher.Stop();
  posecast_subscription_destroy(sub);
  posecast_client_destroy(client);
}

// ---- the tools ----------------------------------------------------------------------------

TEST_F(ClientIntegrationTest, SubToolCountJsonBvhAndPng) {
  testing::TempDir dir;
  auto client = ConnectTo(server_->address());
  ASSERT_NE(client, nullptr);
  testing::ChildProcess sub(
      {POSECAST_SUB_BIN, "--server", server_->address(), "--actor", "sub-tool", "--count", "25",
       "--seconds", "60", "--json", dir.File("out.json"), "--bvh", dir.File("out.bvh"), "--png",
       dir.File("out.png"), "--quiet"},
      dir.File("sub.log"));
  BackgroundPublisher publisher(client.get(), "sub-tool");
  const int code = sub.Wait(seconds(90));
  publisher.Stop();
  const std::string log = testing::ReadFile(dir.File("sub.log"));
  ASSERT_EQ(code, 0) << log;
  EXPECT_THAT(log, HasSubstr("sub-tool: 25 poses"));

  const auto json = nlohmann::json::parse(testing::ReadFile(dir.File("out.json")));
  EXPECT_EQ(json["actor"], "sub-tool");
  EXPECT_EQ(json["poses"], 25);
  ASSERT_EQ(json["frames"].size(), 25u);
  for (const char* key : {"p50", "p90", "p99", "max"})
    EXPECT_TRUE(json["latency_ms"].contains(key));
  uint64_t previous = 0;
  for (const auto& f : json["frames"]) {
    EXPECT_GT(f["latency_ms"].get<double>(), 0.0);
    EXPECT_GT(f["sequence"].get<uint64_t>(), previous);
    previous = f["sequence"].get<uint64_t>();
  }
  auto bvh = ReadBvh(dir.File("out.bvh"));
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  // 25 poses, plus the frames interpolated where the publisher's capture times left a gap (a
  // stall of this shared machine), which posecast-sub reports.
  int filled = 0;
  if (const size_t at = log.find("--bvh: "); at != std::string::npos) {
    filled = std::atoi(log.c_str() + at + 7);
    EXPECT_THAT(log, HasSubstr("missing poses interpolated to keep the capture timeline"));
  }
  EXPECT_EQ(bvh->num_frames(), 25 + filled);
  EXPECT_EQ(bvh->skeleton.num_joints(), 31);
  const std::string png = testing::ReadFile(dir.File("out.png"));
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

TEST_F(ClientIntegrationTest, SubToolRejectsBadFlags) {
  std::string output;
  EXPECT_EQ(testing::RunProcess({POSECAST_SUB_BIN, "--actor", "x"}, &output, seconds(20)), 1);
  EXPECT_THAT(output, HasSubstr("--server is required"));
  EXPECT_EQ(testing::RunProcess({POSECAST_SUB_BIN, "--server", server_->address(), "--actor", "x",
                                 "--count", "zero"},
                                &output, seconds(20)),
            1);
  EXPECT_THAT(output, HasSubstr("--count: expected an integer, got 'zero'"));
}

TEST_F(ClientIntegrationTest, BenchToolWritesTheReport) {
  testing::TempDir dir;
  std::string output;
  const int code = testing::RunProcess(
      {POSECAST_BENCH_BIN, "--server", server_->address(), "--actors", "2", "--subscribers", "2",
       "--rate", "40", "--seconds", "1", "--warmup", "0.5", "--json", dir.File("bench.json")},
      &output, seconds(120));
  ASSERT_EQ(code, 0) << output;
  const auto json = nlohmann::json::parse(testing::ReadFile(dir.File("bench.json")));
  for (const char* key : {"p50", "p90", "p99", "max"}) {
    ASSERT_TRUE(json["latency_ms"].contains(key)) << key;
    EXPECT_GT(json["latency_ms"][key].get<double>(), 0.0) << key;
  }
  EXPECT_LE(json["latency_ms"]["p50"].get<double>(), json["latency_ms"]["p99"].get<double>());
  for (const char* stage : {"ingest", "queue_wait", "solve", "fanout", "delivery", "end_to_end"}) {
    ASSERT_TRUE(json["stages"].contains(stage)) << stage;
    for (const char* key : {"p50", "p90", "p99", "max"}) {
      EXPECT_TRUE(json["stages"][stage].contains(key)) << stage << " " << key;
    }
  }
  // About 1.5 s at 40 Hz for each of 2 actors.
  EXPECT_GE(json["frames_published"].get<int>(), 2 * 40);
  ASSERT_EQ(json["subscribers"].size(), 4u);
  for (const auto& s : json["subscribers"]) {
    EXPECT_GT(s["delivered"].get<int>(), 0);
    EXPECT_TRUE(s.contains("missed"));
    EXPECT_EQ(s["rejected"].get<int>(), 0);
  }
  EXPECT_EQ(testing::RunProcess(
                {POSECAST_BENCH_BIN, "--server", "10.1.2.3:50051", "--actors", "1", "--subscribers",
                 "1", "--rate", "40", "--seconds", "1", "--json", dir.File("x.json")},
                &output, seconds(20)),
            1);
  EXPECT_THAT(output, HasSubstr("--server must be a loopback address"));
}

// A token file rotated while the client runs: the next calls use the new token, and the
// subscription the server ends for the revoked one (its tokens reloaded) resumes with the new
// token by itself; a client whose file still holds the revoked token finishes, as before.
TEST(ClientAuthTest, ARotatedTokenFileIsPickedUpWithoutANewClient) {
  testing::TempDir dir;
  const std::string admin = "admin-token-0123456789";
  const std::string old_viewer = "old-viewer-token-012345";
  const std::string new_viewer = "new-viewer-token-012345";
  const std::string stale_viewer = "stale-viewer-token-0123";
  testing::WriteFile(dir.File("tokens"), "admin " + admin + "\nviewer " + old_viewer + "\nviewer " +
                                             stale_viewer + "\n");
  testing::WriteFile(dir.File("viewer.token"), old_viewer + "\n");
  testing::WriteFile(dir.File("stale.token"), stale_viewer + "\n");
  ServerProcess server({"--tokens", dir.File("tokens")});
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;

  ClientOptions options;
  options.server = server.address();
  options.token_file = dir.File("viewer.token");
  options.reconnect.initial_delay = milliseconds(50);
  auto viewing = Client::Connect(options);
  ASSERT_TRUE(viewing.ok()) << viewing.status();
  options.token_file = dir.File("stale.token");
  auto stale = Client::Connect(options);
  ASSERT_TRUE(stale.ok()) << stale.status();
  auto publishing = ConnectTo(server.address(), admin);
  ASSERT_NE(publishing, nullptr);
  SubscribeOptions subscribe;
  subscribe.actor = "rotating";
  subscribe.wait_for_actor = true;
  auto sub = (*viewing)->SubscribePull(subscribe);
  auto stale_sub = (*stale)->SubscribePull(subscribe);
  ASSERT_TRUE(sub.ok() && stale_sub.ok());
  BackgroundPublisher publisher(publishing.get(), "rotating");
  ASSERT_TRUE((*sub)->Pop(seconds(30)).has_value()) << server.log();
  ASSERT_TRUE((*stale_sub)->Pop(seconds(30)).has_value()) << server.log();

  // Rotation: the viewer's file gets the new token; the server drops both old viewer tokens.
  testing::WriteFile(dir.File("viewer.token"), new_viewer + "\n");
  testing::WriteFile(dir.File("tokens"), "admin " + admin + "\nviewer " + new_viewer + "\n");
  server.Signal(SIGHUP);
  const auto deadline = std::chrono::steady_clock::now() + seconds(30);
  while ((*sub)->stats().reconnects < 1 && std::chrono::steady_clock::now() < deadline) {
    (*sub)->Pop(std::chrono::milliseconds(100));
  }
  SubscriptionStats stats = (*sub)->stats();
  EXPECT_GE(stats.reconnects, 1) << server.log();
  EXPECT_EQ(stats.last_error.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_THAT(std::string(stats.last_error.message()), ::testing::HasSubstr("revoked"));
  ASSERT_TRUE((*sub)->Pop(seconds(30)).has_value()) << server.log();  // after the reconnect
  EXPECT_FALSE((*sub)->stats().finished);
  EXPECT_TRUE((*viewing)->ListActors().ok());  // unary calls use the new token too

  while ((*stale_sub)->Pop(std::chrono::milliseconds(100)).has_value()) {
  }
  EXPECT_TRUE((*stale_sub)->stats().finished);
  EXPECT_EQ((*stale_sub)->stats().last_error.code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ((*stale)->ListActors().status().code(), absl::StatusCode::kUnauthenticated);

  // A token file that cannot be read is a Connect error naming it.
  options.token_file = dir.File("missing.token");
  auto missing = Client::Connect(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(std::string(missing.status().message()), ::testing::HasSubstr("missing.token"));
  options.token = "both-given-0123456789";
  EXPECT_EQ(Client::Connect(options).status().message(),
            "client: give token or token_file, not both");
  publisher.Stop();
}

}  // namespace
}  // namespace posecast::client
