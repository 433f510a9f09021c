// Station → site mapping files and boresight values.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "posecast/agent/boresight.h"
#include "posecast/core/station_map.h"

namespace posecast::agent {
namespace {

using ::testing::HasSubstr;

constexpr double kTight = 1e-12;

TEST(StationMapTest, DefaultIsOneToSixInSiteOrder) {
  const StationMap map = StationMap::Default();
  EXPECT_EQ(map.SiteOf(1), SensorSite::kHead);
  EXPECT_EQ(map.SiteOf(2), SensorSite::kTorso);
  EXPECT_EQ(map.SiteOf(3), SensorSite::kLeftHand);
  EXPECT_EQ(map.SiteOf(4), SensorSite::kRightHand);
  EXPECT_EQ(map.SiteOf(5), SensorSite::kLeftAnkle);
  EXPECT_EQ(map.SiteOf(6), SensorSite::kRightAnkle);
  EXPECT_EQ(map.SiteOf(7), std::nullopt);
  EXPECT_EQ(map.SiteOf(0), std::nullopt);
  EXPECT_EQ(map.StationOf(SensorSite::kRightAnkle), 6);
}

TEST(StationMapTest, ParsesCommentsBlankLinesAndAnyOrder) {
  auto map = StationMap::Parse(
      "# swapped hands, ankles on 9 and C\n\n 4 left_hand\n3 RIGHT_HAND  # comment\n"
      "1\thead\n2 torso\n9 left_ankle\n12 right_ankle\n",
      "map.txt");
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->SiteOf(4), SensorSite::kLeftHand);
  EXPECT_EQ(map->SiteOf(3), SensorSite::kRightHand);
  EXPECT_EQ(map->SiteOf(12), SensorSite::kRightAnkle);
  EXPECT_EQ(map->StationOf(SensorSite::kLeftAnkle), 9);
  EXPECT_EQ(map->SiteOf(5), std::nullopt);
}

TEST(StationMapTest, SitesLeftOutHaveNoStation) {
  auto map = StationMap::Parse("1 head\n", "m");
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->StationOf(SensorSite::kTorso), std::nullopt);
  EXPECT_EQ(map->SiteOf(2), std::nullopt);
}

TEST(StationMapTest, ToTextRoundTrips) {
  auto map = StationMap::Parse("7 torso\n1 head\n", "m");
  ASSERT_TRUE(map.ok());
  auto again = StationMap::Parse(map->ToText(), "again");
  ASSERT_TRUE(again.ok()) << again.status();
  for (int station = 1; station <= kMaxStations; ++station) {
    EXPECT_EQ(again->SiteOf(station), map->SiteOf(station)) << station;
  }
}

TEST(StationMapTest, ErrorsNameFileLineAndWhat) {
  struct Case {
    const char* text;
    const char* message;
  } cases[] = {
      {"1 head\n13 torso\n", "m.txt:2: station must be a number 1-12, got '13'"},
      {"0 head\n", "m.txt:1: station must be a number 1-12, got '0'"},
      {"x head\n", "m.txt:1: station must be a number 1-12, got 'x'"},
      {"1 elbow\n", "m.txt:1: unknown site 'elbow' (expected one of head, torso, left_hand"},
      {"1 head\n1 torso\n", "m.txt:2: station 1 already assigned on line 1"},
      {"1 head\n2 head\n", "m.txt:2: site head already has a station (line 1)"},
      {"1 head torso\n", "m.txt:1: expected '<station 1-12> <site>', got '1 head torso'"},
      {"# nothing\n", "m.txt: no station assignment"},
  };
  for (const Case& c : cases) {
    auto map = StationMap::Parse(c.text, "m.txt");
    ASSERT_FALSE(map.ok()) << c.text;
    EXPECT_THAT(map.status().message(), HasSubstr(c.message)) << c.text;
  }
}

TEST(StationMapTest, ReadNamesAMissingFile) {
  auto map = StationMap::Read("/nonexistent/map.txt");
  ASSERT_FALSE(map.ok());
  EXPECT_THAT(map.status().message(), HasSubstr("/nonexistent/map.txt"));
}

TrackedFrame FrameWithTorso(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  TrackedFrame f;
  for (SiteReading& s : f.sites) {
    s.position_m = Eigen::Vector3d(1.0, 1.5, 2.0);
    s.orientation = Eigen::Quaterniond::Identity();
  }
  f.site(SensorSite::kTorso).position_m = p;
  f.site(SensorSite::kTorso).orientation = q;
  return f;
}

TEST(BoresightTest, ZeroesHeadingAndFloorPositionKeepingHeight) {
  const double yaw = 0.7;
  const Eigen::Quaterniond heading(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()));
  // The torso is tilted forward too: the tilt (swing) must survive, only the yaw is removed.
  const Eigen::Quaterniond tilt(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
  TrackedFrame frame = FrameWithTorso(Eigen::Vector3d(2.0, 1.2, -3.0), heading * tilt);
  Boresight boresight;
  ASSERT_TRUE(boresight.Capture(frame));
  EXPECT_NEAR(boresight.heading().angularDistance(heading), 0.0, 1e-9);
  EXPECT_TRUE(boresight.origin_m().isApprox(Eigen::Vector3d(2.0, 0.0, -3.0), kTight));

  boresight.Apply(&frame);
  const SiteReading& torso = frame.site(SensorSite::kTorso);
  EXPECT_TRUE(torso.position_m.isApprox(Eigen::Vector3d(0.0, 1.2, 0.0), kTight))
      << torso.position_m.transpose();
  EXPECT_NEAR(torso.orientation.angularDistance(tilt), 0.0, 1e-9);
  // Another site: p' = R⁻¹ (p − p0).
  const Eigen::Vector3d expected =
      heading.conjugate() * (Eigen::Vector3d(1.0, 1.5, 2.0) - Eigen::Vector3d(2.0, 0.0, -3.0));
  EXPECT_TRUE(frame.site(SensorSite::kHead).position_m.isApprox(expected, kTight));
  EXPECT_NEAR(frame.site(SensorSite::kHead).orientation.angularDistance(heading.conjugate()), 0.0,
              1e-9);
}

TEST(BoresightTest, InactiveIsIdentityAndNeedsAValidReference) {
  TrackedFrame frame =
      FrameWithTorso(Eigen::Vector3d(2.0, 1.2, -3.0),
                     Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitY())));
  const TrackedFrame before = frame;
  Boresight boresight;
  boresight.Apply(&frame);
  EXPECT_EQ(frame.site(SensorSite::kTorso).position_m, before.site(SensorSite::kTorso).position_m);

  frame.site(SensorSite::kTorso).orientation_valid = false;
  EXPECT_FALSE(boresight.Capture(frame));
  EXPECT_FALSE(boresight.active());

  BoresightOptions position_only;
  position_only.heading = false;
  Boresight positional(position_only);
  ASSERT_TRUE(positional.Capture(frame));
  positional.Apply(&frame);
  EXPECT_TRUE(
      frame.site(SensorSite::kTorso).position_m.isApprox(Eigen::Vector3d(0, 1.2, 0), kTight));
  EXPECT_NEAR(frame.site(SensorSite::kTorso)
                  .orientation.angularDistance(before.site(SensorSite::kTorso).orientation),
              0.0, 1e-12);
}

TEST(BoresightTest, TwistAboutYIgnoresSwingAndHandlesTheDegenerateCase) {
  for (double yaw : {-3.0, -1.0, 0.0, 0.5, 2.9}) {
    const Eigen::Quaterniond h(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()));
    const Eigen::Quaterniond swing(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 0, 1).normalized()));
    // swing-twist: q = swing · twist has twist exactly h only when the swing axis ⟂ Y.
    const Eigen::Quaterniond twist = TwistAboutY(swing * h);
    EXPECT_NEAR(twist.norm(), 1.0, kTight);
    EXPECT_NEAR(twist.x(), 0.0, kTight);
    EXPECT_NEAR(twist.z(), 0.0, kTight);
    const Eigen::Quaterniond rest = swing * h * twist.conjugate();
    // What remains has no rotation about Y (its y component vanishes).
    EXPECT_NEAR(rest.y(), 0.0, 1e-9) << yaw;
  }
  const Eigen::Quaterniond half_turn_x(0.0, 1.0, 0.0, 0.0);
  EXPECT_TRUE(TwistAboutY(half_turn_x).isApprox(Eigen::Quaterniond::Identity()));
}

}  // namespace
}  // namespace posecast::agent
