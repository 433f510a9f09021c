#include "posecast/bridge/net.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstring>

#include "posecast/core/str_cat.h"

namespace posecast::bridge {
namespace {

std::string Errno() { return std::strerror(errno); }

absl::StatusOr<addrinfo*> Resolve(const HostPort& at, int socktype, bool passive) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = socktype;
  if (passive) hints.ai_flags = AI_PASSIVE;
  addrinfo* result = nullptr;
  const std::string port = StrCat(at.port);
  const int rc =
      getaddrinfo(at.host.empty() ? nullptr : at.host.c_str(), port.c_str(), &hints, &result);
  if (rc != 0) {
    return absl::InvalidArgumentError(
        StrCat(at.ToString(), ": cannot resolve host '", at.host, "': ", gai_strerror(rc)));
  }
  return result;
}

// Writes all of `data` (blocking); false on error.
bool SendAll(int fd, std::string_view data) {
  while (!data.empty()) {
    const ssize_t n = send(fd, data.data(), data.size(), MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data.remove_prefix(static_cast<size_t>(n));
  }
  return true;
}

}  // namespace

std::string HostPort::ToString() const {
  return host.find(':') != std::string::npos ? StrCat("[", host, "]:", port)
                                             : StrCat(host, ":", port);
}

absl::StatusOr<HostPort> ParseHostPort(std::string_view spec, std::string_view flag,
                                       std::string_view default_host) {
  HostPort out;
  std::string_view port = spec;
  if (!spec.empty() && spec.front() == '[') {
    const size_t close = spec.find(']');
    if (close == std::string_view::npos || close + 1 >= spec.size() || spec[close + 1] != ':') {
      return absl::InvalidArgumentError(StrCat(flag, " '", spec, "': expected [IPV6]:PORT"));
    }
    out.host = std::string(spec.substr(1, close - 1));
    port = spec.substr(close + 2);
  } else if (const size_t colon = spec.rfind(':'); colon != std::string_view::npos) {
    if (spec.find(':') != colon) {
      return absl::InvalidArgumentError(
          StrCat(flag, " '", spec, "': an IPv6 address needs brackets: [ADDRESS]:PORT"));
    }
    out.host = std::string(spec.substr(0, colon));
    port = spec.substr(colon + 1);
  }
  if (out.host.empty()) out.host = std::string(default_host);
  int value = -1;
  const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
  if (port.empty() || ec != std::errc() || end != port.data() + port.size() || value < 0 ||
      value > 65535) {
    return absl::InvalidArgumentError(
        StrCat(flag, " '", spec, "': expected HOST:PORT with a port from 0 to 65535"));
  }
  out.port = value;
  return out;
}

absl::StatusOr<std::unique_ptr<UdpSender>> UdpSender::Open(const HostPort& to) {
  if (to.port == 0) {
    return absl::InvalidArgumentError(StrCat(to.ToString(), ": port 0 is not a destination"));
  }
  absl::StatusOr<addrinfo*> resolved = Resolve(to, SOCK_DGRAM, false);
  if (!resolved.ok()) return resolved.status();
  std::string error = "no address";
  for (addrinfo* a = *resolved; a != nullptr; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = Errno();
      continue;
    }
    if (connect(fd, a->ai_addr, a->ai_addrlen) == 0) {
      freeaddrinfo(*resolved);
      return std::unique_ptr<UdpSender>(new UdpSender(to, fd));
    }
    error = Errno();
    close(fd);
  }
  freeaddrinfo(*resolved);
  return absl::UnavailableError(StrCat(to.ToString(), ": cannot open a UDP socket: ", error));
}

UdpSender::~UdpSender() {
  if (fd_ >= 0) close(fd_);
}

bool UdpSender::Send(std::span<const uint8_t> datagram) {
  const ssize_t n = send(fd_, datagram.data(), datagram.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  if (n == static_cast<ssize_t>(datagram.size())) {
    ++counters_.datagrams;
    counters_.bytes += datagram.size();
    return true;
  }
  ++counters_.errors;
  counters_.last_error = n < 0 ? Errno() : "short send";
  return false;
}

size_t UdpSender::SendBatch(std::span<const std::span<const uint8_t>> datagrams) {
  size_t sent = 0;
  while (sent < datagrams.size()) {
    const size_t n = std::min(kMaxBatch, datagrams.size() - sent);
    iovec iov[kMaxBatch];
    mmsghdr msgs[kMaxBatch] = {};
    for (size_t i = 0; i < n; ++i) {
      const std::span<const uint8_t> d = datagrams[sent + i];
      iov[i].iov_base = const_cast<uint8_t*>(d.data());
      iov[i].iov_len = d.size();
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    const int done = sendmmsg(fd_, msgs, static_cast<unsigned>(n), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (done <= 0) {
      // The first datagram of the batch failed: count it and go on with the next.
      ++counters_.errors;
      counters_.last_error = done < 0 ? Errno() : "nothing sent";
      ++sent;
      continue;
    }
    for (int i = 0; i < done; ++i) {
      ++counters_.datagrams;
      counters_.bytes += msgs[i].msg_len;
    }
    sent += static_cast<size_t>(done);
  }
  return sent;
}

absl::StatusOr<std::unique_ptr<BvhStreamServer>> BvhStreamServer::Listen(const HostPort& at,
                                                                         std::string header) {
  absl::StatusOr<addrinfo*> resolved = Resolve(at, SOCK_STREAM, true);
  if (!resolved.ok()) return resolved.status();
  std::string error = "no address";
  for (addrinfo* a = *resolved; a != nullptr; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      error = Errno();
      continue;
    }
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    if (bind(fd, a->ai_addr, a->ai_addrlen) == 0 && listen(fd, 16) == 0) {
      sockaddr_storage bound{};
      socklen_t len = sizeof(bound);
      getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &len);
      const int port = bound.ss_family == AF_INET6
                           ? ntohs(reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port)
                           : ntohs(reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
      freeaddrinfo(*resolved);
      return std::unique_ptr<BvhStreamServer>(new BvhStreamServer(fd, port, std::move(header)));
    }
    error = Errno();
    close(fd);
  }
  freeaddrinfo(*resolved);
  return absl::UnavailableError(StrCat(at.ToString(), ": cannot listen: ", error));
}

BvhStreamServer::BvhStreamServer(int fd, int port, std::string header)
    : listen_fd_(fd), port_(port), header_(std::move(header)) {
  accept_thread_ = std::thread([this] { AcceptLoop(); });
}

BvhStreamServer::~BvhStreamServer() {
  stop_ = true;
  shutdown(listen_fd_, SHUT_RDWR);
  accept_thread_.join();
  close(listen_fd_);
  std::lock_guard lock(mu_);
  for (int fd : clients_) close(fd);
}

void BvhStreamServer::AcceptLoop() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    // The header whole and in order before any line: under the lock, so no broadcast
    // interleaves with it.
    std::lock_guard lock(mu_);
    if (!SendAll(fd, header_)) {
      close(fd);
      continue;
    }
    clients_.push_back(fd);
    ++clients_accepted_;
  }
}

void BvhStreamServer::Broadcast(std::string_view line) {
  std::lock_guard lock(mu_);
  for (size_t i = 0; i < clients_.size();) {
    const ssize_t n = send(clients_[i], line.data(), line.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(line.size())) {
      ++lines_sent_;
      ++i;
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      ++lines_missed_;
      ++i;
      continue;
    }
    // A partial line would corrupt the stream for this client, and an error ends it: drop it.
    ++lines_missed_;
    close(clients_[i]);
    clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
  }
}

int BvhStreamServer::clients() const {
  std::lock_guard lock(mu_);
  return static_cast<int>(clients_.size());
}

}  // namespace posecast::bridge
