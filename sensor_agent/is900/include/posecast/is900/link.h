// A byte-stream link to an IS-900 (or to its emulator): write bytes, read with a timeout.
//
// Implementations: a file descriptor (serial port in termios raw 8N1, a TCP socket, a pty
// master), and an in-memory pair for tests. Links are used by one thread for reading and may be
// written from the same or one other thread.
#ifndef POSECAST_IS900_LINK_H_
#define POSECAST_IS900_LINK_H_

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace posecast::is900 {

class Link {
 public:
  virtual ~Link() = default;
  // Writes every byte. Fails (naming the link) on error, or DeadlineExceeded when the peer does
  // not accept the bytes within the link's write timeout (bytes may be partly written then).
  virtual absl::Status Write(std::span<const uint8_t> bytes) = 0;
  absl::Status Write(std::string_view text) {
    return Write(
        std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
  }
  // Reads what is available (at most buffer.size() bytes), waiting up to `timeout` for the first
  // byte. Returns 0 on timeout; fails (Unavailable) when the peer closed or the link failed.
  virtual absl::StatusOr<size_t> Read(std::span<uint8_t> buffer, absl::Duration timeout) = 0;
  // For messages: "serial /dev/ttyUSB0 @115200", "tcp 10.0.0.5:4000", "memory".
  virtual std::string Describe() const = 0;
};

// Baud rates drivers probe, fastest first.
inline constexpr std::array<int, 5> kProbeBaudRates = {115200, 57600, 38400, 19200, 9600};

// Puts a tty in raw mode (cfmakeraw), 8N1, no flow control, CLOCAL|CREAD, at `baud` (one of
// 115200, 57600, 38400, 19200, 9600, 4800, 2400, 1200; 0 leaves the speed).
absl::Status ConfigureRawTty(int fd, int baud, std::string_view what);

// Takes ownership of `fd` (made non-blocking). `write_timeout` bounds Write().
std::unique_ptr<Link> MakeFdLink(int fd, std::string description,
                                 absl::Duration write_timeout = absl::Seconds(2));

// Opens a serial device (or pty slave) raw 8N1 at `baud` and flushes stale input.
absl::StatusOr<std::unique_ptr<Link>> OpenSerialLink(const std::string& path, int baud);

// Tries each baud rate: opens, sends "c" and "S" and waits `timeout_per_rate` for a status
// record. Returns the first rate that answers; fails listing the rates tried.
absl::StatusOr<int> ProbeSerialBaud(const std::string& path,
                                    std::span<const int> bauds = kProbeBaudRates,
                                    absl::Duration timeout_per_rate = absl::Milliseconds(500));

// TCP client carrying the same byte stream (e.g. a serial-to-Ethernet bridge on port 4000).
absl::StatusOr<std::unique_ptr<Link>> ConnectTcpLink(const std::string& host, int port,
                                                     absl::Duration timeout = absl::Seconds(3));

// Two connected in-memory links (what one writes the other reads). Destroying one end makes the
// other's Read fail with Unavailable once drained, and its Write fail.
std::pair<std::unique_ptr<Link>, std::unique_ptr<Link>> CreateMemoryLinkPair();

}  // namespace posecast::is900

#endif  // POSECAST_IS900_LINK_H_
