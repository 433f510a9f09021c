// The bearer-token file: what parses, the grants it yields, and an error naming the file, the
// line and what was expected for every malformed entry.
#include "posecast/server/tokens.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

namespace posecast::server {
namespace {

using ::testing::HasSubstr;

constexpr char kAdmin[] = "admin-0123456789abcdef";
constexpr char kViewer[] = "viewer-0123456789abcdef";
constexpr char kPublisher[] = "publish-0123456789abcdef";

TEST(TokenTableTest, ParsesRolesCommentsBlankLinesAndCrlf) {
  const std::string text = std::string("# ops tokens\r\n\r\nadmin ") + kAdmin +
                           "  # on-call\r\n\tviewer " + kViewer + "\r\npublish " + kPublisher +
                           " alice bob.2\r\npublish wildcard-0123456789abcdef *";
  absl::StatusOr<TokenTable> table = TokenTable::Parse(text, "ops.tokens");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_EQ(table->size(), 4);

  const TokenGrant* admin = table->Find(kAdmin);
  ASSERT_NE(admin, nullptr);
  EXPECT_EQ(admin->role, Role::kAdmin);
  EXPECT_EQ(admin->line, 3);
  EXPECT_TRUE(admin->MayPublish("anyone"));
  EXPECT_TRUE(admin->MayAdminister("anyone"));

  const TokenGrant* viewer = table->Find(kViewer);
  ASSERT_NE(viewer, nullptr);
  EXPECT_EQ(viewer->line, 4);
  EXPECT_TRUE(viewer->MayView("alice"));
  EXPECT_FALSE(viewer->MayPublish("alice"));
  EXPECT_FALSE(viewer->MayAdminister("alice"));
  EXPECT_TRUE(viewer->IsViewerOrAdmin());

  const TokenGrant* publisher = table->Find(kPublisher);
  ASSERT_NE(publisher, nullptr);
  EXPECT_EQ(publisher->actors, (std::vector<std::string>{"alice", "bob.2"}));
  EXPECT_TRUE(publisher->MayPublish("bob.2"));
  EXPECT_TRUE(publisher->MayView("alice"));
  EXPECT_FALSE(publisher->MayPublish("carol"));
  EXPECT_FALSE(publisher->MayView("carol"));
  EXPECT_FALSE(publisher->IsViewerOrAdmin());

  const TokenGrant* wildcard = table->Find("wildcard-0123456789abcdef");
  ASSERT_NE(wildcard, nullptr);
  EXPECT_TRUE(wildcard->MayPublish("carol"));

  EXPECT_EQ(table->Find("admin-0123456789abcdeX"), nullptr);  // same length, one byte off
  EXPECT_EQ(table->Find("admin-0123456789abcde"), nullptr);   // a prefix
  EXPECT_EQ(table->Find(""), nullptr);
}

TEST(TokenTableTest, AUtf8ByteOrderMarkAtTheStartIsSkipped) {
  absl::StatusOr<TokenTable> table = TokenTable::Parse(std::string("\xef\xbb\xbf"
                                                                   "admin ") +
                                                           kAdmin + "\n",
                                                       "bom.tokens");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_NE(table->Find(kAdmin), nullptr);
}

TEST(TokenTableTest, AnEmptyFileIsAnEmptyTable) {
  absl::StatusOr<TokenTable> table = TokenTable::Parse("# nobody yet\n\n", "empty.tokens");
  ASSERT_TRUE(table.ok());
  EXPECT_EQ(table->size(), 0);
}

struct BadTokens {
  const char* name;
  std::string text;
  std::string error;
};

class TokenTableErrorTest : public ::testing::TestWithParam<BadTokens> {};

TEST_P(TokenTableErrorTest, NamesTheFileTheLineAndWhatWasExpected) {
  absl::StatusOr<TokenTable> table = TokenTable::Parse(GetParam().text, "t.tokens");
  ASSERT_FALSE(table.ok());
  EXPECT_EQ(table.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(table.status().message()), HasSubstr(GetParam().error));
}

INSTANTIATE_TEST_SUITE_P(
    Cases, TokenTableErrorTest,
    ::testing::Values(
        BadTokens{"UnknownRole", "\nroot 0123456789abcdef0123\n",
                  "t.tokens:2: expected 'admin', 'viewer' or 'publish', got 'root'"},
        BadTokens{"AdminWithActors", "admin 0123456789abcdef0123 alice\n",
                  "t.tokens:1: expected 'admin <token>'"},
        BadTokens{"ViewerWithoutToken", "viewer\n", "t.tokens:1: expected 'viewer <token>'"},
        BadTokens{"PublishWithoutActor", "publish 0123456789abcdef0123\n",
                  "t.tokens:1: expected 'publish <token> <actor> [actor...]'"},
        BadTokens{"BadActorName", "publish 0123456789abcdef0123 alice b/ob\n",
                  "t.tokens:1: expected an actor name ([A-Za-z0-9_.-], 1-64 characters) or '*', "
                  "got 'b/ob'"},
        BadTokens{"ShortToken", "admin short\n",
                  "t.tokens:1: expected a token of 16-512 characters, got 5"},
        BadTokens{"LongToken", "admin " + std::string(513, 'x') + "\n",
                  "t.tokens:1: expected a token of 16-512 characters, got 513"},
        BadTokens{"DuplicateToken",
                  "admin 0123456789abcdef0123\n# again\nviewer 0123456789abcdef0123\n",
                  "t.tokens:3: token already declared on line 1"},
        BadTokens{"NonAsciiInToken",
                  "admin 0123456789\xc2\xa0"
                  "abcdef\n",
                  "t.tokens:1: expected printable ASCII in the token, got byte 0xc2 at "
                  "character 11"},
        BadTokens{"ControlByteInToken", std::string("viewer 0123456789abcdef\x7f") + "\n",
                  "t.tokens:1: expected printable ASCII in the token, got byte 0x7f at "
                  "character 17"}),
    [](const ::testing::TestParamInfo<BadTokens>& info) { return std::string(info.param.name); });

TEST(TokenTableTest, LoadNamesAMissingFile) {
  absl::StatusOr<TokenTable> table = TokenTable::Load("/nonexistent/posecast.tokens");
  ASSERT_FALSE(table.ok());
  EXPECT_EQ(table.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(table.status().message(), "/nonexistent/posecast.tokens: cannot open the tokens file");
}

TEST(TokenStoreTest, AReplacementMovesTheGenerationAndOldLookupsKeepTheirGrants) {
  TokenStore store(*TokenTable::Parse(
      std::string("admin ") + kAdmin + "\npublish " + kPublisher + " alice\n", "first"));
  EXPECT_EQ(store.size(), 2);
  TokenStore::Lookup before = store.Find(kPublisher);
  ASSERT_NE(before.grant, nullptr);
  EXPECT_EQ(before.generation, store.generation());
  EXPECT_EQ(store.Find(kViewer).grant, nullptr);

  const uint64_t generation = store.Replace(*TokenTable::Parse(
      std::string("viewer ") + kViewer + "\npublish " + kPublisher + " bob\n", "second"));
  EXPECT_EQ(generation, before.generation + 1);
  EXPECT_EQ(store.generation(), generation);
  EXPECT_EQ(store.Find(kAdmin).grant, nullptr);
  ASSERT_NE(store.Find(kViewer).grant, nullptr);
  TokenStore::Lookup after = store.Find(kPublisher);
  ASSERT_NE(after.grant, nullptr);
  EXPECT_FALSE(after.grant->MayPublish("alice"));
  EXPECT_TRUE(after.grant->MayPublish("bob"));
  // The earlier lookup still holds the first table: its grant is intact.
  EXPECT_TRUE(before.grant->MayPublish("alice"));
  EXPECT_EQ(before.table->size(), 2);
}

TEST(ParseBearerTest, AcceptsTheBearerSchemeInAnyCase) {
  EXPECT_EQ(ParseBearer("Bearer abc"), "abc");
  EXPECT_EQ(ParseBearer("bEaReR   abc  \r"), "abc");
  EXPECT_EQ(ParseBearer("Basic abc"), std::nullopt);
  EXPECT_EQ(ParseBearer("Bearerabc"), std::nullopt);
  EXPECT_EQ(ParseBearer("Bearer    "), std::nullopt);
  EXPECT_EQ(ParseBearer("Bearer"), std::nullopt);
  EXPECT_EQ(ParseBearer(""), std::nullopt);
}

}  // namespace
}  // namespace posecast::server
