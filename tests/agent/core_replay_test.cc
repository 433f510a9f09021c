// Replays: chunk boundaries and order reproduced, frame times shifted to the replay's start.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>

#include "posecast/agent/is900_replay.h"
#include "posecast/agent/replay.h"
#include "posecast/is900/encoder.h"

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
  TrackedFrame frame;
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

// A raw IS-900 recording of `frames` cycles of two stations (head on 1, torso on 2), one read per
// cycle, the reads 25 ms apart from 10 ms after the start.
Recording Is900Recording(int frames) {
  Recording rec;
  rec.header.kind = RecordingKind::kRawBytes;
  rec.header.start_unix_ns = 1'700'000'000'000'000'000;
  const is900::OutputList list = is900::OutputList::Recommended();
  rec.header.metadata = {{"source", "is900"},      {"format", "binary"},
                         {"units", "centimetres"}, {"output_list", list.ToString()},
                         {"stations", "1,2"},      {"station_map", "1:head,2:torso"}};
  std::array<uint8_t, 128> record;
  for (int f = 0; f < frames; ++f) {
    const size_t offset = rec.bytes.size();
    for (int station = 1; station <= 2; ++station) {
      is900::StationSample sample;
      sample.station = station;
      sample.position_m = Eigen::Vector3d(0.01 * f, 0.1 * station, -1.5);
      const size_t n = is900::EncodeRecord(sample, list, is900::Format::kBinary,
                                           is900::Units::kCentimetres, record);
      rec.bytes.append(reinterpret_cast<const char*>(record.data()), n);
    }
    rec.chunks.push_back({10'000'000 + 25'000'000LL * f, offset, rec.bytes.size() - offset});
  }
  return rec;
}

TEST(Is900DecodeTest, OfflineDecodingGivesTheReplaysFramesAtTheRecordedTimes) {
  const Recording rec = Is900Recording(5);
  absl::StatusOr<is900::DecodedRecording> decoded = is900::DecodeRecording(rec, "");
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_EQ(decoded->frames.size(), 5u);
  EXPECT_EQ(decoded->counters.at("chunks"), 5u);
  EXPECT_EQ(decoded->counters.at("records"), 10u);
  EXPECT_EQ(decoded->counters.at("incomplete_frames"), 0u);

  auto replay = MakeIs900ReplaySource(rec, /*realtime=*/false, "");
  ASSERT_TRUE(replay.ok()) << replay.status();
  std::vector<TrackedFrame> replayed;
  TrackedFrame frame;
  while (true) {
    absl::StatusOr<ReadResult> r = (*replay)->Next(milliseconds(100), &frame);
    ASSERT_TRUE(r.ok()) << r.status();
    if (*r == ReadResult::kEnd) break;
    if (*r == ReadResult::kFrame) replayed.push_back(frame);
  }
  ASSERT_EQ(replayed.size(), 5u);
  const int64_t shift = replayed[0].t_capture_ns - decoded->frames[0].frame.t_capture_ns;
  for (int f = 0; f < 5; ++f) {
    EXPECT_EQ(decoded->frames[f].t_ns, 10'000'000 + 25'000'000LL * f);
    const TrackedFrame& d = decoded->frames[f].frame;
    // The recording's start + the read's time; the replay is the same shifted to its own start.
    EXPECT_EQ(d.t_capture_ns, rec.header.start_unix_ns + 10'000'000 + 25'000'000LL * f);
    EXPECT_EQ(replayed[f].t_capture_ns - d.t_capture_ns, shift);
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_EQ(d.sites[s].position_valid, s < 2) << f << " " << s;
      EXPECT_EQ(d.sites[s].position_m, replayed[f].sites[s].position_m) << f << " " << s;
    }
    // Tracker frame (x forward, y right, z down) to the server frame: y right → −x, z down → −y.
    EXPECT_NEAR(d.sites[1].position_m.x(), -0.2, 1e-6);
    EXPECT_NEAR(d.sites[1].position_m.y(), 1.5, 1e-6);
    EXPECT_NEAR(d.sites[1].position_m.z(), 0.01 * f, 1e-6);
  }

  Recording frames;
  frames.header.kind = RecordingKind::kFrames;
  EXPECT_THAT(is900::DecodeRecording(frames, "").status().message(),
              HasSubstr("a raw recording must come from the IS-900 source (metadata "
                        "source=is900)"));
  Recording bad = rec;
  bad.header.metadata["tracker_origin"] = "1,2";
  EXPECT_THAT(is900::DecodeRecording(bad, "").status().message(),
              HasSubstr("IS-900 recording: bad tracker_origin '1,2'"));
}

}  // namespace
}  // namespace posecast::agent
