// Real processes for the cluster tests (cluster_e2e_test, docs/scale-out.md): a nats-server with
// JetStream in a temporary store on loopback, posecast servers and edges (posecast-server,
// options as JSON), sensor agents replaying recordings, and subscribers that keep every pose by
// sequence. Spawning, waiting, files and ports are tests/common's.
#ifndef POSECAST_TESTS_CLUSTER_CLUSTER_TEST_UTIL_H_
#define POSECAST_TESTS_CLUSTER_CLUSTER_TEST_UTIL_H_

#include <grpcpp/grpcpp.h>
#include <sys/types.h>

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "nlohmann/json.hpp"
#include "posecast/v1/posecast.grpc.pb.h"
#include "tests/common/net.h"
#include "tests/common/process.h"
#include "tests/server/server_test_util.h"

namespace posecast::testing {

// nats-server -js on 127.0.0.1, its store in a temporary folder kept across Restart().
class NatsServer {
 public:
  // `config` (may be empty): a nats-server configuration file's text (e.g. authorization).
  explicit NatsServer(std::string config = "");
  ~NatsServer();
  bool started() const { return pid_ > 0; }
  std::string url() const { return "nats://127.0.0.1:" + std::to_string(port_); }
  // SIGTERM and wait; then start again on the same port and store (false when it did not).
  void Stop();
  bool Start();
  std::string log() const;

 private:
  TempDir dir_;
  std::string config_;
  int port_ = 0;
  int monitor_port_ = 0;
  pid_t pid_ = -1;
  int starts_ = 0;
};

// posecast-server's command line for `options`: each key (ServerOptions' and ClusterOptions'
// names, as docs/scale-out.md lists them: "nats", "role", "lease_ttl_ms", …) becomes its flag.
std::vector<std::string> ServerCommandLine(const nlohmann::json& options);

// A posecast server or edge: posecast-server with `options` as flags (listen, metrics and port
// file on free loopback ports are added).
class Node {
 public:
  explicit Node(nlohmann::json options, const std::string& name = "node");
  ~Node();
  bool started() const { return grpc_port_ > 0; }
  std::string address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }
  int grpc_port() const { return grpc_port_; }
  int metrics_port() const { return metrics_port_; }
  // SIGKILL (a crash): nothing is released.
  void Kill();
  // SIGTERM and wait: the exit code (-1 when killed or timed out).
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(30));
  bool running() const { return pid_ > 0; }
  std::string log() const;
  bool WaitForLog(const std::string& text,
                  std::chrono::milliseconds timeout = std::chrono::seconds(30)) const;
  // The value of one sample of its /metrics (-1 when absent).
  double Metric(const std::string& sample) const;
  v1::PoseCast::Stub* stub();

 private:
  TempDir dir_;
  pid_t pid_ = -1;
  int grpc_port_ = 0;
  int metrics_port_ = 0;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
};

// Runs posecast-server with `options` to its exit (e.g. a refusal): the exit code and
// the log in *log.
int RunNodeToExit(const nlohmann::json& options, std::string* log,
                  std::chrono::milliseconds timeout = std::chrono::seconds(30));

// posecast-agent with `args` (its log kept).
class AgentProcess {
 public:
  explicit AgentProcess(std::vector<std::string> args);
  ~AgentProcess();
  int Stop(std::chrono::milliseconds timeout = std::chrono::seconds(20));
  int Wait(std::chrono::milliseconds timeout);
  std::string log() const;

 private:
  TempDir dir_;
  pid_t pid_ = -1;
};

// Makes a `rate` Hz sensor recording of `seconds` with posecast-agent simulate (builtin motion
// `motion`, noise seeded by `seed`) at `path`; false (with the agent's log) when it failed.
bool RecordSimulation(const std::string& path, const std::string& motion, int seed, int seconds,
                      int rate, std::string* log);

// A NATS nkey user made with openssl (an Ed25519 key pair, encoded as nkeys are): its public key
// ("U…") in *public_key and a file holding its seed and public key, one a line (nk -gen user
// -pubout's format), at `path`. False when openssl failed.
bool MakeNkeyUser(const std::string& dir, const std::string& path, std::string* public_key);

// The number of frames in a recording (posecast-agent info), -1 when it cannot be read.
int RecordingFrames(const std::string& path);

// One received pose.
struct Pose {
  uint64_t sequence = 0;
  std::vector<double> dofs;
  bool restarted = false;
  bool calibrated_hint = false;  // unused by the server; kept for symmetry
  int64_t received_ns = 0;
  v1::StageTimestamps stamps;  // as the C++ runtime decoded them
};

// A Subscribe stream read on its own thread, every pose kept.
class PoseReader {
 public:
  PoseReader(const std::string& address, const std::string& actor, bool wait_for_actor = true,
             uint32_t queue_size = 256);
  ~PoseReader();
  // Waits until a pose with sequence >= seq arrived (false: the stream ended or timed out).
  bool WaitFor(uint64_t seq, std::chrono::milliseconds timeout);
  // Waits until `n` poses arrived.
  bool WaitCount(size_t n, std::chrono::milliseconds timeout);
  std::vector<Pose> poses() const;
  bool ended() const;
  grpc::Status status() const;  // valid once ended()
  // Cancels the stream (if open) and returns its final status.
  grpc::Status Close();

 private:
  void Run();
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::PoseCast::Stub> stub_;
  grpc::ClientContext context_;
  v1::SubscribeRequest request_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Pose> poses_;
  bool ended_ = false;
  grpc::Status status_;
  std::thread thread_;
};

// Poses by sequence (the first of each sequence).
std::map<uint64_t, const Pose*> BySequence(const std::vector<Pose>& poses);

}  // namespace posecast::testing

#endif  // POSECAST_TESTS_CLUSTER_CLUSTER_TEST_UTIL_H_
