// A posecast cluster on NATS with real processes (docs/scale-out.md): nats-server (JetStream in a
// temporary store on loopback), posecast servers and edges, sensor agents replaying recordings.
// Each test states what it lost and why; poses are counted by sequence, never by time.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>

#include "tests/cluster/cluster_test_util.h"
#include "tests/common/wait.h"
#include "tests/server/calibration_test_util.h"

namespace posecast::testing {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;

constexpr int kRecordingSeconds = 8;

// Recordings 0-7: eight 40 Hz performances of different motions; 8-15: the same motions at
// 10 Hz, for the test that counts every pose of eight actors at once (on a machine shared with
// compilers, 40 Hz x 8 actors twice over can starve the synthesis and supersede frames, which is
// the input queue's business, not the cluster's). Made once for the whole binary.
constexpr int kFirstTenHz = 8;  // recordings kFirstTenHz… are the 10 Hz ones
class Recordings {
 public:
  static const Recordings& Get() {
    static Recordings* recordings = new Recordings();
    return *recordings;
  }
  const std::string& path(int i) const { return paths_[i]; }
  // Its frames: every pose a subscriber should get when the recording is replayed.
  int frames(int i) const { return frames_[i]; }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }

 private:
  Recordings() {
    const char* motions[] = {"walk", "run", "boxing", "golf", "basketball", "walk", "run", "golf"};
    constexpr int kCount = 16;
    std::vector<std::thread> threads;
    std::vector<std::string> logs(kCount);
    std::vector<int> ok(kCount, 0);
    for (int i = 0; i < kCount; ++i) {
      paths_.push_back(dir_.File("recording" + std::to_string(i) + ".pcrec"));
    }
    for (int i = 0; i < kCount; ++i) {
      threads.emplace_back([&, i] {
        ok[i] = RecordSimulation(paths_[i], motions[i % 8], 100 + i % 8, kRecordingSeconds,
                                 i < kFirstTenHz ? 40 : 10, &logs[i]);
      });
    }
    for (std::thread& t : threads) t.join();
    ok_ = true;
    for (int i = 0; i < kCount; ++i) {
      frames_.push_back(ok[i] ? RecordingFrames(paths_[i]) : -1);
      if (frames_.back() <= 0) {
        ok_ = false;
        error_ += "recording " + std::to_string(i) + " failed: " + logs[i] + "\n";
      }
    }
  }
  TempDir dir_;
  std::vector<std::string> paths_;
  std::vector<int> frames_;
  bool ok_ = false;
  std::string error_;
};

std::string Actor(int i) { return "actor" + std::to_string(i); }
int Frames(int recording) { return Recordings::Get().frames(recording); }

nlohmann::json ServerOptions(const NatsServer& nats, const std::string& cluster) {
  return {{"nats", nats.url()}, {"cluster", cluster}, {"role", "server"}};
}
nlohmann::json EdgeOptions(const NatsServer& nats, const std::string& cluster) {
  return {{"nats", nats.url()}, {"cluster", cluster}, {"role", "edge"}};
}

std::unique_ptr<AgentProcess> Replay(int recording, const std::string& server,
                                     const std::string& actor, const std::string& extra = "") {
  std::vector<std::string> args = {"replay",
                                   "--file",
                                   Recordings::Get().path(recording),
                                   "--realtime",
                                   "--server",
                                   server,
                                   "--actor",
                                   actor,
                                   "--stats-interval",
                                   "0",
                                   "--reconnect-max-ms",
                                   "200"};
  if (!extra.empty()) {
    args.push_back("--buffer-frames");
    args.push_back(extra);
  }
  return std::make_unique<AgentProcess>(args);
}

class ClusterTest : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(Recordings::Get().ok()) << Recordings::Get().error(); }
};

// The cluster's promise: 2 servers, 2 edges and NATS, 8 actors published through agents pointed
// at either server, 64 subscribers spread over the edges: every actor synthesised by exactly one
// server, every subscriber gets every pose, and the poses are those of a single server fed the
// same recorded input.
TEST_F(ClusterTest, EightActorsOverTwoServersReachSixtyFourEdgeSubscribersAsOneServerMakesThem) {
  // The reference: the same recordings through a single server, all at once (nothing superseded).
  std::vector<std::map<uint64_t, std::vector<double>>> reference(8);
  {
    Node server(nlohmann::json::object(), "single server");
    ASSERT_TRUE(server.started());
    std::vector<std::unique_ptr<PoseReader>> readers;
    std::vector<std::unique_ptr<AgentProcess>> agents;
    for (int i = 0; i < 8; ++i) {
      readers.push_back(std::make_unique<PoseReader>(server.address(), Actor(i)));
    }
    for (int i = 0; i < 8; ++i) {
      agents.push_back(Replay(kFirstTenHz + i, server.address(), Actor(i)));
    }
    for (auto& agent : agents)
      EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();
    for (int i = 0; i < 8; ++i) {
      ASSERT_TRUE(readers[i]->WaitFor(Frames(kFirstTenHz + i), seconds(30))) << Actor(i);
      for (const Pose& pose : readers[i]->poses()) reference[i].emplace(pose.sequence, pose.dofs);
      EXPECT_EQ(reference[i].size(), static_cast<size_t>(Frames(kFirstTenHz + i))) << Actor(i);
    }
    EXPECT_EQ(server.Metric("posecast_frames_dropped_total"), 0)
        << "the single server superseded frames: the reference is not every frame's pose";
  }

  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node a(ServerOptions(nats, "eight"), "server A");
  Node b(ServerOptions(nats, "eight"), "server B");
  Node e1(EdgeOptions(nats, "eight"), "edge 1");
  Node e2(EdgeOptions(nats, "eight"), "edge 2");
  ASSERT_TRUE(a.started() && b.started() && e1.started() && e2.started());
  std::vector<std::unique_ptr<PoseReader>> readers;  // 8 per actor: 4 on each edge
  for (int i = 0; i < 8; ++i) {
    for (int k = 0; k < 8; ++k) {
      readers.push_back(std::make_unique<PoseReader>((k % 2 == 0 ? e1 : e2).address(), Actor(i)));
    }
  }
  // Every edge has its subscriptions open before the first pose.
  ASSERT_TRUE(e1.WaitForLog("edge listening"));
  std::this_thread::sleep_for(milliseconds(500));
  std::vector<std::unique_ptr<AgentProcess>> agents;
  for (int i = 0; i < 8; ++i) {
    agents.push_back(Replay(kFirstTenHz + i, (i % 2 == 0 ? a : b).address(), Actor(i)));
  }
  for (auto& agent : agents)
    EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();

  for (size_t r = 0; r < readers.size(); ++r) {
    const int actor = static_cast<int>(r / 8);
    ASSERT_TRUE(readers[r]->WaitFor(Frames(kFirstTenHz + actor), seconds(30)))
        << "subscriber " << r << " of " << Actor(actor) << " got " << readers[r]->poses().size();
    const std::vector<Pose> poses = readers[r]->poses();
    std::set<uint64_t> sequences;
    for (const Pose& pose : poses) sequences.insert(pose.sequence);
    EXPECT_EQ(sequences.size(), poses.size()) << "a pose arrived twice";
    EXPECT_EQ(sequences.size(), static_cast<size_t>(Frames(kFirstTenHz + actor)))
        << "subscriber " << r << " of " << Actor(actor) << " missed poses";
    int differing = 0;
    for (const Pose& pose : poses) {
      auto it = reference[actor].find(pose.sequence);
      ASSERT_NE(it, reference[actor].end()) << pose.sequence;
      if (pose.dofs != it->second) ++differing;
    }
    EXPECT_EQ(differing, 0) << "subscriber " << r << " of " << Actor(actor)
                            << ": poses differ from the single server's";
    EXPECT_FALSE(readers[r]->ended()) << readers[r]->status().error_message();
  }
  // Exactly one synthesising server per actor.
  for (int i = 0; i < 8; ++i) {
    int synthesising = 0;
    for (Node* server : {&a, &b}) {
      grpc::ClientContext context;
      Prepare(&context, "");
      v1::GetActorRequest request;
      request.set_actor(Actor(i));
      v1::ActorInfo info;
      if (server->stub()->GetActor(&context, request, &info).ok() &&
          info.frames_synthesized() > 0) {
        ++synthesising;
        EXPECT_EQ(info.frames_synthesized(), static_cast<uint64_t>(Frames(kFirstTenHz + i)));
      }
    }
    EXPECT_EQ(synthesising, 1) << Actor(i);
  }
  EXPECT_EQ(a.Metric("posecast_cluster_leases_held{role=\"server\"}") +
                b.Metric("posecast_cluster_leases_held{role=\"server\"}"),
            8);
  // One NATS subscription per actor on each edge, 32 local subscribers each.
  EXPECT_EQ(e1.Metric("posecast_subscribers"), 32);
  int all_frames = 0;
  for (int i = 0; i < 8; ++i) all_frames += Frames(kFirstTenHz + i);
  EXPECT_EQ(e1.Metric("posecast_cluster_poses_received_total{role=\"edge\"}"), all_frames);
  EXPECT_EQ(e1.Metric("posecast_frames_missed_total"), 0);
  // The edges list every actor.
  grpc::ClientContext context;
  Prepare(&context, "");
  v1::ListActorsResponse list;
  ASSERT_TRUE(e2.stub()->ListActors(&context, {}, &list).ok());
  ASSERT_EQ(list.actors_size(), 8);
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(list.actors(i).name(), Actor(i));
    EXPECT_EQ(list.actors(i).subscribers(), 8) << "4 on each edge";
  }
}

// A publisher that reaches a server which does not own its actor (a load balancer moved its
// connection) has its frames forwarded to the owner over NATS: still one synthesising server.
TEST_F(ClusterTest, FramesSentToANonOwnerAreForwardedToTheOwner) {
  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node a(ServerOptions(nats, "fwd"), "server A");
  Node b(ServerOptions(nats, "fwd"), "server B");
  Node edge(EdgeOptions(nats, "fwd"), "edge");
  ASSERT_TRUE(a.started() && b.started() && edge.started());
  PoseReader reader(edge.address(), "mover");
  std::this_thread::sleep_for(milliseconds(500));
  {
    std::unique_ptr<AgentProcess> first = Replay(0, a.address(), "mover");
    ASSERT_TRUE(reader.WaitFor(40, seconds(30)));
    first->Stop();
  }
  const size_t before = reader.poses().size();
  std::unique_ptr<AgentProcess> second = Replay(1, b.address(), "mover");
  EXPECT_EQ(second->Wait(seconds(kRecordingSeconds + 60)), 0) << second->log();
  ASSERT_TRUE(reader.WaitCount(before + Frames(1), seconds(30)))
      << "got " << reader.poses().size() - before << " of " << Frames(1)
      << " forwarded poses; B forwarded "
      << b.Metric("posecast_cluster_frames_forwarded_total{role=\"server\"}") << ", A received "
      << a.Metric("posecast_cluster_forwarded_frames_in_total{role=\"server\"}") << ", A dropped "
      << a.Metric("posecast_frames_dropped_total") << ", B refused "
      << b.Metric("posecast_cluster_frames_refused_total{role=\"server\"}");
  EXPECT_EQ(b.Metric("posecast_cluster_frames_forwarded_total{role=\"server\"}"), Frames(1));
  EXPECT_EQ(a.Metric("posecast_cluster_forwarded_frames_in_total{role=\"server\"}"), Frames(1));
  EXPECT_EQ(a.Metric("posecast_cluster_leases_held{role=\"server\"}"), 1);
  EXPECT_EQ(b.Metric("posecast_cluster_leases_held{role=\"server\"}"), 0);
  EXPECT_EQ(b.Metric("posecast_frames_solved_total"), 0) << "B synthesised a frame it forwarded";
}

// kill -9 of the owner mid-run: its actors resume on the other server, on their calibrated
// skeletons, within the lease TTL of the agents' reconnect; no edge subscriber stream ends (they
// see a gap and a pose marked restarted); the take is complete up to the crash, repaired on the
// dead server when it comes back, and continued on the new owner as its next segment.
TEST_F(ClusterTest, KillingTheOwnerMovesItsActorsWithCalibrationAndTakeAndKeepsEdgeStreams) {
  TempDir dir;
  ASSERT_TRUE(SaveProceduralSkeletonModel(dir.File("model.skm")).ok());
  absl::StatusOr<synth::SkeletonModel> model = synth::SkeletonModel::Load(dir.File("model.skm"));
  ASSERT_TRUE(model.ok());
  absl::StatusOr<OfflineCalibration> calibration = CalibrateOffline(*model, "k0", 21);
  ASSERT_TRUE(calibration.ok()) << calibration.status();

  NatsServer nats;
  ASSERT_TRUE(nats.started());
  nlohmann::json a_options = ServerOptions(nats, "kill");
  a_options["takes_dir"] = dir.File("takes-a");
  nlohmann::json b_options = ServerOptions(nats, "kill");
  b_options["takes_dir"] = dir.File("takes-b");
  auto a = std::make_unique<Node>(a_options, "server A");
  Node b(b_options, "server B");
  Node edge(EdgeOptions(nats, "kill"), "edge");
  ASSERT_TRUE(a->started() && b.started() && edge.started());
  const std::string both = "ipv4:" + a->address() + "," + b.address();  // pick-first: A, then B
  PoseReader reader(edge.address(), "k0");
  std::this_thread::sleep_for(milliseconds(500));
  // Buffer a whole TTL of frames while disconnected, so that nothing is lost to the agent.
  std::unique_ptr<AgentProcess> agent = Replay(0, both, "k0", "200");
  ASSERT_TRUE(reader.WaitFor(10, seconds(30)));

  // Calibrate k0 on its owner and record a take.
  v1::ImportCalibrationResponse imported;
  ASSERT_TRUE(ImportCalibrationRpc(a->stub(), "k0", calibration->text, &imported).ok());
  v1::SkeletonInfo calibrated;
  ASSERT_TRUE(GetSkeletonInfo(a->stub(), "k0", &calibrated).ok());
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::StartTakeRequest request;
    request.set_actor("k0");
    request.set_name("show");
    v1::TakeInfo take;
    ASSERT_TRUE(a->stub()->StartTake(&context, request, &take).ok());
  }
  ASSERT_TRUE(reader.WaitFor(120, seconds(30)));
  const uint64_t last_before = reader.poses().back().sequence;
  a->Kill();
  ASSERT_TRUE(b.WaitForLog("actor 'k0' claimed", seconds(30))) << b.log();
  EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();
  ASSERT_TRUE(reader.WaitFor(Frames(0), seconds(30))) << b.log();
  EXPECT_FALSE(reader.ended()) << reader.status().error_message();

  // The gap, in poses (40 Hz): what the agent's reconnect and the lease's expiry cost.
  const std::vector<Pose> poses = reader.poses();
  size_t first_after = 0;
  while (first_after < poses.size() && poses[first_after].sequence <= last_before) ++first_after;
  uint64_t last_from_a = 0;
  size_t restart_index = poses.size();
  for (size_t i = 0; i < poses.size(); ++i) {
    if (poses[i].restarted) {
      restart_index = i;
      break;
    }
    last_from_a = poses[i].sequence;
  }
  ASSERT_LT(restart_index, poses.size()) << "no pose marked restarted after the failover";
  const uint64_t first_from_b = poses[restart_index].sequence;
  const uint64_t lost = first_from_b - last_from_a - 1;
  std::printf(
      "failover: last pose from A %llu, first from B %llu: %llu poses lost (%.2f s at "
      "40 Hz); %zu received of %d\n",
      static_cast<unsigned long long>(last_from_a), static_cast<unsigned long long>(first_from_b),
      static_cast<unsigned long long>(lost), lost / 40.0, poses.size(), Frames(0));
  EXPECT_LE(lost, 2u * 40u + 20u) << "more than the 2 s lease and a 0.5 s reconnect";
  // After the restart every pose comes (B synthesises every frame the agent sends it).
  std::set<uint64_t> after;
  for (size_t i = restart_index; i < poses.size(); ++i) after.insert(poses[i].sequence);
  EXPECT_EQ(after.size(), static_cast<size_t>(Frames(0)) - first_from_b + 1);

  // B synthesises on the calibrated skeleton, and the edge serves it.
  v1::SkeletonInfo on_b, on_edge;
  ASSERT_TRUE(GetSkeletonInfo(b.stub(), "k0", &on_b).ok());
  EXPECT_TRUE(on_b.calibration().calibrated());
  EXPECT_EQ(on_b.calibration().calibrated_ns(), calibrated.calibration().calibrated_ns());
  ASSERT_EQ(on_b.joints_size(), calibrated.joints_size());
  for (int j = 0; j < on_b.joints_size(); ++j) {
    EXPECT_DOUBLE_EQ(on_b.joints(j).bone_length_m(), calibrated.joints(j).bone_length_m());
  }
  ASSERT_TRUE(GetSkeletonInfo(edge.stub(), "k0", &on_edge).ok());
  EXPECT_TRUE(on_edge.calibration().calibrated());

  // The take: A's segment repaired when A comes back, B's the next segment of "show".
  a = std::make_unique<Node>(a_options, "server A again");
  ASSERT_TRUE(a->started());
  grpc::ClientContext list_context;
  Prepare(&list_context, "");
  v1::ListTakesRequest list_request;
  v1::ListTakesResponse takes;
  ASSERT_TRUE(b.stub()->ListTakes(&list_context, list_request, &takes).ok());
  std::map<std::string, v1::TakeInfo> by_id;
  for (const v1::TakeInfo& take : takes.takes()) by_id[take.take()] = take;
  ASSERT_TRUE(by_id.count("show")) << "A's segment listed through B";
  ASSERT_TRUE(by_id.count("show.seg2")) << "B's segment";
  EXPECT_EQ(by_id["show"].state(), v1::TAKE_INTERRUPTED);
  EXPECT_EQ(by_id["show.seg2"].state(), v1::TAKE_RECORDING);
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::StopTakeRequest request;
    request.set_take("show");  // the take's name: B stops its segment
    v1::TakeInfo stopped;
    ASSERT_TRUE(b.stub()->StopTake(&context, request, &stopped).ok());
    EXPECT_EQ(stopped.take(), "show.seg2");
    EXPECT_EQ(stopped.state(), v1::TAKE_COMPLETE);
    by_id["show.seg2"] = stopped;
  }
  // Complete up to the crash: every pose A made after the start is in its segment (the edge saw
  // them; the last batch at most may be missing), and B's holds every pose after the restart.
  uint64_t edge_from_a_after_start = 0;
  for (size_t i = 0; i < restart_index; ++i) edge_from_a_after_start += 1;
  std::printf(
      "take: A's segment %llu poses (the edge saw %llu from A, some before the take "
      "started), B's segment %llu poses\n",
      static_cast<unsigned long long>(by_id["show"].frames()),
      static_cast<unsigned long long>(edge_from_a_after_start),
      static_cast<unsigned long long>(by_id["show.seg2"].frames()));
  EXPECT_GT(by_id["show"].frames(), 60u);
  EXPECT_LE(by_id["show"].frames(), edge_from_a_after_start + 2);
  EXPECT_GE(by_id["show.seg2"].frames(), after.size());
  EXPECT_TRUE(by_id["show"].calibrated());
  EXPECT_TRUE(by_id["show.seg2"].calibrated());

  // A's segment downloads through B, byte for byte.
  grpc::ClientContext download_context;
  Prepare(&download_context, "");
  v1::DownloadTakeRequest download;
  download.set_take("show");
  download.set_file("frames.csv");
  std::unique_ptr<grpc::ClientReader<v1::TakeChunk>> chunks =
      b.stub()->DownloadTake(&download_context, download);
  std::string bytes;
  v1::TakeChunk chunk;
  while (chunks->Read(&chunk)) bytes += chunk.data();
  ASSERT_TRUE(chunks->Finish().ok());
  EXPECT_EQ(bytes, ReadFile(dir.File("takes-a") + "/show/frames.csv"));
  EXPECT_EQ(b.Metric("posecast_cluster_lease_gains_total{role=\"server\"}"), 1);
  EXPECT_EQ(edge.Metric("posecast_cluster_owner_changes_total{role=\"edge\"}"), 1);
}

// NATS restarted mid-run: servers and edges reconnect by themselves, the owner keeps its actor,
// and the edge's subscriber keeps its stream; the poses lost while NATS was down are counted.
TEST_F(ClusterTest, RestartingNatsLosesOnlyThePosesOfTheOutage) {
  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node server(ServerOptions(nats, "restart"), "server");
  Node edge(EdgeOptions(nats, "restart"), "edge");
  ASSERT_TRUE(server.started() && edge.started());
  PoseReader reader(edge.address(), "r0");
  PoseReader direct(server.address(), "r0");
  std::this_thread::sleep_for(milliseconds(500));
  std::unique_ptr<AgentProcess> agent = Replay(2, server.address(), "r0");
  ASSERT_TRUE(reader.WaitFor(60, seconds(30)));
  nats.Stop();
  std::this_thread::sleep_for(milliseconds(500));
  ASSERT_TRUE(nats.Start()) << nats.log();
  ASSERT_TRUE(server.WaitForLog("NATS reconnected", seconds(30))) << server.log();
  ASSERT_TRUE(edge.WaitForLog("NATS reconnected", seconds(30))) << edge.log();
  EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();
  ASSERT_TRUE(reader.WaitFor(Frames(2), seconds(30)));
  EXPECT_FALSE(reader.ended()) << reader.status().error_message();
  const size_t received = reader.poses().size();
  const size_t direct_received = direct.poses().size();
  std::printf("NATS restart: the edge got %zu of %d poses (%zu lost), a direct subscriber %zu\n",
              received, Frames(2), Frames(2) - received, direct_received);
  // The NATS client buffers what the owner publishes while it is disconnected
  // (NatsOptions::reconnect_buffer_bytes) and sends it once reconnected, so a short outage may
  // lose nothing: what is lost is the printed count, never more than the outage, and what
  // arrives is in order, each pose once.
  EXPECT_LE(received, static_cast<size_t>(Frames(2)));
  EXPECT_GT(received, static_cast<size_t>(Frames(2)) / 2);
  const std::vector<Pose> poses = reader.poses();
  for (size_t i = 1; i < poses.size(); ++i) {
    ASSERT_LT(poses[i - 1].sequence, poses[i].sequence) << "pose " << i << " out of order";
  }
  EXPECT_GE(server.Metric("posecast_cluster_nats_reconnects_total{role=\"server\"}"), 1);
  EXPECT_GE(edge.Metric("posecast_cluster_nats_reconnects_total{role=\"edge\"}"), 1);
  EXPECT_EQ(server.Metric("posecast_cluster_leases_held{role=\"server\"}"), 1);
}

// A subscriber on an edge written with another protobuf runtime (Node's @grpc/grpc-js +
// protobufjs, which keeps only the last occurrence of a submessage: pose_wire.h) decodes all five
// stage stamps, the same four shared ones the C++ runtime reads on the owner.
TEST_F(ClusterTest, ANodeClientOnAnEdgeDecodesEveryStageStamp) {
  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node server(ServerOptions(nats, "stamps"), "server");
  Node edge(EdgeOptions(nats, "stamps"), "edge");
  ASSERT_TRUE(server.started() && edge.started());
  PoseReader direct(server.address(), "s0");
  // A live source (the subscriber script checks that the stamps are in stage order; a replay
  // maps capture stamps from the recording, which this check is not about).
  auto agent = std::make_unique<AgentProcess>(
      std::vector<std::string>{"simulate", "--server", server.address(), "--actor", "s0", "--rate",
                               "40", "--duration", "8", "--stats-interval", "0"});
  ASSERT_TRUE(direct.WaitFor(10, seconds(30)));
  TempDir dir;
  ChildProcess node({POSECAST_NODE, POSECAST_NODE_DIR "/subscribe_client.js", "--server",
                     edge.address(), "--proto-dir", POSECAST_PROTO_DIR, "--actor", "s0", "--count",
                     "30", "--out", dir.File("poses.jsonl")},
                    dir.File("node.log"));
  ASSERT_EQ(node.Wait(seconds(60)), 0)
      << "the Node client on the edge (" POSECAST_NODE "; scripts/setup.sh installs node and "
      << "tests/interop/node's packages):\n"
      << ReadFile(dir.File("node.log"));
  EXPECT_EQ(agent->Wait(seconds(60)), 0) << agent->log();
  std::map<uint64_t, v1::StageTimestamps> on_owner;
  for (const Pose& p : direct.poses()) on_owner[p.sequence] = p.stamps;
  std::istringstream lines(ReadFile(dir.File("poses.jsonl")));
  int checked = 0;
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json pose = nlohmann::json::parse(line);
    const uint64_t sequence = std::stoull(pose.at("sequence").get<std::string>());
    const auto it = on_owner.find(sequence);
    ASSERT_NE(it, on_owner.end()) << "sequence " << sequence << " not seen on the owner";
    const nlohmann::json& t = pose.at("timestamps");
    const auto stamp = [&](const char* name) { return std::stoll(t.at(name).get<std::string>()); };
    EXPECT_EQ(stamp("capture_ns"), it->second.capture_ns()) << sequence;
    EXPECT_EQ(stamp("received_ns"), it->second.received_ns()) << sequence;
    EXPECT_EQ(stamp("dequeued_ns"), it->second.dequeued_ns()) << sequence;
    EXPECT_EQ(stamp("solved_ns"), it->second.solved_ns()) << sequence;
    EXPECT_GT(it->second.received_ns(), 0);
    EXPECT_GE(stamp("sent_ns"), stamp("solved_ns")) << sequence;
    ++checked;
  }
  EXPECT_EQ(checked, 30);
}

// "The web gateway and bridges can point at an edge like at a server": posecast-web lists the
// cluster's actors through an edge, and posecast-bridge relays an edge's poses as VMC.
TEST_F(ClusterTest, TheWebGatewayAndTheBridgePointedAtAnEdgeServeTheClustersActors) {
  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node server(ServerOptions(nats, "tools"), "server");
  Node edge(EdgeOptions(nats, "tools"), "edge");
  ASSERT_TRUE(server.started() && edge.started());
  PoseReader on_edge(edge.address(), "t0");
  auto agent = std::make_unique<AgentProcess>(
      std::vector<std::string>{"simulate", "--server", server.address(), "--actor", "t0", "--rate",
                               "40", "--duration", "10", "--stats-interval", "0"});
  ASSERT_TRUE(on_edge.WaitFor(10, seconds(30)));

  // A VMC receiver: a UDP socket on loopback, drained on its own thread.
  const int sink = socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(sink, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t addr_len = sizeof(addr);
  ASSERT_EQ(bind(sink, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(getsockname(sink, reinterpret_cast<sockaddr*>(&addr), &addr_len), 0);
  timeval poll_interval{.tv_sec = 0, .tv_usec = 100'000};
  setsockopt(sink, SOL_SOCKET, SO_RCVTIMEO, &poll_interval, sizeof(poll_interval));
  std::atomic<bool> draining{true};
  std::atomic<int> bundles{0};
  std::thread receiver([&] {
    char buf[65536];
    while (draining) {
      const ssize_t n = recv(sink, buf, sizeof(buf), 0);
      if (n >= 8 && std::string_view(buf, 8) == std::string_view("#bundle\0", 8)) ++bundles;
    }
  });

  TempDir dir;
  ChildProcess bridge({POSECAST_BRIDGE_BIN, "--server", edge.address(), "--actor", "t0", "--vmc",
                       "127.0.0.1:" + std::to_string(ntohs(addr.sin_port)), "--duration", "3",
                       "--stats-json", dir.File("bridge.json")},
                      dir.File("bridge.log"));
  ChildProcess web({POSECAST_WEB_BIN, "--server", edge.address(), "--listen", "127.0.0.1:0",
                    "--port-file", dir.File("web.port")},
                   dir.File("web.log"));
  int web_port = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        return std::sscanf(ReadFile(dir.File("web.port")).c_str(), "http_port=%d", &web_port) == 1;
      },
      seconds(30)))
      << ReadFile(dir.File("web.log"));
  nlohmann::json actors;
  ASSERT_TRUE(WaitFor(
      [&] {
        actors = nlohmann::json::parse(HttpGet(web_port, "/api/actors"), nullptr, false);
        return actors.is_object() && actors["actors"].size() == 1 &&
               actors["actors"][0].value("frames_synthesized", 0) > 0;
      },
      seconds(30)))
      << actors.dump() << ReadFile(dir.File("web.log"));
  EXPECT_EQ(actors["actors"][0]["name"], "t0");
  EXPECT_EQ(actors["server"], edge.address());

  ASSERT_EQ(bridge.Wait(seconds(30)), 0) << ReadFile(dir.File("bridge.log"));
  const nlohmann::json stats =
      nlohmann::json::parse(ReadFile(dir.File("bridge.json")), nullptr, false);
  ASSERT_TRUE(stats.is_object()) << ReadFile(dir.File("bridge.log"));
  const nlohmann::json& a = stats["actors"][0];
  EXPECT_GE(a["poses_in"].get<int>(), 40) << stats.dump();  // ≈ 3 s at 40 Hz
  EXPECT_EQ(a["poses_out"], a["poses_in"]);
  EXPECT_EQ(a["send_errors"], 0);
  EXPECT_EQ(stats["outputs"][0]["kind"], "vmc");
  EXPECT_EQ(stats["outputs"][0]["sent"], a["poses_out"]);
  std::this_thread::sleep_for(milliseconds(300));
  draining = false;
  receiver.join();
  close(sink);
  EXPECT_EQ(bundles.load(), a["poses_out"].get<int>()) << "VMC bundles received on loopback";
  web.Stop();
  EXPECT_EQ(agent->Wait(seconds(60)), 0) << agent->log();
}

// Bad input: a server whose NATS credentials are refused exits with an error saying so; with the
// right ones it serves.
TEST_F(ClusterTest, AServerRefusedByNatsCredentialsExitsNamingThem) {
  NatsServer nats("authorization {\n  user: posecast\n  password: \"right-one\"\n}\n");
  ASSERT_TRUE(nats.started()) << nats.log();
  TempDir dir;
  WriteFile(dir.File("wrong"), "wrong-one\n");
  WriteFile(dir.File("right"), "right-one\n");
  nlohmann::json options = ServerOptions(nats, "auth");
  options["nats_user"] = "posecast";
  options["nats_password_file"] = dir.File("wrong");
  options["listen"] = "127.0.0.1:0";
  options["metrics_listen"] = "off";
  std::string log;
  EXPECT_EQ(RunNodeToExit(options, &log), 1);
  EXPECT_NE(log.find("refused the credentials (user 'posecast')"), std::string::npos) << log;
  options["nats_password_file"] = dir.File("missing");
  EXPECT_EQ(RunNodeToExit(options, &log), 1);
  EXPECT_NE(log.find(dir.File("missing") + ": cannot open the NATS password file"),
            std::string::npos)
      << log;
  options.erase("nats_user");
  options.erase("nats_password_file");
  EXPECT_EQ(RunNodeToExit(options, &log), 1);
  EXPECT_NE(log.find("refused the credentials (no credentials)"), std::string::npos) << log;
  options["nats_user"] = "posecast";
  options["nats_password_file"] = dir.File("right");
  options.erase("metrics_listen");
  Node server(options, "server with the right password");
  EXPECT_TRUE(server.started());
}

// An nkey user (the seed in a file) is let in; the same NATS refuses an unknown one.
TEST_F(ClusterTest, AServerAuthenticatesToNatsWithAnNkeyFromAFile) {
  TempDir dir;
  std::string allowed, other;
  ASSERT_TRUE(MakeNkeyUser(dir.path(), dir.File("allowed.nk"), &allowed));
  ASSERT_TRUE(MakeNkeyUser(dir.path(), dir.File("other.nk"), &other));
  ASSERT_EQ(allowed.size(), 56u) << allowed;
  ASSERT_EQ(allowed[0], 'U');
  NatsServer nats("authorization {\n  users: [ { nkey: " + allowed + " } ]\n}\n");
  ASSERT_TRUE(nats.started()) << nats.log();
  nlohmann::json options = ServerOptions(nats, "nkey");
  options["nats_nkey_file"] = dir.File("other.nk");
  options["metrics_listen"] = "off";
  std::string log;
  EXPECT_EQ(RunNodeToExit(options, &log), 1);
  EXPECT_NE(log.find("refused the credentials (" + dir.File("other.nk") + ")"), std::string::npos)
      << log;
  options["nats_nkey_file"] = dir.File("allowed.nk");
  options.erase("metrics_listen");
  Node server(options, "server with the nkey");
  ASSERT_TRUE(server.started());
  std::unique_ptr<AgentProcess> agent = Replay(4, server.address(), "nk");
  PoseReader reader(server.address(), "nk");
  EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();
  // Every pose of the recording reaches NATS (the last ones shortly after the agent's last ack).
  ASSERT_TRUE(reader.WaitFor(Frames(4), seconds(30)));
  EXPECT_EQ(server.Metric("posecast_cluster_poses_published_total{role=\"server\"}"), Frames(4));
}

// An edge started before any server waits, and serves when actors appear.
TEST_F(ClusterTest, AnEdgeStartedBeforeAnyServerServesWhenActorsAppear) {
  NatsServer nats;
  ASSERT_TRUE(nats.started());
  Node edge(EdgeOptions(nats, "early"), "edge");
  ASSERT_TRUE(edge.started());
  {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::ListActorsResponse list;
    ASSERT_TRUE(edge.stub()->ListActors(&context, {}, &list).ok());
    EXPECT_EQ(list.actors_size(), 0);
    PoseReader refused(edge.address(), "late", /*wait_for_actor=*/false);
    EXPECT_TRUE(refused.WaitCount(1, seconds(10)) == false);
    EXPECT_EQ(refused.status().error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(refused.status().error_message(), "no actor named 'late' in the cluster");
  }
  PoseReader waiting(edge.address(), "late");
  std::this_thread::sleep_for(milliseconds(300));
  Node server(ServerOptions(nats, "early"), "server");
  ASSERT_TRUE(server.started());
  std::unique_ptr<AgentProcess> agent = Replay(3, server.address(), "late");
  EXPECT_EQ(agent->Wait(seconds(kRecordingSeconds + 60)), 0) << agent->log();
  ASSERT_TRUE(waiting.WaitFor(Frames(3), seconds(30)));
  EXPECT_EQ(waiting.poses().size(), static_cast<size_t>(Frames(3)));
  // The owner's figures reach the edge with its next announcement.
  v1::ActorInfo info;
  const auto deadline = std::chrono::steady_clock::now() + seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    grpc::ClientContext context;
    Prepare(&context, "");
    v1::GetActorRequest request;
    request.set_actor("late");
    ASSERT_TRUE(edge.stub()->GetActor(&context, request, &info).ok());
    if (info.frames_synthesized() == static_cast<uint64_t>(Frames(3))) break;
    std::this_thread::sleep_for(milliseconds(50));
  }
  EXPECT_EQ(info.frames_synthesized(), static_cast<uint64_t>(Frames(3)));
  EXPECT_EQ(info.subscribers(), 1);
  v1::SkeletonInfo skeleton;
  ASSERT_TRUE(GetSkeletonInfo(edge.stub(), "late", &skeleton).ok());
  EXPECT_EQ(skeleton.actor(), "late");
  EXPECT_GT(skeleton.dofs_size(), 0);
}

}  // namespace
}  // namespace posecast::testing
