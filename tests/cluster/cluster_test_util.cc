#include "tests/cluster/cluster_test_util.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>

namespace posecast::testing {

// ---------------------------------------------------------------------------------------------

NatsServer::NatsServer(std::string config) : config_(std::move(config)) {
  port_ = FreeLoopbackPort();
  monitor_port_ = FreeLoopbackPort();
  if (!Start()) ADD_FAILURE() << "nats-server did not start; log:\n" << log();
}

NatsServer::~NatsServer() { Stop(); }

bool NatsServer::Start() {
  std::vector<std::string> args = {POSECAST_NATS_SERVER_BIN,
                                   "-a",
                                   "127.0.0.1",
                                   "-p",
                                   std::to_string(port_),
                                   "-m",
                                   std::to_string(monitor_port_),
                                   "-js",
                                   "-sd",
                                   dir_.File("store")};
  if (!config_.empty()) {
    WriteFile(dir_.File("nats.conf"), config_);
    args.push_back("-c");
    args.push_back(dir_.File("nats.conf"));
  }
  ++starts_;
  const std::string log_path = dir_.File("nats-" + std::to_string(starts_) + ".log");
  pid_ = SpawnProcess(args, log_path);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    if (HttpGet(monitor_port_, "/healthz?js-enabled-only=true", &status).find("ok") !=
            std::string::npos &&
        status == 200) {
      return true;
    }
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

void NatsServer::Stop() {
  if (pid_ <= 0) return;
  kill(pid_, SIGTERM);
  WaitExit(pid_, std::chrono::seconds(20));
  pid_ = -1;
}

std::string NatsServer::log() const {
  std::string out;
  for (int i = 1; i <= starts_; ++i)
    out += ReadFile(dir_.File("nats-" + std::to_string(i) + ".log"));
  return out;
}

// ---------------------------------------------------------------------------------------------

std::vector<std::string> ServerCommandLine(const nlohmann::json& options) {
  // The options' names in docs/scale-out.md and ServerOptions, and posecast-server's flag for each.
  static const std::map<std::string, std::string> kFlags = {
      {"db_path", "--db"},
      {"skeleton_model_path", "--skeleton-model"},
      {"state_dir", "--state-dir"},
      {"takes_dir", "--takes-dir"},
      {"listen", "--listen"},
      {"metrics_listen", "--metrics-listen"},
      {"tokens_path", "--tokens"},
      {"port_file", "--port-file"},
      {"workers", "--workers"},
      {"log_level", "--log-level"},
      {"default_queue_size", "--queue-size"},
      {"input_queue_frames", "--input-queue"},
      {"shutdown_grace_ms", "--shutdown-grace-ms"},
      {"nats", "--nats"},
      {"cluster", "--cluster"},
      {"role", "--role"},
      {"advertise", "--advertise"},
      {"lease_ttl_ms", "--lease-ttl-ms"},
      {"heartbeat_ms", "--heartbeat-ms"},
      {"announce_ms", "--announce-ms"},
      {"kv_replicas", "--kv-replicas"},
      {"nats_user", "--nats-user"},
      {"nats_password_file", "--nats-password-file"},
      {"nats_nkey_file", "--nats-nkey-file"},
      {"nats_creds", "--nats-creds"},
      {"nats_tls_ca", "--nats-tls-ca"},
  };
  std::vector<std::string> args = {POSECAST_SERVER_BIN};
  for (const auto& [key, value] : options.items()) {
    auto flag = kFlags.find(key);
    if (flag == kFlags.end()) {
      ADD_FAILURE() << "no posecast-server flag for option '" << key << "'";
      continue;
    }
    args.push_back(flag->second);
    args.push_back(value.is_string() ? value.get<std::string>() : value.dump());
  }
  return args;
}

Node::Node(nlohmann::json options, const std::string& name) {
  if (!options.contains("listen")) options["listen"] = "127.0.0.1:0";
  if (!options.contains("metrics_listen")) options["metrics_listen"] = "127.0.0.1:0";
  if (!options.contains("workers")) options["workers"] = 2;
  // The tests count every pose: on this shared machine a stall must not supersede a frame in
  // an actor's input queue (the queue's own behaviour is tested in tests/server).
  if (!options.contains("input_queue_frames")) options["input_queue_frames"] = 64;
  options["port_file"] = dir_.File("ports");
  pid_ = SpawnProcess(ServerCommandLine(options), dir_.File("log"));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    std::string ports = ReadFile(dir_.File("ports"));
    if (!ports.empty()) {
      std::sscanf(ports.c_str(), "grpc_port=%d\nmetrics_port=%d", &grpc_port_, &metrics_port_);
      break;
    }
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (grpc_port_ == 0) {
    ADD_FAILURE() << name << " did not start; log:\n" << log();
    return;
  }
  if (!WaitServing(InsecureChannel(address()).get(), std::chrono::seconds(60))) {
    ADD_FAILURE() << name << " is not serving; log:\n" << log();
  }
}

Node::~Node() {
  if (pid_ > 0) Stop();
}

void Node::Kill() {
  if (pid_ <= 0) return;
  kill(pid_, SIGKILL);
  WaitExit(pid_, std::chrono::seconds(10));
  pid_ = -1;
}

int Node::Stop(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  kill(pid_, SIGTERM);
  const int code = WaitExit(pid_, timeout);
  pid_ = -1;
  return code;
}

std::string Node::log() const { return ReadFile(dir_.File("log")); }

bool Node::WaitForLog(const std::string& text, std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (log().find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

double Node::Metric(const std::string& sample) const {
  return MetricValue(HttpGet(metrics_port_, "/metrics"), sample);
}

v1::PoseCast::Stub* Node::stub() {
  if (!stub_) stub_ = v1::PoseCast::NewStub(InsecureChannel(address()));
  return stub_.get();
}

int RunNodeToExit(const nlohmann::json& options, std::string* log,
                  std::chrono::milliseconds timeout) {
  TempDir dir;
  pid_t pid = SpawnProcess(ServerCommandLine(options), dir.File("log"));
  const int code = WaitExit(pid, timeout);
  *log = ReadFile(dir.File("log"));
  return code;
}

// ---------------------------------------------------------------------------------------------

AgentProcess::AgentProcess(std::vector<std::string> args) {
  args.insert(args.begin(), POSECAST_AGENT_BIN);
  pid_ = SpawnProcess(args, dir_.File("log"));
}

AgentProcess::~AgentProcess() {
  if (pid_ > 0) Stop();
}

int AgentProcess::Stop(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  kill(pid_, SIGTERM);
  const int code = WaitExit(pid_, timeout);
  pid_ = -1;
  return code;
}

int AgentProcess::Wait(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return -1;
  const int code = WaitExit(pid_, timeout);
  pid_ = -1;
  return code;
}

std::string AgentProcess::log() const { return ReadFile(dir_.File("log")); }

bool RecordSimulation(const std::string& path, const std::string& motion, int seed, int seconds,
                      int rate, std::string* log) {
  // Nobody listens on the server address: the agent only records (its uplink keeps retrying).
  AgentProcess agent({"simulate", "--motion", "builtin:" + motion, "--rate", std::to_string(rate),
                      "--noise", "pos=0.002,ori=0.5,seed=" + std::to_string(seed), "--record", path,
                      "--duration", std::to_string(seconds), "--server",
                      "127.0.0.1:" + std::to_string(FreeLoopbackPort()), "--actor", "recorder",
                      "--stats-interval", "0"});
  agent.Wait(std::chrono::seconds(seconds + 30));
  *log = agent.log();
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  return in && in.tellg() > 0;
}

namespace {

// nkeys' CRC-16 (XMODEM: polynomial 0x1021, initial 0), appended little-endian.
uint16_t Crc16(const std::string& bytes) {
  uint16_t crc = 0;
  for (unsigned char c : bytes) {
    crc ^= static_cast<uint16_t>(c) << 8;
    for (int i = 0; i < 8; ++i) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

std::string Base32(const std::string& bytes) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZ234567";
  std::string out;
  uint32_t buffer = 0;
  int bits = 0;
  for (unsigned char c : bytes) {
    buffer = (buffer << 8) | c;
    bits += 8;
    while (bits >= 5) {
      out.push_back(kAlphabet[(buffer >> (bits - 5)) & 31]);
      bits -= 5;
    }
  }
  if (bits > 0) out.push_back(kAlphabet[(buffer << (5 - bits)) & 31]);
  return out;
}

std::string NkeyEncode(std::string raw) {
  const uint16_t crc = Crc16(raw);
  raw.push_back(static_cast<char>(crc & 0xff));
  raw.push_back(static_cast<char>(crc >> 8));
  return Base32(raw);
}

}  // namespace

bool MakeNkeyUser(const std::string& dir, const std::string& path, std::string* public_key) {
  const std::string key = dir + "/nkey.der", pub = dir + "/nkey.pub.der";
  if (WaitExit(SpawnProcess({"/usr/bin/openssl", "genpkey", "-algorithm", "ed25519", "-outform",
                             "DER", "-out", key},
                            dir + "/openssl.log"),
               std::chrono::seconds(30)) != 0 ||
      WaitExit(SpawnProcess({"/usr/bin/openssl", "pkey", "-inform", "DER", "-in", key, "-pubout",
                             "-outform", "DER", "-out", pub},
                            dir + "/openssl-pub.log"),
               std::chrono::seconds(30)) != 0) {
    return false;
  }
  // Both DER encodings end with the raw 32-byte key.
  const std::string key_der = ReadFile(key), pub_der = ReadFile(pub);
  if (key_der.size() < 32 || pub_der.size() < 32) return false;
  const std::string seed = key_der.substr(key_der.size() - 32);
  const std::string raw_public = pub_der.substr(pub_der.size() - 32);
  constexpr unsigned char kUser = 20 << 3, kSeed = 18 << 3;
  *public_key = NkeyEncode(std::string(1, static_cast<char>(kUser)) + raw_public);
  const std::string encoded_seed = NkeyEncode(
      std::string{static_cast<char>(kSeed | (kUser >> 5)), static_cast<char>((kUser & 31) << 3)} +
      seed);
  WriteFile(path, encoded_seed + "\n" + *public_key + "\n");
  return true;
}

int RecordingFrames(const std::string& path) {
  AgentProcess info({"info", "--file", path});
  if (info.Wait(std::chrono::seconds(30)) != 0) return -1;
  const std::string text = info.log();
  const size_t at = text.find(" frames over ");
  if (at == std::string::npos) return -1;
  size_t start = text.rfind('\n', at);
  start = start == std::string::npos ? 0 : start + 1;
  return std::atoi(text.c_str() + start);
}

// ---------------------------------------------------------------------------------------------

PoseReader::PoseReader(const std::string& address, const std::string& actor, bool wait_for_actor,
                       uint32_t queue_size)
    : channel_(InsecureChannel(address)), stub_(v1::PoseCast::NewStub(channel_)) {
  request_.set_actor(actor);
  request_.set_wait_for_actor(wait_for_actor);
  request_.set_queue_size(queue_size);
  thread_ = std::thread([this] { Run(); });
}

PoseReader::~PoseReader() {
  context_.TryCancel();
  if (thread_.joinable()) thread_.join();
}

void PoseReader::Run() {
  std::unique_ptr<grpc::ClientReader<v1::PoseFrame>> reader = stub_->Subscribe(&context_, request_);
  v1::PoseFrame frame;
  while (reader->Read(&frame)) {
    Pose pose;
    pose.sequence = frame.sequence();
    pose.dofs.assign(frame.dof_values().begin(), frame.dof_values().end());
    pose.restarted = frame.status().restarted();
    pose.stamps = frame.timestamps();
    pose.received_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                           std::chrono::system_clock::now().time_since_epoch())
                           .count();
    std::lock_guard lock(mu_);
    poses_.push_back(std::move(pose));
    cv_.notify_all();
  }
  grpc::Status status = reader->Finish();
  std::lock_guard lock(mu_);
  ended_ = true;
  status_ = status;
  cv_.notify_all();
}

bool PoseReader::WaitFor(uint64_t seq, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mu_);
  return cv_.wait_for(
             lock, timeout,
             [&] { return ended_ || (!poses_.empty() && poses_.back().sequence >= seq); }) &&
         !poses_.empty() && poses_.back().sequence >= seq;
}

bool PoseReader::WaitCount(size_t n, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mu_);
  return cv_.wait_for(lock, timeout, [&] { return ended_ || poses_.size() >= n; }) &&
         poses_.size() >= n;
}

std::vector<Pose> PoseReader::poses() const {
  std::lock_guard lock(mu_);
  return poses_;
}

bool PoseReader::ended() const {
  std::lock_guard lock(mu_);
  return ended_;
}

grpc::Status PoseReader::status() const {
  std::lock_guard lock(mu_);
  return status_;
}

grpc::Status PoseReader::Close() {
  context_.TryCancel();
  if (thread_.joinable()) thread_.join();
  return status();
}

std::map<uint64_t, const Pose*> BySequence(const std::vector<Pose>& poses) {
  std::map<uint64_t, const Pose*> out;
  for (const Pose& pose : poses) out.emplace(pose.sequence, &pose);
  return out;
}

}  // namespace posecast::testing
