// Helpers for the posecast-server integration tests: run the real server process on loopback,
// talk to it with the generated stubs, make simulated sensor frames.
#ifndef POSECAST_TESTS_SERVER_SERVER_TEST_UTIL_H_
#define POSECAST_TESTS_SERVER_SERVER_TEST_UTIL_H_

#include <grpcpp/grpcpp.h>
#include <sys/types.h>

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

namespace posecast {
// posecast/core/sensor_model.h (not included: test files include httplib, whose <resolv.h>
// `_res` macro breaks Eigen when it comes first).
struct SensorFrame;
}  // namespace posecast

namespace posecast::testing {

// A temporary directory removed on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// Forks and execs args[0] with stdout and stderr to log_path, stdin from /dev/null.
pid_t SpawnProcess(const std::vector<std::string>& args, const std::string& log_path);
// waitpid with a timeout; the exit code, or -1 (signalled, or timed out and then SIGKILLed).
int WaitExit(pid_t pid, std::chrono::milliseconds timeout);

void WriteFile(const std::string& path, const std::string& text);
std::string ReadFile(const std::string& path);

// The posecast-server process, listening on free loopback ports.
class ServerProcess {
 public:
  // Starts the server with `extra_args` (plus --listen/--metrics-listen on port 0 and a port
  // file) and waits for its ports. Fails the test (ADD_FAILURE) when it does not come up.
  explicit ServerProcess(std::vector<std::string> extra_args, std::string listen = "127.0.0.1:0");
  ~ServerProcess();

  bool started() const { return grpc_port_ > 0; }
  int grpc_port() const { return grpc_port_; }
  int metrics_port() const { return metrics_port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  // SIGTERM, then waits (up to `timeout`); returns the exit code, -1 if killed or timed out.
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(20));
  // Sends `signal` to the server (e.g. SIGHUP: reload the tokens file).
  void Signal(int signal) const;
  std::string log() const;
  // Waits until the log contains `text` (true) or `timeout` passes.
  bool WaitForLog(const std::string& text,
                  std::chrono::milliseconds timeout = std::chrono::seconds(20)) const;

 private:
  TempDir dir_;
  pid_t pid_ = -1;
  int grpc_port_ = 0;
  int metrics_port_ = 0;
};

// Runs the server binary to completion with `args` (for refusals); returns its exit code and
// stderr in *output.
int RunServerToExit(const std::vector<std::string>& args, std::string* output,
                    std::chrono::milliseconds timeout = std::chrono::seconds(20));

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
