// Replays: chunk boundaries and order reproduced, frame times shifted to the replay's start.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "posecast/agent/replay.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using ::testing::HasSubstr;

Recording RawRecording() {
  Recording rec;
  rec.header.kind = RecordingKind::kRawBytes;
  rec.header.metadata["source"] = "is900";
  const std::vector<std::pair<int64_t, std::string>> chunks = {
      {0, "01 "},
      {1'000'000, std::string("\x0d\x0a", 2)},
      {1'000'000, "02 abc"},
      {30'000'000, "x"},
      {31'000'000, std::string(100, 'y')}};
  for (const auto& [t, bytes] : chunks) {
    rec.chunks.push_back({t, rec.bytes.size(), bytes.size()});
    rec.bytes += bytes;
  }
  return rec;
}

TEST(ReplayTest, ChunksComeBackOneReadEachInOrderWithTheirSpacing) {
  const Recording rec = RawRecording();
  for (bool realtime : {false, true}) {
    ReplayChunks replay(&rec, realtime);
    std::string_view bytes;
    int64_t arrival = 0;
    int64_t first_arrival = 0;
    int64_t previous = 0;
    size_t i = 0;
    while (true) {
      ReadResult r = replay.Next(milliseconds(200), &bytes, &arrival);
      if (r == ReadResult::kTimeout) continue;
      if (r == ReadResult::kEnd) break;
      ASSERT_LT(i, rec.chunks.size());
      EXPECT_EQ(bytes, rec.chunk_bytes(rec.chunks[i])) << i;
      if (i == 0) first_arrival = arrival;
      EXPECT_EQ(arrival - first_arrival, rec.chunks[i].t_ns) << i;
      EXPECT_GE(arrival, previous);
      previous = arrival;
      ++i;
    }
    EXPECT_EQ(i, rec.chunks.size());
    EXPECT_EQ(replay.delivered(), rec.chunks.size());
  }
}

TEST(ReplayTest, RealtimeChunkReplayWaitsForTheRecordedTime) {
  Recording rec = RawRecording();
  rec.chunks[1].t_ns = 10'000'000'000;  // 10 s after the first
  ReplayChunks replay(&rec, /*realtime=*/true);
  std::string_view bytes;
  int64_t arrival = 0;
  EXPECT_EQ(replay.Next(milliseconds(10), &bytes, &arrival), ReadResult::kFrame);
  EXPECT_EQ(replay.Next(milliseconds(10), &bytes, &arrival), ReadResult::kTimeout);
  EXPECT_EQ(replay.delivered(), 1u);
}

TEST(ReplayTest, FramesAreRestampedRelativeToTheReplayStart) {
  Recording rec;
  rec.header.kind = RecordingKind::kFrames;
  rec.header.start_unix_ns = 1'000'000'000'000;
  for (int i = 0; i < 4; ++i) {
    RecordedFrame f;
    f.t_ns = i * 25'000'000LL;
    f.frame.t_capture_ns = rec.header.start_unix_ns + 5'000'000 + i * 25'000'000LL;
    f.frame.sites[0].position_m.x() = i;
    rec.frames.push_back(f);
  }
  rec.frames[3].frame.t_capture_ns = 0;  // unknown stays unknown
  auto source = ReplayFrameSource::Create(rec, /*realtime=*/false);
  ASSERT_TRUE(source.ok());
  AgentFrame frame;
  std::vector<int64_t> stamps;
  for (int i = 0; i < 4; ++i) {
    ASSERT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kFrame);
    EXPECT_EQ(frame.sites[0].position_m.x(), i);
    stamps.push_back(frame.t_capture_ns);
  }
  EXPECT_EQ(stamps[1] - stamps[0], 25'000'000);
  EXPECT_EQ(stamps[2] - stamps[0], 50'000'000);
  EXPECT_EQ(stamps[3], 0);
  EXPECT_GT(stamps[0], rec.header.start_unix_ns + 1'000'000'000);  // now, not then
  EXPECT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kEnd);
}

TEST(ReplayTest, RawRecordingIsNotAFrameReplay) {
  auto source = ReplayFrameSource::Create(RawRecording(), false);
  ASSERT_FALSE(source.ok());
  EXPECT_THAT(source.status().message(), HasSubstr("raw tracker bytes"));
  EXPECT_THAT(source.status().message(), HasSubstr("source=is900"));
}

}  // namespace
}  // namespace posecast::agent
