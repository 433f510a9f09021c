// The IS-900 source against the is900 library's simulated tracker on a real pty: station → site
// mapping, tracker units and frame → server metres, status mapping, faults, and raw recordings
// decoded again by the replay source.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <thread>

#include "is900/is900_test_util.h"
#include "posecast/agent/is900_replay.h"
#include "posecast/agent/is900_source.h"
#include "posecast/agent/reopening_source.h"
#include "posecast/agent/runner.h"
#include "posecast/is900/link.h"
#include "posecast/is900/simulator.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using ::testing::HasSubstr;

constexpr double kFloat32PositionTolM = 1e-5;  // float32 on the wire, a few metres
constexpr double kAngleTol = 1e-5;

// A fixed pose per station in the tracker frame: station n at (n, 0.1 n, 2) m (Z down: 2 m
// below the tracker origin), rotated n × 10° about the tracker's Z (down) axis.
Eigen::Vector3d TrackerPosition(int n) { return Eigen::Vector3d(n, 0.1 * n, 2.0); }
Eigen::Quaterniond TrackerOrientation(int n) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(n * 10.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
}

class SimulatedTracker {
 public:
  explicit SimulatedTracker(is900::FaultOptions faults = {}, double rate_hz = 100.0) {
    link_ = (std::filesystem::temp_directory_path() /
             ("posecast_agent_is900_" + std::to_string(getpid()) + "_" + std::to_string(++count_)))
                .string();
    is900::SimulatorOptions options;
    options.link_path = link_;
    options.emulator.rate_hz = rate_hz;
    options.emulator.faults = std::move(faults);
    options.on_ready = [this](const std::string&) { ready_ = true; };
    thread_ = std::thread([this, options] {
      status_ = is900::RunSimulatedIs900(
          options,
          [](const is900::CycleInfo&, is900::StationPoses* poses) {
            for (int n = 1; n <= 6; ++n) {
              is900::StationPose& p = (*poses)[n - 1];
              p.present = true;
              p.position_m = TrackerPosition(n);
              p.orientation = TrackerOrientation(n);
            }
            return true;
          },
          &stop_);
    });
    for (int i = 0; i < 500 && !ready_; ++i) std::this_thread::sleep_for(milliseconds(10));
  }
  ~SimulatedTracker() {
    stop_ = true;
    thread_.join();
  }
  const std::string& link() const { return link_; }
  bool ready() const { return ready_; }

 private:
  static inline int count_ = 0;
  std::string link_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> ready_{false};
  absl::Status status_;
  std::thread thread_;
};

TrackedFrame NextFrame(FrameSource& source) {
  TrackedFrame frame;
  for (int i = 0; i < 100; ++i) {
    auto r = source.Next(milliseconds(100), &frame);
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok() || *r == ReadResult::kFrame) break;
  }
  return frame;
}

TEST(Is900SourceTest, MapsStationsAndConvertsUnitsAndFrames) {
  for (is900::Units units : {is900::Units::kCentimetres, is900::Units::kInches}) {
    SimulatedTracker tracker;
    ASSERT_TRUE(tracker.ready());
    Is900SourceOptions options;
    options.device = tracker.link();
    options.units = units;
    // Hands swapped, ankles on 5 and 6, head on station 2, torso on station 1.
    auto map = StationMap::Parse(
        "2 head\n1 torso\n4 left_hand\n3 right_hand\n5 left_ankle\n6 right_ankle\n", "map");
    ASSERT_TRUE(map.ok());
    options.map = *map;
    options.frame.origin_server_m = Eigen::Vector3d(0.5, 3.0, -1.0);  // ceiling 3 m up
    auto source = Is900Source::Open(options);
    ASSERT_TRUE(source.ok()) << source.status();
    EXPECT_THAT((*source)->Describe(),
                HasSubstr(units == is900::Units::kInches ? "inches" : "centimetres"));
    const TrackedFrame frame = NextFrame(**source);
    const std::array<int, kNumSensorSites> station_of_site = {2, 1, 4, 3, 5, 6};
    for (int s = 0; s < kNumSensorSites; ++s) {
      const int n = station_of_site[s];
      // is900 frame transform: server = (−y, −z, x) + origin; R_server = M R Mᵀ.
      const Eigen::Vector3d t = TrackerPosition(n);
      const Eigen::Vector3d expected =
          Eigen::Vector3d(-t.y(), -t.z(), t.x()) + options.frame.origin_server_m;
      EXPECT_LT((frame.sites[s].position_m - expected).norm(), kFloat32PositionTolM)
          << SensorSiteName(static_cast<SensorSite>(s)) << ": "
          << frame.sites[s].position_m.transpose();
      // Rotation about tracker +Z (down) is rotation about server −Y.
      const Eigen::Quaterniond q_expected(
          Eigen::AngleAxisd(n * 10.0 * M_PI / 180.0, -Eigen::Vector3d::UnitY()));
      EXPECT_LT(frame.sites[s].orientation.angularDistance(q_expected), kAngleTol) << s;
      EXPECT_TRUE(frame.sites[s].position_valid);
      EXPECT_TRUE(frame.sites[s].orientation_valid);
      EXPECT_EQ(frame.status[s], TrackerStatus::kOk);
    }
    // Heights: 2 m below a tracker origin 3 m up is 1 m above the floor.
    EXPECT_NEAR(frame.site(SensorSite::kHead).position_m.y(), 1.0, kFloat32PositionTolM);
    EXPECT_GT(frame.t_capture_ns, UnixNowNs() - 10'000'000'000LL);
    EXPECT_LE(frame.t_capture_ns, UnixNowNs());
  }
}

TEST(Is900SourceTest, LostAndSilentStationsAndUnmappedSites) {
  is900::FaultOptions faults;
  faults.station_faults = {{is900::StationFault::Kind::kLost, 5, 0.0, 100.0},
                           {is900::StationFault::Kind::kSilent, 3, 0.0, 100.0}};
  SimulatedTracker tracker(faults);
  ASSERT_TRUE(tracker.ready());
  Is900SourceOptions options;
  options.device = tracker.link();
  auto map = StationMap::Parse("1 head\n2 torso\n3 left_hand\n5 left_ankle\n", "map");
  ASSERT_TRUE(map.ok());
  options.map = *map;
  auto source = Is900Source::Open(options);
  ASSERT_TRUE(source.ok()) << source.status();
  TrackedFrame frame;
  for (int i = 0; i < 60; ++i) frame = NextFrame(**source);  // past the silence timeout
  EXPECT_EQ(frame.status[0], TrackerStatus::kOk);
  EXPECT_EQ(frame.status[static_cast<int>(SensorSite::kLeftAnkle)], TrackerStatus::kNotTracking);
  EXPECT_FALSE(frame.site(SensorSite::kLeftAnkle).position_valid);
  EXPECT_TRUE(frame.site(SensorSite::kLeftAnkle).orientation_valid);
  EXPECT_EQ(frame.status[static_cast<int>(SensorSite::kLeftHand)], TrackerStatus::kDisconnected);
  EXPECT_FALSE(frame.site(SensorSite::kLeftHand).position_valid);
  EXPECT_EQ(frame.status[static_cast<int>(SensorSite::kRightHand)], TrackerStatus::kDisconnected);
  const SourceCounters c = (*source)->counters();
  EXPECT_GT(c.at("lost_samples"), 0u);
  EXPECT_GT(c.at("frames_with_silent_station"), 0u);
}

TEST(Is900SourceTest, RawRecordingReplaysToTheSameFrames) {
  is900::FaultOptions faults;
  faults.garbage_probability = 0.2;
  faults.split_probability = 0.5;
  SimulatedTracker tracker(faults);
  ASSERT_TRUE(tracker.ready());
  Is900SourceOptions options;
  options.device = tracker.link();
  auto source = Is900Source::Open(options);
  ASSERT_TRUE(source.ok()) << source.status();
  const std::string path = tracker.link() + ".pcrec";
  RecordingHeader header;
  header.kind = RecordingKind::kRawBytes;
  header.start_unix_ns = UnixNowNs();
  header.metadata = (*source)->RecordingMetadata();
  EXPECT_EQ(header.metadata.at("output_list"), "2,11,21,40,1");
  auto writer = RecordingWriter::Create(path, header);
  ASSERT_TRUE(writer.ok());
  RecorderTap tap(writer->get(), header.start_unix_ns);
  (*source)->SetRawTap(&tap);
  std::vector<TrackedFrame> live;
  for (int i = 0; i < 40; ++i) live.push_back(NextFrame(**source));
  (*source)->SetRawTap(nullptr);
  ASSERT_TRUE((*writer)->Close().ok());

  auto recording = ReadRecording(path);
  ASSERT_TRUE(recording.ok()) << recording.status();
  EXPECT_GT(recording->chunks.size(), 10u);
  auto replay = MakeIs900ReplaySource(*std::move(recording), /*realtime=*/false, "");
  ASSERT_TRUE(replay.ok()) << replay.status();
  std::vector<TrackedFrame> replayed;
  TrackedFrame frame;
  while (true) {
    auto r = (*replay)->Next(milliseconds(100), &frame);
    ASSERT_TRUE(r.ok()) << r.status();
    if (*r == ReadResult::kEnd) break;
    if (*r == ReadResult::kFrame) replayed.push_back(frame);
  }
  // The recording starts at the first read after the tap was set, so it may begin mid-cycle:
  // the first replayed frame can be partial. The rest are the live frames' values.
  ASSERT_GE(replayed.size(), live.size() - 2);
  const TrackedFrame& last = replayed[replayed.size() - 2];
  for (int s = 0; s < kNumSensorSites; ++s) {
    EXPECT_LT((last.sites[s].position_m - live.back().sites[s].position_m).norm(), 1e-9) << s;
    EXPECT_TRUE(last.sites[s].position_valid);
  }
  EXPECT_GT((*replay)->counters().at("resyncs"), 0u);  // the garbage was skipped again
  std::filesystem::remove(path);
}

TEST(Is900SourceTest, OpenFailuresNameTheLink) {
  Is900SourceOptions options;
  options.device = "/nonexistent/ttyUSB9";
  auto source = Is900Source::Open(options);
  ASSERT_FALSE(source.ok());
  EXPECT_THAT(source.status().message(), HasSubstr("/nonexistent/ttyUSB9"));
  options.device.clear();
  options.tcp = "localhost";
  EXPECT_THAT(Is900Source::Open(options).status().message(),
              HasSubstr("--tcp: expected HOST:PORT, got 'localhost'"));
  Recording bad;
  bad.header.kind = RecordingKind::kRawBytes;
  bad.header.metadata = {{"source", "is900"}, {"format", "binary"}};
  EXPECT_THAT(MakeIs900ReplaySource(bad, false, "").status().message(),
              HasSubstr("metadata has no 'units'"));
}

// A serial-to-Ethernet bridge on loopback: accepts one connection after another and serves each
// with its own emulated tracker (a fresh, unconfigured one) until the test drops it.
class TcpBridge {
 public:
  TcpBridge() {
    listener_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bind(listener_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
    listen(listener_, 4);
    socklen_t len = sizeof(addr);
    getsockname(listener_, reinterpret_cast<sockaddr*>(&addr), &len);
    port_ = ntohs(addr.sin_port);
    thread_ = std::thread([this] {
      while (!stop_) {
        pollfd p{listener_, POLLIN, 0};
        if (poll(&p, 1, 20) <= 0) continue;
        const int fd = accept(listener_, nullptr, nullptr);
        if (fd < 0) continue;
        std::lock_guard<std::mutex> lock(mu_);
        emulator_ = std::make_unique<is900::testing::EmulatorThread>(
            is900::EmulatorOptions{}, poses_.AsSource(), is900::MakeFdLink(fd, "bridge"));
        ++accepted_;
      }
    });
  }
  ~TcpBridge() {
    stop_ = true;
    thread_.join();
    Drop();
    close(listener_);
  }
  // The bridge restarts: the connection closes under the agent.
  void Drop() {
    std::lock_guard<std::mutex> lock(mu_);
    emulator_.reset();
  }
  int port() const { return port_; }
  int accepted() {
    std::lock_guard<std::mutex> lock(mu_);
    return accepted_;
  }

 private:
  int listener_ = -1;
  int port_ = 0;
  is900::testing::RecordingPoseSource poses_;
  std::mutex mu_;
  std::unique_ptr<is900::testing::EmulatorThread> emulator_;
  int accepted_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST(Is900SourceTest, AClosedTcpBridgeIsConnectedAndSetUpAgain) {
  TcpBridge bridge;
  Is900SourceOptions options;
  options.tcp = "127.0.0.1:" + std::to_string(bridge.port());
  auto first = Is900Source::Open(options);
  ASSERT_TRUE(first.ok()) << first.status();
  ReopenOptions reopen;
  reopen.initial_backoff = milliseconds(10);
  reopen.max_backoff = milliseconds(50);
  std::vector<std::string> log;
  reopen.log = [&](const std::string& line) { log.push_back(line); };
  ReopeningSource source(*std::move(first), MakeOpener(&Is900Source::Open, options), reopen);
  const auto frames = [&](int n) {
    int got = 0;
    TrackedFrame frame;
    for (int i = 0; i < 300 && got < n; ++i) {
      auto r = source.Next(milliseconds(50), &frame);
      EXPECT_TRUE(r.ok()) << r.status();
      if (r.ok() && *r == ReadResult::kFrame) {
        ++got;
        for (int s = 0; s < kNumSensorSites; ++s) EXPECT_TRUE(frame.sites[s].position_valid);
      }
    }
    return got;
  };
  EXPECT_EQ(frames(20), 20);
  bridge.Drop();
  EXPECT_EQ(frames(20), 20) << ::testing::PrintToString(log);
  EXPECT_EQ(bridge.accepted(), 2);  // the second connection ran the whole setup again
  ASSERT_GE(log.size(), 2u);
  EXPECT_THAT(log.front(), HasSubstr("link lost: tcp 127.0.0.1:"));
  EXPECT_THAT(log.front(), HasSubstr("closed by the peer"));
  EXPECT_THAT(log.back(), HasSubstr("link open again"));
  const SourceCounters c = source.counters();
  EXPECT_EQ(c.at("link_failures"), 1u);
  EXPECT_EQ(c.at("link_reopens"), 1u);
  EXPECT_GE(c.at("cycles"), 40u);  // summed over both connections
}

}  // namespace
}  // namespace posecast::agent
