#include "posecast/is900/decoder.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "agent/is900/is900_test_util.h"
#include "core/alloc_counter.h"
#include "posecast/core/rotation.h"
#include "posecast/is900/encoder.h"

namespace posecast::is900 {
namespace {

using testing::Append;
using testing::Encode;
using testing::QuatAngle;
using testing::RandomSample;

struct Stream {
  std::vector<StationSample> samples;
  std::vector<uint8_t> bytes;
};

// `cycles` cycles of stations 1..num_stations, each record encoded with `list`.
Stream MakeStream(const OutputList& list, Format format, Units units, int cycles, int num_stations,
                  uint64_t seed) {
  std::mt19937_64 rng(seed);
  Stream s;
  for (int c = 0; c < cycles; ++c) {
    for (int st = 1; st <= num_stations; ++st) {
      StationSample sample = RandomSample(rng, st, 10.0 + c * 0.01);
      s.samples.push_back(sample);
      Append(&s.bytes, Encode(sample, list, format, units));
    }
  }
  return s;
}

Decoder MakeDecoder(const OutputList& list, Format format, Units units, int num_stations) {
  std::vector<int> stations;
  for (int s = 1; s <= num_stations; ++s) stations.push_back(s);
  absl::StatusOr<DecoderConfig> config = DecoderConfig::ForStations(stations, list, format, units);
  EXPECT_TRUE(config.ok()) << config.status();
  absl::StatusOr<Decoder> decoder = Decoder::Create(*config);
  EXPECT_TRUE(decoder.ok()) << decoder.status();
  return *std::move(decoder);
}

std::vector<StationRecord> FeedChunks(Decoder* decoder, const std::vector<uint8_t>& bytes,
                                      const std::vector<size_t>& cuts) {
  std::vector<StationRecord> out;
  size_t start = 0;
  auto sink = [&](const StationRecord& r) { out.push_back(r); };
  for (size_t cut : cuts) {
    decoder->Feed(std::span<const uint8_t>(bytes.data() + start, cut - start), sink);
    start = cut;
  }
  decoder->Feed(std::span<const uint8_t>(bytes.data() + start, bytes.size() - start), sink);
  return out;
}

void ExpectMatches(const StationSample& want, const StationRecord& got, const OutputList& list,
                   Format format) {
  const bool binary = format == Format::kBinary;
  const double pos_tol = binary ? testing::kBinaryPositionTolM : testing::kAsciiPositionTolM;
  const double quat_tol = binary ? testing::kBinaryQuatAngleTol : testing::kAsciiQuatAngleTol;
  EXPECT_EQ(got.station, want.station);
  if (list.Contains(OutputItem::kPosition)) {
    ASSERT_TRUE(got.has_position);
    EXPECT_TRUE(got.position_valid);
    EXPECT_LE((got.position_m - want.position_m).cwiseAbs().maxCoeff(), pos_tol)
        << got.position_m.transpose() << " vs " << want.position_m.transpose();
  } else {
    EXPECT_FALSE(got.has_position);
    EXPECT_FALSE(got.position_valid);
  }
  if (list.Contains(OutputItem::kQuaternion)) {
    ASSERT_TRUE(got.has_quaternion);
    EXPECT_TRUE(got.orientation_valid);
    EXPECT_LE(QuatAngle(got.orientation, want.orientation), quat_tol);
  }
  if (list.Contains(OutputItem::kEuler)) {
    ASSERT_TRUE(got.has_euler);
    const Eigen::Quaterniond from_euler =
        EulerToQuaternion(EulerOrder::kZYX, got.euler_deg * (kPi / 180.0));
    // Euler angles carry 2 decimals of a degree in ASCII.
    EXPECT_LE(QuatAngle(from_euler, want.orientation), binary ? 1e-5 : 2e-4);
    if (!list.Contains(OutputItem::kQuaternion)) {
      EXPECT_TRUE(got.orientation_valid);
      EXPECT_LE(QuatAngle(got.orientation, want.orientation), binary ? 1e-5 : 2e-4);
    }
  }
  if (!list.Contains(OutputItem::kEuler) && !list.Contains(OutputItem::kQuaternion)) {
    EXPECT_FALSE(got.orientation_valid);
  }
  if (list.Contains(OutputItem::kTimestamp)) {
    ASSERT_TRUE(got.has_timestamp);
    EXPECT_NEAR(got.tracker_time_s, want.tracker_time_s, binary ? 1e-5 : testing::kAsciiTimeTolS);
  }
  if (list.Contains(OutputItem::kButtons)) {
    ASSERT_TRUE(got.has_buttons);
    EXPECT_EQ(got.buttons, want.buttons);
  }
  if (list.Contains(OutputItem::kTrackingStatus)) {
    ASSERT_TRUE(got.has_tracking_status);
    EXPECT_EQ(got.tracking_status, want.tracking_status);
  } else {
    EXPECT_EQ(got.tracking_status, -1);
  }
}

const char* const kLists[] = {
    "2,11,21,40,1", "2,4,1", "2",
    "11",           "4",     "21,22,40",
    "0,2,0,11,0,1", "1,2,1", "2,4,11,21,22,40,1",
    "40,2",         "22",    "11,2,4,21,0,1",
};

class DecoderListTest : public ::testing::TestWithParam<std::tuple<const char*, Format, Units>> {};

TEST_P(DecoderListTest, DecodesWholeByteByByteAndRandomSplits) {
  const auto [csv, format, units] = GetParam();
  const absl::StatusOr<OutputList> list = OutputList::Parse(csv);
  ASSERT_TRUE(list.ok()) << list.status();
  const Stream stream = MakeStream(*list, format, units, 20, 6, 7);
  ASSERT_EQ(stream.bytes.size(), size_t(list->RecordLength(format)) * 120);

  // Everything in one read (merged records).
  {
    Decoder decoder = MakeDecoder(*list, format, units, 6);
    const std::vector<StationRecord> got = FeedChunks(&decoder, stream.bytes, {});
    ASSERT_EQ(got.size(), stream.samples.size());
    for (size_t i = 0; i < got.size(); ++i) ExpectMatches(stream.samples[i], got[i], *list, format);
    EXPECT_EQ(decoder.stats().records, 120u);
    EXPECT_EQ(decoder.stats().bytes_skipped, 0u);
    EXPECT_EQ(decoder.stats().resyncs, 0u);
    for (int s = 0; s < 6; ++s) EXPECT_EQ(decoder.stats().records_by_station[s], 20u);
    EXPECT_EQ(decoder.buffered(), 0u);
  }
  // Byte by byte.
  {
    Decoder decoder = MakeDecoder(*list, format, units, 6);
    std::vector<size_t> cuts;
    for (size_t i = 1; i < stream.bytes.size(); ++i) cuts.push_back(i);
    const std::vector<StationRecord> got = FeedChunks(&decoder, stream.bytes, cuts);
    ASSERT_EQ(got.size(), stream.samples.size());
    for (size_t i = 0; i < got.size(); ++i) ExpectMatches(stream.samples[i], got[i], *list, format);
    EXPECT_EQ(decoder.stats().bytes_skipped, 0u);
  }
  // Random split points (seeded), several seeds.
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    std::mt19937_64 rng(seed);
    std::vector<size_t> cuts;
    size_t at = 0;
    while (true) {
      at += 1 + rng() % 97;
      if (at >= stream.bytes.size()) break;
      cuts.push_back(at);
    }
    Decoder decoder = MakeDecoder(*list, format, units, 6);
    const std::vector<StationRecord> got = FeedChunks(&decoder, stream.bytes, cuts);
    ASSERT_EQ(got.size(), stream.samples.size()) << "seed " << seed;
    for (size_t i = 0; i < got.size(); ++i) ExpectMatches(stream.samples[i], got[i], *list, format);
    EXPECT_EQ(decoder.stats().bytes_skipped, 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(AllLists, DecoderListTest,
                         ::testing::Combine(::testing::ValuesIn(kLists),
                                            ::testing::Values(Format::kBinary, Format::kAscii),
                                            ::testing::Values(Units::kInches,
                                                              Units::kCentimetres)));

TEST(DecoderTest, GarbageBeforeAndBetweenRecordsIsSkippedExactly) {
  const OutputList list = OutputList::Recommended();
  for (Format format : {Format::kBinary, Format::kAscii}) {
    const Stream clean = MakeStream(list, format, Units::kCentimetres, 10, 6, 3);
    const size_t record = size_t(list.RecordLength(format));
    std::mt19937_64 rng(11);
    std::vector<uint8_t> bytes;
    size_t garbage = 0;
    for (size_t i = 0; i < clean.samples.size(); ++i) {
      // Garbage without '0' cannot start a record, so every garbage byte must be skipped.
      const size_t n = (i % 3 == 0) ? rng() % 40 : 0;
      for (size_t k = 0; k < n; ++k) {
        uint8_t b = uint8_t(rng());
        if (b == '0') b = 'x';
        bytes.push_back(b);
      }
      garbage += n;
      bytes.insert(bytes.end(), clean.bytes.begin() + i * record,
                   clean.bytes.begin() + (i + 1) * record);
    }
    Decoder decoder = MakeDecoder(list, format, Units::kCentimetres, 6);
    const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {17, 18, 300, 301, 302});
    ASSERT_EQ(got.size(), clean.samples.size());
    for (size_t i = 0; i < got.size(); ++i) ExpectMatches(clean.samples[i], got[i], list, format);
    EXPECT_EQ(decoder.stats().bytes_skipped, garbage);
    EXPECT_GT(decoder.stats().resyncs, 0u);
    EXPECT_EQ(decoder.stats().records, clean.samples.size());
  }
}

TEST(DecoderTest, RandomGarbageWithHeaderLookalikesNeverCostsAGoodRecord) {
  const OutputList list = OutputList::Recommended();
  const Stream clean = MakeStream(list, Format::kBinary, Units::kCentimetres, 30, 6, 5);
  const size_t record = size_t(list.RecordLength(Format::kBinary));
  std::mt19937_64 rng(99);
  std::vector<uint8_t> bytes;
  for (size_t i = 0; i < clean.samples.size(); ++i) {
    const size_t n = rng() % 50;
    for (size_t k = 0; k < n; ++k) {
      // Dense in header lookalikes: '0', station characters and spaces.
      static constexpr char kAlphabet[] = "0123456ABC \r\n\xff";
      bytes.push_back(uint8_t(kAlphabet[rng() % (sizeof(kAlphabet) - 1)]));
    }
    bytes.insert(bytes.end(), clean.bytes.begin() + i * record,
                 clean.bytes.begin() + (i + 1) * record);
  }
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 6);
  const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {});
  ASSERT_EQ(got.size(), clean.samples.size());
  for (size_t i = 0; i < got.size(); ++i) {
    ExpectMatches(clean.samples[i], got[i], list, Format::kBinary);
  }
  EXPECT_EQ(decoder.stats().bytes_skipped + got.size() * record, bytes.size());
}

// Floats whose bytes hold CR LF must not end a record early.
TEST(DecoderTest, FloatsContainingCrLfDoNotBreakFraming) {
  const OutputList list = OutputList::Recommended();
  // Little-endian bytes 0D 0A 80 3F → 0x3F800A0D ≈ 1.0012.
  const float crlf_float = std::bit_cast<float>(uint32_t{0x3F800A0D});
  const float crlf_time = std::bit_cast<float>(uint32_t{0x41200D0A});  // ≈ 10.003
  StationSample s;
  s.station = 2;
  s.position_m = Eigen::Vector3d(crlf_float, crlf_float, -crlf_float) * 0.01;
  s.orientation = Eigen::Quaterniond(1, 0, 0, 0);
  s.tracker_time_s = crlf_time;
  s.tracking_status = 0x0D;
  std::vector<uint8_t> record = Encode(s, list, Format::kBinary, Units::kCentimetres);
  // The record really carries CR LF inside its floats.
  int crlf_inside = 0;
  for (size_t i = 3; i + 2 < record.size(); ++i) {
    crlf_inside += record[i] == 0x0D && record[i + 1] == 0x0A;
  }
  ASSERT_GE(crlf_inside, 3);
  std::vector<uint8_t> bytes;
  for (int i = 0; i < 5; ++i) Append(&bytes, record);
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 6);
  const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {5, 40, 41, 100});
  ASSERT_EQ(got.size(), 5u);
  for (const StationRecord& r : got) {
    EXPECT_EQ(r.station, 2);
    EXPECT_FLOAT_EQ(float(r.position_m.x() / 0.01), crlf_float);
    EXPECT_FLOAT_EQ(float(r.tracker_time_s), crlf_time);
    EXPECT_EQ(r.tracking_status, 0x0D);
  }
  EXPECT_EQ(decoder.stats().bytes_skipped, 0u);
}

TEST(DecoderTest, TruncatedRecordIsSkippedAndTheNextOnesDecode) {
  const OutputList list = OutputList::Recommended();
  for (Format format : {Format::kBinary, Format::kAscii}) {
    const Stream clean = MakeStream(list, format, Units::kInches, 4, 6, 21);
    const size_t record = size_t(list.RecordLength(format));
    std::vector<uint8_t> bytes;
    // Record 0 complete, record 1 cut after 20 bytes, then records 2.. complete.
    bytes.insert(bytes.end(), clean.bytes.begin(), clean.bytes.begin() + record + 20);
    bytes.insert(bytes.end(), clean.bytes.begin() + 2 * record, clean.bytes.end());
    Decoder decoder = MakeDecoder(list, format, Units::kInches, 6);
    const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {record + 5});
    ASSERT_EQ(got.size(), clean.samples.size() - 1);
    ExpectMatches(clean.samples[0], got[0], list, format);
    for (size_t i = 1; i < got.size(); ++i) {
      ExpectMatches(clean.samples[i + 1], got[i], list, format);
    }
    EXPECT_EQ(decoder.stats().bytes_skipped, 20u);
    EXPECT_EQ(decoder.stats().resyncs, 1u);
  }
}

TEST(DecoderTest, IncompleteTailWaitsForTheRest) {
  const OutputList list = OutputList::Recommended();
  const Stream s = MakeStream(list, Format::kBinary, Units::kCentimetres, 1, 1, 2);
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 1);
  int n = 0;
  decoder.Feed(std::span<const uint8_t>(s.bytes.data(), 37), [&](const StationRecord&) { ++n; });
  EXPECT_EQ(n, 0);
  EXPECT_EQ(decoder.buffered(), 37u);
  decoder.Feed(std::span<const uint8_t>(s.bytes.data() + 37, 1),
               [&](const StationRecord&) { ++n; });
  EXPECT_EQ(n, 1);
  EXPECT_EQ(decoder.buffered(), 0u);
  decoder.Feed(std::span<const uint8_t>(s.bytes.data(), 10), [&](const StationRecord&) { ++n; });
  decoder.Reset();
  EXPECT_EQ(decoder.buffered(), 0u);
  EXPECT_EQ(decoder.stats().bytes_skipped, 10u);
}

TEST(DecoderTest, LostStationHasInvalidPositionButValidOrientation) {
  const OutputList list = OutputList::Recommended();
  std::mt19937_64 rng(4);
  StationSample s = RandomSample(rng, 5, 1.0);
  s.tracking_status = 0;
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 6);
  std::vector<StationRecord> got =
      FeedChunks(&decoder, Encode(s, list, Format::kBinary, Units::kCentimetres), {});
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].tracking_status, 0);
  EXPECT_FALSE(got[0].position_valid);
  EXPECT_TRUE(got[0].orientation_valid);
  EXPECT_EQ(decoder.stats().invalid_positions, 1u);

  // A configurable minimum status gates low-quality positions too.
  absl::StatusOr<DecoderConfig> config =
      DecoderConfig::ForStations(std::vector<int>{5}, list, Format::kBinary, Units::kCentimetres);
  config->min_tracking_status = 100;
  absl::StatusOr<Decoder> strict = Decoder::Create(*config);
  ASSERT_TRUE(strict.ok());
  s.tracking_status = 99;
  got = FeedChunks(&*strict, Encode(s, list, Format::kBinary, Units::kCentimetres), {});
  ASSERT_EQ(got.size(), 1u);
  EXPECT_FALSE(got[0].position_valid);
  s.tracking_status = 100;
  got = FeedChunks(&*strict, Encode(s, list, Format::kBinary, Units::kCentimetres), {});
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(got[0].position_valid);
}

TEST(DecoderTest, NonFiniteAndNonUnitValuesAreFlagged) {
  const OutputList list = OutputList::Recommended();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (Format format : {Format::kBinary, Format::kAscii}) {
    Decoder decoder = MakeDecoder(list, format, Units::kCentimetres, 6);
    std::vector<uint8_t> bytes;
    StationSample s;
    s.station = 1;
    s.position_m = Eigen::Vector3d(nan, 0, 0);
    Append(&bytes, Encode(s, list, format, Units::kCentimetres));
    s.position_m = Eigen::Vector3d(0, inf, 0);
    s.orientation.coeffs() << 0, 0, 0, 2;  // norm 2: flagged
    Append(&bytes, Encode(s, list, format, Units::kCentimetres));
    s.position_m = Eigen::Vector3d(0.5, 0, 0);
    s.orientation.coeffs() << 0, 0, 0, 1.02;  // within tolerance: normalised
    s.tracker_time_s = nan;
    Append(&bytes, Encode(s, list, format, Units::kCentimetres));
    s.orientation.coeffs() << nan, 0, 0, 1;
    Append(&bytes, Encode(s, list, format, Units::kCentimetres));
    const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {});
    ASSERT_EQ(got.size(), 4u) << FormatName(format);
    EXPECT_FALSE(got[0].position_valid);
    EXPECT_TRUE(got[0].orientation_valid);
    EXPECT_FALSE(got[1].position_valid);
    EXPECT_FALSE(got[1].orientation_valid);
    EXPECT_TRUE(got[2].position_valid);
    EXPECT_TRUE(got[2].orientation_valid);
    EXPECT_TRUE(got[2].orientation_renormalised);
    EXPECT_NEAR(got[2].orientation.norm(), 1.0, 1e-12);
    EXPECT_FALSE(got[2].timestamp_valid);
    EXPECT_FALSE(got[3].orientation_valid);
    EXPECT_EQ(decoder.stats().invalid_positions, 2u);
    EXPECT_EQ(decoder.stats().invalid_orientations, 2u);
  }
}

TEST(DecoderTest, RecordsOfUnconfiguredStationsAreNoise) {
  const OutputList list = OutputList::Recommended();
  std::mt19937_64 rng(8);
  std::vector<uint8_t> bytes;
  const StationSample a = RandomSample(rng, 1, 0.0);
  const StationSample b = RandomSample(rng, 9, 0.0);  // not configured
  Append(&bytes, Encode(a, list, Format::kBinary, Units::kCentimetres));
  Append(&bytes, Encode(b, list, Format::kBinary, Units::kCentimetres));
  Append(&bytes, Encode(a, list, Format::kBinary, Units::kCentimetres));
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 6);
  const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {});
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].station, 1);
  EXPECT_EQ(got[1].station, 1);
  EXPECT_EQ(decoder.stats().bytes_skipped, 38u);
}

TEST(DecoderTest, PerStationOutputLists) {
  DecoderConfig config;
  config.format = Format::kBinary;
  config.lists[0] = OutputList::Recommended();
  config.lists[11] = OutputList::Default();
  absl::StatusOr<Decoder> decoder = Decoder::Create(config);
  ASSERT_TRUE(decoder.ok());
  EXPECT_EQ(decoder->max_record_length(), 38);
  std::mt19937_64 rng(1);
  const StationSample a = RandomSample(rng, 1, 0.0);
  const StationSample c = RandomSample(rng, 12, 0.0);
  std::vector<uint8_t> bytes;
  Append(&bytes, Encode(c, OutputList::Default(), Format::kBinary, Units::kCentimetres));
  Append(&bytes, Encode(a, OutputList::Recommended(), Format::kBinary, Units::kCentimetres));
  const std::vector<StationRecord> got = FeedChunks(&*decoder, bytes, {3});
  ASSERT_EQ(got.size(), 2u);
  ExpectMatches(c, got[0], OutputList::Default(), Format::kBinary);
  ExpectMatches(a, got[1], OutputList::Recommended(), Format::kBinary);
}

TEST(DecoderTest, AsciiFieldsMustBeNumbers) {
  const OutputList list = OutputList::Recommended();
  std::mt19937_64 rng(3);
  const StationSample s = RandomSample(rng, 3, 5.0);
  std::vector<uint8_t> good = Encode(s, list, Format::kAscii, Units::kCentimetres);
  std::vector<uint8_t> bad = good;
  bad[10] = 'x';  // inside the position's second field
  std::vector<uint8_t> bytes = bad;
  Append(&bytes, good);
  Decoder decoder = MakeDecoder(list, Format::kAscii, Units::kCentimetres, 6);
  const std::vector<StationRecord> got = FeedChunks(&decoder, bytes, {});
  ASSERT_EQ(got.size(), 1u);
  ExpectMatches(s, got[0], list, Format::kAscii);
  EXPECT_EQ(decoder.stats().bad_records, 1u);
  EXPECT_EQ(decoder.stats().bytes_skipped, good.size());

  double v = 0;
  EXPECT_TRUE(ParseAsciiFloatField("  -1.25", &v));
  EXPECT_EQ(v, -1.25);
  EXPECT_TRUE(ParseAsciiFloatField(" +12.50", &v));
  EXPECT_EQ(v, 12.5);
  EXPECT_TRUE(ParseAsciiFloatField("    nan", &v));
  EXPECT_TRUE(std::isnan(v));
  EXPECT_FALSE(ParseAsciiFloatField("       ", &v));
  EXPECT_FALSE(ParseAsciiFloatField(" 1.0   ", &v));
  EXPECT_FALSE(ParseAsciiFloatField("  1 2.0", &v));
  EXPECT_FALSE(ParseAsciiFloatField("   0x10", &v));
  int b = 0;
  EXPECT_TRUE(ParseAsciiByteField("255", &b));
  EXPECT_EQ(b, 255);
  EXPECT_TRUE(ParseAsciiByteField("  0", &b));
  EXPECT_EQ(b, 0);
  EXPECT_FALSE(ParseAsciiByteField("256", &b));
  EXPECT_FALSE(ParseAsciiByteField("   ", &b));
  EXPECT_FALSE(ParseAsciiByteField(" -1", &b));
}

TEST(DecoderTest, AsciiEncodingDropsDecimalsToFit) {
  StationSample s;
  s.station = 1;
  s.tracker_time_s = 12345.678;
  s.position_m = Eigen::Vector3d(12.3456, -0.5, 0);  // 1234.56 cm
  const absl::StatusOr<OutputList> list = OutputList::Parse("2,21");
  std::vector<uint8_t> rec = Encode(s, *list, Format::kAscii, Units::kCentimetres);
  const std::string text(rec.begin(), rec.end());
  EXPECT_EQ(text, "01 1234.56 -50.00   0.0012345.7");
  s.position_m.x() = 1e6;  // 1e8 cm does not fit in 7 characters
  std::vector<uint8_t> buf(64);
  EXPECT_EQ(EncodeRecord(s, *list, Format::kAscii, Units::kCentimetres, buf), 0u);
  EXPECT_EQ(EncodeRecord(s, *list, Format::kBinary, Units::kCentimetres,
                         std::span<uint8_t>(buf.data(), 10)),
            0u);
  s.station = 13;
  EXPECT_EQ(EncodeRecord(s, *list, Format::kBinary, Units::kCentimetres, buf), 0u);
}

TEST(DecoderTest, RejectsBadConfigs) {
  EXPECT_THAT(Decoder::Create(DecoderConfig{}).status().message(),
              ::testing::HasSubstr("no station has an output list"));
  EXPECT_THAT(DecoderConfig::ForStations(std::vector<int>{13}, OutputList::Recommended(),
                                         Format::kBinary, Units::kInches)
                  .status()
                  .message(),
              ::testing::HasSubstr("station 13 is out of range"));
  absl::StatusOr<DecoderConfig> config = DecoderConfig::ForStations(
      std::vector<int>{1}, OutputList::Recommended(), Format::kBinary, Units::kInches);
  config->quaternion_norm_tolerance = 0;
  EXPECT_THAT(Decoder::Create(*config).status().message(),
              ::testing::HasSubstr("quaternion_norm_tolerance"));
}

TEST(DecoderTest, FeedAllocatesNothing) {
  const OutputList list = OutputList::Recommended();
  const Stream stream = MakeStream(list, Format::kBinary, Units::kCentimetres, 50, 6, 1);
  std::vector<uint8_t> bytes = stream.bytes;
  bytes.insert(bytes.begin() + 3 * 38, 30, 'g');  // between records 3 and 4
  Decoder decoder = MakeDecoder(list, Format::kBinary, Units::kCentimetres, 6);
  Decoder ascii_decoder = MakeDecoder(list, Format::kAscii, Units::kCentimetres, 6);
  const Stream ascii = MakeStream(list, Format::kAscii, Units::kCentimetres, 50, 6, 1);
  uint64_t count = 0;
  posecast::testing::AllocationScope scope;
  for (size_t i = 0; i < bytes.size(); i += 13) {
    decoder.Feed(std::span<const uint8_t>(bytes.data() + i, std::min<size_t>(13, bytes.size() - i)),
                 [&](const StationRecord&) { ++count; });
  }
  ascii_decoder.Feed(ascii.bytes, [&](const StationRecord&) { ++count; });
  EXPECT_EQ(scope.allocations(), 0u);
  EXPECT_EQ(count, 600u);
}

}  // namespace
}  // namespace posecast::is900
