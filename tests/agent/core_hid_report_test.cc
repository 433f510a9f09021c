// The HID report layout, byte by byte.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

#include "posecast/agent/hid_report.h"

namespace posecast::agent {
namespace {

using ::testing::HasSubstr;

// Station 3, status 200, counter 0x0102, time 0x0A0B0C0D µs, position (1.0 m, −0.25 m,
// 0.00015 m → 1.5 units rounds to 2), quaternion (0.5, 0.5, −0.5, 0.5) in Q14.
std::vector<uint8_t> Report(bool numbered) {
  std::vector<uint8_t> r = {0x03, 200,  0x02, 0x01, 0x0D, 0x0C,
                            0x0B, 0x0A, 0x10, 0x27, 0x00, 0x00,  // x = 10000 × 0.1 mm = 1 m
                            0x3C, 0xF6, 0xFF, 0xFF,              // y = −2500 → −0.25 m
                            0x02, 0x00, 0x00, 0x00,              // z = 2 → 0.0002 m
                            0x00, 0x20, 0x00, 0x20,              // w = x = 8192 / 16384 = 0.5
                            0x00, 0xE0, 0x00, 0x20,              // y = −0.5, z = 0.5
                            0,    0,    0,    0};
  if (numbered) r.insert(r.begin(), 0x01);
  return r;
}

TEST(HidReportTest, DecodesTheDocumentedLayout) {
  for (bool numbered : {true, false}) {
    HidReportFormat format;
    format.numbered = numbered;
    auto s = DecodeHidReport(Report(numbered), format);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_EQ(s->station, 3);
    EXPECT_EQ(s->tracking_status, 200);
    EXPECT_EQ(s->counter, 0x0102);
    EXPECT_EQ(s->device_time_us, 0x0A0B0C0Du);
    EXPECT_DOUBLE_EQ(s->position_tracker_m.x(), 1.0);
    EXPECT_DOUBLE_EQ(s->position_tracker_m.y(), -0.25);
    EXPECT_DOUBLE_EQ(s->position_tracker_m.z(), 0.0002);
    EXPECT_TRUE(s->orientation_valid);
    EXPECT_DOUBLE_EQ(s->orientation_tracker.w(), 0.5);
    EXPECT_DOUBLE_EQ(s->orientation_tracker.y(), -0.5);
  }
}

TEST(HidReportTest, LongerFixedSizeReportsAreAccepted) {
  std::vector<uint8_t> r = Report(true);
  r.resize(64, 0xEE);  // bytes past the 32-byte payload are ignored
  EXPECT_TRUE(DecodeHidReport(r, HidReportFormat{}).ok());
}

TEST(HidReportTest, EncodeDecodeRoundTripsWithinTheQuantisation) {
  HidSample in;
  in.station = 12;
  in.tracking_status = 0;
  in.counter = 65535;
  in.device_time_us = 123456789;
  in.position_tracker_m = Eigen::Vector3d(-2.34567, 0.00004, 3.0);
  in.orientation_tracker =
      Eigen::Quaterniond(Eigen::AngleAxisd(2.0, Eigen::Vector3d(1, -2, 3).normalized()));
  std::array<uint8_t, kHidPayloadBytes + 1> buffer{};
  for (bool numbered : {true, false}) {
    HidReportFormat format;
    format.numbered = numbered;
    const size_t n = EncodeHidReport(in, format, buffer);
    EXPECT_EQ(n, numbered ? 33u : 32u);
    auto out = DecodeHidReport(std::span<const uint8_t>(buffer.data(), n), format);
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(out->station, 12);
    EXPECT_EQ(out->counter, 65535);
    EXPECT_EQ(out->device_time_us, 123456789u);
    EXPECT_LE((out->position_tracker_m - in.position_tracker_m).cwiseAbs().maxCoeff(),
              kHidPositionUnitM / 2 + 1e-12);
    EXPECT_LT(out->orientation_tracker.angularDistance(in.orientation_tracker), 2e-4);
  }
}

TEST(HidReportTest, MalformedReportsNameTheByte) {
  const HidReportFormat numbered;
  std::vector<uint8_t> r = Report(true);
  r[0] = 0x02;
  EXPECT_THAT(DecodeHidReport(r, numbered).status().message(),
              HasSubstr("byte 0: report id 2, expected 1"));
  r = Report(true);
  r.resize(20);
  EXPECT_THAT(DecodeHidReport(r, numbered).status().message(),
              HasSubstr("20 bytes, expected at least 29"));
  r = Report(true);
  r[1] = 13;
  EXPECT_THAT(DecodeHidReport(r, numbered).status().message(),
              HasSubstr("byte 1: station 13 outside 1-12"));
  r = Report(true);
  r[30] = 7;
  EXPECT_THAT(DecodeHidReport(r, numbered).status().message(),
              HasSubstr("byte 30: reserved byte is 7, expected 0"));
  EXPECT_FALSE(DecodeHidReport({}, numbered).ok());
}

TEST(HidReportTest, ANonUnitQuaternionIsAnInvalidOrientation) {
  std::vector<uint8_t> r = Report(false);
  r[21] = 0x40;  // w = 1.0 on top of the others: |q| ≈ 1.32
  auto s = DecodeHidReport(r, HidReportFormat{false, 0});
  ASSERT_TRUE(s.ok());
  EXPECT_FALSE(s->orientation_valid);
  std::fill(r.begin() + 20, r.begin() + 28, 0);  // all zero
  s = DecodeHidReport(r, HidReportFormat{false, 0});
  ASSERT_TRUE(s.ok());
  EXPECT_FALSE(s->orientation_valid);
}

TEST(HidReportTest, AnInvalidOrientationIsEncodedAsTheZeroQuaternionAndStaysInvalid) {
  HidSample in;
  in.station = 4;
  in.position_tracker_m = Eigen::Vector3d(0.5, -0.25, 1.0);
  in.orientation_tracker = Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5);  // ignored: invalid
  in.orientation_valid = false;
  std::array<uint8_t, kHidPayloadBytes + 1> buffer{};
  const HidReportFormat format{false, 0};
  const size_t n = EncodeHidReport(in, format, buffer);
  for (size_t i = 20; i < 28; ++i) EXPECT_EQ(buffer[i], 0) << "byte " << i;
  auto out = DecodeHidReport(std::span<const uint8_t>(buffer.data(), n), format);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_FALSE(out->orientation_valid);
  EXPECT_EQ(out->station, 4);
  EXPECT_LE((out->position_tracker_m - in.position_tracker_m).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace posecast::agent
