// VMC tracker input (posecast/agent/vmc_input.h) in process: OSC messages and bundles decode
// to the float32 values sent, every malformed datagram is refused naming its byte offset, the
// serial map's errors name file and line, Unity axes become posecast's by sign flips, and the
// frame assembler makes one frame per bundle (or per round of single messages) with stale and
// unmapped sites invalid and DISCONNECTED.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "posecast/agent/vmc_input.h"

namespace posecast::agent {
namespace {

using ::testing::HasSubstr;

// A tiny OSC encoder of the test's own (big-endian, 4-byte padding), independent of the
// bridge's writer.
struct Osc {
  std::vector<uint8_t> b;
  Osc& Str(const std::string& s) {
    b.insert(b.end(), s.begin(), s.end());
    b.insert(b.end(), 4 - s.size() % 4, 0);
    return *this;
  }
  Osc& U32(uint32_t v) {
    for (int k = 3; k >= 0; --k) b.push_back(static_cast<uint8_t>(v >> (8 * k)));
    return *this;
  }
  Osc& F(float v) { return U32(std::bit_cast<uint32_t>(v)); }
};

std::vector<uint8_t> Tracker(const std::string& address, const std::string& serial,
                             std::array<float, 7> v) {
  Osc o;
  o.Str(address).Str(",sfffffff").Str(serial);
  for (float x : v) o.F(x);
  return o.b;
}

std::vector<uint8_t> Bundle(const std::vector<std::vector<uint8_t>>& elements) {
  Osc o;
  o.Str("#bundle").U32(0).U32(1);
  for (const auto& e : elements) {
    o.U32(static_cast<uint32_t>(e.size()));
    o.b.insert(o.b.end(), e.begin(), e.end());
  }
  return o.b;
}

std::vector<VmcTrackerPose> DecodeAll(const std::vector<uint8_t>& d, absl::Status* status,
                                      std::vector<std::string>* serials) {
  std::vector<VmcTrackerPose> out;
  VmcDecodeCounts counts;
  *status = DecodeVmcDatagram(
      d,
      [&](const VmcTrackerPose& p) {
        out.push_back(p);
        serials->push_back(std::string(p.serial));
      },
      &counts);
  return out;
}

TEST(VmcDecode, MessagesAndNestedBundlesGiveTheFloatsSent) {
  const auto hmd = Tracker("/VMC/Ext/Hmd/Pos", "HMD", {0.5f, 1.7f, -0.25f, 0, 0.6f, 0, 0.8f});
  const auto tra = Tracker("/VMC/Ext/Tra/Pos", "LHR-1", {0.1f, 1.f, 0.2f, 0, 0, 0, 1});
  const auto con = Tracker("/VMC/Ext/Con/Pos", "C", {1e-7f, -3.f, 7.5f, 1, 0, 0, 0});
  Osc other;
  other.Str("/VMC/Ext/T").Str(",f").F(12.5f);
  absl::Status status;
  std::vector<std::string> serials;
  const auto poses = DecodeAll(Bundle({other.b, hmd, Bundle({tra, con})}), &status, &serials);
  ASSERT_TRUE(status.ok()) << status;
  ASSERT_EQ(poses.size(), 3u);
  EXPECT_EQ(serials, (std::vector<std::string>{"HMD", "LHR-1", "C"}));
  EXPECT_EQ(poses[0].device, VmcDevice::kHmd);
  EXPECT_EQ(poses[1].device, VmcDevice::kTracker);
  EXPECT_EQ(poses[2].device, VmcDevice::kController);
  EXPECT_EQ(poses[0].position[1], 1.7f);
  EXPECT_EQ(poses[0].rotation_xyzw[1], 0.6f);
  EXPECT_EQ(poses[2].position[0], 1e-7f);
  VmcDecodeCounts counts;
  ASSERT_TRUE(DecodeVmcDatagram(
                  Bundle({other.b, hmd}), [](const VmcTrackerPose&) {}, &counts)
                  .ok());
  EXPECT_EQ(counts.bundles, 1u);
  EXPECT_EQ(counts.messages, 2u);
  EXPECT_EQ(counts.ignored_messages, 1u);
  EXPECT_EQ(counts.tracker_messages, 1u);
}

TEST(VmcDecode, MalformedDatagramsAreRefusedNamingTheByte) {
  const auto good = Tracker("/VMC/Ext/Tra/Pos", "S", {1, 2, 3, 0, 0, 0, 1});
  struct Case {
    std::vector<uint8_t> bytes;
    std::string message;
  };
  std::vector<uint8_t> truncated(good.begin(), good.end() - 4);
  std::vector<uint8_t> unterminated = {'/', 'a', 'b', 'c'};
  std::vector<uint8_t> odd(good.begin(), good.end() - 1);
  Osc wrong_tags;
  wrong_tags.Str("/VMC/Ext/Tra/Pos").Str(",sfff").Str("S").F(1).F(2).F(3);
  Osc bad_size;
  bad_size.Str("#bundle").U32(0).U32(1).U32(1000);
  Osc no_slash;
  no_slash.Str("abc").Str(",");
  std::vector<uint8_t> deep = good;
  for (int k = 0; k < kMaxVmcBundleDepth + 1; ++k) deep = Bundle({deep});
  const std::vector<Case> cases = {
      {truncated, "VMC datagram byte 60: expected a float argument (4 bytes)"},
      {unterminated, "VMC datagram byte 0: expected an OSC address (a NUL-terminated OSC string)"},
      {odd, "OSC packets are multiples of 4"},
      {wrong_tags.b,
       "expected the type tags \",sfffffff\" (serial, position, rotation x y z w), "
       "got \",sfff\""},
      {bad_size.b, "VMC datagram byte 20: a bundle element of 1000 bytes (does not fit)"},
      {no_slash.b, "expected an OSC address starting with '/'"},
      {deep, "bundles nested deeper than 8"},
      {{}, "empty OSC packet"},
  };
  for (const Case& c : cases) {
    absl::Status status;
    std::vector<std::string> serials;
    DecodeAll(c.bytes, &status, &serials);
    EXPECT_FALSE(status.ok()) << c.message;
    EXPECT_THAT(status.message(), HasSubstr(c.message));
  }
}

TEST(VmcDecode, UnityAxesBecomePosecastsBySignFlips) {
  VmcTrackerPose p;
  p.position = {0.25f, 1.5f, -0.75f};
  p.rotation_xyzw = {0.1f, 0.2f, 0.3f, 0.927362f};
  const SiteReading r = SiteReadingFromVmc(p);
  EXPECT_TRUE(r.position_valid && r.orientation_valid);
  EXPECT_EQ(r.position_m, Eigen::Vector3d(-0.25, 1.5, -0.75));
  EXPECT_EQ(r.orientation.w(), double{0.927362f});
  EXPECT_EQ(r.orientation.x(), double{0.1f});
  EXPECT_EQ(r.orientation.y(), -double{0.2f});
  EXPECT_EQ(r.orientation.z(), -double{0.3f});
  // A rotated point agrees: converting the point and the rotation commutes with rotating.
  const Eigen::Quaterniond unity(double{0.927362f}, 0.1f, 0.2f, 0.3f);
  const Eigen::Vector3d v(0.3, -0.1, 0.8), u(-0.3, -0.1, 0.8);
  const Eigen::Vector3d turned = unity.normalized() * u;
  EXPECT_LT((r.orientation.normalized() * v - Eigen::Vector3d(-turned.x(), turned.y(), turned.z()))
                .norm(),
            1e-12);
  p.rotation_xyzw = {0, 0, 0, 0};
  EXPECT_FALSE(SiteReadingFromVmc(p).orientation_valid);
  p.position = {std::nanf(""), 0, 0};
  EXPECT_FALSE(SiteReadingFromVmc(p).position_valid);
}

TEST(VmcTrackerMapTest, ParsesAndRefusesNamingTheLine) {
  absl::StatusOr<VmcTrackerMap> map =
      VmcTrackerMap::Parse("# serial site\nHMD head\n  LHR-1\tTorso  # strap\n", "t.map");
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->SiteOf("HMD"), SensorSite::kHead);
  EXPECT_EQ(map->SiteOf("LHR-1"), SensorSite::kTorso);
  EXPECT_EQ(map->SiteOf("LHR-2"), std::nullopt);
  EXPECT_EQ(map->SerialOf(SensorSite::kTorso), "LHR-1");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"HMD\n", "t.map:1: expected '<serial> <site>', got 'HMD'"},
      {"HMD head\nX nose\n", "t.map:2: unknown site 'nose' (expected one of head, torso"},
      {"HMD head\nHMD torso\n", "t.map:2: serial 'HMD' is already mapped on line 1"},
      {"A head\nB head\n", "t.map:2: site head is already mapped on line 1"},
      {"# nothing\n", "t.map: no assignment"},
  };
  for (const auto& [text, message] : bad) {
    absl::StatusOr<VmcTrackerMap> m = VmcTrackerMap::Parse(text, "t.map");
    ASSERT_FALSE(m.ok()) << text;
    EXPECT_THAT(m.status().message(), HasSubstr(message));
  }
}

class AssemblerTest : public ::testing::Test {
 protected:
  VmcFrameAssembler Make() {
    return VmcFrameAssembler(*VmcTrackerMap::Parse("HMD head\nT torso\nLA left_ankle\n", "m"),
                             std::chrono::milliseconds(100));
  }
  std::vector<uint8_t> At(const std::string& serial, float x) {
    return Tracker("/VMC/Ext/Tra/Pos", serial, {x, 1, 0, 0, 0, 0, 1});
  }
};

TEST_F(AssemblerTest, ABundleIsOneFrameWithUnmappedSitesDisconnected) {
  VmcFrameAssembler a = Make();
  TrackedFrame f;
  ASSERT_TRUE(a.Feed(Bundle({At("HMD", 1), At("T", 2), At("nobody", 9)}), 5'000'000'000, &f));
  EXPECT_EQ(f.t_capture_ns, 5'000'000'000);
  EXPECT_TRUE(f.site(SensorSite::kHead).position_valid);
  EXPECT_EQ(f.site(SensorSite::kHead).position_m.x(), -1.0);
  EXPECT_EQ(f.site(SensorSite::kTorso).position_m.x(), -2.0);
  EXPECT_EQ(f.status[static_cast<int>(SensorSite::kTorso)], TrackerStatus::kOk);
  // Mapped but never heard, and not mapped at all: invalid, DISCONNECTED.
  for (SensorSite s : {SensorSite::kLeftAnkle, SensorSite::kLeftHand, SensorSite::kRightAnkle}) {
    EXPECT_FALSE(f.site(s).position_valid || f.site(s).orientation_valid);
    EXPECT_EQ(f.status[static_cast<int>(s)], TrackerStatus::kDisconnected);
  }
  EXPECT_EQ(a.counts().unknown_serials, 1u);
  EXPECT_EQ(a.counts().frames, 1u);
  // A bundle with nothing mapped makes no frame.
  EXPECT_FALSE(a.Feed(Bundle({At("nobody", 1)}), 5'010'000'000, &f));
}

TEST_F(AssemblerTest, ASiteGoesStaleWhenItsTrackerStopsArriving) {
  VmcFrameAssembler a = Make();
  TrackedFrame f;
  ASSERT_TRUE(a.Feed(Bundle({At("HMD", 1), At("T", 2)}), 1'000'000'000, &f));
  // 100 ms later only the head arrives: the torso is still live (exactly at the limit)…
  ASSERT_TRUE(a.Feed(Bundle({At("HMD", 3)}), 1'100'000'000, &f));
  EXPECT_TRUE(f.site(SensorSite::kTorso).position_valid);
  EXPECT_EQ(f.site(SensorSite::kTorso).position_m.x(), -2.0);
  // …and 1 ns past it, not.
  ASSERT_TRUE(a.Feed(Bundle({At("HMD", 4)}), 1'100'000'001, &f));
  EXPECT_FALSE(f.site(SensorSite::kTorso).position_valid);
  EXPECT_EQ(f.status[static_cast<int>(SensorSite::kTorso)], TrackerStatus::kDisconnected);
  EXPECT_EQ(f.site(SensorSite::kHead).position_m.x(), -4.0);
}

TEST_F(AssemblerTest, SingleMessagesMakeAFrameWhenASerialRepeats) {
  VmcFrameAssembler a = Make();
  TrackedFrame f;
  EXPECT_FALSE(a.Feed(At("HMD", 1), 1'000'000'000, &f));
  EXPECT_FALSE(a.Feed(At("T", 2), 1'001'000'000, &f));
  EXPECT_FALSE(a.Feed(At("LA", 3), 1'002'000'000, &f));
  // The head again: the previous round is a frame, without this message.
  ASSERT_TRUE(a.Feed(At("HMD", 10), 1'010'000'000, &f));
  EXPECT_EQ(f.site(SensorSite::kHead).position_m.x(), -1.0);
  EXPECT_EQ(f.site(SensorSite::kLeftAnkle).position_m.x(), -3.0);
  EXPECT_FALSE(a.Feed(At("T", 11), 1'011'000'000, &f));
  ASSERT_TRUE(a.Feed(At("T", 12), 1'012'000'000, &f));
  EXPECT_EQ(f.site(SensorSite::kHead).position_m.x(), -10.0);
  EXPECT_EQ(f.site(SensorSite::kTorso).position_m.x(), -11.0);
  EXPECT_EQ(a.counts().frames, 2u);
}

// A tracker that is heard but sends neither a usable position nor rotation is NOT_TRACKING (the
// fuzzer's find: it was OK with both flags false).
TEST_F(AssemblerTest, ATrackerWithUnusableValuesIsNotTracking) {
  VmcFrameAssembler a = Make();
  TrackedFrame f;
  ASSERT_TRUE(a.Feed(
      Bundle({Tracker("/VMC/Ext/Hmd/Pos", "HMD", {std::nanf(""), 0, 0, 0, 0, 0, 0}), At("T", 2)}),
      1'000'000'000, &f));
  EXPECT_FALSE(f.site(SensorSite::kHead).position_valid ||
               f.site(SensorSite::kHead).orientation_valid);
  EXPECT_EQ(f.status[static_cast<int>(SensorSite::kHead)], TrackerStatus::kNotTracking);
  EXPECT_EQ(f.status[static_cast<int>(SensorSite::kTorso)], TrackerStatus::kOk);
}

TEST_F(AssemblerTest, ABadDatagramIsCountedAndItsGoodPartKept) {
  VmcFrameAssembler a = Make();
  TrackedFrame f;
  std::vector<uint8_t> d = Bundle({At("HMD", 1), At("T", 2)});
  d.resize(d.size() -
           8);  // the torso message loses its last float: the bundle element no longer fits
  absl::Status error;
  EXPECT_TRUE(a.Feed(d, 1'000'000'000, &f, &error));
  EXPECT_FALSE(error.ok());
  EXPECT_THAT(error.message(), HasSubstr("does not fit"));
  EXPECT_EQ(a.counts().bad_datagrams, 1u);
  EXPECT_TRUE(f.site(SensorSite::kHead).position_valid);
  EXPECT_FALSE(f.site(SensorSite::kTorso).position_valid);
}

}  // namespace
}  // namespace posecast::agent
