// Helpers for the service's tests, in-process (server_test) and against the real process
// (e2e_test, with tests/server/server_process.h): talk to a server with the generated stubs, make
// simulated sensor frames, read its HTTP endpoints and Prometheus text. tests/common's files
// (TempDir, ReadFile, WriteFile) come with it.
#ifndef POSECAST_TESTS_SERVER_SERVER_TEST_UTIL_H_
#define POSECAST_TESTS_SERVER_SERVER_TEST_UTIL_H_

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "posecast/v1/posecast.grpc.pb.h"
#include "tests/common/files.h"

namespace posecast {
// posecast/core/sensor_model.h (not included: test files include httplib, whose <resolv.h>
// `_res` macro breaks Eigen when it comes first).
struct SensorFrame;
}  // namespace posecast

namespace posecast::testing {

// Polls grpc.health.v1 until SERVING (true) or the deadline.
grpc::health::v1::HealthCheckResponse::ServingStatus CheckHealth(grpc::Channel* channel,
                                                                 const std::string& service);
bool WaitServing(grpc::Channel* channel, std::chrono::seconds timeout);

std::shared_ptr<grpc::Channel> InsecureChannel(const std::string& address,
                                               const grpc::ChannelArguments& args = {});

// Sets "authorization: Bearer <token>" when token is non-empty, and a deadline.
void Prepare(grpc::ClientContext* context, const std::string& token,
             std::chrono::milliseconds deadline = std::chrono::seconds(30));

// A core sensor frame as the proto (tracker status OK), captured at t0_ns + frame.time_s.
v1::SensorFrame SensorFrameToProto(const std::string& actor, uint64_t sequence, int64_t t0_ns,
                                   const SensorFrame& frame);

// Simulated sensor frames from a procedural walk, for actor `actor`, sequences 1..n.
std::vector<v1::SensorFrame> SimulatedFrames(const std::string& actor, int n);

// GET http://127.0.0.1:port/path body ("" on failure).
std::string HttpGet(int port, const std::string& path, int* status = nullptr);
// The value of one sample line (e.g. `posecast_rejects_total{reason="non_finite"}`), -1 if absent.
double MetricValue(const std::string& exposition, const std::string& sample);

// A Publish stream used in lockstep: Send() writes one frame and reads its ack.
class Publisher {
 public:
  Publisher(v1::PoseCast::Stub* stub, const std::string& token = "");
  // False when the stream broke (then Finish() says why).
  bool Send(const v1::SensorFrame& frame, v1::PublishAck* ack);
  grpc::Status Finish();

 private:
  grpc::ClientContext context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::SensorFrame, v1::PublishAck>> stream_;
};

// Publishes `frames` on one Publish stream, one every `period` (a performer streaming live),
// until they are all sent, the stream breaks, or `stop` (when given) becomes true. Returns how
// many were acknowledged.
size_t PublishPaced(v1::PoseCast::Stub* stub, const std::vector<v1::SensorFrame>& frames,
                    std::chrono::milliseconds period, const std::string& token = "",
                    const std::atomic<bool>* stop = nullptr);

// A Subscribe stream read on its own thread (or not read at all while paused).
class Subscriber {
 public:
  struct Received {
    uint64_t sequence;
    uint64_t missed;
    uint64_t delivered_total;
    uint64_t missed_total;
    int dofs;
    int globals;
    v1::StageTimestamps timestamps;
  };
  Subscriber(v1::PoseCast::Stub* stub, const v1::SubscribeRequest& request,
             const std::string& token = "", bool start_paused = false);
  ~Subscriber();
  void Resume();
  // Waits until a frame with sequence >= seq arrived (or the stream ended / timeout).
  bool WaitFor(uint64_t seq, std::chrono::milliseconds timeout = std::chrono::seconds(30));
  std::vector<Received> received() const;
  // Cancels (if still open) and returns the final status.
  grpc::Status Close();
  // Waits for the server to end the stream.
  grpc::Status WaitEnd(std::chrono::milliseconds timeout);

 private:
  void Run();
  std::unique_ptr<grpc::ClientContext> context_;
  std::unique_ptr<grpc::ClientReader<v1::PoseFrame>> reader_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Received> received_;
  bool paused_;
  bool ended_ = false;
  grpc::Status status_;
  std::thread thread_;
};

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_SERVER_SERVER_TEST_UTIL_H_
