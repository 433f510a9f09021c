// The VMC tracker source (`posecast-agent vmc`): listens for VMC tracker messages on a UDP port
// and makes six-site frames of them (vmc_input.h: decoding, the serial map, frame assembly and
// per-site validity). Frames are stamped with the datagram's arrival time. gRPC-free.
#ifndef POSECAST_AGENT_VMC_SOURCE_H_
#define POSECAST_AGENT_VMC_SOURCE_H_

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/agent/source.h"
#include "posecast/agent/vmc_input.h"

namespace posecast::agent {

struct VmcSourceOptions {
  std::string listen = "127.0.0.1:39539";  // HOST:PORT (port 0: any free port)
  std::chrono::milliseconds stale_after{250};
};

class VmcSource : public FrameSource {
 public:
  // Binds the UDP socket; fails naming the address.
  static absl::StatusOr<std::unique_ptr<VmcSource>> Open(VmcTrackerMap map,
                                                         const VmcSourceOptions& options);
  ~VmcSource() override;
  absl::StatusOr<ReadResult> Next(std::chrono::milliseconds timeout, TrackedFrame* frame) override;
  std::string Describe() const override;
  SourceCounters counters() const override;
  int port() const { return port_; }  // the bound port

 private:
  VmcSource(int fd, int port, std::string address, VmcTrackerMap map,
            std::chrono::milliseconds stale_after)
      : fd_(fd),
        port_(port),
        address_(std::move(address)),
        assembler_(std::move(map), stale_after),
        buffer_(65536) {}
  int fd_;
  int port_;
  std::string address_;
  VmcFrameAssembler assembler_;
  std::vector<uint8_t> buffer_;
  std::string last_error_;
};

}  // namespace posecast::agent

#endif  // POSECAST_AGENT_VMC_SOURCE_H_
