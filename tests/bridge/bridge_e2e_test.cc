// posecast-bridge against the real posecast-server, its outputs decoded by code we did not
// write: VMC bundles by the npm `osc` package under node (tests/interop/node/osc_receiver.js),
// VRChat trackers by liblo's oscdump, the BVH stream by a plain TCP client. Each output is
// matched to the pose it carries (by the hips' position) and checked against posecast's forward
// kinematics of that pose, as a receiver would rebuild it:
//   VMC: a T-pose humanoid with the actor's bone lengths (the bundles' bone offsets, constant,
//        straight legs and horizontal arms), the received local rotations and root → every
//        humanoid joint within 1 cm; every unfolded bone's rotation follows its joint's frame
//        within 1°.
//   VRChat: every tracker's position within 1 cm of its joint, its rotation within 1° of the
//        humanoid's world rotation of that bone.
//   BVH stream: the header and lines parse as BVH whose FK is the pose's.
// Also: --max-rate, the statistics file, reconnecting after a server restart, usage errors.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_split.h"
#include "posecast/bridge/humanoid.h"
#include "posecast/bridge/net.h"
#include "posecast/bridge/osc.h"
#include "posecast/bridge/vmc.h"
#include "posecast/client/client.h"
#include "posecast/core/bvh.h"
#include "posecast/core/rotation.h"
#include "tests/client/client_test_util.h"
#include "tests/common/net.h"

namespace posecast::bridge {
namespace {

using client::testing::ChildProcess;
using client::testing::ReadFile;
using client::testing::RunProcess;
using client::testing::ServerProcess;
using client::testing::TempDir;
using client::testing::WaitFor;
using posecast::testing::FreeLoopbackPort;
using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;

constexpr double kPositionTolM = 0.01;  // DESIGN.md §5
constexpr double kRotationTolDeg = 1.0;
// Matching an output to its pose by the hips: float32 of metres (VMC), 6 decimals (oscdump).
constexpr double kMatchM = 1e-4;

// One VMC bundle as the npm osc package decoded it.
struct VmcBundle {
  std::vector<std::string> addresses;
  float time_s = 0;
  Eigen::Vector3d root = Eigen::Vector3d::Zero();
  Eigen::Quaterniond root_rotation = Eigen::Quaterniond::Identity();
  std::vector<std::string> bones;
  std::map<std::string, Eigen::Vector3d> position;
  std::map<std::string, Eigen::Quaterniond> rotation;
};

std::vector<VmcBundle> ReadVmc(const std::string& path) {
  std::vector<VmcBundle> out;
  std::istringstream lines(ReadFile(path));
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_TRUE(j.at("bundle").get<bool>()) << line.substr(0, 200);
    VmcBundle b;
    for (const nlohmann::json& m : j.at("packets")) {
      const std::string address = m.at("address");
      const nlohmann::json& args = m.at("args");
      b.addresses.push_back(address);
      auto f = [&](int k) {
        EXPECT_EQ(args.at(k).at("type"), "f") << address;
        return args.at(k).at("value").get<double>();
      };
      if (address == "/VMC/Ext/T") b.time_s = static_cast<float>(f(0));
      if (address != "/VMC/Ext/Root/Pos" && address != "/VMC/Ext/Bone/Pos") continue;
      EXPECT_EQ(args.size(), 8u) << address;
      EXPECT_EQ(args.at(0).at("type"), "s");
      const std::string name = args.at(0).at("value");
      const Eigen::Vector3d p(f(1), f(2), f(3));
      const Eigen::Quaterniond q(f(7), f(4), f(5), f(6));  // sent as x y z w
      if (address == "/VMC/Ext/Root/Pos") {
        EXPECT_EQ(name, "root");
        b.root = p;
        b.root_rotation = q;
      } else {
        b.bones.push_back(name);
        b.position[name] = p;
        b.rotation[name] = q;
      }
    }
    out.push_back(std::move(b));
  }
  return out;
}

// oscdump lines "TIMETAG ADDRESS fff X Y Z", grouped per tracker name: position or rotation.
struct VrchatSample {
  std::string tracker;
  bool position = false;
  Eigen::Vector3d value;
};
std::vector<VrchatSample> ReadVrchat(const std::string& path) {
  std::vector<VrchatSample> out;
  std::istringstream lines(ReadFile(path));
  for (std::string line; std::getline(lines, line);) {
    const std::vector<std::string> w = absl::StrSplit(line, ' ', absl::SkipEmpty());
    if (w.size() != 6 || w[2] != "fff") continue;  // the probe and anything else
    const std::vector<std::string> path_parts = absl::StrSplit(w[1], '/');
    // "", "tracking", "trackers", NAME, "position"|"rotation"
    if (path_parts.size() != 5 || path_parts[1] != "tracking" || path_parts[2] != "trackers") {
      ADD_FAILURE() << "unexpected message " << line;
      continue;
    }
    out.push_back({path_parts[3], path_parts[4] == "position",
                   Eigen::Vector3d(std::stod(w[3]), std::stod(w[4]), std::stod(w[5]))});
  }
  return out;
}

class BridgeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server_.Start(&error)) << error;
    client::ClientOptions options;
    options.server = server_.address();
    options.connect_timeout = seconds(10);
    auto c = client::Client::Connect(options);
    ASSERT_TRUE(c.ok()) << c.status();
    client_ = *std::move(c);
    ASSERT_TRUE(client_->CreateActor("ann").ok());
    auto skeleton = client_->GetSkeleton("ann");
    ASSERT_TRUE(skeleton.ok());
    skeleton_ = skeleton->skeleton;
    client::SubscribeOptions sub;
    sub.actor = "ann";
    sub.global_transforms = true;
    sub.server_queue_size = 1024;
    auto s = client_->Subscribe(sub, [this](const client::Pose& pose) {
      std::lock_guard lock(mu_);
      poses_.push_back(pose);
    });
    ASSERT_TRUE(s.ok()) << s.status();
    subscription_ = *std::move(s);
  }

  // `n` frames of the simulated walk at 40 Hz, capture times exactly 25 ms apart.
  void Publish(uint64_t first, uint64_t n) {
    auto publisher = client_->Publish("ann");
    ASSERT_TRUE(publisher.ok()) << publisher.status();
    const auto& walk = client::testing::SimulatedWalk();
    const int64_t t0 = client::NowUnixNs();
    auto next = std::chrono::steady_clock::now();
    for (uint64_t i = 0; i < n; ++i) {
      ASSERT_TRUE((*publisher)
                      ->Send(walk[(first + i) % walk.size()], first + i,
                             t0 + static_cast<int64_t>(i) * 25'000'000)
                      .ok());
      next += milliseconds(25);
      std::this_thread::sleep_until(next);
    }
    EXPECT_TRUE((*publisher)->WaitForAcks(n, seconds(20)));
    EXPECT_TRUE((*publisher)->Finish().ok());
  }

  void WaitForSynthesis(uint64_t frames) {
    ASSERT_TRUE(WaitFor(
        [&] {
          auto a = client_->GetActor("ann");
          return a.ok() && a->frames_synthesized + a->frames_dropped >= frames;
        },
        seconds(60)));
    std::this_thread::sleep_for(milliseconds(500));  // the last poses' way to every output
  }

  // The actor's subscriber count (0 while it does not exist).
  int Subscribers() {
    absl::StatusOr<client::ActorInfo> a = client_->GetActor("ann");
    return a.ok() ? a->subscribers : 0;
  }

  // The pose whose hips (Unity axes) are at `hips`, or nullptr.
  const client::Pose* PoseAt(const Eigen::Vector3d& hips) {
    const client::Pose* best = nullptr;
    double best_d = kMatchM;
    for (const client::Pose& p : poses_) {
      const double d = (ToUnity(p.global_joints[0].translation_m) - hips).norm();
      if (d < best_d) {
        best_d = d;
        best = &p;
      }
    }
    return best;
  }

  std::vector<std::string> BridgeArgs(std::vector<std::string> extra) {
    std::vector<std::string> args = {
        POSECAST_BRIDGE_BIN,  "--server", server_.address(), "--actor", "ann",
        "--reconnect-max-ms", "500"};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }

  TempDir dir_;
  ServerProcess server_;
  std::unique_ptr<client::Client> client_;
  Skeleton skeleton_;
  std::mutex mu_;
  std::vector<client::Pose> poses_;
  std::unique_ptr<client::Subscription> subscription_;
};

// Starts the node VMC receiver on `port` and waits until it listens.
std::unique_ptr<ChildProcess> StartVmcReceiver(const TempDir& dir, int port,
                                               const std::string& out) {
  const std::string ready = out + ".ready";
  auto p = std::make_unique<ChildProcess>(
      std::vector<std::string>{POSECAST_NODE, POSECAST_NODE_DIR "/osc_receiver.js", "--port",
                               std::to_string(port), "--out", out, "--ready", ready},
      out + ".log");
  EXPECT_TRUE(WaitFor([&] { return std::ifstream(ready).good(); }, seconds(30)))
      << "node osc receiver (scripts/setup.sh installs node and the npm packages): "
      << ReadFile(out + ".log");
  return p;
}

// Starts oscdump on `port` and waits until a probe datagram shows in its output.
std::unique_ptr<ChildProcess> StartOscdump(int port, const std::string& out) {
  auto p = std::make_unique<ChildProcess>(
      std::vector<std::string>{POSECAST_OSCDUMP, "-L", std::to_string(port)}, out);
  absl::StatusOr<std::unique_ptr<UdpSender>> probe = UdpSender::Open({"127.0.0.1", port});
  EXPECT_TRUE(probe.ok());
  OscWriter w;
  w.BeginMessage("/probe", "i");
  w.Int32(1);
  w.EndMessage();
  EXPECT_TRUE(WaitFor(
      [&] {
        (*probe)->Send(w.bytes());
        return ReadFile(out).find("/probe") != std::string::npos;
      },
      seconds(30)))
      << POSECAST_OSCDUMP << " (Debian liblo-tools; scripts/setup.sh): " << ReadFile(out);
  return p;
}

TEST_F(BridgeTest, VmcVrchatAndBvhStreamReproduceThePoseThroughIndependentDecoders) {
  const int vmc_port = FreeLoopbackPort(SOCK_DGRAM);
  const int vrchat_port = FreeLoopbackPort(SOCK_DGRAM);
  const int bvh_port = FreeLoopbackPort(SOCK_STREAM);
  auto vmc = StartVmcReceiver(dir_, vmc_port, dir_.File("vmc.jsonl"));
  auto vrchat = StartOscdump(vrchat_port, dir_.File("vrchat.txt"));
  ChildProcess bridge(BridgeArgs({"--vmc", "127.0.0.1:" + std::to_string(vmc_port), "--vrchat",
                                  "127.0.0.1:" + std::to_string(vrchat_port), "--bvh-stream",
                                  "127.0.0.1:" + std::to_string(bvh_port), "--stats-json",
                                  dir_.File("stats.json")}),
                      dir_.File("bridge.log"));
  ASSERT_TRUE(WaitFor([&] { return Subscribers() == 2; }, seconds(30)))
      << ReadFile(dir_.File("bridge.log"));
  // A BVH stream client: connect, then read the header.
  const int tcp = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_port = htons(static_cast<uint16_t>(bvh_port));
  at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(tcp, reinterpret_cast<sockaddr*>(&at), sizeof(at)), 0);
  std::string stream;
  auto read_available = [&](milliseconds idle) {
    char buffer[65536];
    pollfd p{tcp, POLLIN, 0};
    while (poll(&p, 1, static_cast<int>(idle.count())) > 0) {
      const ssize_t n = read(tcp, buffer, sizeof(buffer));
      if (n <= 0) break;
      stream.append(buffer, static_cast<size_t>(n));
    }
  };
  ASSERT_TRUE(WaitFor(
      [&] {
        read_available(milliseconds(10));
        return stream.find("Frame Time:") != std::string::npos;
      },
      seconds(10)));

  Publish(1, 120);
  WaitForSynthesis(120);
  read_available(milliseconds(500));
  close(tcp);
  EXPECT_EQ(bridge.Stop(seconds(20)), 0) << ReadFile(dir_.File("bridge.log"));
  vmc->Stop();
  vrchat->Stop();
  std::lock_guard lock(mu_);
  ASSERT_GE(poses_.size(), 60u);

  absl::StatusOr<HumanoidRig> rig = HumanoidRig::Create(skeleton_, CmuHumanoidMap());
  ASSERT_TRUE(rig.ok());
  GlobalPose rest(skeleton_);
  ASSERT_TRUE(ForwardKinematics(skeleton_, skeleton_.RestPose(), &rest));

  // ---- VMC ----
  const std::vector<VmcBundle> bundles = ReadVmc(dir_.File("vmc.jsonl"));
  ASSERT_GE(bundles.size(), poses_.size() * 9 / 10);
  const VmcBundle& first = bundles.front();
  ASSERT_EQ(first.bones.size(), static_cast<size_t>(rig->num_bones()));
  ASSERT_EQ(first.addresses.size(), 3u + first.bones.size());
  EXPECT_EQ(first.addresses[0], "/VMC/Ext/OK");
  EXPECT_EQ(first.addresses[1], "/VMC/Ext/T");
  EXPECT_EQ(first.addresses[2], "/VMC/Ext/Root/Pos");
  // The T-pose the receiver builds: the bundles' bone offsets (every bundle the same), with the
  // actor's bone lengths, straight legs and horizontal arms (Unity: the actor's left at −X).
  std::map<std::string, Eigen::Vector3d> offset = first.position;
  std::map<std::string, std::string> parent_of;
  std::map<std::string, const HumanoidBoneMapping*> row;
  for (const HumanoidBoneMapping& m : CmuHumanoidMap()) {
    parent_of[std::string(m.bone)] = std::string(m.parent);
    row[std::string(m.bone)] = &m;
  }
  for (const std::string& bone : first.bones) {
    if (bone == "Hips") continue;
    const int j = *skeleton_.FindJoint(row.at(bone)->joint);
    const int pj = *skeleton_.FindJoint(row.at(parent_of.at(bone))->joint);
    const double length = (rest.joints[j].translation_m - rest.joints[pj].translation_m).norm();
    EXPECT_NEAR(offset.at(bone).norm(), length, 1e-6) << bone;
  }
  for (const char* down : {"LeftLowerLeg", "LeftFoot", "RightLowerLeg", "RightFoot"}) {
    EXPECT_LT((offset.at(down).normalized() - Eigen::Vector3d(0, -1, 0)).norm(), 1e-6) << down;
  }
  for (const char* left : {"LeftLowerArm", "LeftHand"}) {
    EXPECT_LT((offset.at(left).normalized() - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-6) << left;
  }
  double max_position_m = 0.0, max_rotation_deg = 0.0;
  std::map<std::string, Eigen::Quaterniond> follows;  // W⁻¹·G of the first matched bundle
  std::map<const client::Pose*, std::map<std::string, Eigen::Quaterniond>> world_of_pose;
  float previous_t = -1;
  int matched = 0;
  for (const VmcBundle& b : bundles) {
    EXPECT_GT(b.time_s, previous_t);
    previous_t = b.time_s;
    EXPECT_NEAR(b.root_rotation.angularDistance(Eigen::Quaterniond::Identity()), 0.0, 1e-6);
    EXPECT_EQ(b.root.y(), 0.0);
    for (const std::string& bone : b.bones) {
      if (bone == "Hips") continue;
      EXPECT_EQ(b.position.at(bone), offset.at(bone)) << bone;
    }
    // Rebuild: root, then each bone from its parent.
    std::map<std::string, Eigen::Vector3d> p;
    std::map<std::string, Eigen::Quaterniond> w;
    p["Hips"] = b.root + b.root_rotation * b.position.at("Hips");
    w["Hips"] = b.root_rotation * b.rotation.at("Hips").normalized();
    for (const std::string& bone : b.bones) {
      if (bone == "Hips") continue;
      const std::string& parent = parent_of.at(bone);
      p[bone] = p.at(parent) + w.at(parent) * offset.at(bone);
      w[bone] = w.at(parent) * b.rotation.at(bone).normalized();
    }
    const client::Pose* pose = PoseAt(p.at("Hips"));
    if (pose == nullptr) {
      ADD_FAILURE() << "a VMC bundle matches no pose (hips at " << p.at("Hips").transpose() << ")";
      continue;
    }
    ++matched;
    world_of_pose[pose] = w;
    for (const std::string& bone : b.bones) {
      const int j = *skeleton_.FindJoint(row.at(bone)->joint);
      const double error = (p.at(bone) - ToUnity(pose->global_joints[j].translation_m)).norm();
      max_position_m = std::max(max_position_m, error);
      EXPECT_LE(error, kPositionTolM) << bone << " of pose " << pose->sequence;
      if (row.at(bone)->joint != row.at(bone)->rotation_joint) continue;
      const Eigen::Quaterniond fixed =
          w.at(bone).conjugate() * ToUnity(pose->global_joints[j].rotation);
      if (follows.count(bone) == 0) follows[bone] = fixed;
      const double deg = RadToDeg(follows.at(bone).angularDistance(fixed));
      max_rotation_deg = std::max(max_rotation_deg, deg);
      EXPECT_LE(deg, kRotationTolDeg) << bone << " of pose " << pose->sequence;
    }
  }
  EXPECT_EQ(matched, static_cast<int>(bundles.size()));
  std::cout << "[bridge] VMC: " << matched << " bundles x " << first.bones.size()
            << " bones, max joint error " << max_position_m * 1e3 << " mm, max rotation error "
            << max_rotation_deg << " deg\n";
  ::testing::Test::RecordProperty("vmc_max_position_mm", std::to_string(max_position_m * 1e3));
  ::testing::Test::RecordProperty("vmc_max_rotation_deg", std::to_string(max_rotation_deg));

  // ---- VRChat ----
  const std::vector<VrchatSample> samples = ReadVrchat(dir_.File("vrchat.txt"));
  const std::vector<VrchatTracker> trackers = DefaultVrchatTrackers();
  ASSERT_GE(samples.size(), 2 * trackers.size() * poses_.size() * 9 / 10);
  double vr_position_m = 0.0, vr_rotation_deg = 0.0;
  int vr_matched = 0;
  for (size_t i = 0; i + 2 * trackers.size() <= samples.size(); i += 2 * trackers.size()) {
    // One pose: position and rotation of each tracker, in the default order.
    ASSERT_EQ(samples[i].tracker, "1");
    ASSERT_TRUE(samples[i].position);
    const client::Pose* pose = PoseAt(samples[i].value);
    ASSERT_NE(pose, nullptr) << "VRChat hip at " << samples[i].value.transpose();
    ++vr_matched;
    for (size_t t = 0; t < trackers.size(); ++t) {
      const VrchatSample& position = samples[i + 2 * t];
      const VrchatSample& rotation = samples[i + 2 * t + 1];
      ASSERT_EQ(position.tracker, trackers[t].name);
      ASSERT_EQ(rotation.tracker, trackers[t].name);
      ASSERT_TRUE(position.position && !rotation.position);
      const int j = *skeleton_.FindJoint(row.at(trackers[t].bone)->joint);
      const double error = (position.value - ToUnity(pose->global_joints[j].translation_m)).norm();
      vr_position_m = std::max(vr_position_m, error);
      EXPECT_LE(error, kPositionTolM) << trackers[t].name;
      if (world_of_pose.count(pose) == 0) continue;  // its VMC bundle was lost
      const Eigen::Quaterniond q = FromUnityEulerDegrees(rotation.value);
      const double deg = RadToDeg(q.angularDistance(world_of_pose.at(pose).at(trackers[t].bone)));
      vr_rotation_deg = std::max(vr_rotation_deg, deg);
      EXPECT_LE(deg, kRotationTolDeg) << trackers[t].name << " of pose " << pose->sequence;
    }
  }
  EXPECT_GT(vr_matched, 0);
  std::cout << "[bridge] VRChat: " << vr_matched << " poses x " << trackers.size()
            << " trackers, max position error " << vr_position_m * 1e3 << " mm, max rotation error "
            << vr_rotation_deg << " deg\n";
  ::testing::Test::RecordProperty("vrchat_max_position_mm", std::to_string(vr_position_m * 1e3));
  ::testing::Test::RecordProperty("vrchat_max_rotation_deg", std::to_string(vr_rotation_deg));

  // ---- BVH stream ----
  const size_t motion = stream.find("MOTION\n");
  ASSERT_NE(motion, std::string::npos);
  EXPECT_EQ(stream.substr(0, motion), BvhWriter(skeleton_).hierarchy());
  // The header says "Frames: 0" (a stream has no count): give the parser the lines' count.
  const size_t body = stream.find('\n', stream.find("Frame Time:")) + 1;
  const std::string lines = stream.substr(body);
  const int n_lines = static_cast<int>(std::count(lines.begin(), lines.end(), '\n'));
  ASSERT_GE(n_lines, static_cast<int>(poses_.size() * 9 / 10));
  absl::StatusOr<Motion> streamed =
      ParseBvh(stream.substr(0, motion) + BvhWriter::MotionHeader(n_lines, 0.025) +
                   lines.substr(0, lines.rfind('\n') + 1),
               "stream.bvh");
  ASSERT_TRUE(streamed.ok()) << streamed.status();
  GlobalPose from_stream(streamed->skeleton);
  double bvh_m = 0.0;
  for (int f = 0; f < streamed->num_frames(); ++f) {
    ASSERT_TRUE(ForwardKinematics(streamed->skeleton, streamed->frame(f), &from_stream));
    const client::Pose* pose = PoseAt(ToUnity(from_stream.joints[0].translation_m));
    ASSERT_NE(pose, nullptr) << "BVH stream frame " << f;
    for (int j = 0; j < skeleton_.num_joints(); ++j) {
      const int k = *streamed->skeleton.FindJoint(skeleton_.joint_name(j));
      bvh_m = std::max(
          bvh_m,
          (from_stream.joints[k].translation_m - pose->global_joints[j].translation_m).norm());
    }
  }
  EXPECT_LE(bvh_m, 1e-6);
  std::cout << "[bridge] BVH stream: " << streamed->num_frames() << " frames, max joint error "
            << bvh_m * 1e3 << " mm\n";

  // ---- the statistics ----
  const nlohmann::json stats = nlohmann::json::parse(ReadFile(dir_.File("stats.json")));
  const nlohmann::json& ann = stats.at("actors").at(0);
  EXPECT_EQ(ann.at("actor"), "ann");
  EXPECT_EQ(ann.at("poses_in").get<uint64_t>(), ann.at("poses_out").get<uint64_t>());
  EXPECT_GE(ann.at("poses_out").get<size_t>(), bundles.size());
  EXPECT_EQ(ann.at("added_latency_ms").at("count"), ann.at("poses_out"));
  EXPECT_GT(ann.at("added_latency_ms").at("max").get<double>(), 0.0);
  ASSERT_EQ(stats.at("outputs").size(), 3u);
  EXPECT_EQ(stats.at("outputs").at(0).at("kind"), "vmc");
  EXPECT_EQ(stats.at("outputs").at(0).at("sent"), ann.at("poses_out"));
  EXPECT_EQ(stats.at("outputs").at(1).at("kind"), "vrchat");
  EXPECT_EQ(stats.at("outputs").at(1).at("sent").get<uint64_t>(),
            2 * trackers.size() * ann.at("poses_out").get<uint64_t>());
  EXPECT_EQ(stats.at("outputs").at(2).at("kind"), "bvh-stream");
  // The status lines.
  EXPECT_THAT(ReadFile(dir_.File("bridge.log")), HasSubstr("posecast-bridge: ann connected in "));
}

TEST_F(BridgeTest, MaxRateThinsThePosesAndReconnectsAfterAServerRestart) {
  const int vmc_port = FreeLoopbackPort(SOCK_DGRAM);
  auto vmc = StartVmcReceiver(dir_, vmc_port, dir_.File("vmc.jsonl"));
  ChildProcess bridge(BridgeArgs({"--vmc", "127.0.0.1:" + std::to_string(vmc_port), "--max-rate",
                                  "20", "--stats-json", dir_.File("stats.json")}),
                      dir_.File("bridge.log"));
  ASSERT_TRUE(WaitFor([&] { return Subscribers() == 2; }, seconds(30)));
  Publish(1, 80);
  WaitForSynthesis(80);
  // The server goes away and comes back on the same port; the bridge's subscription resumes.
  server_.Kill();
  std::string error;
  ASSERT_TRUE(server_.Start(&error)) << error;
  // The first subscription to come back creates the actor (wait_for_actor).
  ASSERT_TRUE(WaitFor([&] { return Subscribers() == 2; }, seconds(30)))
      << ReadFile(dir_.File("bridge.log"));
  const size_t before_restart = [&] {
    std::lock_guard lock(mu_);
    return poses_.size();
  }();
  Publish(1000, 40);
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard lock(mu_);
        return poses_.size() >= before_restart + 20;
      },
      seconds(60)));
  std::this_thread::sleep_for(milliseconds(500));
  EXPECT_EQ(bridge.Stop(seconds(20)), 0);
  vmc->Stop();

  std::lock_guard lock(mu_);
  std::vector<int64_t> emitted;  // capture times of the poses the bundles carried
  bool after_restart = false;
  for (const VmcBundle& b : ReadVmc(dir_.File("vmc.jsonl"))) {
    const client::Pose* pose = PoseAt(b.root + b.position.at("Hips"));
    ASSERT_NE(pose, nullptr);
    if (pose->sequence >= 1000) after_restart = true;
    emitted.push_back(pose->times.capture_ns);
  }
  EXPECT_TRUE(after_restart) << "no bundle after the server restarted";
  ASSERT_GE(emitted.size(), 10u);
  // At most 20 poses per second of capture time (5 % slack for the capture clock).
  for (size_t i = 1; i < emitted.size(); ++i) {
    if (emitted[i] < emitted[i - 1]) continue;  // the restart began a new capture clock
    EXPECT_GE(emitted[i] - emitted[i - 1], 47'500'000) << i;
  }
  const nlohmann::json stats = nlohmann::json::parse(ReadFile(dir_.File("stats.json")));
  const nlohmann::json& ann = stats.at("actors").at(0);
  EXPECT_GT(ann.at("skipped_rate").get<uint64_t>(), 0u);
  EXPECT_EQ(ann.at("poses_in").get<uint64_t>(),
            ann.at("poses_out").get<uint64_t>() + ann.at("skipped_rate").get<uint64_t>());
  EXPECT_GE(ann.at("reconnects").get<int>(), 1);
}

TEST(BridgeTool, HelpAndUsageErrorsNameTheProblem) {
  std::string out;
  EXPECT_EQ(RunProcess({POSECAST_BRIDGE_BIN, "--help"}, &out, seconds(30)), 0);
  for (const char* flag : {"--server", "--actor", "--vmc", "--vrchat", "--vrchat-trackers",
                           "--bvh-stream", "--max-rate", "--stats-json", "UDP carries no token"}) {
    EXPECT_THAT(out, HasSubstr(flag));
  }
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--actor", "a", "--vmc", "x:1"}, "--server is required"},
      {{"--server", "127.0.0.1:1", "--actor", "a"}, "no output: give --vmc HOST:PORT"},
      {{"--server", "127.0.0.1:1", "--actor", "a", "--vmc", "nohost"},
       "--vmc 'nohost': expected HOST:PORT with a port from 0 to 65535"},
      {{"--server", "127.0.0.1:1", "--actor", "a", "--actor", "b", "--vmc", "h:1"},
       "with several actors, name the actor of each output: ACTOR=HOST:PORT"},
      {{"--server", "127.0.0.1:1", "--actor", "a", "--vmc", "b=h:1"},
       "actor 'b' is not subscribed (--actor)"},
      {{"--server", "127.0.0.1:1", "--actor", "a", "--vrchat", "--vrchat-trackers", "hip,nose"},
       "unknown VRChat tracker 'nose'"},
      {{"--server", "127.0.0.1:1", "--actor", "a", "--vmc", "h:1", "--max-rate", "-5"},
       "--max-rate"},
  };
  for (const auto& [args, message] : cases) {
    std::vector<std::string> argv = {POSECAST_BRIDGE_BIN};
    argv.insert(argv.end(), args.begin(), args.end());
    EXPECT_EQ(RunProcess(argv, &out, seconds(30)), 2) << message << "\n" << out;
    EXPECT_THAT(out, HasSubstr(message));
  }
  // A server that is not there: a runtime failure (exit 1) naming it.
  const std::string port = std::to_string(FreeLoopbackPort(SOCK_STREAM));
  EXPECT_EQ(RunProcess({POSECAST_BRIDGE_BIN, "--server", "127.0.0.1:" + port, "--actor", "a",
                        "--vmc", "127.0.0.1:9", "--status-interval", "0"},
                       &out, seconds(60)),
            1)
      << out;
  EXPECT_THAT(out, HasSubstr("cannot reach 127.0.0.1:" + port));
  // An unresolvable host.
  EXPECT_EQ(RunProcess({POSECAST_BRIDGE_BIN, "--server", "127.0.0.1:" + port, "--actor", "a",
                        "--vmc", "no.such.host.invalid:39539"},
                       &out, seconds(60)),
            1)
      << out;
  EXPECT_THAT(out, HasSubstr("no.such.host.invalid:39539: cannot resolve host"));
}

}  // namespace
}  // namespace posecast::bridge
