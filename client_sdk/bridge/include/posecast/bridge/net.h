// The bridge's sockets: UDP datagrams to a destination (VMC, VRChat), and the TCP server of
// the BVH stream. POSIX sockets, IPv4 and IPv6.
//
// Threading: a UdpSender is used by one thread at a time. A BvhStreamServer accepts on its own
// thread; Broadcast() may be called from any one thread while it runs.
#ifndef POSECAST_BRIDGE_NET_H_
#define POSECAST_BRIDGE_NET_H_

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace posecast::bridge {

// "HOST:PORT", "[v6]:PORT", or ":PORT"/"PORT" (host `default_host`). Errors name `flag`.
struct HostPort {
  std::string host;
  int port = 0;
  std::string ToString() const;
};
absl::StatusOr<HostPort> ParseHostPort(std::string_view spec, std::string_view flag,
                                       std::string_view default_host);

struct SendCounters {
  uint64_t datagrams = 0;
  uint64_t bytes = 0;
  uint64_t errors = 0;
  std::string last_error;
};

class UdpSender {
 public:
  // Resolves `to` and opens a connected UDP socket; fails naming the destination.
  static absl::StatusOr<std::unique_ptr<UdpSender>> Open(const HostPort& to);
  ~UdpSender();
  // One datagram. A failure (e.g. ECONNREFUSED when nothing listens on loopback) is counted,
  // not fatal: the receiver may start later.
  bool Send(std::span<const uint8_t> datagram);
  // Several datagrams with one system call (sendmmsg); returns how many were sent. Failures are
  // counted as for Send. At most kMaxBatch per call (more are sent in several calls).
  static constexpr size_t kMaxBatch = 32;
  size_t SendBatch(std::span<const std::span<const uint8_t>> datagrams);
  const SendCounters& counters() const { return counters_; }
  const HostPort& destination() const { return to_; }

 private:
  UdpSender(HostPort to, int fd) : to_(std::move(to)), fd_(fd) {}
  HostPort to_;
  int fd_ = -1;
  SendCounters counters_;
};

// A TCP server: each client that connects gets `header()` first, then every line broadcast
// after it. A client that cannot take a line at once (its socket buffer is full) misses that
// line (counted); one whose connection failed is dropped.
class BvhStreamServer {
 public:
  static absl::StatusOr<std::unique_ptr<BvhStreamServer>> Listen(const HostPort& at,
                                                                 std::string header);
  ~BvhStreamServer();
  int port() const { return port_; }  // the bound port (for ":0")
  void Broadcast(std::string_view line);
  int clients() const;
  uint64_t lines_sent() const { return lines_sent_; }
  uint64_t lines_missed() const { return lines_missed_; }
  uint64_t clients_accepted() const { return clients_accepted_; }

 private:
  BvhStreamServer(int fd, int port, std::string header);
  void AcceptLoop();

  const int listen_fd_;
  const int port_;
  const std::string header_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  std::vector<int> clients_;  // under mu_
  std::atomic<uint64_t> lines_sent_{0};
  std::atomic<uint64_t> lines_missed_{0};
  std::atomic<uint64_t> clients_accepted_{0};
  std::thread accept_thread_;
};

}  // namespace posecast::bridge

#endif  // POSECAST_BRIDGE_NET_H_
