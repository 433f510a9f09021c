#include "posecast/agent/vmc_source.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <charconv>
#include <cstring>

#include "posecast/core/str_cat.h"

namespace posecast::agent {
namespace {

int64_t NowUnixNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

absl::StatusOr<std::unique_ptr<VmcSource>> VmcSource::Open(VmcTrackerMap map,
                                                           const VmcSourceOptions& options) {
  const std::string& spec = options.listen;
  const size_t colon = spec.rfind(':');
  std::string host = colon == std::string::npos ? "" : spec.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  const std::string port_text = colon == std::string::npos ? spec : spec.substr(colon + 1);
  int port = -1;
  const auto [end, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (port_text.empty() || ec != std::errc() || end != port_text.data() + port_text.size() ||
      port < 0 || port > 65535) {
    return absl::InvalidArgumentError(
        StrCat("--listen '", spec, "': expected HOST:PORT with a port from 0 to 65535"));
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const int rc =
      getaddrinfo(host.empty() ? nullptr : host.c_str(), port_text.c_str(), &hints, &found);
  if (rc != 0) {
    return absl::InvalidArgumentError(
        StrCat("--listen '", spec, "': cannot resolve '", host, "': ", gai_strerror(rc)));
  }
  std::string error = "no address";
  for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = std::strerror(errno);
      continue;
    }
    // Room for bursts: a sender's bundles arrive while the uplink publishes.
    const int buffer = 1 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &buffer, sizeof(buffer));
    if (bind(fd, a->ai_addr, a->ai_addrlen) == 0) {
      sockaddr_storage bound{};
      socklen_t len = sizeof(bound);
      getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
      const int bound_port = bound.ss_family == AF_INET6
                                 ? ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port)
                                 : ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
      freeaddrinfo(found);
      return std::unique_ptr<VmcSource>(
          new VmcSource(fd, bound_port, spec, std::move(map), options.stale_after));
    }
    error = std::strerror(errno);
    close(fd);
  }
  freeaddrinfo(found);
  return absl::UnavailableError(StrCat("--listen '", spec, "': cannot bind UDP: ", error));
}

VmcSource::~VmcSource() { close(fd_); }

absl::StatusOr<ReadResult> VmcSource::Next(std::chrono::milliseconds timeout, TrackedFrame* frame) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    pollfd p{fd_, POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(std::max<int64_t>(0, left.count())));
    if (ready < 0 && errno != EINTR) {
      return absl::UnavailableError(StrCat("VMC socket ", address_, ": ", std::strerror(errno)));
    }
    if (ready <= 0) {
      if (std::chrono::steady_clock::now() >= deadline) return ReadResult::kTimeout;
      continue;
    }
    const ssize_t n = recv(fd_, buffer_.data(), buffer_.size(), MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      return absl::UnavailableError(StrCat("VMC socket ", address_, ": ", std::strerror(errno)));
    }
    absl::Status error;
    if (assembler_.Feed(std::span<const uint8_t>(buffer_.data(), static_cast<size_t>(n)),
                        NowUnixNs(), frame, &error)) {
      if (!error.ok()) last_error_ = std::string(error.message());
      return ReadResult::kFrame;
    }
    if (!error.ok()) last_error_ = std::string(error.message());
  }
}

std::string VmcSource::Describe() const {
  return StrCat("VMC trackers on udp ", address_, " (port ", port_, ")");
}

SourceCounters VmcSource::counters() const {
  const VmcAssemblerCounts& c = assembler_.counts();
  return {{"datagrams", c.datagrams},
          {"bad_datagrams", c.bad_datagrams},
          {"tracker_messages", c.decode.tracker_messages},
          {"ignored_messages", c.decode.ignored_messages},
          {"unknown_serials", c.unknown_serials},
          {"vmc_frames", c.frames}};
}

}  // namespace posecast::agent
