// End to end through a real pseudo-terminal: the emulator serves the pty master (RunSimulatedIs900
// in a thread), Is900Device opens the symlinked slave as a serial port.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "agent/is900/is900_test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/is900/device.h"
#include "posecast/is900/link.h"
#include "posecast/is900/simulator.h"

namespace posecast::is900 {
namespace {

using ::testing::HasSubstr;
using testing::QuatAngle;
using testing::RecordingPoseSource;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / (name + "." + std::to_string(getpid())))
      .string();
}

// RunSimulatedIs900 in a thread; waits until the path exists.
class SimulatorThread {
 public:
  SimulatorThread(SimulatorOptions options, PoseSource source) {
    options.on_ready = [this](const std::string& path) {
      std::lock_guard<std::mutex> lock(mu_);
      path_ = path;
      cv_.notify_all();
    };
    options.on_finish = [this](const Is900Emulator& e) {
      forbidden_ = e.stats().forbidden_commands;
      lost_ = e.stats().lost_records;
      silenced_ = e.stats().silenced_records;
      garbage_ = e.stats().garbage_bytes;
      split_ = e.stats().split_cycles;
      records_ = e.stats().records;
    };
    thread_ = std::thread([this, options, source = std::move(source)] {
      status_ = RunSimulatedIs900(options, source, &stop_);
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
      cv_.notify_all();
    });
  }
  ~SimulatorThread() { Stop().IgnoreError(); }  // a test that cares calls Stop() itself
  std::string WaitForPath() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, std::chrono::seconds(5), [&] { return !path_.empty() || done_; });
    return path_;
  }
  absl::Status Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    return status_;
  }
  uint64_t forbidden() const { return forbidden_; }
  uint64_t garbage() const { return garbage_; }
  uint64_t split() const { return split_; }
  uint64_t records() const { return records_; }
  uint64_t lost() const { return lost_; }
  uint64_t silenced() const { return silenced_; }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::string path_;
  bool done_ = false;
  std::atomic<bool> stop_{false};
  absl::Status status_;
  uint64_t forbidden_ = 0, garbage_ = 0, split_ = 0, records_ = 0, lost_ = 0, silenced_ = 0;
  std::thread thread_;
};

TEST(PtyTest, RawModeCarriesEveryByteValueBothWays) {
  absl::StatusOr<std::unique_ptr<Pty>> pty = Pty::Open();
  ASSERT_TRUE(pty.ok()) << pty.status();
  std::unique_ptr<Link> master = (*pty)->TakeMasterLink(absl::Seconds(1));
  absl::StatusOr<std::unique_ptr<Link>> slave = OpenSerialLink((*pty)->slave_path(), 115200);
  ASSERT_TRUE(slave.ok()) << slave.status();
  std::vector<uint8_t> all(256);
  for (int i = 0; i < 256; ++i) all[size_t(i)] = uint8_t(i);
  for (int dir = 0; dir < 2; ++dir) {
    Link* from = dir == 0 ? master.get() : slave->get();
    Link* to = dir == 0 ? slave->get() : master.get();
    ASSERT_TRUE(from->Write(all).ok());
    std::vector<uint8_t> got;
    std::array<uint8_t, 512> buf;
    const absl::Time deadline = absl::Now() + absl::Seconds(2);
    while (got.size() < all.size() && absl::Now() < deadline) {
      absl::StatusOr<size_t> n = to->Read(buf, absl::Milliseconds(100));
      ASSERT_TRUE(n.ok()) << n.status();
      got.insert(got.end(), buf.begin(), buf.begin() + long(*n));
    }
    EXPECT_EQ(got, all) << (dir == 0 ? "master → slave" : "slave → master");
  }
}

TEST(PtyTest, SymlinkReplacesAStaleLinkRefusesFilesAndIsRemoved) {
  const std::string path = TempPath("posecast_is900_pty_link");
  std::filesystem::remove(path);
  ASSERT_EQ(symlink("/nonexistent/stale", path.c_str()), 0);
  std::string slave;
  {
    absl::StatusOr<std::unique_ptr<Pty>> pty = Pty::Open(path);
    ASSERT_TRUE(pty.ok()) << pty.status();
    slave = (*pty)->slave_path();
    EXPECT_EQ(std::filesystem::read_symlink(path).string(), slave);
    EXPECT_EQ((*pty)->device_path(), path);
  }
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(path)));
  { std::ofstream(path) << "not a link"; }
  absl::StatusOr<std::unique_ptr<Pty>> pty = Pty::Open(path);
  EXPECT_THAT(pty.status().message(), HasSubstr("exists and is not a symlink"));
  EXPECT_TRUE(std::filesystem::is_regular_file(path));
  std::filesystem::remove(path);
}

TEST(PtyTest, ProbeFindsTheSimulatorAndFailsOnASilentPort) {
  RecordingPoseSource source;
  SimulatorOptions options;
  options.link_path = TempPath("posecast_is900_probe");
  SimulatorThread sim(options, source.AsSource());
  const std::string path = sim.WaitForPath();
  ASSERT_FALSE(path.empty());
  absl::StatusOr<int> baud = ProbeSerialBaud(path);
  ASSERT_TRUE(baud.ok()) << baud.status();
  EXPECT_EQ(*baud, 115200);
  ASSERT_TRUE(sim.Stop().ok());

  absl::StatusOr<std::unique_ptr<Pty>> silent = Pty::Open();
  ASSERT_TRUE(silent.ok());
  absl::StatusOr<int> none =
      ProbeSerialBaud((*silent)->slave_path(), kProbeBaudRates, absl::Milliseconds(50));
  EXPECT_THAT(none.status().message(),
              HasSubstr("no IS-900 status record at any baud rate (115200, 57600, 38400, 19200, "
                        "9600)"));
  EXPECT_THAT(OpenSerialLink((*silent)->slave_path(), 1234).status().message(),
              HasSubstr("unsupported baud rate 1234"));
  EXPECT_THAT(OpenSerialLink("/nonexistent/tty", 115200).status().message(),
              HasSubstr("serial /nonexistent/tty @115200: open failed"));
}

struct E2eCase {
  Format format;
  Units units;
  bool motion;  // poses from a procedural walk through the sensor model
};

class PtyEndToEndTest : public ::testing::TestWithParam<E2eCase> {};

TEST_P(PtyEndToEndTest, DecodedFramesMatchTheGeneratedPosesUnderFaults) {
  const E2eCase c = GetParam();
  std::unique_ptr<RecordingPoseSource> source;
  if (c.motion) {
    ProceduralOptions po;
    po.seconds_per_sequence = 3.0;
    po.variations_per_behaviour = 1;
    TrackerFrame frame;
    frame.origin_server_m = Eigen::Vector3d(0, 3.0, 0);
    absl::StatusOr<PoseSource> motion =
        MakeMotionPoseSource(GenerateDefaultMotions(po).front().motion, frame);
    ASSERT_TRUE(motion.ok()) << motion.status();
    source = std::make_unique<RecordingPoseSource>(*std::move(motion));
  } else {
    source = std::make_unique<RecordingPoseSource>();
  }
  SimulatorOptions options;
  options.link_path = TempPath("posecast_is900_e2e");
  options.emulator.rate_hz = 60;
  options.emulator.seed = 17;
  options.emulator.faults.garbage_probability = 0.15;
  options.emulator.faults.split_probability = 0.4;
  // Stream time counts from the simulator's start; setup takes well under 1 s.
  options.emulator.faults.station_faults = {*ParseStationFault("lost:2:1.2:0.5"),
                                            *ParseStationFault("silent:4:1.4:0.6")};
  SimulatorThread sim(options, source->AsSource());
  const std::string path = sim.WaitForPath();
  ASSERT_EQ(path, options.link_path);

  absl::StatusOr<std::unique_ptr<Link>> link = OpenSerialLink(path, 115200);
  ASSERT_TRUE(link.ok()) << link.status();
  DeviceOptions device_options;
  device_options.format = c.format;
  device_options.units = c.units;
  device_options.silence_timeout = absl::Milliseconds(150);
  absl::StatusOr<std::unique_ptr<Is900Device>> device =
      Is900Device::Open(*std::move(link), device_options);
  ASSERT_TRUE(device.ok()) << device.status();

  const double pos_tol =
      c.format == Format::kBinary ? 2e-6 : 0.5 * 0.01 * MetresPerUnit(c.units) + 1e-9;
  const double quat_tol = c.format == Format::kBinary ? 1e-6 : testing::kAsciiQuatAngleTol;
  int frames = 0, lost2 = 0, silent4 = 0, missing4 = 0, checked = 0;
  const absl::Time end = absl::Now() + absl::Seconds(2.6);
  while (absl::Now() < end) {
    CycleFrame frame;
    absl::Status s = (*device)->ReadCycle(absl::Seconds(1), &frame);
    ASSERT_TRUE(s.ok()) << s;
    ++frames;
    ASSERT_TRUE(frame.has_tracker_time);
    const std::optional<StationPoses> sent = source->Lookup(frame.tracker_time_s);
    ASSERT_TRUE(sent.has_value()) << "tracker time " << frame.tracker_time_s;
    for (int st = 1; st <= 6; ++st) {
      const StationState& state = frame.stations[size_t(st - 1)];
      if (!state.fresh) continue;
      const StationRecord& r = state.record;
      const StationPose& want = (*sent)[size_t(st - 1)];
      EXPECT_LE((r.position_m - want.position_m).cwiseAbs().maxCoeff(), pos_tol)
          << "station " << st;
      EXPECT_LE(QuatAngle(r.orientation, want.orientation), quat_tol) << "station " << st;
      EXPECT_TRUE(r.orientation_valid);
      if (r.tracking_status == 0) {
        ++lost2;
        EXPECT_EQ(st, 2);
        EXPECT_FALSE(r.position_valid);
      } else {
        EXPECT_TRUE(r.position_valid);
      }
      ++checked;
    }
    if (!frame.stations[3].fresh) ++missing4;
    if (frame.stations[3].silent) ++silent4;
    for (int st : {1, 3, 5, 6}) EXPECT_FALSE(frame.stations[size_t(st - 1)].silent) << st;
  }
  EXPECT_TRUE((*device)->Stop().ok());
  ASSERT_TRUE(sim.Stop().ok());

  // ~2.6 s at 60 Hz, whatever setup cost.
  EXPECT_GT(frames, 100);
  EXPECT_GT(checked, 5 * frames);
  EXPECT_EQ((*device)->stats().frames_dropped, 0u);
  // Station 2 was lost for 0.5 s and station 4 silent for 0.6 s (~30 and ~36 cycles; fewer if
  // the emulator was starved of CPU). Every lost record arrived flagged; every silenced cycle
  // is a frame without station 4 (a cycle split by a stall can add one more), and the
  // watchdog flagged it after 150 ms.
  EXPECT_GE(sim.lost(), 15u);
  EXPECT_EQ(uint64_t(lost2), sim.lost());
  EXPECT_GE(sim.silenced(), 15u);
  EXPECT_GE(uint64_t(missing4), sim.silenced());
  EXPECT_LE(uint64_t(missing4), sim.silenced() + 3);
  EXPECT_GE(uint64_t(silent4) + 12, sim.silenced());
  EXPECT_LE(silent4, missing4);
  // Faults really happened, and the decoder resynchronised past every garbage burst.
  EXPECT_GT(sim.garbage(), 0u);
  EXPECT_GT(sim.split(), 0u);
  EXPECT_GT((*device)->decoder_stats().resyncs, 0u);
  EXPECT_GT((*device)->decoder_stats().bytes_skipped, 0u);
  EXPECT_EQ(sim.forbidden(), 0u);
  // The symlink is gone once the simulator stopped.
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(path)));
}

INSTANTIATE_TEST_SUITE_P(Formats, PtyEndToEndTest,
                         ::testing::Values(E2eCase{Format::kBinary, Units::kCentimetres, false},
                                           E2eCase{Format::kAscii, Units::kInches, false},
                                           E2eCase{Format::kBinary, Units::kInches, true},
                                           E2eCase{Format::kAscii, Units::kCentimetres, true}),
                         [](const ::testing::TestParamInfo<E2eCase>& info) {
                           return std::string(FormatName(info.param.format)) + "_" +
                                  std::string(UnitsName(info.param.units)) +
                                  (info.param.motion ? "_motion" : "");
                         });

}  // namespace
}  // namespace posecast::is900
