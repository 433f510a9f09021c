// posecast-agent as a process against the real posecast-server: CLI usage and exit codes, the
// uplink's acks/rejects/drops counters, tokens, and resuming by itself after a server restart.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <thread>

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

// Every frame handed to the uplink ends in exactly one of these.
void ExpectFramesAccountedFor(const nlohmann::json& u) {
  EXPECT_EQ(u["submitted"].get<uint64_t>(),
            u["acked"].get<uint64_t>() + u["dropped_disconnected"].get<uint64_t>() +
                u["dropped_connected"].get<uint64_t>() + u["lost_in_flight"].get<uint64_t>() +
                u["unsent_at_exit"].get<uint64_t>())
      << u.dump(2);
  EXPECT_EQ(u["acked"].get<uint64_t>(),
            u["accepted"].get<uint64_t>() + u["rejected"].get<uint64_t>());
}

TEST(AgentCliTest, UsageErrorsExitTwoAndHelpExitsZero) {
  std::string out;
  EXPECT_EQ(testing::RunProcess({kAgent}, &out), 2);
  EXPECT_THAT(out, HasSubstr("usage: posecast-agent <command>"));
  EXPECT_EQ(testing::RunProcess({kAgent, "--help"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("exit codes: 0 ok, 1 runtime error, 2 usage error"));
  const std::string overview = out;
  for (const char* command : {"simulate", "replay"}) {
    EXPECT_THAT(overview, HasSubstr(std::string("  ") + command + "\n"));
    EXPECT_EQ(testing::RunProcess({kAgent, command, "--help"}, &out), 0) << command;
    EXPECT_THAT(out, HasSubstr(std::string("usage: posecast-agent ") + command));
    EXPECT_THAT(out, HasSubstr("--server HOST:PORT"));
    EXPECT_THAT(out, HasSubstr("--stats-json FILE"));
  }
  EXPECT_EQ(testing::RunProcess({kAgent, "dance"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("unknown command 'dance'"));
  EXPECT_EQ(testing::RunProcess({kAgent, "simulate", "--actor", "a"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--server is required"));
  EXPECT_EQ(
      testing::RunProcess(
          {kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a", "--rate", "fast"}, &out),
      2);
  EXPECT_THAT(out, HasSubstr("--rate: expected a number, got 'fast'"));
  EXPECT_EQ(testing::RunProcess(
                {kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a", "--wobble"}, &out),
            2);
  EXPECT_THAT(out, HasSubstr("unknown flag --wobble"));
  EXPECT_EQ(testing::RunProcess(
                {kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a", "--noise", "pos=x"},
                &out),
            2);
  EXPECT_EQ(
      testing::RunProcess({kAgent, "replay", "--server", "127.0.0.1:1", "--actor", "a"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--file is required"));
}

TEST(AgentCliTest, RuntimeErrorsExitOne) {
  std::string out;
  EXPECT_EQ(testing::RunProcess({kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a",
                                 "--motion", "/no/such/walk.bvh"},
                                &out),
            1);
  EXPECT_THAT(out, HasSubstr("/no/such/walk.bvh: no such file"));
  EXPECT_EQ(testing::RunProcess({kAgent, "replay", "--server", "127.0.0.1:1", "--actor", "a",
                                 "--file", "/no/such.pcrec"},
                                &out),
            1);
  EXPECT_THAT(out, HasSubstr("/no/such.pcrec"));
  EXPECT_EQ(testing::RunProcess({kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a",
                                 "--token-file", "/no/token"},
                                &out),
            1);
  EXPECT_THAT(out, HasSubstr("/no/token: cannot open token file"));
}

TEST(AgentCliTest, DisconnectedAgentKeepsOnlyTheNewestFramesAndReportsTheDrops) {
  client::testing::TempDir dir;
  // Nothing listens on port 1: the agent never connects.
  std::string out;
  const int code = testing::RunProcess(
      {kAgent, "simulate", "--server", "127.0.0.1:1", "--actor", "a", "--rate", "500", "--frames",
       "60", "--buffer-frames", "10", "--stats-json", dir.File("stats.json"), "--noise", "none"},
      &out);
  EXPECT_EQ(code, 0) << out;
  const nlohmann::json stats = ReadJson(dir.File("stats.json"));
  ASSERT_TRUE(stats.is_object()) << out;
  EXPECT_EQ(stats["stop_reason"], "frames");
  EXPECT_EQ(stats["frames_read"], 60);
  const nlohmann::json& u = stats["uplink"];
  EXPECT_EQ(u["submitted"], 60);
  EXPECT_EQ(u["sent"], 0);
  EXPECT_EQ(u["dropped_disconnected"], 50);
  EXPECT_EQ(u["unsent_at_exit"], 10);
  EXPECT_EQ(u["streams"], 0);
  EXPECT_GE(u["connect_attempts"].get<int>(), 1);
  ExpectFramesAccountedFor(u);
  EXPECT_THAT(out, HasSubstr("dropped_disconnected=50"));
}

class AgentServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server_.Start(&error)) << error;
  }
  client::testing::TempDir dir_;
  client::testing::ServerProcess server_;
};

TEST_F(AgentServerTest, SimulatedFramesAreAcceptedAndSynthesised) {
  testing::PoseCounter poses(server_.address(), "sim-1");
  ASSERT_TRUE(poses.ok());
  std::string out;
  const int code = testing::RunProcess(
      {kAgent, "simulate", "--server", server_.address(), "--actor", "sim-1", "--rate", "100",
       "--frames", "120", "--stats-json", dir_.File("stats.json")},
      &out);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json stats = ReadJson(dir_.File("stats.json"));
  const nlohmann::json& u = stats["uplink"];
  EXPECT_EQ(stats["frames_read"], 120);
  EXPECT_EQ(u["sent"], 120);
  EXPECT_EQ(u["accepted"], 120) << out;
  EXPECT_EQ(u["rejected"], 0);
  EXPECT_EQ(u["streams"], 1);
  ExpectFramesAccountedFor(u);
  EXPECT_TRUE(poses.WaitFor(10, seconds(20))) << poses.count();
  EXPECT_THAT(out, HasSubstr("posecast-agent: stopped (frames)"));
}

TEST_F(AgentServerTest, RejectsAreCountedByReasonFromAReplayedRecording) {
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  header.start_unix_ns = client::NowUnixNs();
  {
    auto writer = RecordingWriter::Create(dir_.File("bad.pcrec"), header);
    ASSERT_TRUE(writer.ok()) << writer.status();
    const auto& walk = client::testing::SimulatedWalk();
    for (int i = 0; i < 10; ++i) {
      TrackedFrame f;
      f.t_capture_ns = header.start_unix_ns + i * 25'000'000LL;
      f.sites = walk[i].sites;
      f.status.fill(TrackerStatus::kOk);
      if (i == 3 || i == 7) f.sites[2].orientation = Eigen::Quaterniond(2, 0, 0, 0);
      ASSERT_TRUE((*writer)->AppendFrame(i * 25'000'000LL, f).ok());
    }
  }
  std::string out;
  const int code = testing::RunProcess(
      {kAgent, "replay", "--file", dir_.File("bad.pcrec"), "--server", server_.address(), "--actor",
       "replayed", "--stats-json", dir_.File("stats.json")},
      &out);
  ASSERT_EQ(code, 0) << out;
  const nlohmann::json stats = ReadJson(dir_.File("stats.json"));
  EXPECT_EQ(stats["stop_reason"], "end of source");
  const nlohmann::json& u = stats["uplink"];
  EXPECT_EQ(u["accepted"], 8) << u.dump(2);
  EXPECT_EQ(u["rejected"], 2);
  EXPECT_EQ(u["rejects_by_reason"]["NON_UNIT_QUATERNION"], 2);
  EXPECT_THAT(u["last_reject"].get<std::string>(), HasSubstr("site 2"));
  ExpectFramesAccountedFor(u);
}

TEST_F(AgentServerTest, RecordThenReplayPublishesTheSameFrames) {
  std::string out;
  ASSERT_EQ(
      testing::RunProcess({kAgent, "simulate", "--server", server_.address(), "--actor", "rec",
                           "--rate", "200", "--frames", "50", "--record", dir_.File("sim.pcrec")},
                          &out),
      0)
      << out;
  auto recording = ReadRecording(dir_.File("sim.pcrec"));
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_EQ(recording->header.kind, RecordingKind::kFrames);
  EXPECT_EQ(recording->header.metadata.at("source"), "simulate");
  EXPECT_EQ(recording->header.metadata.at("actor"), "rec");
  ASSERT_EQ(recording->frames.size(), 50u);
  ASSERT_EQ(testing::RunProcess(
                {kAgent, "replay", "--file", dir_.File("sim.pcrec"), "--server", server_.address(),
                 "--actor", "rec2", "--stats-json", dir_.File("stats.json")},
                &out),
            0)
      << out;
  EXPECT_EQ(ReadJson(dir_.File("stats.json"))["uplink"]["accepted"], 50);
}

class AgentAuthTest : public ::testing::Test {
 protected:
  AgentAuthTest()
      : server_({"--tokens", [this] {
                   client::testing::WriteFile(dir_.File("tokens"),
                                              "publish aaaaaaaaaaaaaaaaaaaaaaaa alice\n"
                                              "viewer  vvvvvvvvvvvvvvvvvvvvvvvv\n");
                   return dir_.File("tokens");
                 }()}) {}
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(server_.Start(&error)) << error;
    client::testing::WriteFile(dir_.File("alice.token"), "aaaaaaaaaaaaaaaaaaaaaaaa\n");
    client::testing::WriteFile(dir_.File("bad.token"), "bbbbbbbbbbbbbbbbbbbbbbbb\n");
  }
  client::testing::TempDir dir_;
  client::testing::ServerProcess server_;
};

TEST_F(AgentAuthTest, TheActorsTokenPublishesAndABadTokenIsAFatalError) {
  std::string out;
  EXPECT_EQ(testing::RunProcess({kAgent, "simulate", "--server", server_.address(), "--actor",
                                 "alice", "--token-file", dir_.File("alice.token"), "--rate", "200",
                                 "--frames", "20", "--stats-json", dir_.File("ok.json")},
                                &out),
            0)
      << out;
  EXPECT_EQ(ReadJson(dir_.File("ok.json"))["uplink"]["accepted"], 20);

  EXPECT_EQ(testing::RunProcess({kAgent, "simulate", "--server", server_.address(), "--actor",
                                 "alice", "--token-file", dir_.File("bad.token"), "--rate", "100",
                                 "--duration", "30", "--stats-json", dir_.File("bad.json")},
                                &out, seconds(25)),
            1);
  EXPECT_THAT(out, HasSubstr("unknown token"));
  EXPECT_EQ(ReadJson(dir_.File("bad.json"))["ok"], false);

  EXPECT_EQ(testing::RunProcess(
                {kAgent, "simulate", "--server", server_.address(), "--actor", "bob",
                 "--token-file", dir_.File("alice.token"), "--rate", "100", "--duration", "30"},
                &out, seconds(25)),
            1);
  EXPECT_THAT(out, HasSubstr("as 'bob' refused (PERMISSION_DENIED)"));
}

// A token rotated while the agent streams: the new token goes into the agent's token file and
// the server's tokens file, the server reloads (SIGHUP) and ends the stream of the old token;
// the agent reads its file again and goes on publishing with the new token.
TEST_F(AgentAuthTest, ARotatedTokenFileKeepsTheAgentPublishing) {
  client::testing::WriteFile(dir_.File("rotating.token"), "aaaaaaaaaaaaaaaaaaaaaaaa\n");
  ChildProcess agent({kAgent, "simulate", "--server", server_.address(), "--actor", "alice",
                      "--token-file", dir_.File("rotating.token"), "--rate", "40", "--loop",
                      "--reconnect-max-ms", "500", "--stats-json", dir_.File("rotated.json")},
                     dir_.File("rotated.log"));
  std::this_thread::sleep_for(seconds(2));
  ASSERT_TRUE(agent.running()) << agent.log();
  client::testing::WriteFile(dir_.File("rotating.token"), "cccccccccccccccccccccccc\n");
  client::testing::WriteFile(dir_.File("tokens"), "publish cccccccccccccccccccccccc alice\n");
  server_.Signal(SIGHUP);
  std::this_thread::sleep_for(seconds(3));
  EXPECT_TRUE(agent.running()) << agent.log();
  agent.Signal(SIGINT);
  EXPECT_EQ(agent.Wait(seconds(20)), 0) << agent.log();
  const nlohmann::json stats = ReadJson(dir_.File("rotated.json"));
  EXPECT_EQ(stats["ok"], true) << stats.dump(2);
  EXPECT_GE(stats["uplink"]["reconnects"].get<int>(), 1) << stats.dump(2);
  // About 5 s at 40 Hz: frames were accepted after the rotation too, not only the first 2 s.
  EXPECT_GE(stats["uplink"]["accepted"].get<int>(), 150) << stats.dump(2);
  EXPECT_EQ(stats["uplink"]["rejected"], 0) << stats.dump(2);

  // Without a rotation (the file still holds the removed token) it is a fatal error, as before.
  client::testing::WriteFile(dir_.File("tokens"), "publish dddddddddddddddddddddddd alice\n");
  ChildProcess stale(
      {kAgent, "simulate", "--server", server_.address(), "--actor", "alice", "--token-file",
       dir_.File("rotating.token"), "--rate", "40", "--loop", "--reconnect-max-ms", "500"},
      dir_.File("stale.log"));
  std::this_thread::sleep_for(seconds(1));
  server_.Signal(SIGHUP);
  EXPECT_EQ(stale.Wait(seconds(20)), 1) << stale.log();
  EXPECT_THAT(stale.log(), HasSubstr("the token was revoked"));
}

// The agent resumes by itself after the server is killed and restarted on the same port, and
// poses flow again; what was lost in the outage is reported.
TEST_F(AgentServerTest, ResumesAfterTheServerIsKilledAndRestarted) {
  ChildProcess agent({kAgent, "simulate", "--server", server_.address(), "--actor", "phoenix",
                      "--rate", "40", "--loop", "--buffer-frames", "20", "--reconnect-max-ms",
                      "500", "--stats-interval", "1", "--stats-json", dir_.File("stats.json")},
                     dir_.File("agent.log"));
  {
    testing::PoseCounter before(server_.address(), "phoenix");
    ASSERT_TRUE(before.ok());
    ASSERT_TRUE(before.WaitFor(20, seconds(30))) << agent.log();
  }
  server_.Kill();
  std::this_thread::sleep_for(seconds(2));  // the agent buffers (and drops) meanwhile
  ASSERT_TRUE(agent.running()) << agent.log();
  std::string error;
  ASSERT_TRUE(server_.Start(&error)) << error;
  {
    testing::PoseCounter after(server_.address(), "phoenix");
    ASSERT_TRUE(after.ok());
    EXPECT_TRUE(after.WaitFor(20, seconds(30))) << agent.log();
  }
  agent.Signal(SIGTERM);
  ASSERT_EQ(agent.Wait(seconds(20)), 0) << agent.log();
  const nlohmann::json stats = ReadJson(dir_.File("stats.json"));
  ASSERT_TRUE(stats.is_object()) << agent.log();
  EXPECT_EQ(stats["stop_reason"], "signal");
  const nlohmann::json& u = stats["uplink"];
  EXPECT_GE(u["streams"].get<int>(), 2) << u.dump(2);
  EXPECT_GE(u["reconnects"].get<int>(), 1);
  EXPECT_GT(u["last_outage_s"].get<double>(), 1.0);  // the server was gone for 2 s at least
  // 2 s at 40 Hz is 80 frames against a buffer of 20: the oldest were dropped and counted.
  EXPECT_GT(u["dropped_disconnected"].get<uint64_t>(), 0u);
  ExpectFramesAccountedFor(u);
  EXPECT_THAT(agent.log(), HasSubstr("DISCONNECTED"));
}

}  // namespace
}  // namespace posecast::agent
