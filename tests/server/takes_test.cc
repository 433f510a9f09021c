// TakeStore on an in-process actor (no gRPC): every delivered pose lands in the take's BVH and
// CSV exactly as WriteBvh would write it, every accepted sensor frame in its sensors.pcrec bit
// for bit; poses and frames are either written or counted as dropped; a deleted actor or a
// shutdown ends a take; refusals name what is wrong; a take a crash left "recording" is
// repaired into a readable, INTERRUPTED take.
#include "posecast/server/takes.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "absl/strings/str_split.h"
#include "posecast/core/bvh.h"
#include "posecast/core/procedural.h"
#include "posecast/core/recording.h"
#include "posecast/core/resample.h"
#include "tests/common/clock.h"
#include "tests/common/files.h"

namespace posecast::server {
namespace {

using posecast::testing::NowUnixNs;
using posecast::testing::ReadFile;
using posecast::testing::TempDir;
using posecast::testing::WriteFile;
using ::testing::HasSubstr;

constexpr int64_t kStartNs = 1'700'000'000'000'000'000;
constexpr int64_t kPeriodNs = 10'000'000;  // 100 Hz

// Frame `f` of the procedural walk as the engine would deliver it.
std::shared_ptr<const SolvedFrame> FrameOf(const Motion& walk, int f, int sites_missing = 0) {
  auto frame = std::make_shared<SolvedFrame>();
  const std::span<const double> pose = walk.frame(f % walk.num_frames());
  frame->base.mutable_dof_values()->Add(pose.begin(), pose.end());
  frame->base.set_sequence(static_cast<uint64_t>(f + 1));
  frame->base.mutable_status()->set_sites_missing(sites_missing);
  frame->base.mutable_status()->set_prior_only(sites_missing == 6);
  frame->capture_ns = kStartNs + f * kPeriodNs;
  frame->solved_ns = frame->capture_ns + 2'000'000;
  return frame;
}

// Sensor frame `f` as ingest accepts it: every value distinct, some sites not tracking.
PendingFrame InputOf(int f) {
  PendingFrame in;
  in.sequence = static_cast<uint64_t>(f + 1);
  in.capture_ns = kStartNs + f * kPeriodNs;
  in.received_ns = NowUnixNs();
  for (int s = 0; s < kNumSensorSites; ++s) {
    SiteReading& r = in.frame.sites[s];
    r.position_m = Eigen::Vector3d(0.01 * f + s, -0.5 * s, 1.0 / (f + s + 1));
    r.orientation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.01 * f + 0.3 * s, Eigen::Vector3d::UnitY()));
    r.position_valid = (f + s) % 7 != 0;
    r.orientation_valid = (f + s) % 5 != 0;
  }
  in.frame.time_s = static_cast<double>(in.capture_ns) * 1e-9;
  return in;
}

// Accepts sensor frames [from, to) and delivers their poses, as the engine does.
void Feed(Actor& actor, const Motion& walk, int from, int to) {
  for (int f = from; f < to; ++f) {
    actor.Ingest(InputOf(f), /*stream_id=*/1);
    actor.Deliver(FrameOf(walk, f));
  }
}

class TakeStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::optional<Motion> walk = GenerateDefaultMotion("walk");
    ASSERT_TRUE(walk.has_value());
    walk_ = *std::move(walk);
  }
  std::string TakeFile(const std::string& take, const std::string& file) const {
    return dir_.File("takes") + "/" + take + "/" + file;
  }
  // What a crash leaves of an ended take: take.json still "recording" with no counts, the BVH
  // header never patched, `bvh_tail` (half a line) after the last frame.
  void LeaveAsACrashWould(const std::string& take, const std::string& bvh_tail = "") {
    const std::string json_path = TakeFile(take, "take.json");
    nlohmann::json json = nlohmann::json::parse(ReadFile(json_path));
    json["state"] = "recording";
    json["frames"] = 0;
    json["filled_frames"] = 0;
    WriteFile(json_path, json.dump(2));
    std::string bvh = ReadFile(TakeFile(take, "motion.bvh"));
    bvh.replace(bvh.find("Frames: ") + 8, 10, "         0");
    WriteFile(TakeFile(take, "motion.bvh"), bvh + bvh_tail);
  }
  // The take's motion.bvh reads as `frames` frames at `fps`.
  void ExpectBvh(const std::string& take, int frames, double fps) {
    absl::StatusOr<Motion> read = ReadBvh(TakeFile(take, "motion.bvh"));
    ASSERT_TRUE(read.ok()) << read.status();
    EXPECT_EQ(read->num_frames(), frames);
    EXPECT_EQ(read->fps, fps);
  }
  // The take as a server starting on the folder finds it (repaired).
  TakeInfo Reopened(const std::string& take) {
    absl::StatusOr<std::unique_ptr<TakeStore>> store = TakeStore::Open(dir_.File("takes"));
    EXPECT_TRUE(store.ok()) << store.status();
    if (!store.ok()) return {};
    absl::StatusOr<TakeInfo> info = (*store)->Get(take);
    EXPECT_TRUE(info.ok()) << info.status();
    return info.ok() ? *info : TakeInfo{};
  }
  TempDir dir_;
  Motion walk_;
};

TEST_F(TakeStoreTest, EveryDeliveredPoseIsWrittenAsWriteBvhWouldWriteIt) {
  ServiceMetrics metrics;
  TakeStoreOptions options;
  options.metrics = &metrics;
  absl::StatusOr<std::unique_ptr<TakeStore>> store = TakeStore::Open(dir_.File("takes"), options);
  ASSERT_TRUE(store.ok()) << store.status();
  auto actor = std::make_shared<Actor>("ann", kStartNs);
  absl::StatusOr<TakeInfo> started = (*store)->Start(actor, walk_.skeleton, "walk-1");
  ASSERT_TRUE(started.ok()) << started.status();
  EXPECT_EQ(started->take, "walk-1");
  EXPECT_EQ(started->actor, "ann");
  EXPECT_EQ(started->state, TakeState::kRecording);
  EXPECT_FALSE(started->calibrated);
  EXPECT_EQ(actor->num_subscribers(), 0);  // the recorder is not a subscription
  v1::ActorInfo during;
  actor->FillInfo(&during);
  EXPECT_EQ(during.recording_take(), "walk-1");
  EXPECT_EQ(metrics.takes_recording.value(), 1);
  constexpr int kFrames = 150;
  for (int f = 0; f < kFrames; ++f) {
    actor->Ingest(InputOf(f), /*stream_id=*/1);
    actor->Deliver(FrameOf(walk_, f, f == 7 ? 2 : 0));
  }
  absl::StatusOr<TakeInfo> stopped = (*store)->Stop("walk-1");
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  EXPECT_EQ(actor->num_subscribers(), 0);
  EXPECT_EQ(metrics.takes_recording.value(), 0);
  v1::ActorInfo after;
  actor->FillInfo(&after);
  EXPECT_EQ(after.recording_take(), "");
  EXPECT_EQ(metrics.take_poses_written.value(), static_cast<uint64_t>(kFrames));
  EXPECT_EQ(metrics.take_poses_dropped.value(), 0u);
  EXPECT_EQ(metrics.take_sensor_frames_written.value(), static_cast<uint64_t>(kFrames));
  EXPECT_EQ(metrics.take_sensor_frames_dropped.value(), 0u);
  EXPECT_EQ(metrics.take_write_errors.value(), 0u);
  EXPECT_EQ(stopped->state, TakeState::kComplete);
  EXPECT_EQ(stopped->end_reason, "stopped");
  EXPECT_EQ(stopped->frames, static_cast<uint64_t>(kFrames));
  EXPECT_EQ(stopped->dropped, 0u);
  EXPECT_NEAR(stopped->frame_time_s, 0.01, 1e-12);
  EXPECT_GE(stopped->stopped_unix_ns, stopped->started_unix_ns);
  std::vector<std::string> names;
  for (const TakeFileInfo& f : stopped->files) names.push_back(f.name);
  EXPECT_EQ(names,
            (std::vector<std::string>{"motion.bvh", "frames.csv", "sensors.pcrec", "take.json"}));
  EXPECT_EQ(stopped->sensor_frames, static_cast<uint64_t>(kFrames));
  EXPECT_EQ(stopped->sensor_frames_dropped, 0u);

  // sensors.pcrec: the agent's frame recording of every accepted frame, as it was accepted.
  absl::StatusOr<Recording> sensors = ReadRecording(TakeFile("walk-1", "sensors.pcrec"));
  ASSERT_TRUE(sensors.ok()) << sensors.status();
  EXPECT_EQ(sensors->header.kind, RecordingKind::kFrames);
  EXPECT_EQ(sensors->header.start_unix_ns, started->started_unix_ns);
  EXPECT_EQ(sensors->header.metadata.at("source"), "posecast-take");
  EXPECT_EQ(sensors->header.metadata.at("actor"), "ann");
  EXPECT_EQ(sensors->header.metadata.at("take"), "walk-1");
  ASSERT_EQ(sensors->frames.size(), static_cast<size_t>(kFrames));
  int64_t previous_t = 0;
  for (int f = 0; f < kFrames; ++f) {
    const RecordedFrame& got = sensors->frames[f];
    const PendingFrame want = InputOf(f);
    EXPECT_GE(got.t_ns, previous_t);
    previous_t = got.t_ns;
    EXPECT_EQ(got.frame.t_capture_ns, want.capture_ns);
    for (int s = 0; s < kNumSensorSites; ++s) {
      const SiteReading& a = got.frame.sites[s];
      const SiteReading& b = want.frame.sites[s];
      EXPECT_EQ(a.position_m, b.position_m) << f << " " << s;
      EXPECT_EQ(a.orientation.coeffs(), b.orientation.coeffs()) << f << " " << s;
      EXPECT_EQ(a.position_valid, b.position_valid) << f << " " << s;
      EXPECT_EQ(a.orientation_valid, b.orientation_valid) << f << " " << s;
      EXPECT_EQ(got.frame.status[s], b.position_valid || b.orientation_valid
                                         ? TrackerStatus::kOk
                                         : TrackerStatus::kNotTracking);
    }
  }
  EXPECT_LE(sensors->frames.back().t_ns, stopped->stopped_unix_ns - stopped->started_unix_ns);

  // The BVH: WriteBvh's text for the same poses, with the patched count and frame time.
  const std::string bvh = ReadFile(TakeFile("walk-1", "motion.bvh"));
  Motion expected{walk_.name, walk_.skeleton, 100.0, {}};
  for (int f = 0; f < kFrames; ++f) {
    const std::span<const double> pose = walk_.frame(f % walk_.num_frames());
    expected.poses.insert(expected.poses.end(), pose.begin(), pose.end());
  }
  // Same hierarchy, same frame lines; only the patched "Frames:"/"Frame Time:" differ in format.
  const std::string written = WriteBvh(expected);
  const auto split = [](const std::string& t) {
    return std::pair(t.substr(0, t.find("MOTION\n")),
                     t.substr(t.find('\n', t.find("Frame Time:"))));
  };
  EXPECT_EQ(split(bvh), split(written));
  absl::StatusOr<Motion> read = ParseBvh(bvh, "motion.bvh");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_frames(), kFrames);
  EXPECT_EQ(read->fps, 100.0);

  // The CSV: one row per pose, with its sequence, times and status.
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(TakeFile("walk-1", "frames.csv")), '\n', absl::SkipEmpty());
  ASSERT_EQ(rows.size(), static_cast<size_t>(kFrames + 1));
  EXPECT_EQ(rows[0], "sequence,capture_unix_ns,solved_unix_ns,sites_missing,prior_only,bvh_frame");
  EXPECT_EQ(rows[1], "1,1700000000000000000,1700000000002000000,0,0,0");
  EXPECT_EQ(rows[8], "8,1700000000070000000,1700000000072000000,2,0,7");

  // take.json says what Stop said; Get and List read it back.
  const nlohmann::json json = nlohmann::json::parse(ReadFile(TakeFile("walk-1", "take.json")));
  EXPECT_EQ(json["format"], "posecast-take");
  EXPECT_EQ(json["state"], "complete");
  EXPECT_EQ(json["frames"], kFrames);
  EXPECT_EQ(json["filled_frames"], 0);
  EXPECT_EQ(stopped->filled_frames, 0u);
  EXPECT_EQ(stopped->timeline_breaks, 0u);
  absl::StatusOr<TakeInfo> again = (*store)->Stop("walk-1");  // idempotent
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->frames, static_cast<uint64_t>(kFrames));
  std::vector<TakeInfo> listed = (*store)->List("");
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed[0].take, "walk-1");
  EXPECT_TRUE((*store)->List("bob").empty());
}

TEST_F(TakeStoreTest, RefusalsNameWhatIsWrong) {
  absl::StatusOr<std::unique_ptr<TakeStore>> store = TakeStore::Open(dir_.File("takes"));
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  auto bob = std::make_shared<Actor>("bob", kStartNs);
  for (const std::string& bad :
       std::vector<std::string>{"../escape", ".hidden", "a b", std::string(65, 'x')}) {
    absl::Status s = (*store)->Start(ann, walk_.skeleton, bad).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(std::string(s.message()), HasSubstr("characters from [A-Za-z0-9_.-]"));
  }
  absl::StatusOr<TakeInfo> first = (*store)->Start(ann, walk_.skeleton, "");
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_THAT(first->take, ::testing::MatchesRegex("ann_[0-9]{8}T[0-9]{6}Z"));
  EXPECT_EQ((*store)->Start(ann, walk_.skeleton, "other").status(),
            absl::AlreadyExistsError("actor 'ann' is being recorded already (take '" + first->take +
                                     "')"));
  EXPECT_EQ((*store)->Start(bob, walk_.skeleton, first->take).status(),
            absl::AlreadyExistsError("take '" + first->take + "' exists already"));
  EXPECT_EQ((*store)->FilePath(first->take, "motion.bvh").status(),
            absl::FailedPreconditionError("take '" + first->take +
                                          "' is still recording; stop it first"));
  ASSERT_TRUE((*store)->Stop(first->take).ok());
  EXPECT_TRUE((*store)->FilePath(first->take, "motion.bvh").ok());
  EXPECT_EQ((*store)->FilePath(first->take, "calibration.json").status(),
            absl::NotFoundError("take '" + first->take +
                                "' has no file 'calibration.json' (it has motion.bvh, "
                                "frames.csv, sensors.pcrec, take.json)"));
  EXPECT_EQ((*store)->FilePath(first->take, "../../etc/passwd").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ((*store)->Stop("../takes").status(), absl::NotFoundError("no take named '../takes'"));
  EXPECT_EQ((*store)->Get("nope").status(), absl::NotFoundError("no take named 'nope'"));
  // A second take of the same actor is fine once the first has ended.
  EXPECT_TRUE((*store)->Start(ann, walk_.skeleton, "second").ok());
  // Deleting: refused while recording, then the folder goes.
  EXPECT_EQ((*store)->Delete("second").status(),
            absl::FailedPreconditionError("take 'second' is still recording; stop it first"));
  absl::StatusOr<TakeInfo> deleted = (*store)->Delete(first->take);
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(deleted->take, first->take);
  EXPECT_FALSE(std::filesystem::exists(TakeFile(first->take, "take.json")));
  EXPECT_EQ((*store)->Delete(first->take).status(),
            absl::NotFoundError("no take named '" + first->take + "'"));
  EXPECT_EQ((*store)->Delete("..").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(std::filesystem::exists(dir_.File("takes")));

  // A folder that cannot be created or written.
  WriteFile(dir_.File("file"), "x");
  EXPECT_THAT(std::string(TakeStore::Open(dir_.File("file")).status().message()),
              HasSubstr("--takes-dir " + dir_.File("file")));
}

TEST_F(TakeStoreTest, ADeletedActorOrAShutdownEndsTheTakeAndTheCalibrationIsKept) {
  auto store = TakeStore::Open(dir_.File("takes"));
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  auto body = std::make_shared<ActorBody>();
  body->skeleton = walk_.skeleton;
  body->file_text = "{\"calibration\": 1}\n";
  ann->SetBody(body);
  ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "cal").ok());
  // While it records, the actor's body stays the one the take is on.
  EXPECT_EQ(ann->ChangeBody(nullptr),
            absl::FailedPreconditionError("actor 'ann' is being recorded (take 'cal'); stop the "
                                          "take before changing its calibration"));
  bool committed = false;
  EXPECT_FALSE(ann->ChangeBody(nullptr,
                               [&] {
                                 committed = true;
                                 return absl::OkStatus();
                               })
                   .ok());
  EXPECT_FALSE(committed);
  EXPECT_EQ(ann->body(), body);
  for (int f = 0; f < 20; ++f) ann->Deliver(FrameOf(walk_, f));
  EXPECT_EQ(ann->Close(absl::NotFoundError("actor 'ann' was deleted")), 0);  // no subscription
  // The take ends by itself; Stop then reports it.
  absl::StatusOr<TakeInfo> ended;
  for (int i = 0; i < 500; ++i) {
    ended = (*store)->Get("cal");
    if (ended.ok() && ended->state != TakeState::kRecording) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(ended.ok());
  EXPECT_EQ(ended->state, TakeState::kComplete);
  EXPECT_EQ(ended->end_reason, "actor 'ann' was deleted");
  EXPECT_EQ(ended->frames, 20u);
  EXPECT_TRUE(ended->calibrated);
  EXPECT_EQ(ReadFile(TakeFile("cal", "calibration.json")), "{\"calibration\": 1}\n");
  EXPECT_EQ((*store)->Stop("cal")->end_reason, "actor 'ann' was deleted");
  EXPECT_TRUE(ann->ChangeBody(nullptr).ok());  // the take has ended
  EXPECT_EQ(ann->body(), nullptr);
  // A new actor of that name can be recorded.
  auto ann2 = std::make_shared<Actor>("ann", kStartNs);
  ASSERT_TRUE((*store)->Start(ann2, walk_.skeleton, "after").ok());
  for (int f = 0; f < 5; ++f) ann2->Deliver(FrameOf(walk_, f));
  store->reset();  // the server shuts down
  EXPECT_EQ(ann2->num_subscribers(), 0);
  const nlohmann::json json = nlohmann::json::parse(ReadFile(TakeFile("after", "take.json")));
  EXPECT_EQ(json["state"], "complete");
  EXPECT_EQ(json["end_reason"], "server shutdown");
  EXPECT_EQ(json["frames"], 5);
}

TEST_F(TakeStoreTest, PosesAreWrittenOrCountedAsDroppedNeverLost) {
  ServiceMetrics metrics;
  TakeStoreOptions options;
  options.max_backlog = 2;  // a writer that falls behind at once
  options.metrics = &metrics;
  auto store = TakeStore::Open(dir_.File("takes"), options);
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "burst").ok());
  constexpr int kFrames = 3000;
  Feed(*ann, walk_, 0, kFrames);
  absl::StatusOr<TakeInfo> stopped = (*store)->Stop("burst");
  ASSERT_TRUE(stopped.ok());
  EXPECT_EQ(stopped->frames + stopped->dropped, static_cast<uint64_t>(kFrames));
  EXPECT_EQ(stopped->sensor_frames + stopped->sensor_frames_dropped,
            static_cast<uint64_t>(kFrames));
  absl::StatusOr<Recording> sensors = ReadRecording(TakeFile("burst", "sensors.pcrec"));
  ASSERT_TRUE(sensors.ok()) << sensors.status();
  EXPECT_EQ(sensors->frames.size(), stopped->sensor_frames);
  EXPECT_EQ(metrics.take_sensor_frames_written.value(), stopped->sensor_frames);
  EXPECT_EQ(metrics.take_sensor_frames_dropped.value(), stopped->sensor_frames_dropped);
  EXPECT_EQ(metrics.take_poses_written.value(), stopped->frames);
  EXPECT_EQ(metrics.take_poses_dropped.value(), stopped->dropped);
  absl::StatusOr<Motion> read = ReadBvh(TakeFile("burst", "motion.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  // The dropped poses' frames are interpolated on the timeline (how many depends on which poses
  // the writer kept: none before it has learnt the period, none across gaps over 10 s).
  EXPECT_EQ(static_cast<uint64_t>(read->num_frames()), stopped->frames + stopped->filled_frames);
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(TakeFile("burst", "frames.csv")), '\n', absl::SkipEmpty());
  EXPECT_EQ(rows.size(), stopped->frames + 1);
}

// The disk fills up mid-take (a file size limit stands in for it): the take stops writing,
// keeps every complete pose readable, and counts the rest as dropped.
TEST_F(TakeStoreTest, AFailedWriteCutsTheTakeShortButKeepsItReadable) {
  ServiceMetrics metrics;
  TakeStoreOptions options;
  options.metrics = &metrics;
  auto store = TakeStore::Open(dir_.File("takes"), options);
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "full").ok());
  Feed(*ann, walk_, 0, 10);
  for (int i = 0;
       i < 500 && ((*store)->Get("full")->frames < 10 || (*store)->Get("full")->sensor_frames < 10);
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ((*store)->Get("full")->frames, 10u);
  const uintmax_t size = std::filesystem::file_size(TakeFile("full", "motion.bvh"));
  // From now on no file may grow beyond a few more poses (SIGXFSZ ignored: write fails EFBIG).
  std::signal(SIGXFSZ, SIG_IGN);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit limited = saved;
  limited.rlim_cur = size + 4000;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
  Feed(*ann, walk_, 10, 200);
  absl::StatusOr<TakeInfo> stopped = (*store)->Stop("full");
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &saved), 0);
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  EXPECT_EQ(stopped->end_reason, "stopped (a write failed: the take is cut short)");
  EXPECT_GE(stopped->frames, 10u);
  EXPECT_LT(stopped->frames, 200u);
  EXPECT_EQ(stopped->frames + stopped->dropped, 200u);
  EXPECT_GE(stopped->sensor_frames, 10u);
  EXPECT_EQ(stopped->sensor_frames + stopped->sensor_frames_dropped, 200u);
  EXPECT_EQ(metrics.take_write_errors.value(), 1u);
  EXPECT_EQ(metrics.take_poses_dropped.value(), stopped->dropped);
  absl::StatusOr<Motion> read = ReadBvh(TakeFile("full", "motion.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(static_cast<uint64_t>(read->num_frames()), stopped->frames);
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(TakeFile("full", "frames.csv")), '\n', absl::SkipEmpty());
  EXPECT_EQ(rows.size(), stopped->frames + 1);
  absl::StatusOr<Recording> sensors = ReadRecording(TakeFile("full", "sensors.pcrec"));
  ASSERT_TRUE(sensors.ok()) << sensors.status();  // cut back and ended
  EXPECT_EQ(sensors->frames.size(), stopped->sensor_frames);
}

TEST_F(TakeStoreTest, ATakeACrashLeftRecordingIsRepairedAndInterrupted) {
  {
    auto store = TakeStore::Open(dir_.File("takes"));
    ASSERT_TRUE(store.ok());
    auto ann = std::make_shared<Actor>("ann", kStartNs);
    ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "crash").ok());
    Feed(*ann, walk_, 0, 12);
    ASSERT_TRUE((*store)->Stop("crash").ok());
  }
  LeaveAsACrashWould("crash", "1.5 2.5 3");
  // The sensor recording: no end record, the last frame record torn.
  const std::string sensors = ReadFile(TakeFile("crash", "sensors.pcrec"));
  WriteFile(TakeFile("crash", "sensors.pcrec"), sensors.substr(0, sensors.size() - 25 - 100));

  const TakeInfo info = Reopened("crash");
  EXPECT_EQ(info.state, TakeState::kInterrupted);
  EXPECT_EQ(info.frames, 12u);
  EXPECT_EQ(info.end_reason,
            "the server stopped while recording (12 poses and 11 sensor frames kept)");
  EXPECT_EQ(info.sensor_frames, 11u);
  EXPECT_NEAR(info.frame_time_s, 0.01, 1e-12);
  ExpectBvh("crash", 12, 100.0);
  EXPECT_TRUE((*TakeStore::Open(dir_.File("takes")))->FilePath("crash", "motion.bvh").ok());
  absl::StatusOr<Recording> repaired = ReadRecording(TakeFile("crash", "sensors.pcrec"));
  ASSERT_TRUE(repaired.ok()) << repaired.status();
  ASSERT_EQ(repaired->frames.size(), 11u);
  EXPECT_EQ(repaired->frames[10].frame.t_capture_ns, InputOf(10).capture_ns);
}

// A take started before its actor streams: the cold synthesiser supersedes frames from the very
// first pose on. The accepted sensor frames are the stream's clock, so those first gaps are
// filled too and the frame time is the clock's.
TEST_F(TakeStoreTest, TheSensorFramesClockTheTimelineFromTheFirstPose) {
  auto store = TakeStore::Open(dir_.File("takes"));
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "cold").ok());
  for (int f = 0; f < 40; ++f) {
    ann->Ingest(InputOf(f), /*stream_id=*/1);
    if (f >= 12 || f % 3 == 0) ann->Deliver(FrameOf(walk_, f));  // every third pose at first
  }
  absl::StatusOr<TakeInfo> stopped = (*store)->Stop("cold");
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  EXPECT_EQ(stopped->frames, 32u);
  EXPECT_EQ(stopped->sensor_frames, 40u);
  EXPECT_EQ(stopped->filled_frames, 8u);
  EXPECT_NEAR(stopped->frame_time_s, 0.01, 1e-12);
  absl::StatusOr<Motion> read = ReadBvh(TakeFile("cold", "motion.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_frames(), 40);
  EXPECT_EQ(read->fps, 100.0);
  // Pose 12 is BVH frame 12.
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(TakeFile("cold", "frames.csv")), '\n', absl::SkipEmpty());
  ASSERT_EQ(rows.size(), 33u);
  EXPECT_THAT(rows[5], ::testing::EndsWith(",12"));
}

TEST_F(TakeStoreTest, MissingPosesAreInterpolatedSoThatTheBvhKeepsTheCaptureTimeline) {
  auto store = TakeStore::Open(dir_.File("takes"));
  ASSERT_TRUE(store.ok());
  auto ann = std::make_shared<Actor>("ann", kStartNs);
  ASSERT_TRUE((*store)->Start(ann, walk_.skeleton, "gaps").ok());
  // 40 frames at 100 Hz; the poses of frames 10 and 20–22 never reach the take (superseded
  // before synthesis, rejected, lost on the way).
  const auto missing = [](int f) { return f == 10 || (f >= 20 && f <= 22); };
  for (int f = 0; f < 40; ++f) {
    if (!missing(f)) ann->Deliver(FrameOf(walk_, f));
  }
  absl::StatusOr<TakeInfo> stopped = (*store)->Stop("gaps");
  ASSERT_TRUE(stopped.ok()) << stopped.status();
  EXPECT_EQ(stopped->frames, 36u);
  EXPECT_EQ(stopped->filled_frames, 4u);
  EXPECT_EQ(stopped->timeline_breaks, 0u);
  EXPECT_NEAR(stopped->frame_time_s, 0.01, 1e-12);  // not 39 intervals over 35 frames

  // Frame f of the BVH is frame f of the capture: the poses where they were, the missing ones
  // interpolated between their neighbours.
  absl::StatusOr<Motion> read = ReadBvh(TakeFile("gaps", "motion.bvh"));
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->num_frames(), 40);
  EXPECT_EQ(read->fps, 100.0);
  Motion expected{walk_.name, walk_.skeleton, 100.0, {}};
  std::vector<double> between(static_cast<size_t>(walk_.num_dofs()));
  for (int f = 0; f < 40; ++f) {
    if (f == 10) {
      InterpolatePose(walk_.skeleton, walk_.frame(9), walk_.frame(11), 0.5, between);
    } else if (missing(f)) {
      InterpolatePose(walk_.skeleton, walk_.frame(19), walk_.frame(23), (f - 19) / 4.0, between);
    } else {
      const std::span<const double> pose = walk_.frame(f);
      between.assign(pose.begin(), pose.end());
    }
    expected.poses.insert(expected.poses.end(), between.begin(), between.end());
  }
  absl::StatusOr<Motion> want = ParseBvh(WriteBvh(expected), "expected");
  ASSERT_TRUE(want.ok());
  EXPECT_EQ(read->poses, want->poses);  // the same text, so the same values read back

  // frames.csv says which BVH frame each pose is.
  const std::vector<std::string> rows =
      absl::StrSplit(ReadFile(TakeFile("gaps", "frames.csv")), '\n', absl::SkipEmpty());
  ASSERT_EQ(rows.size(), 37u);
  EXPECT_EQ(rows[10], "10,1700000000090000000,1700000000092000000,0,0,9");
  EXPECT_EQ(rows[11], "12,1700000000110000000,1700000000112000000,0,0,11");
  EXPECT_EQ(rows[20], "24,1700000000230000000,1700000000232000000,0,0,23");
  const nlohmann::json json = nlohmann::json::parse(ReadFile(TakeFile("gaps", "take.json")));
  EXPECT_EQ(json["frames"], 36);
  EXPECT_EQ(json["filled_frames"], 4);
  EXPECT_EQ(json["timeline_breaks"], 0);

  // A crash: the repair counts poses and filled frames from the CSV's bvh_frame column.
  store->reset();
  LeaveAsACrashWould("gaps");
  const TakeInfo info = Reopened("gaps");
  EXPECT_EQ(info.state, TakeState::kInterrupted);
  EXPECT_EQ(info.frames, 36u);
  EXPECT_EQ(info.filled_frames, 4u);
  EXPECT_NEAR(info.frame_time_s, 0.01, 1e-12);
  ExpectBvh("gaps", 40, 100.0);
}

}  // namespace
}  // namespace posecast::server
