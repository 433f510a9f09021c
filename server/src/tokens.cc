#include "posecast/server/tokens.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "posecast/core/str_cat.h"

namespace posecast::server {
namespace {

constexpr size_t kMinTokenLength = 16;
constexpr size_t kMaxTokenLength = 512;

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

bool ConstantTimeEquals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

bool ValidActorPattern(std::string_view actor) {
  if (actor == "*") return true;
  if (actor.empty() || actor.size() > 64) return false;
  return std::all_of(actor.begin(), actor.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

}  // namespace

bool TokenGrant::MayPublish(std::string_view actor) const {
  if (role == Role::kAdmin) return true;
  if (role != Role::kPublisher) return false;
  return std::any_of(actors.begin(), actors.end(),
                     [&](const std::string& a) { return a == "*" || a == actor; });
}

bool TokenGrant::MayView(std::string_view actor) const {
  return role != Role::kPublisher || MayPublish(actor);
}

bool TokenGrant::MayAdminister(std::string_view actor) const {
  return role == Role::kAdmin || MayPublish(actor);
}

absl::StatusOr<TokenTable> TokenTable::Parse(std::string_view text, std::string_view source) {
  TokenTable table;
  // Editors on Windows start UTF-8 files with a byte-order mark; it is not part of the first word.
  if (text.starts_with("\xef\xbb\xbf")) text.remove_prefix(3);
  int line_number = 0;
  size_t pos = 0;
  while (pos <= text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    if (size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) {
      if (end == text.size()) break;
      continue;
    }
    auto error = [&](std::string_view what) {
      return absl::InvalidArgumentError(StrCat(source, ":", line_number, ": ", what));
    };
    TokenGrant grant;
    grant.line = line_number;
    if (words[0] == "admin") {
      grant.role = Role::kAdmin;
      if (words.size() != 2) return error("expected 'admin <token>'");
    } else if (words[0] == "viewer") {
      grant.role = Role::kViewer;
      if (words.size() != 2) return error("expected 'viewer <token>'");
    } else if (words[0] == "publish") {
      grant.role = Role::kPublisher;
      if (words.size() < 3) return error("expected 'publish <token> <actor> [actor...]'");
      for (size_t i = 2; i < words.size(); ++i) {
        if (!ValidActorPattern(words[i])) {
          return error(
              StrCat("expected an actor name ([A-Za-z0-9_.-], 1-64 characters) or '*',"
                     " got '",
                     words[i], "'"));
        }
        grant.actors.emplace_back(words[i]);
      }
    } else {
      return error(StrCat("expected 'admin', 'viewer' or 'publish', got '", words[0], "'"));
    }
    std::string_view token = words[1];
    if (token.size() < kMinTokenLength || token.size() > kMaxTokenLength) {
      return error(StrCat("expected a token of ", kMinTokenLength, "-", kMaxTokenLength,
                          " characters, got ", token.size()));
    }
    // A token with a control or non-ASCII byte (a UTF-8 BOM, a pasted non-breaking space) could
    // never be presented in an authorization header, so the file would silently lock it out.
    for (size_t i = 0; i < token.size(); ++i) {
      const auto c = static_cast<unsigned char>(token[i]);
      if (c < 0x21 || c > 0x7e) {
        return error(StrCat("expected printable ASCII in the token, got byte 0x",
                            absl::Hex(c, absl::kZeroPad2), " at character ", i + 1));
      }
    }
    for (const auto& [existing, g] : table.entries_) {
      if (existing == token) {
        return error(StrCat("token already declared on line ", g.line));
      }
    }
    table.entries_.emplace_back(std::string(token), std::move(grant));
    if (end == text.size()) break;
  }
  return table;
}

absl::StatusOr<TokenTable> TokenTable::Load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(StrCat(path, ": cannot open the tokens file"));
  std::ostringstream text;
  text << in.rdbuf();
  return Parse(text.str(), path);
}

const TokenGrant* TokenTable::Find(std::string_view token) const {
  const TokenGrant* found = nullptr;
  // Compare against every entry so the time does not reveal which entry matched.
  for (const auto& [t, grant] : entries_) {
    if (ConstantTimeEquals(t, token)) found = &grant;
  }
  return found;
}

std::optional<std::string_view> ParseBearer(std::string_view value) {
  constexpr std::string_view kScheme = "bearer";
  if (value.size() <= kScheme.size() + 1) return std::nullopt;
  for (size_t i = 0; i < kScheme.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(value[i])) != kScheme[i]) return std::nullopt;
  }
  if (value[kScheme.size()] != ' ') return std::nullopt;
  std::string_view token = value.substr(kScheme.size() + 1);
  while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
  while (!token.empty() && (token.back() == ' ' || token.back() == '\r')) token.remove_suffix(1);
  if (token.empty()) return std::nullopt;
  return token;
}

TokenStore::TokenStore(TokenTable table)
    : table_(std::make_shared<const TokenTable>(std::move(table))) {}

TokenStore::Lookup TokenStore::Find(std::string_view token) const {
  Lookup lookup;
  {
    std::lock_guard lock(mu_);
    lookup.table = table_;
    lookup.generation = generation_.load(std::memory_order_relaxed);
  }
  lookup.grant = lookup.table->Find(token);
  return lookup;
}

uint64_t TokenStore::Replace(TokenTable table) {
  auto replacement = std::make_shared<const TokenTable>(std::move(table));
  std::lock_guard lock(mu_);
  table_.swap(replacement);
  return generation_.fetch_add(1, std::memory_order_acq_rel) + 1;
}

int TokenStore::size() const {
  std::lock_guard lock(mu_);
  return table_->size();
}

}  // namespace posecast::server
