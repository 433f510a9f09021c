#include "posecast/is900/protocol.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace posecast::is900 {
namespace {

using ::testing::HasSubstr;

TEST(ProtocolTest, ItemSizesFollowTheTable) {
  struct Case {
    int code;
    int binary;
    int ascii;
  };
  const Case cases[] = {{0, 1, 1},    {1, 2, 2},  {2, 12, 21}, {4, 12, 21},
                        {11, 16, 28}, {21, 4, 7}, {22, 1, 3},  {40, 1, 3}};
  for (const Case& c : cases) {
    const std::optional<OutputItem> item = OutputItemFromCode(c.code);
    ASSERT_TRUE(item.has_value()) << c.code;
    EXPECT_EQ(OutputItemCode(*item), c.code);
    EXPECT_EQ(OutputItemSize(*item, Format::kBinary), c.binary) << c.code;
    EXPECT_EQ(OutputItemSize(*item, Format::kAscii), c.ascii) << c.code;
  }
  for (int code : {3, 5, 10, 12, 20, 23, 39, 41, -1, 255}) {
    EXPECT_FALSE(OutputItemFromCode(code).has_value()) << code;
  }
}

TEST(ProtocolTest, RecordLengths) {
  EXPECT_EQ(OutputList::Recommended().RecordLength(Format::kBinary), 38);
  EXPECT_EQ(OutputList::Recommended().RecordLength(Format::kAscii), 3 + 21 + 28 + 7 + 3 + 2);
  EXPECT_EQ(OutputList::Default().RecordLength(Format::kBinary), 3 + 12 + 12 + 2);
  EXPECT_EQ(OutputList::Default().RecordLength(Format::kAscii), 3 + 21 + 21 + 2);
  EXPECT_EQ(OutputList().RecordLength(Format::kBinary), 0);
  // Six stations of the recommended list: 228 bytes a cycle (IS900.md).
  EXPECT_EQ(6 * OutputList::Recommended().RecordLength(Format::kBinary), 228);
  absl::StatusOr<OutputList> all = OutputList::Parse("0,2,4,11,21,22,40,1");
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->RecordLength(Format::kBinary), 3 + 1 + 12 + 12 + 16 + 4 + 1 + 1 + 2);
}

TEST(ProtocolTest, OutputListRejectsBadInputNamingIt) {
  EXPECT_THAT(OutputList::Parse("2,5,1").status().message(), HasSubstr("entry 2: unknown item 5"));
  EXPECT_THAT(OutputList::Parse("").status().message(), HasSubstr("is not an item number"));
  EXPECT_THAT(OutputList::Parse("2,,1").status().message(), HasSubstr("entry 2"));
  EXPECT_THAT(OutputList::Parse("2,x").status().message(), HasSubstr("\"x\" is not an item"));
  EXPECT_THAT(OutputList::Parse("2,11,2").status().message(),
              HasSubstr("entry 3: item 2 (position) is listed twice"));
  EXPECT_THAT(OutputList::Create({}).status().message(), HasSubstr("empty"));
  std::vector<int> long_list(kMaxOutputItems + 1, 0);
  EXPECT_THAT(OutputList::Create(long_list).status().message(), HasSubstr("at most"));
  // Separators may repeat.
  EXPECT_TRUE(OutputList::Parse("2, 0, 0, 11, 1, 1").ok());
}

TEST(ProtocolTest, ParsesOutputListCommands) {
  absl::StatusOr<OutputListCommand> cmd = ParseOutputListCommand("O3,2,11,21,40,1\r\n");
  ASSERT_TRUE(cmd.ok()) << cmd.status();
  EXPECT_EQ(cmd->station, 3);
  EXPECT_EQ(cmd->list, OutputList::Recommended());
  EXPECT_EQ(FormatOutputListCommand(12, OutputList::Recommended()), "O12,2,11,21,40,1\r\n");
  cmd = ParseOutputListCommand(FormatOutputListCommand(12, OutputList::Default()));
  ASSERT_TRUE(cmd.ok());
  EXPECT_EQ(cmd->station, 12);
  EXPECT_EQ(cmd->list, OutputList::Default());

  EXPECT_THAT(ParseOutputListCommand("O13,2,1").status().message(),
              HasSubstr("station 13 is out of range 1..12"));
  EXPECT_THAT(ParseOutputListCommand("O0,2,1").status().message(),
              HasSubstr("station 0 is out of range"));
  EXPECT_THAT(ParseOutputListCommand("O1,2,7").status().message(), HasSubstr("unknown item 7"));
  EXPECT_THAT(ParseOutputListCommand("X1,2").status().message(), HasSubstr("does not start"));
  EXPECT_THAT(ParseOutputListCommand("O1").status().message(), HasSubstr("expected O<station>"));
  EXPECT_THAT(ParseOutputListCommand("Oa,2").status().message(), HasSubstr("not a number"));
}

TEST(ProtocolTest, StationCharacters) {
  for (int s = 1; s <= kMaxStations; ++s) {
    const std::optional<char> c = StationChar(s);
    ASSERT_TRUE(c.has_value());
    EXPECT_EQ(StationFromChar(*c), s);
  }
  EXPECT_EQ(StationChar(10), 'A');
  EXPECT_EQ(StationChar(12), 'C');
  EXPECT_FALSE(StationChar(0).has_value());
  EXPECT_FALSE(StationChar(13).has_value());
  EXPECT_FALSE(StationFromChar('0').has_value());
  EXPECT_FALSE(StationFromChar('D').has_value());
  EXPECT_FALSE(StationFromChar('a').has_value());
  EXPECT_THAT(ValidateStation(13).message(), HasSubstr("station 13 is out of range 1..12"));
  EXPECT_TRUE(ValidateStation(1).ok());
}

TEST(ProtocolTest, Units) {
  EXPECT_DOUBLE_EQ(MetresPerUnit(Units::kInches), 0.0254);
  EXPECT_DOUBLE_EQ(MetresPerUnit(Units::kCentimetres), 0.01);
}

}  // namespace
}  // namespace posecast::is900
