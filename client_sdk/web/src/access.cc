#include "access.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <system_error>

#include "posecast/core/file_io.h"
#include "posecast/core/str_cat.h"

namespace posecast::client::web {
namespace {

constexpr size_t kMinTokenLength = 16;
constexpr size_t kMaxTokenLength = 512;

std::vector<std::string_view> Words(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const size_t start = i;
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

}  // namespace

bool Grant::Publishes(std::string_view actor) const {
  if (role != Role::kPublisher) return false;
  return std::any_of(actors.begin(), actors.end(),
                     [&](const std::string& a) { return a == "*" || a == actor; });
}

absl::StatusOr<std::vector<TokenEntry>> ParseTokens(std::string_view text,
                                                    std::string_view source) {
  std::vector<TokenEntry> entries;
  if (text.starts_with("\xef\xbb\xbf")) text.remove_prefix(3);
  int number = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++number;
    if (size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    std::vector<std::string_view> words = Words(line);
    if (words.empty()) continue;
    auto error = [&](std::string_view what) {
      return absl::InvalidArgumentError(StrCat(source, ":", number, ": ", what));
    };
    TokenEntry entry;
    if (words[0] == "admin" || words[0] == "viewer") {
      entry.grant.role = words[0] == "admin" ? Role::kAdmin : Role::kViewer;
      if (words.size() != 2) return error(StrCat("expected '", words[0], " <token>'"));
    } else if (words[0] == "publish") {
      entry.grant.role = Role::kPublisher;
      if (words.size() < 3) return error("expected 'publish <token> <actor> [actor...]'");
      for (size_t i = 2; i < words.size(); ++i) entry.grant.actors.emplace_back(words[i]);
    } else {
      return error(StrCat("expected 'admin', 'viewer' or 'publish', got '", words[0], "'"));
    }
    const std::string_view token = words[1];
    if (token.size() < kMinTokenLength || token.size() > kMaxTokenLength) {
      return error(StrCat("expected a token of ", kMinTokenLength, "-", kMaxTokenLength,
                          " characters, got ", token.size()));
    }
    for (const TokenEntry& e : entries) {
      if (e.token == token) return error("this token is already declared on an earlier line");
    }
    entry.token = std::string(token);
    entries.push_back(std::move(entry));
  }
  return entries;
}

absl::StatusOr<std::unique_ptr<AccessList>> AccessList::Open(const std::string& tokens_file) {
  auto list = std::make_unique<AccessList>();
  if (tokens_file.empty()) return list;
  absl::StatusOr<std::string> text = ReadFileBytes(tokens_file);
  if (!text.ok()) return text.status();
  absl::StatusOr<std::vector<TokenEntry>> entries = ParseTokens(*text, tokens_file);
  if (!entries.ok()) return entries.status();
  if (entries->empty()) {
    return absl::InvalidArgumentError(StrCat(tokens_file, ": holds no token"));
  }
  list->path_ = tokens_file;
  list->entries_ = *std::move(entries);
  std::error_code ec;
  list->mtime_ = std::filesystem::last_write_time(tokens_file, ec);
  list->checked_ = std::chrono::steady_clock::now();
  return list;
}

void AccessList::ReloadIfChanged() {
  const auto now = std::chrono::steady_clock::now();
  if (now - checked_ < std::chrono::seconds(1)) return;
  checked_ = now;
  std::error_code ec;
  const auto mtime = std::filesystem::last_write_time(path_, ec);
  if (ec || mtime == mtime_) return;
  absl::StatusOr<std::string> text = ReadFileBytes(path_);
  if (!text.ok()) return;  // keep the tokens in force, as the server does
  absl::StatusOr<std::vector<TokenEntry>> entries = ParseTokens(*text, path_);
  if (!entries.ok() || entries->empty()) return;
  entries_ = *std::move(entries);
  mtime_ = mtime;
}

std::optional<Grant> AccessList::Find(std::string_view token) {
  if (path_.empty()) return Grant{Role::kAdmin, {}};
  std::lock_guard lock(mu_);
  ReloadIfChanged();
  std::optional<Grant> found;
  for (const TokenEntry& e : entries_) {
    if (ConstantTimeEquals(e.token, token) && !found) found = e.grant;
  }
  return found;
}

bool SplitHostPort(const std::string& host_port, std::string* host, int* port) {
  size_t colon = host_port.rfind(':');
  if (colon == std::string::npos || colon + 1 >= host_port.size()) return false;
  std::string h = host_port.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  if (h.empty()) return false;
  const std::string p = host_port.substr(colon + 1);
  int value = 0;
  auto [end, ec] = std::from_chars(p.data(), p.data() + p.size(), value);
  if (ec != std::errc() || end != p.data() + p.size() || value < 0 || value > 65535) return false;
  *host = h;
  *port = value;
  return true;
}

bool IsLoopbackListen(const std::string& host_port) {
  std::string host;
  int port = 0;
  if (!SplitHostPort(host_port, &host, &port)) return false;
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

}  // namespace posecast::client::web
