// Recording files: round trips of both kinds, and clear errors on damaged files.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "posecast/core/recording.h"

namespace posecast::agent {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("posecast_agent_" + std::to_string(getpid()) + "_" + name))
      .string();
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TrackedFrame TestFrame(int i) {
  TrackedFrame f;
  f.t_capture_ns = 1'700'000'000'000'000'000 + i * 25'000'000LL;
  for (int s = 0; s < kNumSensorSites; ++s) {
    f.sites[s].position_m = Eigen::Vector3d(0.1 * s + i, -0.25 * s, 1.0 / (s + 1));
    f.sites[s].orientation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * (s + i), Eigen::Vector3d(1, 2, 3).normalized()));
    f.sites[s].position_valid = (s + i) % 3 != 0;
    f.sites[s].orientation_valid = (s + i) % 4 != 0;
    f.status[s] = static_cast<TrackerStatus>((s + i) % 5);
  }
  return f;
}

class RecordingTest : public ::testing::Test {
 protected:
  void TearDown() override { std::filesystem::remove(path_); }
  std::string path_ = TempPath("rec.pcrec");
};

TEST_F(RecordingTest, FramesRoundTripBitExactly) {
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  header.start_unix_ns = 1'700'000'000'000'000'000;
  header.metadata = {{"source", "simulate"}, {"rate_hz", "40"}};
  {
    auto writer = RecordingWriter::Create(path_, header);
    ASSERT_TRUE(writer.ok()) << writer.status();
    for (int i = 0; i < 50; ++i) ASSERT_TRUE((*writer)->AppendFrame(i * 1000, TestFrame(i)).ok());
    EXPECT_EQ((*writer)->records(), 50u);
    ASSERT_TRUE((*writer)->Close().ok());
    EXPECT_FALSE((*writer)->AppendFrame(0, TestFrame(0)).ok());  // closed
  }
  auto rec = ReadRecording(path_);
  ASSERT_TRUE(rec.ok()) << rec.status();
  EXPECT_EQ(rec->version, 1);
  EXPECT_EQ(rec->header.kind, RecordingKind::kFrames);
  EXPECT_EQ(rec->header.start_unix_ns, header.start_unix_ns);
  EXPECT_EQ(rec->header.metadata, header.metadata);
  ASSERT_EQ(rec->frames.size(), 50u);
  EXPECT_TRUE(rec->chunks.empty());
  for (int i = 0; i < 50; ++i) {
    const TrackedFrame want = TestFrame(i);
    const TrackedFrame& got = rec->frames[i].frame;
    EXPECT_EQ(rec->frames[i].t_ns, i * 1000);
    EXPECT_EQ(got.t_capture_ns, want.t_capture_ns);
    for (int s = 0; s < kNumSensorSites; ++s) {
      EXPECT_EQ(got.sites[s].position_m, want.sites[s].position_m);
      EXPECT_EQ(got.sites[s].orientation.coeffs(), want.sites[s].orientation.coeffs());
      EXPECT_EQ(got.sites[s].position_valid, want.sites[s].position_valid);
      EXPECT_EQ(got.sites[s].orientation_valid, want.sites[s].orientation_valid);
      EXPECT_EQ(got.status[s], want.status[s]);
    }
  }
}

TEST_F(RecordingTest, RawChunksKeepTheirBoundariesAndTimes) {
  RecordingHeader header;
  header.kind = RecordingKind::kRawBytes;
  header.metadata = {{"source", "is900"}};
  const std::vector<std::string> chunks = {"0", std::string("1 \x0d\x0a\0\xff", 6), "abc",
                                           std::string(3000, 'x')};
  {
    auto writer = RecordingWriter::Create(path_, header);
    ASSERT_TRUE(writer.ok());
    int64_t t = 0;
    for (const std::string& c : chunks) {
      t += 7;
      ASSERT_TRUE(
          (*writer)
              ->AppendChunk(t, std::span(reinterpret_cast<const uint8_t*>(c.data()), c.size()))
              .ok());
    }
    EXPECT_FALSE((*writer)->AppendFrame(99, TestFrame(0)).ok());  // wrong kind
  }                                                               // the destructor closes
  auto rec = ReadRecording(path_);
  ASSERT_TRUE(rec.ok()) << rec.status();
  ASSERT_EQ(rec->chunks.size(), chunks.size());
  for (size_t i = 0; i < chunks.size(); ++i) {
    EXPECT_EQ(rec->chunk_bytes(rec->chunks[i]), chunks[i]);
    EXPECT_EQ(rec->chunks[i].t_ns, 7 * static_cast<int64_t>(i + 1));
  }
}

TEST_F(RecordingTest, WriterRejectsBadMetadataAndUnwritablePaths) {
  RecordingHeader header;
  header.metadata = {{"Bad Key", "x"}};
  auto w = RecordingWriter::Create(path_, header);
  ASSERT_FALSE(w.ok());
  EXPECT_THAT(w.status().message(), HasSubstr("metadata key 'Bad Key' must match"));
  header.metadata = {{"ok", "line\nbreak"}};
  EXPECT_FALSE(RecordingWriter::Create(path_, header).ok());
  header.metadata = {};
  auto u = RecordingWriter::Create("/nonexistent/dir/rec", header);
  ASSERT_FALSE(u.ok());
  EXPECT_THAT(u.status().message(), HasSubstr("/nonexistent/dir/rec: cannot create recording"));
}

class DamagedRecordingTest : public RecordingTest {
 protected:
  void SetUp() override {
    RecordingHeader header;
    header.kind = RecordingKind::kFrames;
    header.metadata = {{"source", "test"}};
    auto writer = RecordingWriter::Create(path_, header);
    ASSERT_TRUE(writer.ok());
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*writer)->AppendFrame(i, TestFrame(i)).ok());
    ASSERT_TRUE((*writer)->Close().ok());
    bytes_ = Slurp(path_);
    header_bytes_ = 24 + std::string("source=test\n").size() + 4;
    record_bytes_ = 13 + kRecordedFrameBytes + 4;
    ASSERT_EQ(bytes_.size(), header_bytes_ + 3 * record_bytes_ + 13 + 8 + 4);
  }
  absl::Status Parse(const std::string& bytes) { return ParseRecording(bytes, "rec").status(); }

  std::string bytes_;
  size_t header_bytes_ = 0;
  size_t record_bytes_ = 0;
};

TEST_F(DamagedRecordingTest, IntactParses) { EXPECT_TRUE(Parse(bytes_).ok()); }

TEST_F(DamagedRecordingTest, FlippedPayloadByteIsAChecksumMismatchNamingTheRecord) {
  std::string bad = bytes_;
  const size_t second = header_bytes_ + record_bytes_;
  bad[second + 13 + 40] ^= 0x01;
  const absl::Status s = Parse(bad);
  EXPECT_THAT(s.message(),
              HasSubstr(absl::StrCat("rec: offset ", second, ": record 2: checksum mismatch")));
}

TEST_F(DamagedRecordingTest, FlippedHeaderByteIsAHeaderChecksumMismatch) {
  std::string bad = bytes_;
  bad[12] ^= 0x40;  // start time
  EXPECT_THAT(Parse(bad).message(), HasSubstr("header checksum mismatch"));
}

TEST_F(DamagedRecordingTest, EveryTruncationIsReportedAsTruncated) {
  for (size_t n = 0; n < bytes_.size(); ++n) {
    const absl::Status s = Parse(bytes_.substr(0, n));
    ASSERT_FALSE(s.ok()) << n;
    if (n >= 8) {
      EXPECT_THAT(s.message(), HasSubstr("truncated")) << n << ": " << s.message();
    }
  }
}

TEST_F(DamagedRecordingTest, MissingEndRecordSaysTheAgentWasKilled) {
  const absl::Status s = Parse(bytes_.substr(0, header_bytes_ + 3 * record_bytes_));
  EXPECT_THAT(s.message(), HasSubstr("truncated: 3 records and no end record"));
}

TEST_F(DamagedRecordingTest, OtherDamage) {
  EXPECT_THAT(Parse("hello world, not a recording").message(), HasSubstr("bad magic"));
  std::string version = bytes_;
  version[8] = 2;
  EXPECT_THAT(Parse(version).message(), HasSubstr("unsupported recording version 2"));
  std::string trailing = bytes_ + "x";
  EXPECT_THAT(Parse(trailing).message(), HasSubstr("1 bytes after the end record"));
  std::string type = bytes_;
  type[header_bytes_] = 9;
  EXPECT_THAT(Parse(type).message(), HasSubstr("record 1: unknown record type 9"));
  std::string huge = bytes_;
  huge[header_bytes_ + 4] = 0x7f;  // payload length high byte
  EXPECT_THAT(Parse(huge).message(), HasSubstr("payload length"));
}

TEST_F(DamagedRecordingTest, ReadRecordingNamesTheFile) {
  auto rec = ReadRecording(path_ + ".missing");
  ASSERT_FALSE(rec.ok());
  EXPECT_THAT(rec.status().message(), HasSubstr(path_ + ".missing"));
}

// A recording whose writer was killed: every cut point repairs to the records before it.
TEST_F(DamagedRecordingTest, EveryTruncationAfterTheHeaderRepairsToItsCompleteRecords) {
  for (size_t n = header_bytes_; n < bytes_.size(); ++n) {
    {
      std::ofstream out(path_, std::ios::binary | std::ios::trunc);
      out << bytes_.substr(0, n);
    }
    const uint64_t complete = (n - header_bytes_) / record_bytes_;
    absl::StatusOr<RecordingRepair> repair = RepairRecording(path_);
    ASSERT_TRUE(repair.ok()) << n << ": " << repair.status();
    EXPECT_FALSE(repair->was_complete);
    EXPECT_EQ(repair->records, complete) << n;
    EXPECT_EQ(repair->bytes_cut, n - header_bytes_ - complete * record_bytes_) << n;
    EXPECT_THAT(repair->problem, HasSubstr("truncated")) << n;
    absl::StatusOr<Recording> rec = ReadRecording(path_);
    ASSERT_TRUE(rec.ok()) << n << ": " << rec.status();
    ASSERT_EQ(rec->frames.size(), complete);
    for (uint64_t i = 0; i < complete; ++i) {
      EXPECT_EQ(rec->frames[i].t_ns, static_cast<int64_t>(i));
      EXPECT_EQ(rec->frames[i].frame.sites[2].position_m, TestFrame(i).sites[2].position_m);
    }
    // The repaired file is the one the writer would have closed after `complete` frames.
    EXPECT_EQ(Slurp(path_).substr(0, header_bytes_ + complete * record_bytes_),
              bytes_.substr(0, header_bytes_ + complete * record_bytes_));
  }
}

TEST_F(DamagedRecordingTest, RepairCutsFromTheFirstDamagedRecordAndSaysWhy) {
  std::string bad = bytes_.substr(0, header_bytes_ + 3 * record_bytes_);
  bad[header_bytes_ + record_bytes_ + 13 + 40] ^= 0x01;  // record 2's payload
  {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out << bad;
  }
  absl::StatusOr<RecordingRepair> repair = RepairRecording(path_);
  ASSERT_TRUE(repair.ok()) << repair.status();
  EXPECT_EQ(repair->records, 1u);
  EXPECT_EQ(repair->bytes_cut, 2 * record_bytes_);
  EXPECT_THAT(repair->problem, HasSubstr("record 2: checksum mismatch"));
  absl::StatusOr<Recording> rec = ReadRecording(path_);
  ASSERT_TRUE(rec.ok()) << rec.status();
  EXPECT_EQ(rec->frames.size(), 1u);
}

TEST_F(DamagedRecordingTest, RepairLeavesAReadableFileAloneAndRefusesABadHeader) {
  absl::StatusOr<RecordingRepair> repair = RepairRecording(path_);
  ASSERT_TRUE(repair.ok()) << repair.status();
  EXPECT_TRUE(repair->was_complete);
  EXPECT_EQ(repair->records, 3u);
  EXPECT_EQ(repair->bytes_cut, 0u);
  EXPECT_EQ(Slurp(path_), bytes_);
  {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out << bytes_ << "junk";
  }
  repair = RepairRecording(path_);
  ASSERT_TRUE(repair.ok()) << repair.status();
  EXPECT_EQ(repair->bytes_cut, 4u);
  EXPECT_EQ(Slurp(path_), bytes_);
  {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out << bytes_.substr(0, header_bytes_ - 1);
  }
  repair = RepairRecording(path_);
  ASSERT_FALSE(repair.ok());
  EXPECT_THAT(repair.status().message(), HasSubstr(path_ + ": offset"));
  EXPECT_THAT(repair.status().message(), HasSubstr("cannot be repaired"));
  EXPECT_FALSE(RepairRecording(path_ + ".missing").ok());
}

TEST_F(DamagedRecordingTest, TheByteEncodersWriteWhatTheWriterWrites) {
  RecordingHeader header;
  header.kind = RecordingKind::kFrames;
  header.metadata = {{"source", "test"}};
  absl::StatusOr<std::string> bytes = EncodeRecordingHeader(header);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  for (int i = 0; i < 3; ++i) AppendFrameRecord(i, TestFrame(i), &*bytes);
  AppendEndRecord(2, 3, &*bytes);
  EXPECT_EQ(*bytes, bytes_);
  header.metadata = {{"Bad", "x"}};
  EXPECT_THAT(EncodeRecordingHeader(header).status().message(),
              HasSubstr("metadata key 'Bad' must match"));
}

}  // namespace
}  // namespace posecast::agent

namespace posecast::agent {
namespace {

// Golden files of format version 1, written by an independent script from the layout in
// recording.h / docs/agent.md (not by RecordingWriter).
TEST(RecordingGoldenTest, Version1FilesParse) {
  const std::string dir = std::string(POSECAST_AGENT_TEST_DATA);
  auto raw = ReadRecording(dir + "/recording_v1_raw.pcrec");
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_EQ(raw->header.kind, RecordingKind::kRawBytes);
  EXPECT_EQ(raw->header.start_unix_ns, 1700000000000000000);
  EXPECT_EQ(raw->header.metadata.at("output_list"), "2,11,21,40,1");
  ASSERT_EQ(raw->chunks.size(), 3u);
  EXPECT_EQ(raw->chunk_bytes(raw->chunks[1]), "\r\n02 ");
  EXPECT_EQ(raw->chunks[2].t_ns, 2'500'000);
  EXPECT_EQ(raw->chunks[2].size, 40u);

  auto frames = ReadRecording(dir + "/recording_v1_frames.pcrec");
  ASSERT_TRUE(frames.ok()) << frames.status();
  ASSERT_EQ(frames->frames.size(), 2u);
  const TrackedFrame& f = frames->frames[1].frame;
  EXPECT_EQ(frames->frames[1].t_ns, 25'000'000);
  EXPECT_EQ(f.t_capture_ns, 1700000000025000000);
  EXPECT_EQ(f.sites[5].position_m, Eigen::Vector3d(0.1, 1.5, -0.2));
  EXPECT_EQ(f.sites[5].orientation.w(), 1.0);
  EXPECT_TRUE(f.sites[5].position_valid && f.sites[5].orientation_valid);
  EXPECT_EQ(f.status[5], TrackerStatus::kOk);
}

}  // namespace
}  // namespace posecast::agent
