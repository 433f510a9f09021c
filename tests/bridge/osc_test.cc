// OSC 1.0 byte layout (opensoundcontrol.org, "The Open Sound Control 1.0 Specification"):
// the specification's own two example messages byte for byte, string padding, type tags,
// bundles (the "#bundle" string, the NTP timetag, size-prefixed elements) and timetags.
#include "posecast/bridge/osc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace posecast::bridge {
namespace {

using ::testing::ElementsAreArray;

std::vector<uint8_t> Bytes(const OscWriter& w) { return {w.bytes().begin(), w.bytes().end()}; }

TEST(Osc, TheSpecificationsFrequencyExampleByteForByte) {
  OscWriter w;
  w.BeginMessage("/oscillator/4/frequency", "f");
  w.Float32(440.0f);
  w.EndMessage();
  const std::vector<uint8_t> spec = {
      0x2f, 0x6f, 0x73, 0x63, 0x69, 0x6c, 0x6c, 0x61, 0x74, 0x6f, 0x72, 0x2f,  // /oscillator/
      0x34, 0x2f, 0x66, 0x72, 0x65, 0x71, 0x75, 0x65, 0x6e, 0x63, 0x79, 0x00,  // 4/frequency\0
      0x2c, 0x66, 0x00, 0x00,                                                  // ,f\0\0
      0x43, 0xdc, 0x00, 0x00};                                                 // 440.0f
  EXPECT_THAT(Bytes(w), ElementsAreArray(spec));
}

TEST(Osc, TheSpecificationsFooExampleByteForByte) {
  OscWriter w;
  w.BeginMessage("/foo", "iisff");
  w.Int32(1000);
  w.Int32(-1);
  w.String("hello");
  w.Float32(1.234f);
  w.Float32(5.678f);
  w.EndMessage();
  const std::vector<uint8_t> spec = {
      0x2f, 0x66, 0x6f, 0x6f, 0x00, 0x00, 0x00, 0x00,  // /foo + 4 NULs (the terminator, padding)
      0x2c, 0x69, 0x69, 0x73, 0x66, 0x66, 0x00, 0x00,  // ,iisff\0\0
      0x00, 0x00, 0x03, 0xe8,                          // 1000
      0xff, 0xff, 0xff, 0xff,                          // -1
      0x68, 0x65, 0x6c, 0x6c, 0x6f, 0x00, 0x00, 0x00,  // hello\0\0\0
      0x3f, 0x9d, 0xf3, 0xb6,                          // 1.234
      0x40, 0xb5, 0xb2, 0x2d};                         // 5.678
  EXPECT_THAT(Bytes(w), ElementsAreArray(spec));
}

TEST(Osc, EveryStringGetsANulAndPaddingToFourBytes) {
  for (size_t n = 0; n < 9; ++n) {
    OscWriter w;
    const std::string s(n, 'x');
    w.BeginMessage("/a", "s");
    w.String(s);
    w.EndMessage();
    // "/a" → 4 bytes, ",s" → 4 bytes, then the string: n + 1 rounded up to a multiple of 4.
    const size_t padded = (n / 4 + 1) * 4;
    ASSERT_EQ(w.size(), 8 + padded) << n;
    for (size_t k = 8 + n; k < w.size(); ++k) EXPECT_EQ(w.bytes()[k], 0) << n;
    EXPECT_EQ(w.size() % 4, 0u);
  }
  // Type tag strings are padded the same way: ",fff" is four characters, so four NULs follow.
  OscWriter w;
  w.BeginMessage("/abc", "fff");
  for (int k = 0; k < 3; ++k) w.Float32(0.0f);
  w.EndMessage();
  const std::vector<uint8_t> head = {'/', 'a', 'b', 'c', 0, 0, 0, 0,
                                     ',', 'f', 'f', 'f', 0, 0, 0, 0};
  EXPECT_EQ(std::vector<uint8_t>(w.bytes().begin(), w.bytes().begin() + 16), head);
  EXPECT_EQ(w.size(), 16u + 12u);
}

TEST(Osc, ABundleIsHashBundleTheTimetagAndSizedElements) {
  OscWriter w;
  w.BeginBundle(0x0102030405060708ull);
  w.BeginMessage("/a", "i");
  w.Int32(7);
  w.EndMessage();
  w.BeginMessage("/bc", "");
  w.EndMessage();
  w.EndBundle();
  const std::vector<uint8_t> want = {
      '#', 'b', 'u', 'n', 'd', 'l', 'e', 0,            // the OSC-string "#bundle"
      0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08,  // timetag, big-endian
      0x00, 0x00, 0x00, 0x0c,                          // element size 12
      '/', 'a', 0, 0, ',', 'i', 0, 0, 0x00, 0x00, 0x00, 0x07, 0x00, 0x00, 0x00,
      0x08,  // element size 8: a message without arguments
             // keeps its ","
      '/', 'b', 'c', 0, ',', 0, 0, 0};
  EXPECT_THAT(Bytes(w), ElementsAreArray(want));
  // Clear() starts over; the writer is reusable.
  w.Clear();
  EXPECT_EQ(w.size(), 0u);
  w.BeginBundle(kOscImmediately);
  w.EndBundle();
  const std::vector<uint8_t> immediately = {'#', 'b', 'u', 'n', 'd', 'l', 'e', 0,
                                            0,   0,   0,   0,   0,   0,   0,   1};
  EXPECT_THAT(Bytes(w), ElementsAreArray(immediately));
}

TEST(Osc, TimetagsCountSecondsFrom1900AndBinaryFractions) {
  // The Unix epoch is 2,208,988,800 s after the NTP epoch.
  EXPECT_EQ(OscTimetagFromUnixNs(0), 2'208'988'800ull << 32);
  EXPECT_EQ(OscTimetagFromUnixNs(1'500'000'000), (2'208'988'801ull << 32) | 0x80000000ull);
  EXPECT_EQ(OscTimetagFromUnixNs(250'000'000), (2'208'988'800ull << 32) | 0x40000000ull);
  // 2026-01-01T00:00:00Z.
  EXPECT_EQ(OscTimetagFromUnixNs(1'767'225'600'000'000'000) >> 32,
            1'767'225'600ull + 2'208'988'800ull);
}

TEST(Osc, FloatsAreBigEndianIeee754) {
  OscWriter w;
  w.BeginMessage("/f", "ff");
  w.Float32(-0.0f);
  w.Float32(1.0f);
  w.EndMessage();
  const std::vector<uint8_t> tail(w.bytes().end() - 8, w.bytes().end());
  EXPECT_THAT(tail, ElementsAreArray({0x80, 0x00, 0x00, 0x00, 0x3f, 0x80, 0x00, 0x00}));
}

}  // namespace
}  // namespace posecast::bridge
