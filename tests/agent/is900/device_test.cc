#include "posecast/is900/device.h"

#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <thread>

#include "agent/is900/is900_test_util.h"
#include "core/alloc_counter.h"
#include "posecast/is900/emulator.h"
#include "posecast/is900/link.h"

namespace posecast::is900 {
namespace {

using ::testing::ElementsAre;
using testing::EmulatorThread;
using ::testing::HasSubstr;
using testing::QuatAngle;
using testing::RecordingPoseSource;

DeviceOptions FastOptions() {
  DeviceOptions o;
  o.reply_timeout = absl::Milliseconds(300);
  o.quiet_period = absl::Milliseconds(60);
  o.silence_timeout = absl::Milliseconds(150);
  return o;
}

// Every fresh station of `frame` matches what the source generated for that tracker time.
void ExpectFrameMatchesSource(const CycleFrame& frame, const RecordingPoseSource& source,
                              Format format, Units units) {
  ASSERT_TRUE(frame.has_tracker_time);
  const std::optional<StationPoses> sent = source.Lookup(frame.tracker_time_s);
  ASSERT_TRUE(sent.has_value()) << "no cycle sent at tracker time " << frame.tracker_time_s;
  const double pos_tol =
      format == Format::kBinary ? 2e-6 : 0.5 * 0.01 * MetresPerUnit(units) + 1e-9;
  const double quat_tol = format == Format::kBinary ? 1e-6 : testing::kAsciiQuatAngleTol;
  for (int s = 1; s <= kMaxStations; ++s) {
    const StationState& st = frame.stations[size_t(s - 1)];
    if (!st.fresh) continue;
    const StationPose& want = (*sent)[size_t(s - 1)];
    EXPECT_EQ(st.record.station, s);
    EXPECT_NEAR(st.record.tracker_time_s, frame.tracker_time_s, 1e-9);
    EXPECT_LE((st.record.position_m - want.position_m).cwiseAbs().maxCoeff(), pos_tol)
        << "station " << s;
    EXPECT_LE(QuatAngle(st.record.orientation, want.orientation), quat_tol) << "station " << s;
  }
}

TEST(Is900DeviceTest, SetupSequenceAgainstTheEmulatorThenStreams) {
  for (Format format : {Format::kBinary, Format::kAscii}) {
    for (Units units : {Units::kCentimetres, Units::kInches}) {
      auto [device_end, tracker_end] = CreateMemoryLinkPair();
      RecordingPoseSource source;
      EmulatorOptions eo;
      eo.rate_hz = 120;
      EmulatorThread emulator(eo, source.AsSource(), std::move(tracker_end));
      DeviceOptions options = FastOptions();
      options.format = format;
      options.units = units;
      absl::StatusOr<std::unique_ptr<Is900Device>> device =
          Is900Device::Open(std::move(device_end), options);
      ASSERT_TRUE(device.ok()) << device.status();
      const SetupReport& report = (*device)->setup_report();
      EXPECT_THAT(
          report.commands,
          ElementsAre("c", "S", "l1,1", "l2,1", "l3,1", "l4,1", "l5,1", "l6,1", "l7,0", "l8,0",
                      "l9,0", "l10,0", "l11,0", "l12,0", "l*", "O1,2,11,21,40,1", "O2,2,11,21,40,1",
                      "O3,2,11,21,40,1", "O4,2,11,21,40,1", "O5,2,11,21,40,1", "O6,2,11,21,40,1",
                      units == Units::kCentimetres ? "u" : "U",
                      format == Format::kBinary ? "f" : "F", "MT", "MZ", "S", "P", "C"));
      // Power-on state: ASCII, inches, continuous — so `c` had output to drain.
      EXPECT_EQ(report.initial_status.format(), Format::kAscii);
      EXPECT_EQ(report.initial_status.units(), Units::kInches);
      EXPECT_FALSE(report.initial_status.continuous());  // read after `c`
      EXPECT_GT(report.drained_bytes, 0u);
      EXPECT_EQ(report.final_status.format(), format);
      EXPECT_EQ(report.final_status.units(), units);
      EXPECT_THAT(report.polled_stations, ElementsAre(1, 2, 3, 4, 5, 6));
      EXPECT_TRUE(report.missing_stations.empty());

      uint64_t last_seq = 0;
      for (int i = 0; i < 30; ++i) {
        CycleFrame frame;
        ASSERT_TRUE((*device)->ReadCycle(absl::Seconds(1), &frame).ok());
        EXPECT_EQ(frame.fresh_stations, 6);
        EXPECT_EQ(frame.silent_stations, 0);
        if (i > 0) {
          EXPECT_EQ(frame.sequence, last_seq + 1);
        }
        last_seq = frame.sequence;
        ExpectFrameMatchesSource(frame, source, format, units);
        for (int s = 1; s <= 6; ++s) {
          EXPECT_TRUE(frame.stations[size_t(s - 1)].record.position_valid);
          EXPECT_EQ(frame.stations[size_t(s - 1)].record.tracking_status, 100 + s);
        }
        for (int s = 7; s <= 12; ++s) EXPECT_FALSE(frame.stations[size_t(s - 1)].enabled);
      }
      EXPECT_TRUE((*device)->Stop().ok());
      ASSERT_TRUE(emulator.Stop().ok());
      EXPECT_EQ(emulator.emulator().stats().forbidden_commands.load(), 0u);
      EXPECT_EQ(emulator.emulator().stats().unknown_commands.load(), 0u);
      EXPECT_EQ((*device)->decoder_stats().bytes_skipped, 0u);
      // Tracker time was zeroed by MZ: the frames carry small times.
      EXPECT_TRUE((*device)->clock().fitted());
    }
  }
}

struct MissingReplyCase {
  std::string ignored;
  std::string expected;
};

TEST(Is900DeviceTest, SetupFailsNamingTheStepWhoseReplyNeverCame) {
  const MissingReplyCase cases[] = {
      {"S", "IS-900 setup step 2 (S, read status) on memory link (a): no status record within"},
      {"l*", "step 4 (l*, verify station states) on memory link (a): no station-state reply"},
      {"l7,1",
       "step 4 (l*, verify station states) on memory link (a): station 7 did not "
       "become enabled"},
      {"f",
       "step 10 (S, verify format and units) on memory link (a): the tracker reports ascii "
       "centimetres, expected binary centimetres"},
      {"P", "step 11 (P, poll one record set) on memory link (a): no record decoded within"},
  };
  for (const MissingReplyCase& c : cases) {
    auto [device_end, tracker_end] = CreateMemoryLinkPair();
    RecordingPoseSource source;
    EmulatorOptions eo;
    eo.faults.ignored_commands = {c.ignored};
    EmulatorThread emulator(eo, source.AsSource(), std::move(tracker_end));
    DeviceOptions options = FastOptions();
    options.stations = {1, 2, 3, 4, 5, 6, 7};  // 7 is off at power-on
    absl::StatusOr<std::unique_ptr<Is900Device>> device =
        Is900Device::Open(std::move(device_end), options);
    ASSERT_FALSE(device.ok()) << "ignoring " << c.ignored;
    EXPECT_THAT(device.status().message(), HasSubstr(c.expected)) << "ignoring " << c.ignored;
  }
}

TEST(Is900DeviceTest, SetupFailsWhenNothingAnswersOrTheLineNeverPauses) {
  {
    auto [device_end, nobody] = CreateMemoryLinkPair();
    absl::StatusOr<std::unique_ptr<Is900Device>> device =
        Is900Device::Open(std::move(device_end), FastOptions());
    ASSERT_FALSE(device.ok());
    EXPECT_THAT(device.status().message(),
                HasSubstr("step 2 (S, read status) on memory link (a): no status record within "
                          "300ms (0 bytes received"));
  }
  {
    auto [device_end, chatter] = CreateMemoryLinkPair();
    std::atomic<bool> stop{false};
    std::thread noise([&, link = chatter.get()] {
      while (!stop) {
        if (!link->Write(std::string_view("0x garbage that never stops")).ok()) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    });
    DeviceOptions options = FastOptions();
    options.drain_limit = absl::Milliseconds(400);
    absl::StatusOr<std::unique_ptr<Is900Device>> device =
        Is900Device::Open(std::move(device_end), options);
    stop = true;
    noise.join();
    ASSERT_FALSE(device.ok());
    EXPECT_THAT(device.status().message(),
                HasSubstr("step 1 (c, stop continuous output) on memory link (a): input did not "
                          "pause for 60ms within 400ms"));
  }
  {
    auto [device_end, peer] = CreateMemoryLinkPair();
    peer.reset();  // closed link
    absl::StatusOr<std::unique_ptr<Is900Device>> device =
        Is900Device::Open(std::move(device_end), FastOptions());
    ASSERT_FALSE(device.ok());
    EXPECT_THAT(device.status().message(), HasSubstr("step 1 (c, stop continuous output)"));
  }
}

TEST(Is900DeviceTest, RejectsBadOptions) {
  auto [a, b] = CreateMemoryLinkPair();
  DeviceOptions options;
  options.stations = {1, 13};
  EXPECT_THAT(Is900Device::Open(std::move(a), options).status().message(),
              HasSubstr("station 13 is out of range"));
  options.stations = {2, 2};
  EXPECT_THAT(options.Validate().message(), HasSubstr("station 2 listed twice"));
  options.stations = {1};
  options.output_list = *OutputList::Parse("21,40,1");
  EXPECT_THAT(options.Validate().message(), HasSubstr("neither position nor orientation"));
}

TEST(Is900DeviceTest, WatchdogMarksSilentStationsAndLostStationsLosePositions) {
  auto [device_end, tracker_end] = CreateMemoryLinkPair();
  RecordingPoseSource source;
  EmulatorOptions eo;
  eo.rate_hz = 100;
  eo.faults.station_faults = {*ParseStationFault("silent:3:0.8:0.6"),
                              *ParseStationFault("lost:5:0.8:0.4")};
  EmulatorThread emulator(eo, source.AsSource(), std::move(tracker_end));
  absl::StatusOr<std::unique_ptr<Is900Device>> device =
      Is900Device::Open(std::move(device_end), FastOptions());
  ASSERT_TRUE(device.ok()) << device.status();
  int frames_silent3 = 0, frames_missing3 = 0, frames_lost5 = 0, frames_back3 = 0;
  bool was_silent = false;
  for (int i = 0; i < 220; ++i) {
    CycleFrame frame;
    absl::Status s = (*device)->ReadCycle(absl::Seconds(1), &frame);
    ASSERT_TRUE(s.ok()) << s;
    const StationState& s3 = frame.stations[2];
    const StationState& s5 = frame.stations[4];
    if (!s3.fresh) ++frames_missing3;
    if (s3.silent) {
      ++frames_silent3;
      was_silent = true;
      // 5 fresh + station 3 silent, unless a stall of the whole emulator split a cycle.
      EXPECT_LE(frame.fresh_stations, 5);
      EXPECT_GE(frame.silent_stations, 1);
    }
    if (was_silent && s3.fresh) ++frames_back3;
    if (s5.fresh && s5.record.tracking_status == 0) {
      ++frames_lost5;
      EXPECT_FALSE(s5.record.position_valid);
      EXPECT_TRUE(s5.record.orientation_valid);
    }
    ExpectFrameMatchesSource(frame, source, Format::kBinary, Units::kCentimetres);
  }
  // 0.6 s silent at 100 Hz (~60 cycles) and 0.4 s lost (~40), fewer when the emulator thread
  // was starved. Every silenced cycle is a frame without station 3 (a cycle split by a stall
  // may add one); the watchdog flags all but the first 150 ms; every lost record is flagged.
  const uint64_t silenced = emulator.emulator().stats().silenced_records;
  const uint64_t lost = emulator.emulator().stats().lost_records;
  EXPECT_GE(silenced, 30u);
  EXPECT_GE(uint64_t(frames_missing3), silenced);
  EXPECT_LE(uint64_t(frames_missing3), silenced + 3);
  EXPECT_GE(uint64_t(frames_silent3) + 20, silenced);
  EXPECT_LE(frames_silent3, frames_missing3);
  EXPECT_GT(frames_back3, 20);
  EXPECT_GE(lost, 20u);
  EXPECT_EQ(uint64_t(frames_lost5), lost);
  EXPECT_EQ((*device)->stats().frames_dropped, 0u);
}

// The whole tracker stalls for longer than the silence timeout: every station goes silent, then
// comes back. Frames must never mix two cycles, with or without timestamps in the list.
TEST(Is900DeviceTest, AStallOfTheWholeTrackerNeverMixesCycles) {
  for (const char* list : {"2,11,21,40,1", "2,11,22,40,1"}) {
    auto [device_end, tracker_end] = CreateMemoryLinkPair();
    RecordingPoseSource recorder;
    PoseSource inner = recorder.AsSource();
    PoseSource stalling = [&inner](const CycleInfo& info, StationPoses* poses) {
      if (info.cycle == 40) std::this_thread::sleep_for(std::chrono::milliseconds(300));
      return inner(info, poses);
    };
    EmulatorOptions eo;
    eo.rate_hz = 100;
    EmulatorThread emulator(eo, stalling, std::move(tracker_end));
    DeviceOptions options = FastOptions();
    options.output_list = *OutputList::Parse(list);
    absl::StatusOr<std::unique_ptr<Is900Device>> device =
        Is900Device::Open(std::move(device_end), options);
    ASSERT_TRUE(device.ok()) << device.status();
    int complete = 0, frames = 0;
    for (; frames < 120; ++frames) {
      CycleFrame frame;
      absl::Status s = (*device)->ReadCycle(absl::Seconds(1), &frame);
      ASSERT_TRUE(s.ok()) << s;
      std::optional<int> buttons;
      for (const StationState& st : frame.stations) {
        if (!st.fresh) continue;
        if (buttons) {
          EXPECT_EQ(st.record.buttons, *buttons) << list << ": a frame mixes cycles";
        }
        buttons = st.record.buttons;
        if (st.record.has_timestamp) {
          EXPECT_EQ(st.record.tracker_time_s, frame.tracker_time_s) << list;
        }
      }
      complete += frame.fresh_stations == 6;
    }
    // The stall split one cycle (its first records completed a frame while the others were
    // still flagged silent); everything else is whole.
    EXPECT_LT(complete, frames) << list;
    EXPECT_GE(complete, frames - 6) << list;
  }
}

TEST(Is900DeviceTest, ReadCycleAllocatesNothing) {
  auto [device_end, tracker_end] = CreateMemoryLinkPair();
  RecordingPoseSource source;
  EmulatorOptions eo;
  eo.rate_hz = 200;
  eo.faults.garbage_probability = 0.2;
  EmulatorThread emulator(eo, source.AsSource(), std::move(tracker_end));
  absl::StatusOr<std::unique_ptr<Is900Device>> device =
      Is900Device::Open(std::move(device_end), FastOptions());
  ASSERT_TRUE(device.ok()) << device.status();
  CycleFrame frame;
  ASSERT_TRUE((*device)->ReadCycle(absl::Seconds(1), &frame).ok());
  int ok = 0;
  uint64_t allocations = 0;
  {
    posecast::testing::AllocationScope scope;
    for (int i = 0; i < 100; ++i) ok += (*device)->ReadCycle(absl::Seconds(1), &frame).ok();
    allocations = scope.allocations();
  }
  EXPECT_EQ(ok, 100);
  EXPECT_EQ(allocations, 0u);
}

TEST(Is900DeviceTest, StreamsOverTcp) {
  const int listener = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(listener, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(listener, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(listen(listener, 1), 0);
  socklen_t len = sizeof(addr);
  getsockname(listener, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);

  RecordingPoseSource source;
  std::unique_ptr<EmulatorThread> emulator;
  std::thread acceptor([&] {
    const int fd = accept(listener, nullptr, nullptr);
    if (fd < 0) return;
    EmulatorOptions eo;
    eo.faults.split_probability = 0.5;
    emulator =
        std::make_unique<EmulatorThread>(eo, source.AsSource(), MakeFdLink(fd, "tcp tracker side"));
  });
  absl::StatusOr<std::unique_ptr<Link>> link = ConnectTcpLink("127.0.0.1", port);
  ASSERT_TRUE(link.ok()) << link.status();
  acceptor.join();
  close(listener);
  absl::StatusOr<std::unique_ptr<Is900Device>> device =
      Is900Device::Open(*std::move(link), FastOptions());
  ASSERT_TRUE(device.ok()) << device.status();
  for (int i = 0; i < 20; ++i) {
    CycleFrame frame;
    ASSERT_TRUE((*device)->ReadCycle(absl::Seconds(1), &frame).ok());
    EXPECT_EQ(frame.fresh_stations, 6);
    ExpectFrameMatchesSource(frame, source, Format::kBinary, Units::kCentimetres);
  }
  ASSERT_TRUE(emulator->Stop().ok());
  EXPECT_THAT(ConnectTcpLink("127.0.0.1", 0).status().message(), HasSubstr("port out of range"));
}

TEST(LinkTest, MemoryLinkReportsAClosedPeer) {
  auto [a, b] = CreateMemoryLinkPair();
  ASSERT_TRUE(a->Write(std::string_view("abc")).ok());
  std::array<uint8_t, 8> buf;
  absl::StatusOr<size_t> n = b->Read(buf, absl::Milliseconds(10));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3u);
  n = b->Read(buf, absl::Milliseconds(10));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 0u);  // timeout
  a.reset();
  EXPECT_EQ(b->Read(buf, absl::Milliseconds(10)).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(b->Write(std::string_view("x")).code(), absl::StatusCode::kUnavailable);
}

TEST(EmulatorTest, ParsesStationFaultsAndRejectsBadOnes) {
  absl::StatusOr<StationFault> f = ParseStationFault("silent:12:2.5:1");
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->kind, StationFault::Kind::kSilent);
  EXPECT_EQ(f->station, 12);
  EXPECT_EQ(f->start_s, 2.5);
  EXPECT_EQ(f->duration_s, 1.0);
  EXPECT_THAT(ParseStationFault("gone:1:0:1").status().message(), HasSubstr("unknown kind"));
  EXPECT_THAT(ParseStationFault("lost:13:0:1").status().message(), HasSubstr("not 1..12"));
  EXPECT_THAT(ParseStationFault("lost:1:0").status().message(), HasSubstr("number of fields"));
  EXPECT_THAT(ParseStationFault("lost:1:0:0").status().message(), HasSubstr("duration"));
}

TEST(EmulatorTest, CountsForbiddenCommandsAndAnswersStatus) {
  auto [host, tracker] = CreateMemoryLinkPair();
  RecordingPoseSource source;
  EmulatorOptions eo;
  eo.later_firmware = true;
  EmulatorThread emulator(eo, source.AsSource(), std::move(tracker));
  ASSERT_TRUE(host->Write(std::string_view("c\r\nW\r\n\x0bxyz\r\nS\r\n")).ok());
  std::string got;
  std::array<uint8_t, 256> buf;
  size_t end = 0;
  std::optional<StatusRecord> status;
  const absl::Time deadline = absl::Now() + absl::Seconds(2);
  while (!(status = FindStatusRecord(got, &end)) && absl::Now() < deadline) {
    absl::StatusOr<size_t> n = host->Read(buf, absl::Milliseconds(50));
    ASSERT_TRUE(n.ok());
    got.append(reinterpret_cast<const char*>(buf.data()), *n);
  }
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->length, 54);
  EXPECT_EQ(status->identification, "posecast IS-900 emulator");
  ASSERT_TRUE(emulator.Stop().ok());
  EXPECT_EQ(emulator.emulator().stats().forbidden_commands.load(), 2u);
  EXPECT_EQ(emulator.emulator().stats().unknown_commands.load(), 1u);
  EXPECT_THAT(emulator.emulator().command_log(), ElementsAre("c", "W", "^K", "xyz", "S"));
}

}  // namespace
}  // namespace posecast::is900
