#include "posecast/core/file_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>

#include "core/test_util.h"

namespace posecast {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("posecast_file_io_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

TEST(FileIoTest, Crc32IsZlibsAndContinues) {
  EXPECT_EQ(Crc32("123456789"), 0xCBF43926u);  // the standard check value
  EXPECT_EQ(Crc32(""), 0u);
  EXPECT_EQ(Crc32("56789", Crc32("1234")), 0xCBF43926u);
}

TEST(FileIoTest, MissingFileNamesPath) {
  auto bytes = ReadFileBytes("/nonexistent/dir/x.amc");
  ASSERT_FALSE(bytes.ok());
  EXPECT_THAT(bytes.status().message(), HasSubstr("/nonexistent/dir/x.amc: cannot open"));
}

TEST(FileIoTest, TruncatedGzipIsAnError) {
  std::string gz = posecast::testing::GzipBytes(std::string(10000, 'a') + "end");
  gz.resize(gz.size() / 2);
  auto out = Gunzip(gz, "t.gz");
  ASSERT_FALSE(out.ok());
  EXPECT_THAT(out.status().message(), HasSubstr("t.gz: corrupt or truncated gzip data"));
}

TEST(FileIoTest, CorruptGzipIsAnError) {
  std::string gz = posecast::testing::GzipBytes("hello world, hello world, hello world");
  gz[12] ^= 0x5a;
  gz[13] ^= 0x33;
  EXPECT_FALSE(Gunzip(gz, "c.gz").ok());
}

TEST(FileIoTest, ReadsPlainAndGzip) {
  const std::string text = "line 1\r\nline 2\n";
  const std::string plain = TempPath("plain.txt");
  const std::string gz = TempPath("g.txt.gz");
  ASSERT_TRUE(WriteFileBytes(plain, text).ok());
  ASSERT_TRUE(WriteFileBytes(gz, posecast::testing::GzipBytes(text)).ok());
  EXPECT_EQ(*ReadFileBytes(plain), text);
  EXPECT_EQ(*ReadFileBytes(gz), text);
  std::filesystem::remove(plain);
  std::filesystem::remove(gz);
}

TEST(FileIoTest, ConcatenatedGzipMembers) {
  const std::string joined =
      posecast::testing::GzipBytes("first ") + posecast::testing::GzipBytes("second");
  EXPECT_EQ(*Gunzip(joined, "j.gz"), "first second");
}

TEST(FileIoTest, SyncedWriteReplacesAndRemoveForgets) {
  const std::string path = TempPath("synced.json");
  ASSERT_TRUE(WriteFileBytes(path, "old\n", WriteDurability::kSynced).ok());
  ASSERT_TRUE(WriteFileBytes(path, "new\n", WriteDurability::kSynced).ok());
  EXPECT_EQ(*ReadFileBytes(path), "new\n");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));  // the temporary was renamed away
  EXPECT_TRUE(RemoveFileSynced(path).ok());
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_TRUE(RemoveFileSynced(path).ok());  // already gone: nothing to do
  // A folder in the way: the rename fails naming the file, the temporary does not stay.
  std::filesystem::create_directories(path + "/in-the-way");
  const absl::Status blocked = WriteFileBytes(path, "x", WriteDurability::kSynced);
  EXPECT_THAT(blocked.message(), HasSubstr(path + ": cannot rename into place"));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  std::filesystem::remove_all(path);
}

TEST(FileIoTest, WriteFailsInMissingFolder) {
  auto status = WriteFileBytes("/nonexistent/dir/out.bin", "x");
  EXPECT_FALSE(status.ok());
  EXPECT_THAT(status.message(), HasSubstr("/nonexistent/dir/out.bin: cannot create"));
}

TEST(FileIoTest, StemOf) {
  EXPECT_EQ(StemOf("a/b/02_01.amc.gz"), "02_01");
  EXPECT_EQ(StemOf("02.asf"), "02");
  EXPECT_EQ(StemOf("dir.v2/file"), "file");
  EXPECT_EQ(StemOf("x.bvh"), "x");
  EXPECT_EQ(StemOf(".hidden"), ".hidden");
}

}  // namespace
}  // namespace posecast
