// `posecast-agent vmc` with a VMC sender we did not write (tests/interop/node/vmc_sender.js, on
// the npm `osc` package): a CMU performance's six sensor signals, sent as VMC trackers (Unity
// axes, float32), give the server exactly the poses that `posecast-agent replay` of the same
// signals rounded to float32 gives a second server (the axis conversion is sign flips, so
// nothing but the float32 rounding differs): every DOF within 1e-9. What the agent recorded
// (--record) is that float32 input exactly. Real processes on loopback: two posecast-servers,
// posecast-agent vmc and replay, node. Also: the command's --help and its errors.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "posecast/client/client.h"
#include "posecast/core/amc.h"
#include "posecast/core/asf.h"
#include "posecast/core/recording.h"
#include "posecast/core/sensor_signals.h"
#include "tests/client/client_test_util.h"

namespace posecast {
namespace {

namespace fs = std::filesystem;
using client::testing::ChildProcess;
using client::testing::ReadFile;
using client::testing::RunProcess;
using client::testing::ServerProcess;
using client::testing::TempDir;
using client::testing::WaitFor;
using std::chrono::seconds;
using ::testing::HasSubstr;

constexpr double kSameRad = 1e-9;
constexpr int kFrames = 100;
constexpr double kRateHz = 25.0;

const char* const kSerials[kNumSensorSites] = {"HMD",       "LHR-TORSO", "LHR-LHAND",
                                               "LHR-RHAND", "LHR-LFOOT", "LHR-RFOOT"};
const char* const kAddresses[kNumSensorSites] = {"/VMC/Ext/Hmd/Pos", "/VMC/Ext/Tra/Pos",
                                                 "/VMC/Ext/Con/Pos", "/VMC/Ext/Con/Pos",
                                                 "/VMC/Ext/Tra/Pos", "/VMC/Ext/Tra/Pos"};

// One server and a subscription that keeps every pose in order.
struct Receiver {
  ServerProcess server;
  std::unique_ptr<client::Client> client;
  std::mutex mu;
  std::vector<client::Pose> poses;
  std::unique_ptr<client::Subscription> subscription;

  void Start() {
    std::string error;
    ASSERT_TRUE(server.Start(&error)) << error;
    client::ClientOptions options;
    options.server = server.address();
    options.connect_timeout = seconds(10);
    auto c = client::Client::Connect(options);
    ASSERT_TRUE(c.ok()) << c.status();
    client = *std::move(c);
    ASSERT_TRUE(client->CreateActor("ann").ok());
    client::SubscribeOptions sub;
    sub.actor = "ann";
    sub.server_queue_size = 1024;
    auto s = client->Subscribe(sub, [this](const client::Pose& pose) {
      std::lock_guard lock(mu);
      poses.push_back(pose);
    });
    ASSERT_TRUE(s.ok()) << s.status();
    subscription = *std::move(s);
    ASSERT_TRUE(WaitFor(
        [&] {
          auto a = client->GetActor("ann");
          return a.ok() && a->subscribers == 1;
        },
        seconds(10)));
  }
  // Waits until `n` frames were accepted and each synthesised or superseded.
  client::ActorInfo WaitDone(uint64_t n) {
    client::ActorInfo info;
    EXPECT_TRUE(WaitFor(
        [&] {
          auto a = client->GetActor("ann");
          if (!a.ok()) return false;
          info = *a;
          std::lock_guard lock(mu);
          return a->frames_received >= n && a->frames_synthesized + a->frames_dropped >= n &&
                 poses.size() >= a->frames_synthesized;
        },
        seconds(120)))
        << "frames received " << info.frames_received << ", synthesised "
        << info.frames_synthesized;
    return info;
  }
};

TEST(VmcInput, TrackersSentByAnotherOscImplementationGiveTheReplaysPoses) {
  const fs::path cmu = fs::path(POSECAST_SHARED_DATA) / "cmu/subjects/02";
  if (!fs::exists(cmu / "02_01.amc.gz")) {
    GTEST_SKIP() << "real mocap corpus not found at " POSECAST_SHARED_DATA << "; skipping";
  }
  absl::StatusOr<Skeleton> skeleton = ReadAsf((cmu / "02.asf").string());
  ASSERT_TRUE(skeleton.ok()) << skeleton.status();
  absl::StatusOr<Motion> motion = ReadAmc((cmu / "02_01.amc.gz").string(), *skeleton);
  ASSERT_TRUE(motion.ok()) << motion.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(*skeleton);
  ASSERT_TRUE(layout.ok());
  SignalOptions noise;
  noise.seed = 23;
  absl::StatusOr<std::vector<SensorFrame>> signals = SynthesizeSignals(*motion, *layout, noise);
  ASSERT_TRUE(signals.ok()) << signals.status();
  ASSERT_GE(signals->size(), 3u * kFrames);

  // The same signals twice: as VMC tracker frames (Unity axes, float32) for the node sender, and
  // as a frame recording of the float32-rounded values (posecast axes) for the replay.
  TempDir dir;
  std::ofstream vmc_frames(dir.File("frames.jsonl"));
  RecordingHeader header;
  header.start_unix_ns = client::NowUnixNs();
  header.metadata["source"] = "vmc_input_test";
  auto writer = RecordingWriter::Create(dir.File("signals.pcrec"), header);
  ASSERT_TRUE(writer.ok()) << writer.status();
  std::vector<TrackedFrame> sent;  // what the replay publishes, in posecast axes
  for (int f = 0; f < kFrames; ++f) {
    const SensorFrame& in = (*signals)[3 * f];  // 120 → 40 fps
    nlohmann::json messages = nlohmann::json::array();
    TrackedFrame rounded;
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& r = in.sites[s];
      const Eigen::Quaterniond q = r.orientation.normalized();
      // Unity: (−x, y, z); rotation x y z w of (w, x, −y, −z).
      const float unity[7] = {static_cast<float>(-r.position_m.x()),
                              static_cast<float>(r.position_m.y()),
                              static_cast<float>(r.position_m.z()),
                              static_cast<float>(q.x()),
                              static_cast<float>(-q.y()),
                              static_cast<float>(-q.z()),
                              static_cast<float>(q.w())};
      nlohmann::json values = nlohmann::json::array();
      for (float v : unity) values.push_back(v);
      messages.push_back({{"address", kAddresses[s]}, {"serial", kSerials[s]}, {"values", values}});
      SiteReading& out = rounded.sites[s];
      out.position_m = Eigen::Vector3d(-double{unity[0]}, unity[1], unity[2]);
      out.orientation =
          Eigen::Quaterniond(unity[6], unity[3], -double{unity[4]}, -double{unity[5]});
      out.position_valid = out.orientation_valid = true;
      rounded.status[s] = TrackerStatus::kOk;
    }
    vmc_frames << nlohmann::json{{"messages", messages}}.dump() << "\n";
    const int64_t t_ns = static_cast<int64_t>(f * 1e9 / kRateHz);
    rounded.t_capture_ns = header.start_unix_ns + t_ns;
    ASSERT_TRUE((*writer)->AppendFrame(t_ns, rounded).ok());
    sent.push_back(rounded);
  }
  vmc_frames.close();
  ASSERT_TRUE((*writer)->Close().ok());
  std::ofstream(dir.File("trackers.map"))
      << "# serial      site\nHMD head\nLHR-TORSO torso\nLHR-LHAND left_hand\n"
         "LHR-RHAND right_hand   # a comment after an assignment\nLHR-LFOOT left_ankle\n"
         "LHR-RFOOT right_ankle\n";
  std::string out;

  // Server A: the VMC agent, fed by the node sender.
  Receiver vmc;
  ASSERT_NO_FATAL_FAILURE(vmc.Start());
  // Port 0: the agent binds a free port and says which ("... (port N)").
  ChildProcess agent({POSECAST_AGENT_BIN,
                      "vmc",
                      "--listen",
                      "127.0.0.1:0",
                      "--map",
                      dir.File("trackers.map"),
                      "--server",
                      vmc.server.address(),
                      "--actor",
                      "ann",
                      "--buffer-frames",
                      "1024",
                      "--stats-interval",
                      "0",
                      "--stats-json",
                      dir.File("agent.json"),
                      "--record",
                      dir.File("vmc.pcrec"),
                      "--frames",
                      std::to_string(kFrames)},
                     dir.File("agent.log"));
  std::string port;
  ASSERT_TRUE(WaitFor(
      [&] {
        const std::string log = ReadFile(dir.File("agent.log"));
        const size_t at = log.find("VMC trackers on udp 127.0.0.1:0 (port ");
        if (at == std::string::npos) return false;
        const size_t start = log.find("(port ", at) + 6;
        port = log.substr(start, log.find(')', start) - start);
        return true;
      },
      seconds(30)))
      << ReadFile(dir.File("agent.log"));
  ASSERT_NE(std::atoi(port.c_str()), 0) << port;
  EXPECT_EQ(
      RunProcess({POSECAST_NODE, POSECAST_NODE_DIR "/vmc_sender.js", "--to", "127.0.0.1:" + port,
                  "--frames", dir.File("frames.jsonl"), "--rate", std::to_string(kRateHz)},
                 &out, seconds(120)),
      0)
      << "the node VMC sender failed (" POSECAST_NODE
         "; scripts/setup.sh installs node and the npm packages):\n"
      << out;
  EXPECT_EQ(agent.Wait(seconds(60)), 0) << ReadFile(dir.File("agent.log"));
  const client::ActorInfo from_vmc = vmc.WaitDone(kFrames);

  // Server B: the replay of the float32-rounded signals, at the same pace.
  Receiver replay;
  ASSERT_NO_FATAL_FAILURE(replay.Start());
  EXPECT_EQ(
      RunProcess({POSECAST_AGENT_BIN, "replay", "--file", dir.File("signals.pcrec"), "--realtime",
                  "--server", replay.server.address(), "--actor", "ann", "--stats-interval", "0"},
                 &out, seconds(120)),
      0)
      << out;
  const client::ActorInfo from_replay = replay.WaitDone(kFrames);

  // Every frame synthesised in both (a superseded frame would change what follows it).
  ASSERT_EQ(from_vmc.frames_received, static_cast<uint64_t>(kFrames));
  ASSERT_EQ(from_replay.frames_received, static_cast<uint64_t>(kFrames));
  ASSERT_EQ(from_vmc.frames_dropped, 0u) << "the server fell behind; rerun on a quieter machine";
  ASSERT_EQ(from_replay.frames_dropped, 0u) << "the server fell behind; rerun on a quieter machine";
  const nlohmann::json stats = nlohmann::json::parse(ReadFile(dir.File("agent.json")));
  EXPECT_EQ(stats.at("source_counters").at("vmc_frames"), kFrames) << stats.dump();
  EXPECT_EQ(stats.at("source_counters").at("tracker_messages"), kNumSensorSites * kFrames);
  EXPECT_EQ(stats.at("source_counters").at("unknown_serials"), 0);
  EXPECT_EQ(stats.at("source_counters").at("bad_datagrams"), 0);
  EXPECT_EQ(stats.at("source_counters").at("datagrams"), kFrames);  // one bundle per frame
  EXPECT_THAT(stats.at("source").get<std::string>(), HasSubstr("VMC trackers on udp 127.0.0.1:0"));

  // What the VMC agent read and recorded (--record) is the replay's input exactly: the axis
  // conversion lost nothing.
  absl::StatusOr<Recording> recorded = ReadRecording(dir.File("vmc.pcrec"));
  ASSERT_TRUE(recorded.ok()) << recorded.status();
  EXPECT_EQ(recorded->header.kind, RecordingKind::kFrames);
  EXPECT_EQ(recorded->header.metadata["source"], "vmc");
  EXPECT_EQ(recorded->header.metadata["actor"], "ann");
  ASSERT_EQ(recorded->frames.size(), static_cast<size_t>(kFrames));
  for (int f = 0; f < kFrames; ++f) {
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& got = recorded->frames[f].frame.sites[s];
      const SiteReading& want = sent[f].sites[s];
      EXPECT_EQ(got.position_m, want.position_m) << "frame " << f << " site " << s;
      EXPECT_EQ(got.orientation.coeffs(), want.orientation.coeffs())
          << "frame " << f << " site " << s;
      EXPECT_TRUE(got.position_valid && got.orientation_valid) << "frame " << f << " site " << s;
      EXPECT_EQ(recorded->frames[f].frame.status[s], TrackerStatus::kOk);
    }
  }

  std::lock_guard a_lock(vmc.mu);
  std::lock_guard b_lock(replay.mu);
  ASSERT_EQ(vmc.poses.size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(replay.poses.size(), static_cast<size_t>(kFrames));
  double max_diff = 0.0;
  double max_motion = 0.0;  // the poses compared move: largest DOF change from the first pose
  for (int f = 0; f < kFrames; ++f) {
    const client::Pose& a = vmc.poses[f];
    const client::Pose& b = replay.poses[f];
    ASSERT_EQ(a.dof_values.size(), b.dof_values.size());
    EXPECT_EQ(a.status.sites_valid, 6) << f;
    for (size_t d = 0; d < a.dof_values.size(); ++d) {
      const double diff = std::abs(a.dof_values[d] - b.dof_values[d]);
      max_diff = std::max(max_diff, diff);
      max_motion = std::max(max_motion, std::abs(a.dof_values[d] - vmc.poses[0].dof_values[d]));
      EXPECT_LE(diff, kSameRad) << "frame " << f << " dof " << d;
    }
  }
  EXPECT_GT(max_motion, 0.1) << "the performance hardly moves: the comparison would say little";
  std::cout << "[vmc-in] " << kFrames << " frames, max DOF difference from the replay " << max_diff
            << " rad (largest DOF change over the clip " << max_motion << " rad)\n";
}

// The command line: its --help, and errors that name the flag, or the map file and line, at fault.
TEST(VmcInput, TheCommandNamesTheFlagOrTheMapLineAtFault) {
  TempDir dir;
  const auto run = [&](std::vector<std::string> args, std::string* out) {
    args.insert(args.begin(), {POSECAST_AGENT_BIN, "vmc"});
    return RunProcess(args, out, seconds(30));
  };
  std::string out;
  EXPECT_EQ(run({"--help"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("usage: posecast-agent vmc"));
  for (const char* flag :
       {"--map FILE REQUIRED", "--listen HOST:PORT=127.0.0.1:39539", "--stale-ms MS:[1, 60000]=250",
        "--server", "--record", "--stats-json"}) {
    EXPECT_THAT(out, HasSubstr(flag));
  }
  const std::vector<std::string> uplink = {"--server", "127.0.0.1:1", "--actor", "ann"};
  const auto with_uplink = [&](std::vector<std::string> args) {
    args.insert(args.end(), uplink.begin(), uplink.end());
    return args;
  };
  EXPECT_EQ(run(uplink, &out), 2);
  EXPECT_THAT(out, HasSubstr("posecast-agent vmc: --map is required"));

  const std::string map = dir.File("trackers.map");
  EXPECT_EQ(run(with_uplink({"--map", map}), &out), 1);
  EXPECT_THAT(out, HasSubstr("--map: " + map + ": cannot open"));
  std::ofstream(map) << "# serial site\nHMD head\nLHR-SPARE   # no site\n";
  EXPECT_EQ(run(with_uplink({"--map", map}), &out), 1);
  EXPECT_THAT(out, HasSubstr("--map: " + map + ":3: expected '<serial> <site>', got 'LHR-SPARE'"));
  std::ofstream(map) << "HMD head\nLHR-1 elbow\n";
  EXPECT_EQ(run(with_uplink({"--map", map}), &out), 1);
  EXPECT_THAT(out, HasSubstr(map + ":2: unknown site 'elbow'"));
  std::ofstream(map) << "HMD head\nLHR-1 torso\nLHR-2 torso\n";
  EXPECT_EQ(run(with_uplink({"--map", map}), &out), 1);
  EXPECT_THAT(out, HasSubstr(map + ":3: site torso is already mapped on line 2"));

  std::ofstream(map) << "HMD head\n";
  EXPECT_EQ(run(with_uplink({"--map", map, "--stale-ms", "0"}), &out), 2);
  EXPECT_THAT(out, HasSubstr("--stale-ms: 0 is outside [1, 60000]"));
  EXPECT_EQ(run(with_uplink({"--map", map, "--listen", "127.0.0.1"}), &out), 2);
  EXPECT_THAT(out, HasSubstr("--listen '127.0.0.1': expected HOST:PORT"));
  // A port another program holds.
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  socklen_t len = sizeof(a);
  ASSERT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const std::string taken = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
  EXPECT_EQ(run(with_uplink({"--map", map, "--listen", taken}), &out), 1);
  EXPECT_THAT(out, HasSubstr("--listen '" + taken + "': cannot bind UDP: Address already in use"));
  close(fd);
}

}  // namespace
}  // namespace posecast
