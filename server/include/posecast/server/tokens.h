// Bearer-token authorisation (docs/service.md, "Tokens file"). A token file has one entry per
// line; '#' starts a comment; blank lines are ignored:
//
//   admin   <token>                   everything
//   viewer  <token>                   Subscribe, ListActors, GetActor, GetSkeleton, WatchStats
//   publish <token> <actor> [actor…]  Publish (and GetActor/GetSkeleton/calibration) for those
//                                     actors; "*" means any actor
//
// Tokens are 16–512 printable non-space ASCII characters (checked) and must be unique across
// entries. A leading UTF-8 byte-order mark is skipped.
#ifndef POSECAST_SERVER_TOKENS_H_
#define POSECAST_SERVER_TOKENS_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace posecast::server {

enum class Role { kAdmin, kViewer, kPublisher };

struct TokenGrant {
  Role role = Role::kViewer;
  std::vector<std::string> actors;  // publishers only; "*" = any
  int line = 0;                     // where it was declared, for logs

  bool MayPublish(std::string_view actor) const;
  bool MayView(std::string_view actor) const;        // viewer/admin: any actor; publisher: its own
  bool MayAdminister(std::string_view actor) const;  // admin, or the actor's publisher
  bool IsViewerOrAdmin() const { return role != Role::kPublisher; }
};

class TokenTable {
 public:
  // Errors read "<source>:<line>: <what was expected>".
  static absl::StatusOr<TokenTable> Parse(std::string_view text, std::string_view source);
  static absl::StatusOr<TokenTable> Load(const std::string& path);

  // The grant for a presented token, compared in constant time per entry; nullopt if unknown.
  const TokenGrant* Find(std::string_view token) const;
  int size() const { return static_cast<int>(entries_.size()); }

 private:
  std::vector<std::pair<std::string, TokenGrant>> entries_;
};

// The tokens in force, replaceable while the server runs (posecast-server reloads its --tokens
// file on SIGHUP). A lookup holds the table it came from, so its grant stays valid for as long
// as a call or stream keeps the lookup; streams compare generation() with their lookup's and
// look their token up again when it moved on.
class TokenStore {
 public:
  explicit TokenStore(TokenTable table);

  struct Lookup {
    std::shared_ptr<const TokenTable> table;
    const TokenGrant* grant = nullptr;  // null: an unknown token
    uint64_t generation = 0;
  };
  Lookup Find(std::string_view token) const;
  uint64_t generation() const { return generation_.load(std::memory_order_acquire); }
  // Makes `table` the one in force; returns its generation.
  uint64_t Replace(TokenTable table);
  int size() const;

 private:
  mutable std::mutex mu_;
  std::shared_ptr<const TokenTable> table_;
  std::atomic<uint64_t> generation_{1};
};

// Extracts the token from an "authorization" metadata value "Bearer <token>" (scheme
// case-insensitive). nullopt when the value has another form.
std::optional<std::string_view> ParseBearer(std::string_view header_value);

}  // namespace posecast::server

#endif  // POSECAST_SERVER_TOKENS_H_
