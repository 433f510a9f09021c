// The HID source through the link-time fake of hidapi: enumeration by VID/PID, opening by path,
// reports → frames, timeouts, errors, lost and malformed reports.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fake_hidapi.h"
#include "posecast/agent/hid_source.h"
#include "posecast/agent/reopening_source.h"

namespace posecast::agent {
namespace {

using std::chrono::milliseconds;
using ::testing::HasSubstr;
using Step = fake_hid::ReadStep;

constexpr uint16_t kVid = 0x1234;
constexpr uint16_t kPid = 0x0abc;

// A transform the test can check: swap x and y, metres kept.
void SwapXy(Eigen::Vector3d* p, Eigen::Quaterniond* q) {
  std::swap((*p)[0], (*p)[1]);
  *q = Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY())) * *q;
}

Step ReportStep(int station, uint16_t counter, uint8_t status = 200, double x = 0.0,
                uint32_t device_time_us = 0) {
  HidSample s;
  s.device_time_us = device_time_us;
  s.station = station;
  s.counter = counter;
  s.tracking_status = status;
  s.position_tracker_m = Eigen::Vector3d(x + station, 0.5, -1.0);
  std::array<uint8_t, kHidPayloadBytes + 1> buffer{};
  const size_t n = EncodeHidReport(s, HidReportFormat{}, buffer);
  return Step{Step::kReport, std::vector<uint8_t>(buffer.begin(), buffer.begin() + n)};
}

class HidSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    fake_hid::Reset();
    fake_hid::AddDevice(0x9999, 0x0001, "/dev/hidraw0", "other");
    fake_hid::AddDevice(kVid, kPid, "/dev/hidraw3", "A1");
    fake_hid::AddDevice(kVid, kPid, "/dev/hidraw4", "A2");
  }
  HidSourceOptions Options(const std::string& path = "") {
    HidSourceOptions o;
    o.vendor_id = kVid;
    o.product_id = kPid;
    o.path = path;
    o.to_server = SwapXy;
    return o;
  }
};

TEST_F(HidSourceTest, EnumeratesByVidPid) {
  auto devices = HidDevice::Enumerate(kVid, kPid);
  ASSERT_TRUE(devices.ok());
  ASSERT_EQ(devices->size(), 2u);
  EXPECT_EQ((*devices)[0].path, "/dev/hidraw3");
  EXPECT_EQ((*devices)[1].serial, "A2");
  EXPECT_EQ((*devices)[0].product, "fake tracker");
  EXPECT_EQ(HidDevice::Enumerate(0, 0)->size(), 3u);
}

TEST_F(HidSourceTest, OpensTheFirstMatchOrTheGivenPath) {
  auto first = HidSource::Open(Options());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_THAT((*first)->Describe(), HasSubstr("1234:0abc at /dev/hidraw3"));
  auto second = HidSource::Open(Options("/dev/hidraw4"));
  ASSERT_TRUE(second.ok());
  EXPECT_THAT((*second)->Describe(), HasSubstr("/dev/hidraw4"));
  EXPECT_EQ(fake_hid::opens(), 2);
  first->reset();
  EXPECT_EQ(fake_hid::closes(), 1);
}

TEST_F(HidSourceTest, NoMatchingOrUnopenableDeviceIsAClearError) {
  HidSourceOptions o = Options();
  o.product_id = 0x7777;
  auto none = HidSource::Open(o);
  ASSERT_FALSE(none.ok());
  EXPECT_THAT(none.status().message(), HasSubstr("no HID device 1234:7777 (0 matching VID:PID)"));
  EXPECT_THAT(HidSource::Open(Options("/dev/hidraw9")).status().message(),
              HasSubstr("no HID device 1234:0abc at /dev/hidraw9"));
  fake_hid::MakeUnopenable("/dev/hidraw3");
  auto denied = HidSource::Open(Options());
  ASSERT_FALSE(denied.ok());
  EXPECT_THAT(denied.status().message(), HasSubstr("/dev/hidraw3: hid_open_path failed"));
}

TEST_F(HidSourceTest, ReportsBecomeTransformedSixSiteFrames) {
  std::vector<Step> steps;
  for (int station = 1; station <= 6; ++station) steps.push_back(ReportStep(station, 10));
  fake_hid::Script("/dev/hidraw3", steps);
  auto source = HidSource::Open(Options());
  ASSERT_TRUE(source.ok());
  TrackedFrame frame;
  auto r = (*source)->Next(milliseconds(250), &frame);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(*r, ReadResult::kFrame);
  EXPECT_EQ(fake_hid::reads(), 6);
  EXPECT_LE(fake_hid::last_read_timeout_ms(), 250);
  for (int s = 0; s < kNumSensorSites; ++s) {
    // Station s+1 sent x = s+1, y = 0.5 (to 0.1 mm); the transform swapped them.
    EXPECT_NEAR(frame.sites[s].position_m.x(), 0.5, 1e-9);
    EXPECT_NEAR(frame.sites[s].position_m.y(), s + 1.0, 1e-9);
    EXPECT_TRUE(frame.sites[s].position_valid);
    EXPECT_TRUE(frame.sites[s].orientation_valid);
    EXPECT_NEAR(frame.sites[s].orientation.angularDistance(
                    Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()))),
                0.0, 1e-9);
    EXPECT_EQ(frame.status[s], TrackerStatus::kOk);
  }
  EXPECT_GT(frame.t_capture_ns, 0);
}

TEST_F(HidSourceTest, TimeoutsStatusLostAndBadReports) {
  std::vector<Step> steps = {Step{Step::kTimeout, {}}};
  for (int station = 1; station <= 6; ++station) {
    steps.push_back(ReportStep(station, 1, station == 5 ? 0 : (station == 6 ? 10 : 200)));
  }
  steps.push_back(Step{Step::kReport, {0x01, 0x03}});  // too short: skipped and counted
  steps.push_back(ReportStep(1, 4));                   // counter 1 → 4: two lost
  fake_hid::Script("/dev/hidraw3", steps);
  auto source = HidSource::Open(Options());
  ASSERT_TRUE(source.ok());
  TrackedFrame frame;
  EXPECT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kTimeout);
  ASSERT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kFrame);
  EXPECT_EQ(frame.status[4], TrackerStatus::kNotTracking);  // station 5, status 0
  EXPECT_FALSE(frame.sites[4].position_valid);
  EXPECT_TRUE(frame.sites[4].orientation_valid);
  EXPECT_EQ(frame.status[5], TrackerStatus::kDegraded);  // status 10
  EXPECT_TRUE(frame.sites[5].position_valid);
  // Station 1 again, then silence: the partial frame is flushed on the timeout.
  ASSERT_EQ(*(*source)->Next(milliseconds(10), &frame), ReadResult::kFrame);
  EXPECT_EQ(frame.status[1], TrackerStatus::kDisconnected);
  EXPECT_EQ(frame.status[0], TrackerStatus::kOk);
  const SourceCounters c = (*source)->counters();
  EXPECT_EQ(c.at("reports"), 8u);
  EXPECT_EQ(c.at("bad_reports"), 1u);
  EXPECT_EQ(c.at("lost_reports"), 2u);
  EXPECT_EQ(c.at("incomplete_frames"), 1u);
}

TEST_F(HidSourceTest, AReadErrorIsFatalAndNamesTheDevice) {
  fake_hid::Script("/dev/hidraw3", {ReportStep(1, 1), Step{Step::kError, {}}});
  auto source = HidSource::Open(Options());
  ASSERT_TRUE(source.ok());
  TrackedFrame frame;
  auto r = (*source)->Next(milliseconds(10), &frame);
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(r.status().message(),
              HasSubstr("/dev/hidraw3: hid_read_timeout failed: device disconnected (fake)"));
}

// What the agent does with the error above: the device is closed, opened again (found again by
// VID/PID) and read from where it left off.
TEST_F(HidSourceTest, AnUnpluggedDeviceIsOpenedAgainByTheAgent) {
  std::vector<Step> steps;
  for (int station = 1; station <= 6; ++station) steps.push_back(ReportStep(station, 1, 200, 0.0));
  steps.push_back(Step{Step::kError, {}});
  for (int station = 1; station <= 6; ++station) steps.push_back(ReportStep(station, 2, 200, 5.0));
  fake_hid::Script("/dev/hidraw3", steps);
  auto first = HidSource::Open(Options());
  ASSERT_TRUE(first.ok()) << first.status();
  ReopenOptions options;
  options.initial_backoff = milliseconds(1);
  options.max_backoff = milliseconds(10);
  std::vector<std::string> log;
  options.log = [&](const std::string& line) { log.push_back(line); };
  ReopeningSource source(*std::move(first), MakeOpener(&HidSource::Open, Options()), options);
  std::vector<double> xs;  // site 0's y after the swap: the report's x
  TrackedFrame frame;
  for (int i = 0; i < 200 && xs.size() < 2; ++i) {
    auto r = source.Next(milliseconds(10), &frame);
    ASSERT_TRUE(r.ok()) << r.status();
    if (*r == ReadResult::kFrame) xs.push_back(frame.sites[0].position_m.y());
  }
  ASSERT_EQ(xs.size(), 2u) << ::testing::PrintToString(log);
  EXPECT_NEAR(xs[0], 1.0, 1e-9);
  EXPECT_NEAR(xs[1], 6.0, 1e-9);  // from the device opened again
  EXPECT_EQ(fake_hid::opens(), 2);
  EXPECT_EQ(fake_hid::closes(), 1);
  ASSERT_EQ(log.size(), 2u);
  EXPECT_THAT(log[0], HasSubstr("link lost: /dev/hidraw3: hid_read_timeout failed: device "
                                "disconnected (fake)"));
  EXPECT_THAT(log[1], HasSubstr("link open again"));
  EXPECT_EQ(source.counters().at("link_reopens"), 1u);
}

// 120 cycles at 60 Hz whose device clock wraps after one second (u32 microseconds), read with
// 5–9 ms of arrival latency jitter: the capture times follow the device clock (a steady 16.667 ms
// apart, across the wrap), not the jittery arrivals; --arrival-time gives the arrivals.
TEST_F(HidSourceTest, CaptureTimesFollowTheDeviceClockNotTheArrivalJitter) {
  constexpr int kCycles = 120;
  constexpr uint32_t kStartUs = 0xffffffffu - 1'000'000u;  // wraps at cycle 60
  std::vector<Step> steps;
  std::vector<int64_t> arrivals;  // injected steady clock, one reading per report
  uint64_t jitter = 12345;
  for (int k = 0; k < kCycles; ++k) {
    const int64_t device_us = int64_t{k} * 1'000'000 / 60;
    for (int station = 1; station <= 6; ++station) {
      steps.push_back(ReportStep(station, static_cast<uint16_t>(k), 200, 0.0,
                                 static_cast<uint32_t>(kStartUs + device_us)));
      jitter = jitter * 6364136223846793005ull + 1442695040888963407ull;
      const int64_t late_us = 5000 + static_cast<int64_t>((jitter >> 33) % 4000);
      arrivals.push_back(int64_t{1'000'000'000'000} + (device_us + late_us + station * 50) * 1000);
    }
  }
  const auto run = [&](bool device_time) {
    fake_hid::Reset();
    fake_hid::AddDevice(kVid, kPid, "/dev/hidraw3", "A1");
    fake_hid::Script("/dev/hidraw3", steps);
    HidSourceOptions o = Options();
    o.device_time = device_time;
    size_t next = 0;
    o.steady_now_ns = [&] { return arrivals.at(next++); };
    auto source = HidSource::Open(o);
    EXPECT_TRUE(source.ok()) << source.status();
    std::vector<int64_t> captures;
    TrackedFrame frame;
    for (int i = 0; i < 4 * kCycles && captures.size() < size_t{kCycles}; ++i) {
      auto r = (*source)->Next(milliseconds(10), &frame);
      EXPECT_TRUE(r.ok()) << r.status();
      if (r.ok() && *r == ReadResult::kFrame) captures.push_back(frame.t_capture_ns);
    }
    EXPECT_EQ(captures.size(), size_t{kCycles});
    EXPECT_THAT((*source)->Describe(),
                HasSubstr(device_time ? "(device clock)" : "(arrival times)"));
    EXPECT_EQ((*source)->counters().at("clock_resets"), 0u);
    return captures;
  };
  const std::vector<int64_t> mapped = run(true);
  const std::vector<int64_t> arrived = run(false);
  ASSERT_EQ(mapped.size(), size_t{kCycles});
  ASSERT_EQ(arrived.size(), size_t{kCycles});
  double worst_mapped = 0, worst_arrival = 0;
  for (int k = 21; k < kCycles; ++k) {  // once the fit has 20 cycles
    const double period_ns = 1e9 / 60;
    worst_mapped = std::max(worst_mapped, std::abs((mapped[k] - mapped[k - 1]) - period_ns));
    worst_arrival = std::max(worst_arrival, std::abs((arrived[k] - arrived[k - 1]) - period_ns));
  }
  EXPECT_LT(worst_mapped, 0.5e6) << "ns";  // the device clock's spacing, wrap included
  EXPECT_GT(worst_arrival, 2e6) << "ns";   // the jitter the mapping removed
  // The arrival times are the station 1 arrivals themselves (shifted to the Unix epoch).
  EXPECT_EQ(arrived[1] - arrived[0], arrivals[6] - arrivals[0]);
  // The mapping keeps the mean latency (fitted against arrivals): within the jitter band.
  const double offset_ms = (mapped[kCycles - 1] - arrived[kCycles - 1]) * 1e-6;
  EXPECT_GT(offset_ms, -4.5);
  EXPECT_LT(offset_ms, 4.5);
}

}  // namespace
}  // namespace posecast::agent
