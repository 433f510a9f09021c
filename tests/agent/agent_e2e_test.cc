// End to end with real processes: posecast-agent simulate-is900 (a pty) → posecast-agent is900
// --device <link> → posecast-server → posecast-sub, with and without faults; a raw recording of
// the IS-900 replayed through the CLI.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <thread>

#include "agent_test_util.h"
#include "client_test_util.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using testing::Eventually;
using ::testing::HasSubstr;
using testing::Process;
using testing::ReadJson;

const std::string kAgent = POSECAST_AGENT_BIN;
const std::string kSub = POSECAST_SUB_BIN;

class AgentE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server_.Start(&error)) << error;
  }
  // Starts the simulator and waits for its symlink.
  std::unique_ptr<Process> StartSimulator(const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {
        kAgent,         "simulate-is900",     "--link", link_, "--rate", "60",
        "--stats-json", dir_.File("sim.json")};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto sim = std::make_unique<Process>(argv, dir_.File("sim.log"));
    EXPECT_TRUE(Eventually([&] { return std::filesystem::exists(link_); }, seconds(20)))
        << sim->log();
    return sim;
  }
  client::testing::TempDir dir_;
  client::testing::ServerProcess server_;
  const std::string link_ = dir_.File("is900");
};

TEST_F(AgentE2eTest, SimulatedIs900ThroughTheAgentReachesASubscriber) {
  auto sim = StartSimulator({});
  Process agent({kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor",
                 "e2e", "--stats-interval", "1", "--stats-json", dir_.File("agent.json")},
                dir_.File("agent.log"));
  std::string out;
  const int sub = testing::Run({kSub, "--server", server_.address(), "--actor", "e2e", "--count",
                                "60", "--seconds", "40", "--json", dir_.File("sub.json")},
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
  const int code =
      testing::Run({kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor",
                    "faulty", "--frames", "120", "--stats-json", dir_.File("agent.json")},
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
  ASSERT_EQ(testing::Run({kAgent, "is900", "--device", link_, "--server", server_.address(),
                          "--actor", "live", "--frames", "90", "--record", dir_.File("raw.pcrec")},
                         &out, seconds(60)),
            0)
      << out;
  sim->Signal(SIGTERM);
  sim->Wait(seconds(20));
  ASSERT_EQ(testing::Run(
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
}

// The tracker's link goes away mid-take (the simulator exits: its pty hangs up and its symlink
// goes, as when a USB-serial adapter is pulled) and comes back (a new simulator on the same
// path): the agent opens it again and runs the setup, poses flow again, the Publish stream
// stayed open all along, and the raw recording spans the outage.
TEST_F(AgentE2eTest, ALostTrackerLinkIsOpenedAgainWithoutDroppingTheStream) {
  auto sim = StartSimulator({});
  Process agent({kAgent, "is900", "--device", link_, "--server", server_.address(), "--actor",
                 "relink", "--link-retry-max-ms", "400", "--stats-interval", "1", "--record",
                 dir_.File("raw.pcrec"), "--stats-json", dir_.File("agent.json")},
                dir_.File("agent.log"));
  testing::PoseCounter poses(server_.address(), "relink");
  ASSERT_TRUE(poses.ok());
  ASSERT_TRUE(poses.WaitFor(30, seconds(30))) << agent.log();
  sim->Signal(SIGTERM);
  ASSERT_EQ(sim->Wait(seconds(20)), 0) << sim->log();
  ASSERT_TRUE(
      Eventually([&] { return agent.log().find("link lost") != std::string::npos; }, seconds(20)))
      << agent.log();
  EXPECT_THAT(agent.log(), HasSubstr("link lost: serial " + link_));
  std::this_thread::sleep_for(milliseconds(1500));  // a few failed attempts: no device
  ASSERT_TRUE(agent.running()) << agent.log();
  EXPECT_THAT(agent.log(), HasSubstr("still down after"));
  EXPECT_THAT(agent.log(), HasSubstr(link_));  // the attempts name the missing device
  const uint64_t before = poses.count();
  sim = StartSimulator({});
  ASSERT_TRUE(Eventually([&] { return agent.log().find("link open again") != std::string::npos; },
                         seconds(20)))
      << agent.log();
  EXPECT_TRUE(poses.WaitFor(before + 30, seconds(30))) << agent.log();
  agent.Signal(SIGTERM);
  ASSERT_EQ(agent.Wait(seconds(20)), 0) << agent.log();
  sim->Signal(SIGTERM);
  EXPECT_EQ(sim->Wait(seconds(20)), 0);
  const nlohmann::json stats = ReadJson(dir_.File("agent.json"));
  ASSERT_TRUE(stats.is_object()) << agent.log();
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
  ASSERT_EQ(testing::Run(
                {kAgent, "replay", "--file", dir_.File("raw.pcrec"), "--server", server_.address(),
                 "--actor", "relink-replay", "--stats-json", dir_.File("replay.json")},
                &out, seconds(60)),
            0)
      << out;
  const nlohmann::json replay = ReadJson(dir_.File("replay.json"));
  const int live = stats["frames_read"].get<int>();
  EXPECT_NEAR(replay["frames_read"].get<int>(), live, 4) << replay.dump(2);
}

TEST(AgentCliHelpTest, EveryCommandHasHelpAndHidWithoutADeviceFails) {
  std::string out;
  for (const char* command : {"is900", "hid", "replay", "simulate", "simulate-is900"}) {
    EXPECT_EQ(testing::Run({kAgent, command, "--help"}, &out), 0) << command;
    EXPECT_THAT(out, HasSubstr(std::string("usage: posecast-agent ") + command));
  }
  EXPECT_EQ(testing::Run({kAgent, "hid", "--server", "127.0.0.1:1", "--actor", "a"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--vid is required"));
  EXPECT_EQ(testing::Run({kAgent, "hid", "--vid", "0xzz", "--pid", "1", "--server", "127.0.0.1:1",
                          "--actor", "a"},
                         &out),
            2);
  EXPECT_THAT(out, HasSubstr("--vid: expected a number like 0x1234, got '0xzz'"));
  // No such device on this machine (real hidapi in the binary).
  EXPECT_EQ(testing::Run({kAgent, "hid", "--vid", "0xfffe", "--pid", "0xfffd", "--server",
                          "127.0.0.1:1", "--actor", "a"},
                         &out),
            1);
  EXPECT_THAT(out, HasSubstr("no HID device fffe:fffd"));
  EXPECT_EQ(testing::Run({kAgent, "is900", "--server", "127.0.0.1:1", "--actor", "a"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("give exactly one of --device and --tcp"));
  EXPECT_EQ(testing::Run({kAgent, "is900", "--device", "/nonexistent/tty", "--server",
                          "127.0.0.1:1", "--actor", "a"},
                         &out),
            1);
  EXPECT_THAT(out, HasSubstr("/nonexistent/tty"));
  // The link flags are checked before the device is touched.
  EXPECT_EQ(testing::Run({kAgent, "is900", "--device", "/nonexistent/tty", "--link-retry-max-ms",
                          "-5", "--server", "127.0.0.1:1", "--actor", "a"},
                         &out),
            2);
  EXPECT_THAT(out, HasSubstr("--link-retry-max-ms"));
  EXPECT_EQ(testing::Run({kAgent, "is900", "--help"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("--link-idle-ms"));
  EXPECT_EQ(
      testing::Run({kAgent, "simulate-is900", "--link", "/tmp/x", "--faults", "meteor"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("unknown fault 'meteor'"));
}

}  // namespace
}  // namespace posecast::agent
