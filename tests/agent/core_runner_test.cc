// The run loop with a scripted source and a recording sink: stop conditions, recording of what
// was read, boresight at start and on request, counters in the JSON summary.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "posecast/agent/runner.h"

namespace posecast::agent {
namespace {

using ::testing::HasSubstr;

class ScriptedSource : public FrameSource {
 public:
  explicit ScriptedSource(int frames, absl::Status fail_at_end = absl::OkStatus())
      : frames_(frames), fail_(std::move(fail_at_end)) {}
  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds, TrackedFrame* frame) override {
    if (next_ == frames_) {
      if (!fail_.ok()) return fail_;
      return ReadResult::kEnd;
    }
    if (next_ % 3 == 1 && !timed_out_) {  // a timeout now and then
      timed_out_ = true;
      return ReadResult::kTimeout;
    }
    timed_out_ = false;
    *frame = TrackedFrame{};
    frame->t_capture_ns = 1000 + next_;
    for (SiteReading& s : frame->sites) s.position_m = Eigen::Vector3d(next_ + 1.0, 1.0, 2.0);
    ++next_;
    return ReadResult::kFrame;
  }
  std::string Describe() const override { return "scripted"; }
  SourceCounters counters() const override { return {{"scripted", static_cast<uint64_t>(next_)}}; }

 private:
  int frames_;
  absl::Status fail_;
  int next_ = 0;
  bool timed_out_ = false;
};

class CollectingSink : public FrameSink {
 public:
  void Submit(const TrackedFrame& frame) override {
    frames.push_back(frame);
    if (on_submit) on_submit(frames.size());
  }
  UplinkCounters counters() const override {
    UplinkCounters c;
    c.submitted = frames.size();
    c.accepted = frames.size();
    return c;
  }
  absl::Status fatal_error() const override { return fatal; }
  void Shutdown(std::chrono::milliseconds) override { shut_down = true; }

  std::vector<TrackedFrame> frames;
  absl::Status fatal;
  bool shut_down = false;
  std::function<void(size_t)> on_submit;
};

TEST(RunnerTest, RunsToTheEndOfTheSourceAndShutsTheSinkDown) {
  ScriptedSource source(10);
  CollectingSink sink;
  RunControl control;
  RunReport report = RunAgent(source, sink, nullptr, RunOptions{}, control);
  EXPECT_TRUE(report.status.ok());
  EXPECT_EQ(report.stop_reason, "end of source");
  EXPECT_EQ(report.frames_read, 10u);
  EXPECT_EQ(sink.frames.size(), 10u);
  EXPECT_TRUE(sink.shut_down);
  EXPECT_EQ(report.source_counters.at("scripted"), 10u);
  EXPECT_EQ(sink.frames[4].t_capture_ns, 1004);
}

TEST(RunnerTest, StopsAfterMaxFramesOrOnRequest) {
  ScriptedSource source(100);
  CollectingSink sink;
  RunControl control;
  RunOptions options;
  options.max_frames = 7;
  EXPECT_EQ(RunAgent(source, sink, nullptr, options, control).stop_reason, "frames");
  EXPECT_EQ(sink.frames.size(), 7u);

  ScriptedSource source2(100);
  CollectingSink sink2;
  sink2.on_submit = [&](size_t n) {
    if (n == 3) control.stop = true;
  };
  RunReport report = RunAgent(source2, sink2, nullptr, RunOptions{}, control);
  EXPECT_EQ(report.stop_reason, "signal");
  EXPECT_EQ(report.frames_read, 3u);
}

TEST(RunnerTest, SourceAndSinkErrorsEndTheRunWithTheirStatus) {
  ScriptedSource source(2, absl::UnavailableError("tracker unplugged"));
  CollectingSink sink;
  RunControl control;
  RunReport report = RunAgent(source, sink, nullptr, RunOptions{}, control);
  EXPECT_EQ(report.stop_reason, "error");
  EXPECT_EQ(report.status.message(), "tracker unplugged");
  EXPECT_EQ(report.frames_read, 2u);

  ScriptedSource source2(100);
  CollectingSink sink2;
  sink2.on_submit = [&](size_t n) {
    if (n == 5) sink2.fatal = absl::PermissionDeniedError("token may not publish 'bob'");
  };
  report = RunAgent(source2, sink2, nullptr, RunOptions{}, control);
  EXPECT_EQ(report.stop_reason, "error");
  EXPECT_EQ(report.status.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(report.frames_read, 5u);
  const auto json = nlohmann::json::parse(StatsJson(report));
  EXPECT_EQ(json["ok"], false);
  EXPECT_EQ(json["error"], "token may not publish 'bob'");
}

TEST(RunnerTest, RecordsWhatWasReadBeforeTheBoresight) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("posecast_agent_run_" + std::to_string(getpid()) + ".pcrec"))
                               .string();
  ScriptedSource source(6);
  CollectingSink sink;
  RunControl control;
  RunOptions options;
  options.zero_at_start = true;
  std::vector<std::string> logs;
  options.log = [&](const std::string& line) { logs.push_back(line); };
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  auto writer = RecordingWriter::Create(path, header);
  ASSERT_TRUE(writer.ok());
  RunReport report = RunAgent(source, sink, writer->get(), options, control);
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_EQ(report.frames_recorded, 6u);
  EXPECT_EQ(report.boresight_captures, 1u);
  ASSERT_FALSE(logs.empty());
  EXPECT_THAT(logs.front(), HasSubstr("boresight: zeroed on torso at x=1 z=2 m"));
  // The sink saw zeroed frames: the torso of frame 0 sits at the floor origin, later frames
  // move by +1 m in x each.
  ASSERT_EQ(sink.frames.size(), 6u);
  EXPECT_TRUE(
      sink.frames[0].site(SensorSite::kTorso).position_m.isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_TRUE(
      sink.frames[5].site(SensorSite::kTorso).position_m.isApprox(Eigen::Vector3d(5, 1, 0)));
  // The recording holds the frames as read.
  auto rec = ReadRecording(path);
  ASSERT_TRUE(rec.ok()) << rec.status();
  ASSERT_EQ(rec->frames.size(), 6u);
  EXPECT_EQ(rec->frames[5].frame.site(SensorSite::kTorso).position_m, Eigen::Vector3d(6, 1, 2));
  std::filesystem::remove(path);
}

TEST(RunnerTest, RezeroRequestCapturesOnTheNextFrame) {
  ScriptedSource source(6);
  CollectingSink sink;
  RunControl control;
  sink.on_submit = [&](size_t n) {
    if (n == 3) control.rezero = true;
  };
  RunReport report = RunAgent(source, sink, nullptr, RunOptions{}, control);
  EXPECT_EQ(report.boresight_captures, 1u);
  EXPECT_EQ(sink.frames[2].site(SensorSite::kTorso).position_m.x(), 3.0);  // before
  EXPECT_TRUE(
      sink.frames[3].site(SensorSite::kTorso).position_m.isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_EQ(sink.frames[5].site(SensorSite::kTorso).position_m.x(), 2.0);
}

TEST(RunnerTest, StatsLineAndJsonCarryTheCounters) {
  RunReport report;
  report.frames_read = 40;
  report.elapsed_s = 2.0;
  report.uplink.sent = 38;
  report.uplink.rejected = 2;
  report.uplink.rejects_by_reason["NON_FINITE"] = 2;
  report.uplink.dropped_disconnected = 5;
  report.uplink.reconnects = 1;
  report.source_counters["resyncs"] = 3;
  const std::string line = FormatStatsLine(report);
  EXPECT_THAT(line, HasSubstr("read=40 (20.0/s) sent=38"));
  EXPECT_THAT(line, HasSubstr("rejected=2 dropped_disconnected=5"));
  EXPECT_THAT(line, HasSubstr("reconnects=1 DISCONNECTED resyncs=3"));
  const auto json = nlohmann::json::parse(StatsJson(report));
  EXPECT_EQ(json["frames_read"], 40);
  EXPECT_EQ(json["uplink"]["rejects_by_reason"]["NON_FINITE"], 2);
  EXPECT_EQ(json["uplink"]["dropped_disconnected"], 5);
  EXPECT_EQ(json["source_counters"]["resyncs"], 3);
}

}  // namespace
}  // namespace posecast::agent
