#include "tests/server/server_test_util.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <sstream>

#include "posecast/core/procedural.h"
#include "posecast/core/sensor_model.h"
#include "posecast/core/sensor_signals.h"
#include "tests/common/clock.h"
#include "tests/common/wait.h"
// After Eigen: <resolv.h> (via httplib) defines a `_res` macro that clashes with Eigen.
#include <httplib.h>

namespace posecast::testing {

grpc::health::v1::HealthCheckResponse::ServingStatus CheckHealth(grpc::Channel* channel,
                                                                 const std::string& service) {
  auto stub = grpc::health::v1::Health::NewStub(
      std::shared_ptr<grpc::Channel>(channel, [](grpc::Channel*) {}));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) return grpc::health::v1::HealthCheckResponse::UNKNOWN;
  return response.status();
}

bool WaitServing(grpc::Channel* channel, std::chrono::seconds timeout) {
  return WaitFor(
      [&] { return CheckHealth(channel, "") == grpc::health::v1::HealthCheckResponse::SERVING; },
      timeout, std::chrono::milliseconds(20));
}

std::shared_ptr<grpc::Channel> InsecureChannel(const std::string& address,
                                               const grpc::ChannelArguments& args) {
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

void Prepare(grpc::ClientContext* context, const std::string& token,
             std::chrono::milliseconds deadline) {
  if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
  context->set_deadline(std::chrono::system_clock::now() + deadline);
}

v1::SensorFrame SensorFrameToProto(const std::string& actor, uint64_t sequence, int64_t t0_ns,
                                   const SensorFrame& frame) {
  v1::SensorFrame f;
  f.set_actor(actor);
  f.set_sequence(sequence);
  f.set_t_capture_ns(t0_ns + static_cast<int64_t>(frame.time_s * 1e9));
  for (const SiteReading& r : frame.sites) {
    v1::SiteReading* out = f.add_sites();
    out->mutable_position_m()->set_x(r.position_m.x());
    out->mutable_position_m()->set_y(r.position_m.y());
    out->mutable_position_m()->set_z(r.position_m.z());
    out->mutable_orientation()->set_w(r.orientation.w());
    out->mutable_orientation()->set_x(r.orientation.x());
    out->mutable_orientation()->set_y(r.orientation.y());
    out->mutable_orientation()->set_z(r.orientation.z());
    out->set_position_valid(r.position_valid);
    out->set_orientation_valid(r.orientation_valid);
    out->set_status(v1::TRACKER_STATUS_OK);
  }
  return f;
}

std::vector<v1::SensorFrame> SimulatedFrames(const std::string& actor, int n) {
  ProceduralOptions options;
  options.seconds_per_sequence = 1.0 + n / options.fps;
  options.variations_per_behaviour = 1;
  std::vector<LabelledMotion> motions = GenerateDefaultMotions(options);
  const Motion& motion = motions.front().motion;
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(motion.skeleton);
  EXPECT_TRUE(layout.ok()) << layout.status();
  absl::StatusOr<std::vector<SensorFrame>> signals =
      SynthesizeSignals(motion, *layout, SignalOptions{});
  EXPECT_TRUE(signals.ok()) << signals.status();
  std::vector<v1::SensorFrame> frames;
  const int64_t t0 = NowUnixNs();
  for (int i = 0; i < n && i < static_cast<int>(signals->size()); ++i) {
    frames.push_back(SensorFrameToProto(actor, static_cast<uint64_t>(i + 1), t0, (*signals)[i]));
  }
  EXPECT_EQ(static_cast<int>(frames.size()), n);
  return frames;
}

std::string HttpGet(int port, const std::string& path, int* status) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(5);
  client.set_read_timeout(5);
  auto res = client.Get(path.c_str());
  if (status != nullptr) *status = res ? res->status : -1;
  return res ? res->body : std::string();
}

double MetricValue(const std::string& exposition, const std::string& sample) {
  std::istringstream lines(exposition);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.size() > sample.size() && line.compare(0, sample.size(), sample) == 0 &&
        line[sample.size()] == ' ') {
      return std::strtod(line.c_str() + sample.size() + 1, nullptr);
    }
  }
  return -1;
}

Publisher::Publisher(v1::PoseCast::Stub* stub, const std::string& token) {
  if (!token.empty()) context_.AddMetadata("authorization", "Bearer " + token);
  context_.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  stream_ = stub->Publish(&context_);
}

bool Publisher::Send(const v1::SensorFrame& frame, v1::PublishAck* ack) {
  if (!stream_->Write(frame)) return false;
  return stream_->Read(ack);
}

grpc::Status Publisher::Finish() {
  stream_->WritesDone();
  v1::PublishAck ack;
  while (stream_->Read(&ack)) {
  }
  return stream_->Finish();
}

size_t PublishPaced(v1::PoseCast::Stub* stub, const std::vector<v1::SensorFrame>& frames,
                    std::chrono::milliseconds period, const std::string& token,
                    const std::atomic<bool>* stop) {
  Publisher publisher(stub, token);
  size_t sent = 0;
  for (const v1::SensorFrame& f : frames) {
    v1::PublishAck ack;
    if ((stop != nullptr && *stop) || !publisher.Send(f, &ack)) break;
    ++sent;
    std::this_thread::sleep_for(period);
  }
  publisher.Finish();
  return sent;
}

Subscriber::Subscriber(v1::PoseCast::Stub* stub, const v1::SubscribeRequest& request,
                       const std::string& token, bool start_paused)
    : context_(std::make_unique<grpc::ClientContext>()), paused_(start_paused) {
  if (!token.empty()) context_->AddMetadata("authorization", "Bearer " + token);
  context_->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(90));
  reader_ = stub->Subscribe(context_.get(), request);
  thread_ = std::thread([this] { Run(); });
}

Subscriber::~Subscriber() { Close(); }

void Subscriber::Run() {
  {
    std::unique_lock lock(mu_);
    cv_.wait(lock, [&] { return !paused_; });
  }
  v1::PoseFrame frame;
  while (reader_->Read(&frame)) {
    Received r{frame.sequence(),     frame.missed(),          frame.delivered_total(),
               frame.missed_total(), frame.dof_values_size(), frame.global_transforms_size(),
               frame.timestamps()};
    std::lock_guard lock(mu_);
    received_.push_back(r);
    cv_.notify_all();
  }
  grpc::Status status = reader_->Finish();
  std::lock_guard lock(mu_);
  status_ = status;
  ended_ = true;
  cv_.notify_all();
}

void Subscriber::Resume() {
  std::lock_guard lock(mu_);
  paused_ = false;
  cv_.notify_all();
}

bool Subscriber::WaitFor(uint64_t seq, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mu_);
  return cv_.wait_for(
             lock, timeout,
             [&] { return ended_ || (!received_.empty() && received_.back().sequence >= seq); }) &&
         !received_.empty() && received_.back().sequence >= seq;
}

std::vector<Subscriber::Received> Subscriber::received() const {
  std::lock_guard lock(mu_);
  return received_;
}

grpc::Status Subscriber::Close() {
  if (thread_.joinable()) {
    context_->TryCancel();
    Resume();
    thread_.join();
  }
  std::lock_guard lock(mu_);
  return status_;
}

grpc::Status Subscriber::WaitEnd(std::chrono::milliseconds timeout) {
  {
    std::unique_lock lock(mu_);
    if (!cv_.wait_for(lock, timeout, [&] { return ended_; })) {
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "stream did not end");
    }
  }
  thread_.join();
  std::lock_guard lock(mu_);
  return status_;
}

}  // namespace posecast::testing
