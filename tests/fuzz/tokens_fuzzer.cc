// Fuzzes the server's bearer-token file parser (posecast::server::TokenTable::Parse): errors name
// the file and the line; a table that parses finds the grant of every token it declared (the
// second field of each entry line) and nothing for a string no line declared.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <string_view>

#include "fuzz_check.h"
#include "posecast/server/tokens.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using posecast::server::TokenTable;
  const std::string text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<TokenTable> table = TokenTable::Parse(text, "fuzz.tokens");
  if (!table.ok()) {
    posecast::fuzz::CheckErrorNamesSource(table.status(), "fuzz.tokens:");
    return 0;
  }
  // Every entry line's token is found, with the line it was declared on (a leading UTF-8 BOM is
  // not part of the first line, as the format says).
  std::istringstream lines(text.starts_with("\xef\xbb\xbf") ? text.substr(3) : text);
  std::string line;
  int number = 0, entries = 0;
  while (std::getline(lines, line)) {
    ++number;
    const size_t hash = line.find('#');
    std::istringstream fields(line.substr(0, hash));
    std::string role, token;
    if (!(fields >> role >> token)) continue;
    ++entries;
    const posecast::server::TokenGrant* grant = table->Find(token);
    if (grant == nullptr) posecast::fuzz::Fail("a declared token is not found", text);
    if (grant->line != number) posecast::fuzz::Fail("a token's grant names another line", text);
  }
  if (entries != table->size()) posecast::fuzz::Fail("entry count differs from the lines", text);
  if (table->Find("") != nullptr) posecast::fuzz::Fail("the empty token is granted", text);
  return 0;
}
