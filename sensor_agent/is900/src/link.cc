#include "posecast/is900/link.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>

#include "posecast/core/str_cat.h"
#include "posecast/is900/status_record.h"

namespace posecast::is900 {
namespace {

std::string Errno() { return std::strerror(errno); }

int ToPollMs(absl::Duration d) {
  if (d <= absl::ZeroDuration()) return 0;
  if (d > absl::Hours(1)) return 3600 * 1000;
  return int(absl::ToInt64Milliseconds(absl::Ceil(d, absl::Milliseconds(1))));
}

class FdLink final : public Link {
 public:
  FdLink(int fd, std::string description, absl::Duration write_timeout)
      : fd_(fd), description_(std::move(description)), write_timeout_(write_timeout) {
    const int flags = fcntl(fd_, F_GETFL);
    if (flags >= 0) fcntl(fd_, F_SETFL, flags | O_NONBLOCK);
    is_tty_ = isatty(fd_) == 1;
  }
  ~FdLink() override { close(fd_); }

  absl::Status Write(std::span<const uint8_t> bytes) override {
    const absl::Time deadline = absl::Now() + write_timeout_;
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n > 0) {
        done += size_t(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
        return absl::UnavailableError(StrCat(description_, ": write failed: ", Errno()));
      }
      const absl::Duration left = deadline - absl::Now();
      if (left <= absl::ZeroDuration()) {
        return absl::DeadlineExceededError(StrCat(description_, ": write of ", bytes.size(),
                                                  " bytes timed out after ", done, " bytes"));
      }
      pollfd p{fd_, POLLOUT, 0};
      poll(&p, 1, ToPollMs(left));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<size_t> Read(std::span<uint8_t> buffer, absl::Duration timeout) override {
    // Poll first: a raw tty (VMIN = VTIME = 0) reads 0 bytes when idle, so a 0 only means
    // "closed" when poll reported a hang-up (or on a socket).
    const absl::Time deadline = absl::Now() + timeout;
    while (true) {
      pollfd p{fd_, POLLIN, 0};
      const int r = poll(&p, 1, ToPollMs(deadline - absl::Now()));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) return absl::UnavailableError(StrCat(description_, ": poll failed: ", Errno()));
      if (r == 0) return size_t{0};
      if (p.revents & POLLNVAL) {
        return absl::UnavailableError(StrCat(description_, ": the descriptor is not open"));
      }
      // On POLLERR (a pty whose other end closed, a USB-serial adapter pulled) the read says why.
      const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
      if (n > 0) return size_t(n);
      if (n == 0 && ((p.revents & POLLHUP) || !is_tty_)) {
        return absl::UnavailableError(StrCat(description_, ": closed by the peer"));
      }
      if (n < 0 && errno == EIO) {
        return absl::UnavailableError(StrCat(description_, ": closed by the peer (EIO)"));
      }
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        return absl::UnavailableError(StrCat(description_, ": read failed: ", Errno()));
      }
      if (p.revents & POLLERR) {
        return absl::UnavailableError(StrCat(description_, ": link error (POLLERR)"));
      }
      if (absl::Now() >= deadline) return size_t{0};
    }
  }

  std::string Describe() const override { return description_; }

 private:
  int fd_;
  bool is_tty_ = false;
  std::string description_;
  absl::Duration write_timeout_;
};

struct MemoryChannel {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<uint8_t> bytes;
  bool writer_closed = false;
  bool reader_closed = false;
};

class MemoryLink final : public Link {
 public:
  MemoryLink(std::shared_ptr<MemoryChannel> in, std::shared_ptr<MemoryChannel> out,
             std::string name)
      : in_(std::move(in)), out_(std::move(out)), name_(std::move(name)) {}
  ~MemoryLink() override {
    {
      std::lock_guard<std::mutex> lock(out_->mu);
      out_->writer_closed = true;
    }
    out_->cv.notify_all();
    std::lock_guard<std::mutex> lock(in_->mu);
    in_->reader_closed = true;
  }

  absl::Status Write(std::span<const uint8_t> bytes) override {
    {
      std::lock_guard<std::mutex> lock(out_->mu);
      if (out_->reader_closed) return absl::UnavailableError(StrCat(name_, ": peer closed"));
      out_->bytes.insert(out_->bytes.end(), bytes.begin(), bytes.end());
    }
    out_->cv.notify_all();
    return absl::OkStatus();
  }

  absl::StatusOr<size_t> Read(std::span<uint8_t> buffer, absl::Duration timeout) override {
    std::unique_lock<std::mutex> lock(in_->mu);
    const auto ready = [&] { return !in_->bytes.empty() || in_->writer_closed; };
    if (!in_->cv.wait_for(lock, absl::ToChronoNanoseconds(timeout), ready)) return size_t{0};
    if (in_->bytes.empty()) return absl::UnavailableError(StrCat(name_, ": peer closed"));
    const size_t n = std::min(buffer.size(), in_->bytes.size());
    std::copy_n(in_->bytes.begin(), n, buffer.begin());
    in_->bytes.erase(in_->bytes.begin(), in_->bytes.begin() + long(n));
    return n;
  }

  std::string Describe() const override { return name_; }

 private:
  std::shared_ptr<MemoryChannel> in_;
  std::shared_ptr<MemoryChannel> out_;
  std::string name_;
};

std::optional<speed_t> BaudConstant(int baud) {
  switch (baud) {
    case 115200:
      return B115200;
    case 57600:
      return B57600;
    case 38400:
      return B38400;
    case 19200:
      return B19200;
    case 9600:
      return B9600;
    case 4800:
      return B4800;
    case 2400:
      return B2400;
    case 1200:
      return B1200;
    default:
      return std::nullopt;
  }
}

}  // namespace

absl::Status ConfigureRawTty(int fd, int baud, std::string_view what) {
  termios tio{};
  if (tcgetattr(fd, &tio) != 0) {
    return absl::FailedPreconditionError(StrCat(what, ": not a terminal: ", Errno()));
  }
  cfmakeraw(&tio);
  tio.c_cflag &= ~(CSIZE | PARENB | CSTOPB | CRTSCTS);
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_iflag &= ~(IXON | IXOFF | IXANY);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  if (baud != 0) {
    const std::optional<speed_t> speed = BaudConstant(baud);
    if (!speed) {
      return absl::InvalidArgumentError(StrCat(what, ": unsupported baud rate ", baud));
    }
    cfsetispeed(&tio, *speed);
    cfsetospeed(&tio, *speed);
  }
  if (tcsetattr(fd, TCSANOW, &tio) != 0) {
    return absl::FailedPreconditionError(StrCat(what, ": tcsetattr failed: ", Errno()));
  }
  return absl::OkStatus();
}

std::unique_ptr<Link> MakeFdLink(int fd, std::string description, absl::Duration write_timeout) {
  return std::make_unique<FdLink>(fd, std::move(description), write_timeout);
}

absl::StatusOr<std::unique_ptr<Link>> OpenSerialLink(const std::string& path, int baud) {
  const std::string what = StrCat("serial ", path, " @", baud);
  if (!BaudConstant(baud)) {
    return absl::InvalidArgumentError(StrCat(what, ": unsupported baud rate ", baud));
  }
  const int fd = open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return absl::UnavailableError(StrCat(what, ": open failed: ", Errno()));
  if (absl::Status s = ConfigureRawTty(fd, baud, what); !s.ok()) {
    close(fd);
    return s;
  }
  tcflush(fd, TCIOFLUSH);
  return MakeFdLink(fd, what);
}

absl::StatusOr<int> ProbeSerialBaud(const std::string& path, std::span<const int> bauds,
                                    absl::Duration timeout_per_rate) {
  std::string tried;
  for (int baud : bauds) {
    absl::StatusOr<std::unique_ptr<Link>> link = OpenSerialLink(path, baud);
    if (!link.ok()) return link.status();
    StrAppend(&tried, tried.empty() ? "" : ", ", baud);
    if (!(*link)->Write(std::string_view("c\r\nS\r\n")).ok()) continue;
    std::string received;
    std::array<uint8_t, 512> buf;
    const absl::Time deadline = absl::Now() + timeout_per_rate;
    while (absl::Now() < deadline) {
      absl::StatusOr<size_t> n = (*link)->Read(buf, deadline - absl::Now());
      if (!n.ok()) break;
      received.append(reinterpret_cast<const char*>(buf.data()), *n);
      size_t end = 0;
      if (FindStatusRecord(received, &end)) return baud;
      if (received.size() > 1 << 16) received.erase(0, received.size() - 4096);
    }
  }
  return absl::NotFoundError(
      StrCat("serial ", path, ": no IS-900 status record at any baud rate (", tried, ")"));
}

absl::StatusOr<std::unique_ptr<Link>> ConnectTcpLink(const std::string& host, int port,
                                                     absl::Duration timeout) {
  const std::string what = StrCat("tcp ", host, ":", port);
  if (port <= 0 || port > 65535) {
    return absl::InvalidArgumentError(StrCat(what, ": port out of range"));
  }
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const std::string port_text = StrCat(port);
  if (const int rc = getaddrinfo(host.c_str(), port_text.c_str(), &hints, &res); rc != 0) {
    return absl::UnavailableError(StrCat(what, ": cannot resolve: ", gai_strerror(rc)));
  }
  std::string last_error = "no address";
  for (addrinfo* ai = res; ai != nullptr; ai = ai->ai_next) {
    const int fd =
        socket(ai->ai_family, ai->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, ai->ai_protocol);
    if (fd < 0) {
      last_error = Errno();
      continue;
    }
    int rc = connect(fd, ai->ai_addr, ai->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = poll(&p, 1, ToPollMs(timeout));
      if (rc == 1) {
        int err = 0;
        socklen_t len = sizeof(err);
        getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        errno = err;
        rc = err == 0 ? 0 : -1;
      } else {
        errno = ETIMEDOUT;
        rc = -1;
      }
    }
    if (rc == 0) {
      freeaddrinfo(res);
      const int one = 1;
      setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
      return MakeFdLink(fd, what);
    }
    last_error = Errno();
    close(fd);
  }
  freeaddrinfo(res);
  return absl::UnavailableError(StrCat(what, ": connect failed: ", last_error));
}

std::pair<std::unique_ptr<Link>, std::unique_ptr<Link>> CreateMemoryLinkPair() {
  auto a_to_b = std::make_shared<MemoryChannel>();
  auto b_to_a = std::make_shared<MemoryChannel>();
  return {std::make_unique<MemoryLink>(b_to_a, a_to_b, "memory link (a)"),
          std::make_unique<MemoryLink>(a_to_b, b_to_a, "memory link (b)")};
}

}  // namespace posecast::is900
