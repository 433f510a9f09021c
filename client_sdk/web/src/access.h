// Who may use the gateway: the server's tokens file (docs/service.md, "Tokens file"), read by the
// gateway itself, since a browser's token is checked before anything reaches the server. Roles
// as the server's: `viewer` and `admin` tokens may watch every actor, a `publish` token its own;
// calibration needs `admin` or a `publish` token for that actor (the server checks it again:
// calibration RPCs carry the browser's own token). The file is read again when it changed (checked
// at most once a second), as the server reloads its own on SIGHUP.
//
// Threading: every method may be called from any thread.
#ifndef POSECAST_CLIENT_WEB_SRC_ACCESS_H_
#define POSECAST_CLIENT_WEB_SRC_ACCESS_H_

#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace posecast::client::web {

enum class Role { kAdmin, kViewer, kPublisher };

struct Grant {
  Role role = Role::kViewer;
  std::vector<std::string> actors;  // publishers: the actors ("*": any)
  // Viewers and admins: every actor; a publish token: its own actors (as the server lets it
  // read their GetActor / GetSkeleton).
  bool MayView(std::string_view actor) const {
    return role != Role::kPublisher || Publishes(actor);
  }
  bool MayViewAll() const { return role != Role::kPublisher; }
  bool MayCalibrate(std::string_view actor) const {
    return role == Role::kAdmin || Publishes(actor);
  }
  bool Publishes(std::string_view actor) const;
};

struct TokenEntry {
  std::string token;
  Grant grant;
};

// Parses a tokens file's text; errors read "<source>:<line>: <what was expected>".
absl::StatusOr<std::vector<TokenEntry>> ParseTokens(std::string_view text, std::string_view source);

class AccessList {
 public:
  // No file: everyone is an admin (a loopback gateway without --tokens).
  static absl::StatusOr<std::unique_ptr<AccessList>> Open(const std::string& tokens_file);
  bool enforced() const { return !path_.empty(); }
  // The grant of a presented token (compared in constant time), nullopt when unknown.
  std::optional<Grant> Find(std::string_view token);

 private:
  void ReloadIfChanged();
  std::string path_;
  std::mutex mu_;
  std::vector<TokenEntry> entries_;
  std::filesystem::file_time_type mtime_{};
  std::chrono::steady_clock::time_point checked_{};
};

// "localhost", "::1", "[::1]" and 127.x.x.x hosts of a HOST:PORT (the server's rule).
bool IsLoopbackListen(const std::string& host_port);
// Splits HOST:PORT ("[::1]:8080" too); false when it has no port.
bool SplitHostPort(const std::string& host_port, std::string* host, int* port);

}  // namespace posecast::client::web

#endif  // POSECAST_CLIENT_WEB_SRC_ACCESS_H_
