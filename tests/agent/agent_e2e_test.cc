// End to end with real processes: posecast-agent simulate-is900 (a pty) → posecast-agent is900
// --device <link> → posecast-server → posecast-sub, with and without faults; a raw recording of
// the IS-900 replayed through the CLI; a server take's sensor recording replayed into another
// actor solves to the take's poses; posecast-agent repair.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "posecast/core/bvh.h"
#include "posecast/core/recording.h"
#include "tests/agent/agent_test_util.h"
#include "tests/client/client_test_util.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using testing::ChildProcess;
using ::testing::HasSubstr;
using testing::ReadJson;
using testing::WaitFor;

const std::string kAgent = POSECAST_AGENT_BIN;
const std::string kSub = POSECAST_SUB_BIN;
const std::string kDb = POSECAST_DB_BIN;

class AgentE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server_.Start(&error)) << error;
  }
  // Starts the simulator and waits for its symlink.
  std::unique_ptr<ChildProcess> StartSimulator(const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {
        kAgent,         "simulate-is900",     "--link", link_, "--rate", "60",
        "--stats-json", dir_.File("sim.json")};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto sim = std::make_unique<ChildProcess>(argv, dir_.File("sim.log"));
    EXPECT_TRUE(WaitFor([&] { return std::filesystem::exists(link_); }, seconds(20))) << sim->log();
    return sim;
  }
  // Stops the agent and the simulator (each must exit 0); returns the agent's --stats-json
  // (agent.json).
  nlohmann::json StopAgentAndSimulator(ChildProcess& agent, ChildProcess& sim) {
    agent.Signal(SIGTERM);
    EXPECT_EQ(agent.Wait(seconds(20)), 0) << agent.log();
    sim.Signal(SIGTERM);
    EXPECT_EQ(sim.Wait(seconds(20)), 0) << sim.log();
    nlohmann::json stats = ReadJson(dir_.File("agent.json"));
    EXPECT_TRUE(stats.is_object()) << agent.log();
    return stats;
  }
  client::testing::TempDir dir_;
  client::testing::ServerProcess server_;
  const std::string link_ = dir_.File("is900");
};

TEST_F(AgentE2eTest, SimulatedIs900ThroughTheAgentReachesASubscriber) {
  auto sim = StartSimulator({});
  ChildProcess agent({kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor",
                      "e2e", "--stats-interval", "1", "--stats-json", dir_.File("agent.json")},
                     dir_.File("agent.log"));
  std::string out;
  const int sub =
      testing::RunProcess({kSub, "--server", server_.address(), "--actor", "e2e", "--count", "60",
                           "--seconds", "40", "--json", dir_.File("sub.json")},
                          &out, seconds(60));
  EXPECT_EQ(sub, 0) << out << "\nagent:\n" << agent.log();
  agent.Signal(SIGTERM);
  ASSERT_EQ(agent.Wait(seconds(20)), 0) << agent.log();
  sim->Signal(SIGTERM);
  EXPECT_EQ(sim->Wait(seconds(20)), 0) << sim->log();
  EXPECT_FALSE(std::filesystem::exists(link_));  // the simulator removed its symlink
  const nlohmann::json stats = ReadJson(dir_.File("agent.json"));
  ASSERT_TRUE(stats.is_object()) << agent.log();
  EXPECT_GE(stats["uplink"]["accepted"].get<int>(), 60);
  EXPECT_EQ(stats["uplink"]["rejected"], 0);
  EXPECT_EQ(stats["source_counters"]["resyncs"], 0);
  EXPECT_EQ(stats["source_counters"]["lost_samples"], 0);
  EXPECT_THAT(stats["source"].get<std::string>(), HasSubstr("IS-900 on serial " + link_));
  const nlohmann::json sim_stats = ReadJson(dir_.File("sim.json"));
  EXPECT_GE(sim_stats["cycles"].get<int>(), stats["frames_read"].get<int>());
  EXPECT_EQ(sim_stats["forbidden_commands"], 0);  // never W or ^K
}

TEST_F(AgentE2eTest, FaultsAreSurvivedAndCounted) {
  auto sim = StartSimulator({"--faults", "garbage=0.2,split=0.5,lost:5:0.5:30,silent:3:0.5:30"});
  std::string out;
  const int code = testing::RunProcess(
      {kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor", "faulty",
       "--frames", "120", "--stats-json", dir_.File("agent.json")},
      &out, seconds(60));
  ASSERT_EQ(code, 0) << out;
  sim->Signal(SIGTERM);
  EXPECT_EQ(sim->Wait(seconds(20)), 0);
  const nlohmann::json stats = ReadJson(dir_.File("agent.json"));
  EXPECT_EQ(stats["frames_read"], 120);
  EXPECT_EQ(stats["uplink"]["accepted"], 120) << stats.dump(2);
  const nlohmann::json& c = stats["source_counters"];
  EXPECT_GT(c["resyncs"].get<int>(), 0) << c.dump();
  EXPECT_GT(c["lost_samples"].get<int>(), 0);
  EXPECT_GT(c["frames_with_silent_station"].get<int>(), 0);
}

TEST_F(AgentE2eTest, RawIs900RecordingReplaysThroughTheCli) {
  auto sim = StartSimulator({"--faults", "split=0.5"});
  std::string out;
  ASSERT_EQ(
      testing::RunProcess({kAgent, "is900", "--device", link_, "--server", server_.address(),
                           "--actor", "live", "--frames", "90", "--record", dir_.File("raw.pcrec")},
                          &out, seconds(60)),
      0)
      << out;
  sim->Signal(SIGTERM);
  sim->Wait(seconds(20));
  ASSERT_EQ(testing::RunProcess(
                {kAgent, "replay", "--file", dir_.File("raw.pcrec"), "--server", server_.address(),
                 "--actor", "again", "--stats-json", dir_.File("replay.json")},
                &out, seconds(60)),
            0)
      << out;
  const nlohmann::json stats = ReadJson(dir_.File("replay.json"));
  EXPECT_THAT(stats["source"].get<std::string>(), HasSubstr("raw IS-900 chunks"));
  // Up to one partial cycle at each end of the recording.
  EXPECT_GE(stats["frames_read"].get<int>(), 88);
  EXPECT_LE(stats["frames_read"].get<int>(), 92);
  EXPECT_EQ(stats["uplink"]["accepted"], stats["frames_read"]);
  // posecast-db solve decodes the same recording offline into the same frames, and solves them.
  const std::string frames = std::to_string(stats["frames_read"].get<int>());
  ASSERT_EQ(testing::RunProcess({kDb, "solve", "--recording", dir_.File("raw.pcrec"), "--bvh",
                                 dir_.File("raw.bvh")},
                                &out, seconds(120)),
            0)
      << out;
  EXPECT_THAT(out, HasSubstr(": " + frames + " frames decoded from "));
  // A loaded machine may make the simulator miss a station now and then ("; N missing filled"
  // follows then); no frame may be left out.
  EXPECT_THAT(out, HasSubstr(frames + " frames solved (0 left out"));
}

// The tracker's link goes away mid-take (the simulator exits: its pty hangs up and its symlink
// goes, as when a USB-serial adapter is pulled) and comes back (a new simulator on the same
// path): the agent opens it again and runs the setup, poses flow again, the Publish stream
// stayed open all along, and the raw recording spans the outage.
TEST_F(AgentE2eTest, ALostTrackerLinkIsOpenedAgainWithoutDroppingTheStream) {
  auto sim = StartSimulator({});
  ChildProcess agent({kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor",
                      "relink", "--link-retry-max-ms", "400", "--stats-interval", "1", "--record",
                      dir_.File("raw.pcrec"), "--stats-json", dir_.File("agent.json")},
                     dir_.File("agent.log"));
  testing::PoseCounter poses(server_.address(), "relink");
  ASSERT_TRUE(poses.ok());
  ASSERT_TRUE(poses.WaitFor(30, seconds(30))) << agent.log();
  sim->Signal(SIGTERM);
  ASSERT_EQ(sim->Wait(seconds(20)), 0) << sim->log();
  ASSERT_TRUE(
      WaitFor([&] { return agent.log().find("link lost") != std::string::npos; }, seconds(20)))
      << agent.log();
  EXPECT_THAT(agent.log(), HasSubstr("link lost: serial " + link_));
  std::this_thread::sleep_for(milliseconds(1500));  // a few failed attempts: no device
  ASSERT_TRUE(agent.running()) << agent.log();
  EXPECT_THAT(agent.log(), HasSubstr("still down after"));
  EXPECT_THAT(agent.log(), HasSubstr(link_));  // the attempts name the missing device
  const uint64_t before = poses.count();
  sim = StartSimulator({});
  ASSERT_TRUE(WaitFor([&] { return agent.log().find("link open again") != std::string::npos; },
                      seconds(20)))
      << agent.log();
  EXPECT_TRUE(poses.WaitFor(before + 30, seconds(30))) << agent.log();
  const nlohmann::json stats = StopAgentAndSimulator(agent, *sim);
  ASSERT_TRUE(stats.is_object());
  const nlohmann::json& c = stats["source_counters"];
  EXPECT_EQ(c["link_failures"], 1) << c.dump();
  EXPECT_EQ(c["link_reopens"], 1);
  EXPECT_GE(c["link_open_attempts"].get<int>(), 2);  // at least one while the device was gone
  EXPECT_EQ(c["link_down"], 0);
  EXPECT_GE(c["link_down_ms"].get<int>(), 1500);
  EXPECT_EQ(stats["uplink"]["streams"], 1);  // the server never saw the outage as a disconnect
  EXPECT_EQ(stats["uplink"]["rejected"], 0);
  EXPECT_EQ(stats["uplink"]["accepted"], stats["frames_read"]);
  // The recording holds both links' bytes: its replay decodes the same frames, give or take a
  // partial cycle at each end and at the junction.
  std::string out;
  ASSERT_EQ(testing::RunProcess(
                {kAgent, "replay", "--file", dir_.File("raw.pcrec"), "--server", server_.address(),
                 "--actor", "relink-replay", "--stats-json", dir_.File("replay.json")},
                &out, seconds(60)),
            0)
      << out;
  const nlohmann::json replay = ReadJson(dir_.File("replay.json"));
  const int live = stats["frames_read"].get<int>();
  EXPECT_NEAR(replay["frames_read"].get<int>(), live, 4) << replay.dump(2);
}

// Started before its tracker (the PC boots first, the tracker is plugged in later): with
// --wait-for-device the agent waits, saying for what, and publishes once the tracker is there;
// a signal while it waits stops it cleanly.
TEST_F(AgentE2eTest, WithWaitForDeviceTheAgentWaitsForATrackerThatIsNotThereYet) {
  ChildProcess agent(
      {kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor", "early",
       "--wait-for-device", "--link-retry-max-ms", "400", "--stats-json", dir_.File("agent.json")},
      dir_.File("agent.log"));
  ASSERT_TRUE(
      WaitFor([&] { return agent.log().find("waiting for the tracker") != std::string::npos; },
              seconds(20)))
      << agent.log();
  std::this_thread::sleep_for(milliseconds(1000));  // a few attempts: no device
  ASSERT_TRUE(agent.running()) << agent.log();
  EXPECT_THAT(agent.log(), HasSubstr(link_));  // the attempts name the missing device
  testing::PoseCounter poses(server_.address(), "early");
  ASSERT_TRUE(poses.ok());
  auto sim = StartSimulator({});
  ASSERT_TRUE(WaitFor([&] { return agent.log().find("tracker found after") != std::string::npos; },
                      seconds(20)))
      << agent.log();
  EXPECT_TRUE(poses.WaitFor(30, seconds(30))) << agent.log();
  const nlohmann::json stats = StopAgentAndSimulator(agent, *sim);
  ASSERT_TRUE(stats.is_object());
  EXPECT_GE(stats["uplink"]["accepted"].get<int>(), 30);
  EXPECT_EQ(stats["source_counters"]["link_failures"], 0);  // waiting at start is not a loss

  // Stopped while it waits: exit 0, saying so; without --wait-for-device: exit 1 at once.
  ChildProcess waiting({kAgent, "is900", "--device", link_, "--server", server_.address(),
                        "--actor", "early", "--wait-for-device"},
                       dir_.File("waiting.log"));
  ASSERT_TRUE(
      WaitFor([&] { return waiting.log().find("waiting for the tracker") != std::string::npos; },
              seconds(20)))
      << waiting.log();
  waiting.Signal(SIGTERM);
  EXPECT_EQ(waiting.Wait(seconds(20)), 0) << waiting.log();
  EXPECT_THAT(waiting.log(), HasSubstr("stopped (signal): stopped while waiting for the tracker"));
  std::string out;
  EXPECT_EQ(testing::RunProcess({kAgent, "is900", "--device", link_, "--server", server_.address(),
                                 "--actor", "early"},
                                &out, seconds(30)),
            1);
  EXPECT_THAT(out, HasSubstr(link_));
  EXPECT_EQ(
      testing::RunProcess({kAgent, "is900", "--device", link_, "--server", server_.address(),
                           "--actor", "early", "--wait-for-device", "--link-retry-max-ms", "0"},
                          &out, seconds(30)),
      2);
  EXPECT_THAT(out, HasSubstr("--wait-for-device needs --link-retry-max-ms above 0"));
}

// Synthesised with every frame (never superseded), and each frame's take written.
client::TakeInfo RecordTake(client::Client& client, const std::string& actor,
                            const std::string& take, uint64_t frames,
                            const std::function<void()>& publish) {
  EXPECT_TRUE(client.StartTake(actor, take).ok());
  publish();
  EXPECT_TRUE(WaitFor(
      [&] {
        absl::StatusOr<client::ActorInfo> info = client.GetActor(actor);
        return info.ok() && info->frames_synthesized + info->frames_dropped >= frames;
      },
      seconds(60)));
  absl::StatusOr<client::ActorInfo> info = client.GetActor(actor);
  EXPECT_TRUE(info.ok());
  if (info.ok()) {
    EXPECT_EQ(info->frames_dropped, 0u) << actor << ": a frame was superseded";
  }
  absl::StatusOr<client::TakeInfo> stopped = client.StopTake(take);
  EXPECT_TRUE(stopped.ok()) << stopped.status();
  return stopped.ok() ? *stopped : client::TakeInfo{};
}

// A take keeps its sensor input: posecast-agent replays the downloaded sensors.pcrec into a new
// actor, and that actor's take is the same frames (capture times shifted to the replay) and,
// solved from them by the same synthesiser, the same poses.
TEST(AgentTakeReplayTest, ATakesSensorRecordingReplaysIntoTheSamePoses) {
  client::testing::TempDir dir;
  // A deep input queue: no frame is superseded even on a slow machine, so both actors solve
  // exactly the same frame sequence.
  client::testing::ServerProcess server({"--takes-dir", dir.File("takes"), "--input-queue", "64"});
  std::string error;
  ASSERT_TRUE(server.Start(&error)) << error;
  client::ClientOptions options;
  options.server = server.address();
  absl::StatusOr<std::unique_ptr<client::Client>> client = client::Client::Connect(options);
  ASSERT_TRUE(client.ok()) << client.status();
  constexpr uint64_t kFrames = 80;
  ASSERT_TRUE((*client)->CreateActor("live").ok());
  const client::TakeInfo live = RecordTake(**client, "live", "live-1", kFrames, [&] {
    std::string out;
    ASSERT_EQ(testing::RunProcess(
                  {kAgent, "simulate", "--motion", "builtin:walk", "--rate", "40", "--frames",
                   std::to_string(kFrames), "--noise",
                   "pos=0.003,ori=0.5,outliers=0.02,dropouts=0.05,dropout_frames=4,seed=3",
                   "--server", server.address(), "--actor", "live"},
                  &out, seconds(60)),
              0)
        << out;
  });
  ASSERT_EQ(live.frames, kFrames) << server.log();
  EXPECT_EQ(live.sensor_frames, kFrames);
  EXPECT_EQ(live.sensor_frames_dropped, 0u);
  absl::StatusOr<uint64_t> bytes =
      (*client)->DownloadTake("live-1", "sensors.pcrec", dir.File("live.pcrec"));
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  std::string info;
  ASSERT_EQ(testing::RunProcess({kAgent, "info", "--file", dir.File("live.pcrec")}, &info), 0)
      << info;
  EXPECT_THAT(info, HasSubstr("  source=posecast-take\n  take=live-1\n"));
  EXPECT_THAT(info, HasSubstr("80 frames over"));

  ASSERT_TRUE((*client)->CreateActor("again").ok());
  const client::TakeInfo again = RecordTake(**client, "again", "again-1", kFrames, [&] {
    std::string out;
    ASSERT_EQ(testing::RunProcess(
                  {kAgent, "replay", "--file", dir.File("live.pcrec"), "--realtime", "--server",
                   server.address(), "--actor", "again", "--stats-json", dir.File("replay.json")},
                  &out, seconds(60)),
              0)
        << out;
    EXPECT_THAT(out, HasSubstr("recorded from posecast-take"));
  });
  ASSERT_EQ(again.frames, kFrames);
  ASSERT_EQ(again.sensor_frames, kFrames);

  // The same sensor frames arrived.
  absl::StatusOr<Recording> first = ReadRecording(dir.File("live.pcrec"));
  absl::StatusOr<Recording> second = ReadRecording(dir.File("takes") + "/again-1/sensors.pcrec");
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->header.metadata.at("actor"), "again");
  ASSERT_EQ(first->frames.size(), kFrames);
  ASSERT_EQ(second->frames.size(), kFrames);
  int invalid_sites = 0;
  for (size_t f = 0; f < kFrames; ++f) {
    const TrackedFrame& a = first->frames[f].frame;
    const TrackedFrame& b = second->frames[f].frame;
    EXPECT_EQ(b.t_capture_ns - second->frames[0].frame.t_capture_ns,
              a.t_capture_ns - first->frames[0].frame.t_capture_ns)
        << f;
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_EQ(a.sites[s].position_valid, b.sites[s].position_valid);
      EXPECT_EQ(a.sites[s].orientation_valid, b.sites[s].orientation_valid);
      invalid_sites += a.sites[s].position_valid && a.sites[s].orientation_valid ? 0 : 1;
      if (a.sites[s].position_valid) {
        EXPECT_EQ(a.sites[s].position_m, b.sites[s].position_m) << f << " " << s;
      }
      if (a.sites[s].orientation_valid) {
        EXPECT_LT(a.sites[s].orientation.angularDistance(b.sites[s].orientation), 1e-12);
      }
    }
  }
  EXPECT_GT(invalid_sites, 0);  // dropped sites travel as dropped sites
  // And the synthesiser made the same poses of them.
  absl::StatusOr<Motion> poses_live = ReadBvh(dir.File("takes") + "/live-1/motion.bvh");
  absl::StatusOr<Motion> poses_again = ReadBvh(dir.File("takes") + "/again-1/motion.bvh");
  ASSERT_TRUE(poses_live.ok()) << poses_live.status();
  ASSERT_TRUE(poses_again.ok()) << poses_again.status();
  ASSERT_EQ(poses_live->poses.size(), poses_again->poses.size());
  double worst = 0.0;
  for (size_t i = 0; i < poses_live->poses.size(); ++i) {
    worst = std::max(worst, std::abs(poses_live->poses[i] - poses_again->poses[i]));
  }
  EXPECT_LT(worst, 1e-3) << "largest difference of a BVH channel (degrees or cm)";
  std::printf("replayed take: %llu frames (%d sites invalid), largest BVH channel difference %g\n",
              static_cast<unsigned long long>(kFrames), invalid_sites, worst);

  // Solved offline (no server) from the same recording: the take's poses again.
  std::string out;
  ASSERT_EQ(testing::RunProcess({kDb, "solve", "--recording", dir.File("live.pcrec"), "--bvh",
                                 dir.File("offline.bvh"), "--csv", dir.File("offline.csv")},
                                &out, seconds(120)),
            0)
      << out;
  EXPECT_THAT(out, HasSubstr("80 frames solved (0 left out) on the database skeleton"));
  absl::StatusOr<Motion> offline = ReadBvh(dir.File("offline.bvh"));
  ASSERT_TRUE(offline.ok()) << offline.status();
  ASSERT_EQ(offline->poses.size(), poses_live->poses.size());
  double worst_offline = 0.0;
  for (size_t i = 0; i < offline->poses.size(); ++i) {
    worst_offline = std::max(worst_offline, std::abs(offline->poses[i] - poses_live->poses[i]));
  }
  EXPECT_LT(worst_offline, 1e-3);
  EXPECT_NEAR(offline->fps, poses_live->fps, 1e-6 * poses_live->fps);
  std::printf("offline solve: largest BVH channel difference to the take %g\n", worst_offline);
  std::ifstream csv(dir.File("offline.csv"));
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "frame,capture_unix_ns,sites_missing,prior_only,bvh_frame");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(rows, static_cast<int>(kFrames));
}

TEST(AgentRepairTest, AKilledRecordingIsMadeReadableAndInfoSaysWhatItHolds) {
  client::testing::TempDir dir;
  const std::string path = dir.File("cut.pcrec");
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  header.metadata = {{"source", "simulate"}, {"actor", "a"}};
  {
    auto writer = RecordingWriter::Create(path, header);
    ASSERT_TRUE(writer.ok()) << writer.status();
    TrackedFrame frame;
    for (int i = 0; i < 5; ++i) ASSERT_TRUE((*writer)->AppendFrame(i, frame).ok());
    ASSERT_TRUE((*writer)->Close().ok());
  }
  std::string out;
  ASSERT_EQ(testing::RunProcess({kAgent, "repair", "--file", path}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("is complete (5 records); nothing to do"));
  // Killed in the middle of the fourth record: no end record, a torn last record.
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 25 - 100);
  EXPECT_EQ(
      testing::RunProcess(
          {kAgent, "replay", "--file", path, "--server", "127.0.0.1:1", "--actor", "a"}, &out),
      1);
  EXPECT_THAT(out, HasSubstr("truncated"));
  ASSERT_EQ(testing::RunProcess({kAgent, "repair", "--file", path}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("record 5: truncated"));
  EXPECT_THAT(out, HasSubstr("kept 4 records, cut 273 bytes, wrote the end record"));
  absl::StatusOr<Recording> rec = ReadRecording(path);
  ASSERT_TRUE(rec.ok()) << rec.status();
  EXPECT_EQ(rec->frames.size(), 4u);
  ASSERT_EQ(testing::RunProcess({kAgent, "info", "--file", path}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("version 1, decoded frames"));
  EXPECT_THAT(out, HasSubstr("  actor=a\n  source=simulate\n"));
  EXPECT_THAT(out, HasSubstr("4 frames over 0.000 s"));  // t_ns 0..3
  EXPECT_THAT(out, HasSubstr("head         position valid 100.0 %, orientation valid 100.0 %"));
  std::filesystem::resize_file(path, 10);
  EXPECT_EQ(testing::RunProcess({kAgent, "info", "--file", path}, &out), 1);
  EXPECT_THAT(out, HasSubstr("truncated header"));
  EXPECT_EQ(testing::RunProcess({kAgent, "repair", "--file", path}, &out), 1);
  EXPECT_THAT(out, HasSubstr("cannot be repaired"));
  EXPECT_EQ(testing::RunProcess({kAgent, "repair"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--file"));
}

TEST(AgentCliHelpTest, EveryCommandHasHelpAndHidWithoutADeviceFails) {
  std::string out;
  for (const char* command :
       {"is900", "hid", "vmc", "replay", "simulate", "simulate-is900", "repair", "info"}) {
    EXPECT_EQ(testing::RunProcess({kAgent, command, "--help"}, &out), 0) << command;
    EXPECT_THAT(out, HasSubstr(std::string("usage: posecast-agent ") + command));
  }
  EXPECT_EQ(testing::RunProcess({kAgent, "hid", "--server", "127.0.0.1:1", "--actor", "a"}, &out),
            2);
  EXPECT_THAT(out, HasSubstr("--vid is required"));
  EXPECT_EQ(testing::RunProcess({kAgent, "hid", "--vid", "0xzz", "--pid", "1", "--server",
                                 "127.0.0.1:1", "--actor", "a"},
                                &out),
            2);
  EXPECT_THAT(out, HasSubstr("--vid: expected a number like 0x1234, got '0xzz'"));
  // No such device on this machine (real hidapi in the binary).
  EXPECT_EQ(testing::RunProcess({kAgent, "hid", "--vid", "0xfffe", "--pid", "0xfffd", "--server",
                                 "127.0.0.1:1", "--actor", "a"},
                                &out),
            1);
  EXPECT_THAT(out, HasSubstr("no HID device fffe:fffd"));
  EXPECT_EQ(testing::RunProcess({kAgent, "is900", "--server", "127.0.0.1:1", "--actor", "a"}, &out),
            2);
  EXPECT_THAT(out, HasSubstr("give exactly one of --device and --tcp"));
  EXPECT_EQ(testing::RunProcess({kAgent, "is900", "--device", "/nonexistent/tty", "--server",
                                 "127.0.0.1:1", "--actor", "a"},
                                &out),
            1);
  EXPECT_THAT(out, HasSubstr("/nonexistent/tty"));
  // The link flags are checked before the device is touched.
  EXPECT_EQ(
      testing::RunProcess({kAgent, "is900", "--device", "/nonexistent/tty", "--link-retry-max-ms",
                           "-5", "--server", "127.0.0.1:1", "--actor", "a"},
                          &out),
      2);
  EXPECT_THAT(out, HasSubstr("--link-retry-max-ms"));
  EXPECT_EQ(testing::RunProcess({kAgent, "is900", "--help"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("--link-idle-ms"));
  EXPECT_EQ(testing::RunProcess(
                {kAgent, "simulate-is900", "--link", "/tmp/x", "--faults", "meteor"}, &out),
            2);
  EXPECT_THAT(out, HasSubstr("unknown fault 'meteor'"));
}

}  // namespace
}  // namespace posecast::agent
