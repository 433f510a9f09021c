#include "posecast/is900/status_record.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace posecast::is900 {
namespace {

using ::testing::HasSubstr;

TEST(StatusRecordTest, Parses55CharacterRecord) {
  // '2', station, 'S', flags, BIT, 6 blanks, version (6), identification (32), CR LF.
  const std::string text =
      std::string("21S00B000") + "      " + " 4.27 " + "IS-900 SimTracker               " + "\r\n";
  ASSERT_EQ(text.size(), 55u);
  absl::StatusOr<StatusRecord> r = ParseStatusRecord(text);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->station_char, '1');
  EXPECT_EQ(r->flags, 0x00B);
  EXPECT_EQ(r->format(), Format::kBinary);
  EXPECT_EQ(r->units(), Units::kCentimetres);
  EXPECT_TRUE(r->continuous());
  EXPECT_EQ(r->bit_error, 0);
  EXPECT_EQ(r->firmware_version, "4.27");
  EXPECT_EQ(r->identification, "IS-900 SimTracker");
  EXPECT_EQ(r->length, 55);
}

TEST(StatusRecordTest, Parses54CharacterRecordsOfLaterFirmware) {
  // LF only after a 32-character identification.
  std::string lf_only =
      std::string("2 S000000") + "      " + " 5.01 " + "InterSense IS-900 later fw      " + "\n";
  ASSERT_EQ(lf_only.size(), 54u);
  absl::StatusOr<StatusRecord> r = ParseStatusRecord(lf_only);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->format(), Format::kAscii);
  EXPECT_EQ(r->units(), Units::kInches);
  EXPECT_FALSE(r->continuous());
  EXPECT_EQ(r->firmware_version, "5.01");
  EXPECT_EQ(r->length, 54);
  // CR LF after a 31-character identification.
  std::string crlf =
      std::string("21S001000") + "      " + " 5.01 " + "InterSense IS-900 later f      " + "\r\n";
  ASSERT_EQ(crlf.size(), 54u);
  r = ParseStatusRecord(crlf);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->format(), Format::kBinary);
}

TEST(StatusRecordTest, FormatRoundTrips) {
  StatusRecord in;
  in.flags = kStatusFlagCentimetres | kStatusFlagContinuous;
  in.bit_error = 0x12;
  in.firmware_version = "4.27";
  in.identification = "posecast IS-900 emulator";
  for (bool later : {false, true}) {
    const std::string text = FormatStatusRecord(in, later);
    EXPECT_EQ(text.size(), later ? 54u : 55u);
    absl::StatusOr<StatusRecord> out = ParseStatusRecord(text);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(out->flags, in.flags);
    EXPECT_EQ(out->bit_error, in.bit_error);
    EXPECT_EQ(out->firmware_version, in.firmware_version);
    EXPECT_EQ(out->identification, in.identification);
    EXPECT_EQ(out->format(), Format::kAscii);
    EXPECT_EQ(out->units(), Units::kCentimetres);
  }
}

TEST(StatusRecordTest, RejectsMalformedRecordsNamingTheOffset) {
  StatusRecord in;
  const std::string good = FormatStatusRecord(in, false);
  EXPECT_THAT(ParseStatusRecord(good.substr(0, 40)).status().message(),
              HasSubstr("length 40, expected 55 or 54"));
  std::string bad = good;
  bad[0] = '3';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(), HasSubstr("at offset 0: expected '2'"));
  bad = good;
  bad[2] = 's';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(), HasSubstr("at offset 2: expected 'S'"));
  bad = good;
  bad[4] = 'G';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(),
              HasSubstr("offset 3: expected 3 hex digits of system flags"));
  bad = good;
  bad[1] = 'Z';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(), HasSubstr("offset 1"));
  bad = good;
  bad[53] = ' ';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(), HasSubstr("offset 53: expected CR"));
  bad = good;
  bad[54] = '\r';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(), HasSubstr("offset 54: expected LF"));
  bad = good;
  bad[30] = '\x01';
  EXPECT_THAT(ParseStatusRecord(bad).status().message(),
              HasSubstr("offset 30: expected a printable"));
}

TEST(StatusRecordTest, FindsARecordAmongDataRecordsAndNoise) {
  StatusRecord in;
  in.flags = kStatusFlagBinary;
  in.identification = "unit 7";
  for (bool later : {false, true}) {
    const std::string noise_before = "01 \x01\x02\r\n2xS junk 2 S 21S";
    const std::string text = noise_before + FormatStatusRecord(in, later) + "01 tail";
    size_t end = 0;
    const std::optional<StatusRecord> found = FindStatusRecord(text, &end);
    ASSERT_TRUE(found.has_value());
    EXPECT_EQ(found->identification, "unit 7");
    EXPECT_EQ(end, noise_before.size() + (later ? 54 : 55));
  }
  size_t end = 0;
  EXPECT_FALSE(FindStatusRecord("21S00B000  short\r\n", &end).has_value());
}

}  // namespace
}  // namespace posecast::is900
