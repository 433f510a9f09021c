// posecast-web: a gateway that shows a posecast-server's actors in a browser (docs/web.md). It is
// an SDK client like any renderer: one Subscribe per watched actor (with the server's global
// transforms and sensor readings), fanned out to every browser watching that actor over
// Server-Sent Events, each browser with a bounded queue of its own (a slow tab drops frames and
// is told how many; it never slows the others). It serves the pages (three.js from Debian's
// libjs-three), the actor list, the actors' skeletons and the calibration RPCs, behind the
// server's tokens file when one is given.
//
// Threading: RunGateway blocks until Stop() (any thread, or SIGINT/SIGTERM in the tool) and
// serves every HTTP connection on a thread of its own (an event stream holds its thread).
#ifndef POSECAST_CLIENT_WEB_GATEWAY_H_
#define POSECAST_CLIENT_WEB_GATEWAY_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/client/client.h"

namespace posecast::client::web {

struct GatewayOptions {
  std::string listen = "127.0.0.1:8080";  // HOST:PORT; port 0 picks a free one
  std::string server = "127.0.0.1:50051";
  // The gateway's own token for the server (first line of the file); empty: none.
  std::string server_token_file;
  std::string server_tls_ca;    // PEM file: talk TLS to the server
  std::string server_tls_name;  // name checked in its certificate instead of the host
  // The server's tokens file: browsers must present a viewer or admin token (login form →
  // cookie, `Authorization: Bearer`, or `?token=`). Empty: no access control (loopback only).
  std::string tokens_file;
  bool insecure = false;  // allow a non-loopback listen without --tokens
  std::string tls_cert;   // PEM files: serve HTTPS
  std::string tls_key;
  std::string port_file;   // written once listening: "http_port=N"
  std::string assets_dir;  // serve the pages from here instead of the built-in copies
  std::string three_dir = "/usr/share/javascript/three";  // Debian libjs-three
  int queue_frames = 8;           // per browser; the oldest queued frame is dropped when full
  int max_streams = 256;          // event streams at once; more are refused with 503
  double actors_refresh_s = 1.0;  // how often the actor list is fetched from the server
};

// Parses posecast-web's command line (CLI11; `--help` text in GatewayUsage()). Fails with the
// flag and what is wrong; the message of --help is the usage itself (code kCancelled).
absl::StatusOr<GatewayOptions> ParseGatewayFlags(const std::vector<std::string>& args);
std::string GatewayUsage();

// Checks the options: listen/server addresses, TLS pairs, queue sizes, and the server's rule
// that a non-loopback --listen needs --tokens (or --insecure).
absl::Status ValidateGatewayOptions(const GatewayOptions& options);

class Gateway {
 public:
  struct Impl;
  // Reads the tokens and certificate files and connects to the server (it need not be up yet:
  // the SDK reconnects). Fails naming the file or the option that is wrong.
  static absl::StatusOr<std::unique_ptr<Gateway>> Create(const GatewayOptions& options);
  ~Gateway();

  // Binds, writes the port file, serves until Stop(). Fails when it cannot listen.
  absl::Status Run();
  void Stop();
  // The bound port (after Run started listening; 0 before).
  int port() const;

 private:
  explicit Gateway(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::client::web

#endif  // POSECAST_CLIENT_WEB_GATEWAY_H_
