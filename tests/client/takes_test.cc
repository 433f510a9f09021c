// Takes against the real posecast-server process (--takes-dir, --tokens): every pose a
// subscriber saw is in the take, as WriteBvh writes it; the download is the server's file; the
// refusals and the token rules; a server killed mid-take gives it back repaired; posecast-takes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "absl/strings/str_split.h"
#include "posecast/client/client.h"
#include "posecast/core/bvh.h"
#include "tests/client/c_api_takes_check.h"
#include "tests/client/client_test_util.h"

namespace posecast::client {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;
using ::testing::HasSubstr;
using testing::ServerProcess;
using testing::WaitFor;

constexpr char kAdmin[] = "admin-token-0123456789";
constexpr char kViewer[] = "viewer-token-0123456789";
constexpr char kAnn[] = "publish-ann-0123456789";

std::unique_ptr<Client> ConnectTo(const std::string& address, const std::string& token) {
  ClientOptions options;
  options.server = address;
  options.token = token;
  options.connect_timeout = seconds(10);
  auto client = Client::Connect(options);
  EXPECT_TRUE(client.ok()) << client.status();
  return client.ok() ? *std::move(client) : nullptr;
}

// Sends `n` frames of the simulated walk at about 100 Hz (capture times exactly 10 ms apart) and
// waits for their acks.
void PublishFrames(Client& client, const std::string& actor, uint64_t n) {
  auto publisher = client.Publish(actor);
  ASSERT_TRUE(publisher.ok()) << publisher.status();
  const auto& frames = testing::SimulatedWalk();
  // Capture times on the tracker's regular 10 ms clock (not the send time, which a loaded
  // machine delays: the take's timeline would take a late send for a missing frame).
  const int64_t t0 = NowUnixNs();
  auto next = std::chrono::steady_clock::now();
  for (uint64_t i = 0; i < n; ++i) {
    const int64_t capture_ns = t0 + static_cast<int64_t>(i) * 10'000'000;
    ASSERT_TRUE((*publisher)->Send(frames[i % frames.size()], i + 1, capture_ns).ok());
    next += milliseconds(10);
    std::this_thread::sleep_until(next);
  }
  EXPECT_TRUE((*publisher)->WaitForAcks(n, seconds(20)));
  EXPECT_TRUE((*publisher)->Finish().ok());
}

// Waits until each of the `sent` frames was synthesised or superseded (the newest frame wins
// when synthesis falls behind, as under a sanitizer); returns how many were synthesised.
uint64_t SynthesisedOnceDone(Client& client, const std::string& actor, uint64_t sent) {
  uint64_t synthesised = 0;
  EXPECT_TRUE(WaitFor(
      [&] {
        absl::StatusOr<ActorInfo> info = client.GetActor(actor);
        if (!info.ok()) return false;
        synthesised = info->frames_synthesized;
        return info->frames_synthesized + info->frames_dropped >= sent;
      },
      seconds(60)));
  return synthesised;
}

class TakesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::WriteFile(dir_.File("tokens"), std::string("admin ") + kAdmin + "\nviewer " + kViewer +
                                                "\npublish " + kAnn + " ann\n");
    server_ = std::make_unique<ServerProcess>(
        std::vector<std::string>{"--takes-dir", takes_dir(), "--tokens", dir_.File("tokens")});
    std::string error;
    ASSERT_TRUE(server_->Start(&error)) << error;
    admin_ = ConnectTo(server_->address(), kAdmin);
    ASSERT_NE(admin_, nullptr);
    ASSERT_TRUE(admin_->CreateActor("ann").ok());
    ASSERT_TRUE(admin_->CreateActor("bob").ok());
  }
  std::string takes_dir() const { return dir_.File("takes"); }

  testing::TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<Client> admin_;
};

TEST_F(TakesTest, EveryPoseIsInTheTakeAndTheDownloadIsTheServersFile) {
  auto viewer = ConnectTo(server_->address(), kViewer);
  auto ann = ConnectTo(server_->address(), kAnn);
  ASSERT_NE(viewer, nullptr);
  ASSERT_NE(ann, nullptr);
  std::mutex mu;
  std::vector<Pose> seen;
  SubscribeOptions options;
  options.actor = "ann";
  options.server_queue_size = 1024;
  auto sub = viewer->Subscribe(options, [&](const Pose& pose) {
    std::lock_guard lock(mu);
    seen.push_back(pose);
  });
  ASSERT_TRUE(sub.ok()) << sub.status();
  ASSERT_TRUE(WaitFor([&] { return admin_->GetActor("ann")->subscribers == 1; }, seconds(10)));

  absl::StatusOr<TakeInfo> started = ann->StartTake("ann", "walk-1");  // the actor's own token
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(admin_->GetActor("ann")->subscribers, 1);  // the take is not a subscriber
  EXPECT_EQ(admin_->GetActor("ann")->recording_take, "walk-1");
  EXPECT_EQ(started->state, TakeState::kRecording) << TakeStateName(started->state);
  EXPECT_EQ(started->actor, "ann");
  PublishFrames(*ann, "ann", 120);
  const uint64_t synthesised = SynthesisedOnceDone(*admin_, "ann", 120);
  ASSERT_GT(synthesised, 0u);
  ASSERT_TRUE(WaitFor(
      [&] {
        std::lock_guard lock(mu);
        return seen.size() >= synthesised;
      },
      seconds(30)))
      << server_->log();
  absl::StatusOr<TakeInfo> stopped = ann->StopTake("walk-1");
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  EXPECT_EQ(stopped->state, TakeState::kComplete) << TakeStateName(stopped->state);
  EXPECT_EQ(stopped->end_reason, "stopped");
  EXPECT_EQ(admin_->GetActor("ann")->recording_take, "");
  EXPECT_EQ(stopped->frames, synthesised);
  EXPECT_EQ(stopped->dropped, 0u);
  EXPECT_NEAR(stopped->frame_time_s, 0.01, 1e-9);  // the capture clock's period
  EXPECT_FALSE(stopped->calibrated);
  // Every accepted frame is in sensors.pcrec, a superseded one too.
  EXPECT_EQ(stopped->sensor_frames, 120u);
  EXPECT_EQ(stopped->sensor_frames_dropped, 0u);

  // The take holds exactly the poses the subscriber received, in order.
  absl::StatusOr<ActorSkeleton> skeleton = viewer->GetSkeleton("ann");
  ASSERT_TRUE(skeleton.ok());
  Motion expected{"ann", skeleton->skeleton, 100.0, {}};
  {
    std::lock_guard lock(mu);
    ASSERT_EQ(seen.size(), synthesised);
    for (const Pose& pose : seen) {
      expected.poses.insert(expected.poses.end(), pose.dof_values.begin(), pose.dof_values.end());
    }
  }
  const std::string on_disk = testing::ReadFile(takes_dir() + "/walk-1/motion.bvh");
  // Same hierarchy, and each pose's frame line (at the BVH frame frames.csv gives it; frames
  // superseded before synthesis leave gaps in the capture times, filled with interpolated
  // frames) is WriteBvh's line for it; only the patched "Frames:"/"Frame Time:" differ in format.
  const std::string written = WriteBvh(expected);
  EXPECT_EQ(on_disk.substr(0, on_disk.find("MOTION\n")),
            written.substr(0, written.find("MOTION\n")));
  const auto frame_lines = [](const std::string& t) {
    return std::vector<std::string>(
        absl::StrSplit(t.substr(t.find('\n', t.find("Frame Time:")) + 1), '\n', absl::SkipEmpty()));
  };
  const std::vector<std::string> disk_lines = frame_lines(on_disk);
  const std::vector<std::string> pose_lines = frame_lines(written);
  EXPECT_EQ(disk_lines.size(), pose_lines.size() + stopped->filled_frames);
  const std::vector<std::string> rows = absl::StrSplit(
      testing::ReadFile(takes_dir() + "/walk-1/frames.csv"), '\n', absl::SkipEmpty());
  ASSERT_EQ(rows.size(), pose_lines.size() + 1);
  for (size_t i = 0; i < pose_lines.size(); ++i) {
    const std::vector<std::string> fields = absl::StrSplit(rows[i + 1], ',');
    ASSERT_EQ(fields.size(), 6u) << rows[i + 1];
    const size_t frame = std::stoul(fields[5]);
    ASSERT_LT(frame, disk_lines.size());
    if (stopped->filled_frames == 0) {
      EXPECT_EQ(disk_lines[frame], pose_lines[i]) << "pose " << i;
      continue;
    }
    // With filled frames between the poses the writer's previous frame (the branch it keeps
    // converted rotations continuous with) differs from WriteBvh's of the poses alone, so the
    // same pose may differ in the last printed digit.
    const std::vector<std::string> disk = absl::StrSplit(disk_lines[frame], ' ');
    const std::vector<std::string> want = absl::StrSplit(pose_lines[i], ' ');
    ASSERT_EQ(disk.size(), want.size()) << "pose " << i;
    for (size_t c = 0; c < want.size(); ++c) {
      const double a = std::stod(disk[c]), b = std::stod(want[c]);
      EXPECT_NEAR(a, b, 1e-9 * std::max(1.0, std::abs(b))) << "pose " << i << " channel " << c;
    }
  }

  // A viewer downloads every file; each is the server's file byte for byte.
  absl::StatusOr<std::vector<TakeInfo>> listed = viewer->ListTakes();
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->size(), 1u);
  ASSERT_EQ((*listed)[0].files.size(), 4u);  // motion.bvh, frames.csv, sensors.pcrec, take.json
  for (const TakeFile& file : (*listed)[0].files) {
    const std::string path = dir_.File("dl-" + file.name);
    absl::StatusOr<uint64_t> bytes = viewer->DownloadTake("walk-1", file.name, path);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    EXPECT_EQ(*bytes, file.bytes);
    EXPECT_EQ(testing::ReadFile(path), testing::ReadFile(takes_dir() + "/walk-1/" + file.name))
        << file.name;
  }
  absl::StatusOr<Motion> read = ReadBvh(dir_.File("dl-motion.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  // Superseded poses (the newest frame wins when synthesis falls behind) are interpolated.
  EXPECT_EQ(read->num_frames(), static_cast<int>(synthesised + stopped->filled_frames));
  EXPECT_EQ(
      absl::StrSplit(testing::ReadFile(dir_.File("dl-frames.csv")), '\n', absl::SkipEmpty())
          .begin()
          ->size(),
      std::string("sequence,capture_unix_ns,solved_unix_ns,sites_missing,prior_only,bvh_frame")
          .size());
}

TEST_F(TakesTest, RefusalsAndTokens) {
  auto viewer = ConnectTo(server_->address(), kViewer);
  auto ann = ConnectTo(server_->address(), kAnn);
  const auto status = [](const auto& result) { return result.status(); };
  EXPECT_EQ(status(viewer->StartTake("ann")),
            absl::PermissionDeniedError(
                "StartTake('ann'): recording takes needs the admin or a publish token"));
  EXPECT_EQ(status(ann->StartTake("bob")),
            absl::PermissionDeniedError("StartTake('bob'): this token may not record actor 'bob'"));
  EXPECT_EQ(status(admin_->StartTake("nobody")),
            absl::NotFoundError("StartTake('nobody'): no actor named 'nobody'"));
  EXPECT_EQ(status(admin_->StartTake("ann", "a b")).code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(admin_->StartTake("bob", "bob-1").ok());
  EXPECT_EQ(status(admin_->StartTake("bob", "bob-2")),
            absl::AlreadyExistsError(
                "StartTake('bob'): actor 'bob' is being recorded already (take 'bob-1')"));
  EXPECT_EQ(status(viewer->DownloadTake("bob-1", "motion.bvh", dir_.File("x.bvh"))),
            absl::FailedPreconditionError("DownloadTake('bob-1', 'motion.bvh'): take 'bob-1' is "
                                          "still recording; stop it first"));
  EXPECT_FALSE(std::filesystem::exists(dir_.File("x.bvh")));
  EXPECT_FALSE(std::filesystem::exists(dir_.File("x.bvh.part")));  // nothing half-written
  EXPECT_EQ(
      status(ann->StopTake("bob-1")),
      absl::PermissionDeniedError("StopTake('bob-1'): this token may not record actor 'bob'"));
  EXPECT_EQ(status(admin_->StopTake("missing")),
            absl::NotFoundError("StopTake('missing'): no take named 'missing'"));
  ASSERT_TRUE(admin_->StopTake("bob-1").ok());
  EXPECT_EQ(status(viewer->DownloadTake("bob-1", "nope", dir_.File("x"))).code(),
            absl::StatusCode::kNotFound);
  // ann's publish token sees ann's takes only.
  ASSERT_TRUE(ann->StartTake("ann", "ann-1").ok());
  ASSERT_TRUE(ann->StopTake("ann-1").ok());
  absl::StatusOr<std::vector<TakeInfo>> mine = ann->ListTakes();
  ASSERT_TRUE(mine.ok()) << mine.status();
  ASSERT_EQ(mine->size(), 1u);
  EXPECT_EQ((*mine)[0].take, "ann-1");
  EXPECT_EQ(viewer->ListTakes()->size(), 2u);
  EXPECT_EQ(status(ann->ListTakes("bob")),
            absl::PermissionDeniedError("ListTakes: this token may not read actor 'bob'"));
  // Deleting: the tokens of StopTake; the take is gone from the list and the disk.
  EXPECT_EQ(status(viewer->DeleteTake("ann-1")),
            absl::PermissionDeniedError(
                "DeleteTake('ann-1'): recording takes needs the admin or a publish token"));
  absl::StatusOr<TakeInfo> deleted = ann->DeleteTake("ann-1");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(deleted->take, "ann-1");
  EXPECT_TRUE(ann->ListTakes()->empty());
  EXPECT_FALSE(std::filesystem::exists(takes_dir() + "/ann-1"));
  EXPECT_EQ(status(ann->DeleteTake("ann-1")),
            absl::NotFoundError("DeleteTake('ann-1'): no take named 'ann-1'"));

  // A server without --takes-dir says how to get takes.
  ServerProcess plain;
  std::string error;
  ASSERT_TRUE(plain.Start(&error)) << error;
  auto client = ConnectTo(plain.address(), "");
  ASSERT_TRUE(client->CreateActor("ann").ok());
  EXPECT_EQ(status(client->StartTake("ann")),
            absl::FailedPreconditionError(
                "StartTake('ann'): this server records no takes (start it with --takes-dir DIR)"));
  EXPECT_EQ(status(client->ListTakes()).code(), absl::StatusCode::kFailedPrecondition);
}

// The server is killed mid-take (SIGKILL: nothing is finalised); started again it repairs the
// take, which then reads as the poses written before the kill.
TEST_F(TakesTest, AServerKilledMidTakeGivesTheTakeBackRepaired) {
  auto ann = ConnectTo(server_->address(), kAnn);
  ASSERT_TRUE(ann->StartTake("ann", "cut").ok());
  PublishFrames(*ann, "ann", 60);
  const uint64_t synthesised = SynthesisedOnceDone(*admin_, "ann", 60);
  // The writer has put every pose in the file (a running take's frames count what is written).
  ASSERT_TRUE(WaitFor(
      [&] {
        absl::StatusOr<std::vector<TakeInfo>> running = ann->ListTakes();
        return running.ok() && running->size() == 1 && (*running)[0].frames == synthesised &&
               (*running)[0].sensor_frames == 60;
      },
      seconds(20)));
  server_->Kill();
  std::string error;
  ASSERT_TRUE(server_->Start(&error)) << error;
  auto viewer = ConnectTo(server_->address(), kViewer);
  absl::StatusOr<std::vector<TakeInfo>> takes = viewer->ListTakes();
  ASSERT_TRUE(takes.ok()) << takes.status();
  ASSERT_EQ(takes->size(), 1u);
  const TakeInfo& cut = (*takes)[0];
  EXPECT_EQ(cut.state, TakeState::kInterrupted) << TakeStateName(cut.state);
  EXPECT_EQ(cut.frames, synthesised);
  EXPECT_EQ(cut.end_reason, "the server stopped while recording (" + std::to_string(synthesised) +
                                " poses and 60 sensor frames kept)");
  EXPECT_EQ(cut.sensor_frames, 60u);
  ASSERT_TRUE(viewer->DownloadTake("cut", "motion.bvh", dir_.File("cut.bvh")).ok());
  absl::StatusOr<Motion> read = ReadBvh(dir_.File("cut.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  // Frames superseded before synthesis (a loaded machine) were filled on the capture timeline,
  // and the repair counted them again from frames.csv.
  EXPECT_EQ(static_cast<uint64_t>(read->num_frames()), synthesised + cut.filled_frames);
  EXPECT_LE(synthesised + cut.filled_frames, 60u);
}

// Large takes over unreliable links: a stream that breaks (here the server is killed and
// started again mid-file) continues where it stopped; a FILE.part an earlier download left is
// resumed when its last 64 KiB are the file's, and started again when they are not.
TEST_F(TakesTest, ADownloadContinuesAfterARestartAndResumesOnlyItsOwnPartialFile) {
  auto viewer = ConnectTo(server_->address(), kViewer);
  ASSERT_NE(viewer, nullptr);
  ASSERT_TRUE(admin_->StartTake("ann", "big").ok());
  ASSERT_TRUE(admin_->StopTake("big").ok());
  // A file of 8 MiB (an hour of poses is hundreds), every byte position distinct enough.
  const std::string server_file = takes_dir() + "/big/frames.csv";
  std::string content(8 << 20, '\0');
  uint64_t x = 12345;
  for (char& c : content) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    c = static_cast<char>(x >> 56);
  }
  testing::WriteFile(server_file, content);
  const std::string path = dir_.File("big.csv");

  // The server dies after the first MiB and comes back on the same port.
  TakeDownloadOptions options;
  bool restarted = false;
  std::string restart_error;
  options.on_progress = [&](uint64_t received, uint64_t total) {
    EXPECT_EQ(total, content.size());
    if (!restarted && received >= (1u << 20)) {
      restarted = true;
      server_->Kill();
      if (!server_->Start(&restart_error)) ADD_FAILURE() << restart_error;
    }
  };
  absl::StatusOr<TakeDownload> done = viewer->DownloadTake("big", "frames.csv", path, options);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_TRUE(restarted);
  EXPECT_EQ(done->bytes, content.size());
  EXPECT_EQ(done->resumed_at, 0u);
  EXPECT_GE(done->attempts, 2);
  EXPECT_TRUE(testing::ReadFile(path) == content);
  EXPECT_FALSE(std::filesystem::exists(path + ".part"));

  // A partial file of this take: only the rest is fetched.
  options.on_progress = nullptr;
  testing::WriteFile(path + ".part", content.substr(0, 3'000'000));
  done = viewer->DownloadTake("big", "frames.csv", path, options);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->resumed_at, 3'000'000u);
  EXPECT_EQ(done->attempts, 1);
  EXPECT_TRUE(testing::ReadFile(path) == content);
  // One of another file (same size, other bytes), or longer than the file: started again.
  for (const std::string& foreign :
       {std::string(3'000'000, 'x'), content + "and more", content.substr(1, 70'000)}) {
    testing::WriteFile(path + ".part", foreign);
    done = viewer->DownloadTake("big", "frames.csv", path, options);
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(done->resumed_at, 0u);
    EXPECT_EQ(done->attempts, 2);  // the refused resume, then the whole file
    EXPECT_TRUE(testing::ReadFile(path) == content);
  }
  // --no-resume's way: the partial file is ignored.
  testing::WriteFile(path + ".part", content.substr(0, 1000));
  options.resume = false;
  done = viewer->DownloadTake("big", "frames.csv", path, options);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->resumed_at, 0u);
  EXPECT_EQ(done->attempts, 1);
  EXPECT_TRUE(testing::ReadFile(path) == content);
  // This machine's side failing is not the server's: no retry, and not UNAVAILABLE.
  done = viewer->DownloadTake("big", "frames.csv", dir_.File("no-such-folder/big.csv"), options);
  EXPECT_EQ(done.status().code(), absl::StatusCode::kInternal) << done.status();
  EXPECT_THAT(std::string(done.status().message()),
              HasSubstr("cannot create " + dir_.File("no-such-folder/big.csv.part")));
  // A server that stays away: the download gives up after max_attempts, keeping what arrived
  // for the next one.
  options.resume = true;
  options.max_attempts = 3;
  testing::WriteFile(path + ".part", content.substr(0, 5000));
  server_->Kill();
  done = viewer->DownloadTake("big", "frames.csv", path, options);
  EXPECT_EQ(done.status().code(), absl::StatusCode::kUnavailable) << done.status();
  EXPECT_EQ(testing::ReadFile(path + ".part"), content.substr(0, 5000));
}

TEST_F(TakesTest, PosecastTakesStartsStopsListsAndDownloads) {
  const std::string tool = POSECAST_TAKES_BIN;
  testing::WriteFile(dir_.File("admin.token"), std::string(kAdmin) + "\n");
  const std::vector<std::string> connect = {tool, "--server", server_->address(), "--token-file",
                                            dir_.File("admin.token")};
  const auto run = [&](std::vector<std::string> words, std::string* out) {
    std::vector<std::string> argv = connect;
    argv.insert(argv.end(), words.begin(), words.end());
    return testing::RunProcess(argv, out, seconds(30));
  };
  std::string out;
  ASSERT_EQ(run({"start", "ann", "--name", "cli-1"}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("take 'cli-1' of actor 'ann': recording, 0 poses"));
  auto ann = ConnectTo(server_->address(), kAnn);
  PublishFrames(*ann, "ann", 30);
  const std::string poses = std::to_string(SynthesisedOnceDone(*admin_, "ann", 30)) + " poses";
  ASSERT_EQ(run({"stop", "cli-1"}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("take 'cli-1' of actor 'ann': complete, " + poses));
  EXPECT_THAT(out, HasSubstr("ended: stopped"));
  ASSERT_EQ(run({"list", "--json", dir_.File("takes.json")}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("cli-1"));
  EXPECT_THAT(out, HasSubstr("1 take(s)"));
  const nlohmann::json json = nlohmann::json::parse(testing::ReadFile(dir_.File("takes.json")));
  ASSERT_EQ(json.size(), 1u);
  EXPECT_EQ(std::to_string(json[0]["frames"].get<uint64_t>()) + " poses", poses);
  EXPECT_EQ(json[0]["state"], "complete");
  ASSERT_EQ(run({"download", "cli-1", "--out", dir_.File("out")}, &out), 0) << out;
  for (const char* file : {"motion.bvh", "frames.csv", "sensors.pcrec", "take.json"}) {
    EXPECT_EQ(testing::ReadFile(dir_.File("out") + "/cli-1/" + file),
              testing::ReadFile(takes_dir() + "/cli-1/" + file))
        << file;
  }
  // A partial file left by an interrupted download is resumed.
  std::filesystem::create_directories(dir_.File("one") + "/cli-1");
  testing::WriteFile(dir_.File("one") + "/cli-1/frames.csv.part",
                     testing::ReadFile(takes_dir() + "/cli-1/frames.csv").substr(0, 10));
  ASSERT_EQ(run({"download", "cli-1", "--out", dir_.File("one"), "--file", "frames.csv"}, &out), 0)
      << out;
  EXPECT_THAT(out, HasSubstr("frames.csv ("));
  EXPECT_THAT(out, HasSubstr(" bytes, resumed at byte 10)"));
  EXPECT_EQ(testing::ReadFile(dir_.File("one") + "/cli-1/frames.csv"),
            testing::ReadFile(takes_dir() + "/cli-1/frames.csv"));
  testing::WriteFile(dir_.File("one") + "/cli-1/frames.csv.part", "0123456789");
  ASSERT_EQ(
      run({"download", "cli-1", "--out", dir_.File("one"), "--file", "frames.csv", "--no-resume"},
          &out),
      0)
      << out;
  EXPECT_THAT(out, ::testing::Not(HasSubstr("resumed")));
  EXPECT_FALSE(std::filesystem::exists(dir_.File("one") + "/cli-1/motion.bvh"));
  EXPECT_TRUE(std::filesystem::exists(dir_.File("one") + "/cli-1/frames.csv"));
  ASSERT_EQ(run({"delete", "cli-1"}, &out), 0) << out;
  EXPECT_THAT(out, HasSubstr("deleted: take 'cli-1' of actor 'ann': complete, " + poses));
  EXPECT_FALSE(std::filesystem::exists(takes_dir() + "/cli-1"));
  // Failures and usage.
  EXPECT_EQ(run({"stop", "nope"}, &out), 1);
  EXPECT_THAT(out, HasSubstr("no take named 'nope'"));
  EXPECT_EQ(run({"download", "nope"}, &out), 1);
  EXPECT_THAT(out, HasSubstr("no take named 'nope'"));
  EXPECT_EQ(run({"dance"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("expected 'start ACTOR', 'stop TAKE'"));
  EXPECT_EQ(run({"stop", "cli-1", "--json", "x"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--json is for 'list'"));
  EXPECT_EQ(testing::RunProcess({tool, "--help"}, &out, seconds(10)), 0);
  EXPECT_THAT(out, HasSubstr("usage: posecast-takes"));
  EXPECT_THAT(out, HasSubstr("posecast-takes ... delete TAKE"));
}

// The C API's take calls, made from C.
TEST_F(TakesTest, TheCApiStartsStopsDownloadsAndDeletes) {
  struct Context {
    std::string address;
    uint64_t synthesised = 0;
  } context{server_->address()};
  c_takes_summary c;
  c_takes_check(
      server_->address().c_str(), kAnn, "ann", dir_.File("c.bvh").c_str(),
      [](void* p) {
        auto* ctx = static_cast<Context*>(p);
        auto client = ConnectTo(ctx->address, kAnn);
        PublishFrames(*client, "ann", 40);
        ctx->synthesised = SynthesisedOnceDone(*client, "ann", 40);
      },
      &context, &c);
  ASSERT_EQ(c.connect, POSECAST_OK);
  EXPECT_EQ(c.start_null, POSECAST_ERROR_INVALID_ARGUMENT);
  EXPECT_EQ(c.start, POSECAST_OK);
  EXPECT_STREQ(c.take, "c-take");
  EXPECT_EQ(c.start_again, POSECAST_ERROR_ALREADY_EXISTS);
  EXPECT_THAT(c.start_again_error, HasSubstr("actor 'ann' is being recorded already"));
  EXPECT_EQ(c.download_recording, POSECAST_ERROR_FAILED_PRECONDITION);
  EXPECT_EQ(c.stop, POSECAST_OK);
  EXPECT_EQ(c.frames, context.synthesised);
  EXPECT_GT(c.frames, 0u);
  EXPECT_EQ(c.dropped, 0u);
  EXPECT_EQ(c.download, POSECAST_OK);
  EXPECT_EQ(c.bytes, std::filesystem::file_size(dir_.File("c.bvh")));
  absl::StatusOr<Motion> read = ReadBvh(dir_.File("c.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  // Every pose, plus the frames superseded before synthesis (a loaded machine) filled on the
  // capture timeline — never more than the 40 published (the C API does not report the filled
  // count; TakesTest.EveryPoseIsInTheTakeAndTheDownloadIsTheServersFile checks it exactly).
  EXPECT_GE(static_cast<uint64_t>(read->num_frames()), context.synthesised);
  EXPECT_LE(read->num_frames(), 40);
  EXPECT_EQ(c.delete_take, POSECAST_OK);
  EXPECT_EQ(c.delete_again, POSECAST_ERROR_NOT_FOUND);
  EXPECT_THAT(c.delete_again_error, HasSubstr("no take named 'c-take'"));
}

}  // namespace
}  // namespace posecast::client
