// ReopeningSource with scripted sources: a failed, ended or idle link is closed and opened again
// with backoff while Next keeps returning timeouts; the frames of every source opened come out
// in order; counters are summed over the sources; the log names every loss, new error and
// recovery; the raw tap moves to each new source; without reopening a failure stays fatal.
// OpenWhenPresent waits for a tracker that is not there yet at start.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <deque>
#include <thread>

#include "posecast/agent/reopening_source.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;

struct Step {
  enum Kind { kFrame, kTimeout, kError, kEnd } kind = kFrame;
  int id = 0;  // kFrame: written into the frame's capture time
  std::string error;
};

// Plays its steps, then times out forever. Remembers the raw taps it was given.
class ScriptedLink : public FrameSource {
 public:
  ScriptedLink(std::vector<Step> steps, std::vector<RawTap*>* taps)
      : steps_(steps.begin(), steps.end()), taps_(taps) {}
  absl::StatusOr<ReadResult> Next(milliseconds timeout, TrackedFrame* frame) override {
    if (steps_.empty()) {  // a quiet link: waits out the timeout like a real one
      std::this_thread::sleep_for(timeout);
      return ReadResult::kTimeout;
    }
    const Step step = steps_.front();
    steps_.pop_front();
    switch (step.kind) {
      case Step::kFrame:
        *frame = TrackedFrame{};
        frame->t_capture_ns = step.id;
        ++frames_;
        return ReadResult::kFrame;
      case Step::kTimeout:
        return ReadResult::kTimeout;
      case Step::kError:
        return absl::UnavailableError(step.error);
      case Step::kEnd:
        return ReadResult::kEnd;
    }
    return ReadResult::kTimeout;
  }
  std::string Describe() const override { return "scripted link"; }
  SourceCounters counters() const override { return {{"frames", frames_}, {"opened", 1}}; }
  bool supports_raw_tap() const override { return true; }
  void SetRawTap(RawTap* tap) override { taps_->push_back(tap); }
  std::map<std::string, std::string> RecordingMetadata() const override {
    return {{"source", "scripted"}};
  }

 private:
  std::deque<Step> steps_;
  std::vector<RawTap*>* taps_;
  uint64_t frames_ = 0;
};

Step Frame(int id) { return {Step::kFrame, id, ""}; }
Step Error(std::string message) { return {Step::kError, 0, std::move(message)}; }

// What each attempt to open again returns: a link with these steps, or this error.
struct Attempt {
  std::vector<Step> steps;
  std::string error;
};

class ReopeningSourceTest : public ::testing::Test {
 protected:
  std::unique_ptr<ReopeningSource> Make(std::vector<Step> first, std::vector<Attempt> attempts,
                                        ReopenOptions options) {
    attempts_ = std::deque<Attempt>(attempts.begin(), attempts.end());
    options.log = [this](const std::string& line) { log_.push_back(line); };
    return std::make_unique<ReopeningSource>(
        std::make_unique<ScriptedLink>(std::move(first), &taps_), ScriptedOpener(), options);
  }

  // Plays attempts_, one per call; fails once they are used up.
  ReopeningSource::Opener ScriptedOpener() {
    return [this]() -> absl::StatusOr<std::unique_ptr<FrameSource>> {
      ++open_calls_;
      if (attempts_.empty()) return absl::NotFoundError("no more attempts scripted");
      Attempt a = attempts_.front();
      attempts_.pop_front();
      if (!a.error.empty()) return absl::UnavailableError(a.error);
      return std::unique_ptr<FrameSource>(new ScriptedLink(std::move(a.steps), &taps_));
    };
  }

  // Calls Next until `count` frames came out (or 2000 calls); returns their ids.
  std::vector<int64_t> Frames(ReopeningSource& source, size_t count) {
    std::vector<int64_t> ids;
    TrackedFrame frame;
    for (int i = 0; i < 2000 && ids.size() < count; ++i) {
      absl::StatusOr<ReadResult> r = source.Next(milliseconds(5), &frame);
      EXPECT_TRUE(r.ok()) << r.status();
      if (!r.ok()) break;
      EXPECT_NE(*r, ReadResult::kEnd);
      if (*r == ReadResult::kFrame) ids.push_back(frame.t_capture_ns);
    }
    return ids;
  }

  static ReopenOptions Fast() {
    ReopenOptions o;
    o.initial_backoff = milliseconds(5);
    o.max_backoff = milliseconds(20);
    o.idle_limit = milliseconds(0);
    return o;
  }

  std::vector<std::string> log_;
  std::vector<RawTap*> taps_;
  std::deque<Attempt> attempts_;
  int open_calls_ = 0;
};

TEST_F(ReopeningSourceTest, AFailedLinkIsOpenedAgainWithBackoffAndFramesFlowAgain) {
  auto source = Make({Frame(1), Frame(2), Frame(3), Error("read /dev/ttyUSB0: Input/output error")},
                     {{{}, "/dev/ttyUSB0: No such file or directory"},
                      {{}, "/dev/ttyUSB0: No such file or directory"},
                      {{}, "IS-900 setup step 2 (S, read status): no status record within 1s"},
                      {{Frame(11), Frame(12)}, ""}},
                     Fast());
  EXPECT_EQ(source->Describe(), "scripted link");
  EXPECT_THAT(Frames(*source, 5), ElementsAre(1, 2, 3, 11, 12));
  EXPECT_EQ(open_calls_, 4);
  EXPECT_TRUE(source->link_up());
  const SourceCounters c = source->counters();
  EXPECT_EQ(c.at("frames"), 5u);  // summed over both links
  EXPECT_EQ(c.at("opened"), 2u);
  EXPECT_EQ(c.at("link_failures"), 1u);
  EXPECT_EQ(c.at("link_reopens"), 1u);
  EXPECT_EQ(c.at("link_open_attempts"), 4u);
  EXPECT_EQ(c.at("link_down"), 0u);
  EXPECT_GE(c.at("link_down_ms"), 5u + 10u + 20u);  // at least the three waits
  // The repeated error is not logged again; the backoff doubles to its limit.
  ASSERT_EQ(log_.size(), 4u) << ::testing::PrintToString(log_);
  EXPECT_EQ(log_[0],
            "scripted link: link lost: read /dev/ttyUSB0: Input/output error; opening it again "
            "in 5 ms");
  EXPECT_THAT(log_[1], MatchesRegex("scripted link: still down after [0-9.]+ s \\(attempt 1\\): "
                                    "/dev/ttyUSB0: No such file or directory; next attempt in "
                                    "10 ms"));
  EXPECT_THAT(log_[2], MatchesRegex("scripted link: still down after [0-9.]+ s \\(attempt 3\\): "
                                    "IS-900 setup step 2 .*; next attempt in 20 ms"));
  EXPECT_THAT(log_[3],
              MatchesRegex("scripted link: link open again after [0-9.]+ s \\(4 attempts\\)"));
}

TEST_F(ReopeningSourceTest, WhileDownNextTimesOutAndTheCountersSayDown) {
  ReopenOptions o = Fast();
  o.max_backoff = milliseconds(5);
  auto source = Make({Error("gone")}, {{{}, "still gone"}, {{}, "still gone"}}, o);
  TrackedFrame frame;
  for (int i = 0; i < 8; ++i) {
    absl::StatusOr<ReadResult> r = source->Next(milliseconds(5), &frame);
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(*r, ReadResult::kTimeout);
  }
  EXPECT_FALSE(source->link_up());
  const SourceCounters c = source->counters();
  EXPECT_EQ(c.at("link_down"), 1u);
  EXPECT_EQ(c.at("link_failures"), 1u);
  EXPECT_EQ(c.at("link_reopens"), 0u);
  EXPECT_GE(c.at("link_open_attempts"), 3u);  // the two scripted, then "no more attempts"
  EXPECT_GT(c.at("link_down_ms"), 0u);
  EXPECT_EQ(c.at("frames"), 0u);  // the closed link's counters stay
  EXPECT_EQ(c.at("opened"), 1u);
  EXPECT_THAT(log_.back(), HasSubstr("no more attempts scripted"));
}

TEST_F(ReopeningSourceTest, AnEndedOrSilentLinkCountsAsLost) {
  ReopenOptions o = Fast();
  o.idle_limit = milliseconds(30);
  auto source = Make({Frame(1), {Step::kEnd, 0, ""}},
                     {{{Frame(2)}, ""},  // then silent: the idle limit closes it
                      {{Frame(3)}, ""}},
                     o);
  EXPECT_THAT(Frames(*source, 3), ElementsAre(1, 2, 3));
  ASSERT_GE(log_.size(), 4u);
  EXPECT_EQ(log_[0], "scripted link: link lost: the stream ended; opening it again in 5 ms");
  EXPECT_THAT(log_[2], MatchesRegex("scripted link: no frame for [0-9.]+ s \\(the tracker stopped "
                                    "sending: powered off or reset\\?\\); opening it again in 5 "
                                    "ms"));
  EXPECT_EQ(source->counters().at("link_failures"), 2u);
  EXPECT_EQ(source->counters().at("link_reopens"), 2u);
  // A silent link was down from its last frame, not from when the silence was noticed.
  EXPECT_GE(source->counters().at("link_down_ms"), 30u);
}

TEST_F(ReopeningSourceTest, TimeoutsWithinTheIdleLimitKeepTheLink) {
  ReopenOptions o = Fast();
  o.idle_limit = milliseconds(60000);
  auto source = Make({Frame(1), {Step::kTimeout, 0, ""}, {Step::kTimeout, 0, ""}, Frame(2)}, {}, o);
  EXPECT_THAT(Frames(*source, 2), ElementsAre(1, 2));
  EXPECT_EQ(open_calls_, 0);
  EXPECT_TRUE(log_.empty());
  EXPECT_EQ(source->counters().at("link_failures"), 0u);
}

TEST_F(ReopeningSourceTest, WithoutReopeningAFailureOrAnEndIsReturned) {
  ReopenOptions o = Fast();
  o.max_backoff = milliseconds(0);
  o.idle_limit = milliseconds(1);
  auto source = Make({Frame(1), {Step::kTimeout, 0, ""}, Error("read failed")}, {}, o);
  TrackedFrame frame;
  EXPECT_EQ(*source->Next(milliseconds(5), &frame), ReadResult::kFrame);
  EXPECT_EQ(*source->Next(milliseconds(5), &frame), ReadResult::kTimeout);  // never "idle"
  absl::StatusOr<ReadResult> r = source->Next(milliseconds(5), &frame);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "read failed");
  auto ends = Make({{Step::kEnd, 0, ""}}, {}, o);
  EXPECT_EQ(*ends->Next(milliseconds(5), &frame), ReadResult::kEnd);
  EXPECT_EQ(open_calls_, 0);
  EXPECT_TRUE(log_.empty());
}

class NullTap : public RawTap {
 public:
  void OnBytes(int64_t, std::span<const uint8_t>) override {}
};

TEST_F(ReopeningSourceTest, TheRawTapAndMetadataFollowEverySourceOpened) {
  NullTap tap;
  auto source = Make({Error("gone")}, {{{Frame(7)}, ""}}, Fast());
  EXPECT_TRUE(source->supports_raw_tap());
  EXPECT_EQ(source->RecordingMetadata().at("source"), "scripted");
  source->SetRawTap(&tap);
  EXPECT_THAT(Frames(*source, 1), ElementsAre(7));
  source->SetRawTap(nullptr);
  // First link: given the tap, then cleared as it closed; the new link: the tap, then cleared.
  EXPECT_THAT(taps_, ElementsAre(&tap, nullptr, &tap, nullptr));
}

TEST_F(ReopeningSourceTest, ATrackerMissingAtStartIsWaitedForWithBackoff) {
  attempts_ = {{{}, "/dev/ttyUSB0: No such file or directory"},
               {{}, "/dev/ttyUSB0: No such file or directory"},
               {{}, "IS-900 setup step 2 (S, read status): no status record within 1s"},
               {{Frame(5)}, ""}};
  const ReopeningSource::Opener opener = ScriptedOpener();
  ReopenOptions options = Fast();
  options.log = [this](const std::string& line) { log_.push_back(line); };
  std::atomic<bool> stop{false};
  absl::StatusOr<std::unique_ptr<FrameSource>> opened = OpenWhenPresent(opener, options, stop);
  ASSERT_TRUE(opened.ok()) << opened.status();
  TrackedFrame frame;
  EXPECT_EQ(*(*opened)->Next(milliseconds(5), &frame), ReadResult::kFrame);
  EXPECT_EQ(frame.t_capture_ns, 5);
  EXPECT_EQ(open_calls_, 4);
  // The first error, the new one (the repeat is not logged), the success.
  ASSERT_EQ(log_.size(), 3u) << ::testing::PrintToString(log_);
  EXPECT_EQ(log_[0],
            "waiting for the tracker: /dev/ttyUSB0: No such file or directory; next attempt in 5 "
            "ms");
  EXPECT_THAT(log_[1],
              MatchesRegex("still waiting for the tracker after [0-9.]+ s \\(attempt 3\\): "
                           "IS-900 setup step 2 .*; next attempt in 20 ms"));
  EXPECT_THAT(log_[2], MatchesRegex("tracker found after [0-9.]+ s \\(4 attempts\\)"));

  // Not waiting (max_backoff 0): the first error, at once.
  log_.clear();
  attempts_ = {{{}, "/dev/ttyUSB0: No such file or directory"}};
  options.max_backoff = milliseconds(0);
  opened = OpenWhenPresent(opener, options, stop);
  EXPECT_EQ(opened.status(), absl::UnavailableError("/dev/ttyUSB0: No such file or directory"));
  EXPECT_TRUE(log_.empty());

  // A stop while waiting: CANCELLED, saying how long and why.
  attempts_.clear();  // every attempt fails
  options.max_backoff = milliseconds(20);
  std::thread stopper([&] {
    std::this_thread::sleep_for(milliseconds(100));
    stop = true;
  });
  opened = OpenWhenPresent(opener, options, stop);
  stopper.join();
  EXPECT_EQ(opened.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(std::string(opened.status().message()),
              MatchesRegex("stopped while waiting for the tracker \\([0-9]+ attempts in [0-9.]+ "
                           "s\\): no more attempts scripted"));
}

}  // namespace
}  // namespace posecast::agent
