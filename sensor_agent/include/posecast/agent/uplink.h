// The agent's uplink: one gRPC Publish stream (posecast.v1) for one actor, with the actor's
// bearer token and TLS when configured. Frames go through a bounded buffer that keeps the
// newest (frame_buffer.h), so nothing blocks the source and a disconnected agent holds at most
// `buffer_frames` frames. A background thread connects, streams, and on any failure reconnects
// with exponential backoff and jitter (the client SDK's Backoff) until shut down; a shutdown
// keeps connecting and sending until the buffer is delivered or the grace period ends. Acks and
// rejects feed the counters (runner.h UplinkCounters). UNAUTHENTICATED and PERMISSION_DENIED
// are permanent: the uplink stops and fatal_error() says why — except that with a token file a
// stream refused with UNAUTHENTICATED while the file now holds another token (a rotation: the
// server reloaded its tokens) reconnects with the new token.
#ifndef POSECAST_AGENT_UPLINK_H_
#define POSECAST_AGENT_UPLINK_H_

#include <chrono>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "posecast/agent/runner.h"
#include "posecast/client/backoff.h"
#include "posecast/client/client.h"

namespace posecast::agent {

struct UplinkOptions {
  std::string server;  // HOST:PORT
  std::string actor;
  std::string token;  // empty: no authorization metadata
  // When set, read again before every stream (the last token read stays while the file cannot
  // be read); `token` is then the one read at start.
  std::string token_file;
  client::TlsOptions tls;
  size_t buffer_frames = 64;
  client::BackoffOptions backoff;  // defaults: 100 ms doubling to 5 s, ±20 % jitter

  // Fails on an empty server or actor, buffer_frames 0, half a client key pair, bad backoff.
  absl::Status Validate() const;
};

class Uplink : public FrameSink {
 public:
  struct State;
  // Validates and starts the connection thread; does not wait for the server.
  static absl::StatusOr<std::unique_ptr<Uplink>> Start(const UplinkOptions& options);
  ~Uplink() override;  // Shutdown(0)

  void Submit(const TrackedFrame& frame) override;
  bool WaitForRoom(std::chrono::milliseconds timeout) override;
  UplinkCounters counters() const override;
  absl::Status fatal_error() const override;
  void Shutdown(std::chrono::milliseconds grace) override;

 private:
  explicit Uplink(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_UPLINK_H_
