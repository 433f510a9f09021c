// posecast-web's command line, parsed with CLI11, and the options' checks.
#include <CLI/CLI.hpp>

#include "access.h"
#include "posecast/client/web/gateway.h"
#include "posecast/core/str_cat.h"

namespace posecast::client::web {
namespace {

void AddFlags(CLI::App& app, GatewayOptions& o) {
  app.description(
      "posecast-web: the actors of a posecast-server in the browser — live 3D avatars, their "
      "health and a guided calibration (docs/web.md). Open http://LISTEN/ once it runs.");
  app.add_option("--listen", o.listen, "HOST:PORT to serve (port 0 picks a free one)")
      ->capture_default_str();
  app.add_option("--server", o.server, "the posecast-server, HOST:PORT")->capture_default_str();
  app.add_option("--token-file", o.server_token_file,
                 "the gateway's own token for the server (viewer or admin), first line of F");
  app.add_option("--server-tls-ca", o.server_tls_ca, "talk TLS to the server, trusting this CA");
  app.add_option("--server-tls-name", o.server_tls_name,
                 "name to check in the server's certificate instead of its host");
  app.add_option("--tokens", o.tokens_file,
                 "the server's tokens file: browsers log in with a viewer or admin token "
                 "(calibration: admin or the actor's publish token)");
  app.add_flag("--insecure", o.insecure, "allow a non-loopback --listen without --tokens");
  app.add_option("--tls-cert", o.tls_cert, "serve HTTPS with this certificate (PEM)");
  app.add_option("--tls-key", o.tls_key, "and this key (PEM)");
  app.add_option("--port-file", o.port_file, "write http_port=N here once listening");
  app.add_option("--queue-frames", o.queue_frames,
                 "frames queued per browser; a slower browser drops the oldest")
      ->capture_default_str();
  app.add_option("--max-streams", o.max_streams, "browser streams at once (more get 503)")
      ->capture_default_str();
  app.add_option("--three-dir", o.three_dir, "three.js (Debian libjs-three)")
      ->capture_default_str();
  app.add_option("--assets-dir", o.assets_dir,
                 "serve the pages from this folder instead of the built-in copies (development)");
}

}  // namespace

std::string GatewayUsage() {
  CLI::App app("posecast-web", "posecast-web");
  GatewayOptions o;
  AddFlags(app, o);
  return app.help();
}

absl::StatusOr<GatewayOptions> ParseGatewayFlags(const std::vector<std::string>& args) {
  CLI::App app("posecast-web", "posecast-web");
  GatewayOptions o;
  AddFlags(app, o);
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 parses from the back
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    return absl::CancelledError(app.help());
  } catch (const CLI::ParseError& e) {
    return absl::InvalidArgumentError(StrCat(e.what(), " (see --help)"));
  }
  if (absl::Status valid = ValidateGatewayOptions(o); !valid.ok()) return valid;
  return o;
}

absl::Status ValidateGatewayOptions(const GatewayOptions& o) {
  std::string host;
  int port = 0;
  if (!SplitHostPort(o.listen, &host, &port)) {
    return absl::InvalidArgumentError(StrCat("--listen: expected HOST:PORT, got '", o.listen, "'"));
  }
  if (!SplitHostPort(o.server, &host, &port) || port == 0) {
    return absl::InvalidArgumentError(StrCat("--server: expected HOST:PORT, got '", o.server, "'"));
  }
  if (o.tls_cert.empty() != o.tls_key.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key must be given together");
  }
  if (!o.server_tls_name.empty() && o.server_tls_ca.empty()) {
    return absl::InvalidArgumentError("--server-tls-name needs --server-tls-ca");
  }
  if (o.queue_frames < 1 || o.queue_frames > 1024) {
    return absl::InvalidArgumentError(
        StrCat("--queue-frames: expected 1 to 1024, got ", o.queue_frames));
  }
  if (o.max_streams < 1 || o.max_streams > 4096) {
    return absl::InvalidArgumentError(
        StrCat("--max-streams: expected 1 to 4096, got ", o.max_streams));
  }
  if (!IsLoopbackListen(o.listen) && o.tokens_file.empty() && !o.insecure) {
    return absl::FailedPreconditionError(
        StrCat("refusing to listen on non-loopback address ", o.listen,
               " without --tokens; pass --insecure to allow unauthenticated access"));
  }
  return absl::OkStatus();
}

}  // namespace posecast::client::web
