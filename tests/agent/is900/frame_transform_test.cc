#include "posecast/is900/frame_transform.h"

#include <gtest/gtest.h>

#include <random>

#include "agent/is900/is900_test_util.h"
#include "posecast/core/procedural.h"
#include "posecast/core/sensor_model.h"
#include "posecast/is900/simulator.h"

namespace posecast::is900 {
namespace {

constexpr double kTol = 1e-12;

TEST(FrameTransformTest, AxisMapIsTheDocumentedRightHandedRotation) {
  const Eigen::Matrix3d m = TrackerToServerAxes();
  EXPECT_NEAR(m.determinant(), 1.0, kTol);
  EXPECT_TRUE((m * m.transpose()).isIdentity(kTol));
  Pose forward{Eigen::Vector3d(1, 0, 0), Eigen::Quaterniond::Identity()};
  EXPECT_TRUE(TrackerToServer(forward).position_m.isApprox(Eigen::Vector3d(0, 0, 1), kTol));
  Pose right{Eigen::Vector3d(0, 1, 0), Eigen::Quaterniond::Identity()};
  EXPECT_TRUE(TrackerToServer(right).position_m.isApprox(Eigen::Vector3d(-1, 0, 0), kTol));
  Pose down{Eigen::Vector3d(0, 0, 2.5), Eigen::Quaterniond::Identity()};
  EXPECT_TRUE(TrackerToServer(down).position_m.isApprox(Eigen::Vector3d(0, -2.5, 0), kTol));
  // Identity stays identity; a yaw about tracker Z (down) is a rotation about server −Y.
  EXPECT_LT(
      testing::QuatAngle(TrackerToServer(forward).orientation, Eigen::Quaterniond::Identity()),
      1e-9);
  Pose yaw{Eigen::Vector3d::Zero(),
           Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()))};
  EXPECT_LT(
      testing::QuatAngle(TrackerToServer(yaw).orientation,
                         Eigen::Quaterniond(Eigen::AngleAxisd(0.7, -Eigen::Vector3d::UnitY()))),
      1e-9);
  // The origin offset: the tracker origin on a ceiling 3 m up.
  TrackerFrame ceiling;
  ceiling.origin_server_m = Eigen::Vector3d(0, 3, 0);
  EXPECT_TRUE(TrackerToServer(down, ceiling).position_m.isApprox(Eigen::Vector3d(0, 0.5, 0), kTol));
}

TEST(FrameTransformTest, RoundTripsRandomPoses) {
  std::mt19937_64 rng(3);
  TrackerFrame frame;
  frame.origin_server_m = Eigen::Vector3d(0.5, 2.8, -1.0);
  for (int i = 0; i < 200; ++i) {
    const StationSample s = testing::RandomSample(rng, 1, 0);
    const Pose tracker{s.position_m, s.orientation};
    const Pose back = ServerToTracker(TrackerToServer(tracker, frame), frame);
    EXPECT_TRUE(back.position_m.isApprox(tracker.position_m, 1e-12));
    EXPECT_LT(testing::QuatAngle(back.orientation, tracker.orientation), 1e-7);
    // Relative geometry is preserved: a point fixed in the station frame maps consistently.
    const Eigen::Vector3d local(0.1, -0.2, 0.3);
    const Pose server = TrackerToServer(tracker, frame);
    const Eigen::Vector3d via_tracker =
        TrackerToServer(Pose{tracker.position_m + tracker.orientation * local, tracker.orientation},
                        frame)
            .position_m;
    const Eigen::Vector3d m_local = TrackerToServerAxes() * local;
    EXPECT_TRUE(via_tracker.isApprox(server.position_m + server.orientation * m_local, 1e-9));
  }
}

TEST(FrameTransformTest, DefaultWiring) {
  EXPECT_EQ(DefaultStationForSite(SensorSite::kHead), 1);
  EXPECT_EQ(DefaultStationForSite(SensorSite::kTorso), 2);
  EXPECT_EQ(DefaultStationForSite(SensorSite::kLeftHand), 3);
  EXPECT_EQ(DefaultStationForSite(SensorSite::kRightHand), 4);
  EXPECT_EQ(DefaultStationForSite(SensorSite::kLeftAnkle), 5);
  EXPECT_EQ(DefaultStationForSite(SensorSite::kRightAnkle), 6);
  for (SensorSite site : kAllSensorSites) {
    EXPECT_EQ(DefaultSiteForStation(DefaultStationForSite(site)), site);
  }
  EXPECT_FALSE(DefaultSiteForStation(7).has_value());
  EXPECT_FALSE(DefaultSiteForStation(0).has_value());
}

// The motion source gives, at whole frames, exactly the sensor model's site poses expressed in
// the tracker frame.
TEST(MotionPoseSourceTest, MatchesTheSensorModelInTheTrackerFrame) {
  ProceduralOptions po;
  po.seconds_per_sequence = 2.0;
  po.variations_per_behaviour = 1;
  const Motion motion = GenerateDefaultMotions(po).front().motion;
  TrackerFrame frame;
  frame.origin_server_m = Eigen::Vector3d(0, 3.0, 0);
  absl::StatusOr<PoseSource> source = MakeMotionPoseSource(motion, frame, /*loop=*/false);
  ASSERT_TRUE(source.ok()) << source.status();
  absl::StatusOr<SensorLayout> layout = SensorLayout::DefaultFor(motion.skeleton);
  ASSERT_TRUE(layout.ok());
  SensorModelWorkspace ws(motion.skeleton);
  SensorFrame want;
  for (int f = 0; f < motion.num_frames(); f += 7) {
    CycleInfo info;
    info.stream_time_s = f / motion.fps;
    StationPoses poses{};
    ASSERT_TRUE((*source)(info, &poses));
    ASSERT_TRUE(PredictSites(motion.skeleton, *layout, motion.frame(f), &ws, &want));
    for (SensorSite site : kAllSensorSites) {
      const StationPose& p = poses[size_t(DefaultStationForSite(site) - 1)];
      ASSERT_TRUE(p.present);
      const Pose server = TrackerToServer(Pose{p.position_m, p.orientation}, frame);
      const SiteReading& r = want.sites[size_t(site)];
      EXPECT_LT((server.position_m - r.position_m).norm(), 1e-9) << SensorSiteName(site);
      EXPECT_LT(testing::QuatAngle(server.orientation, r.orientation), 1e-6);
      // Ceiling origin: the tracker's Z (down) is positive for a body below it.
      EXPECT_GT(p.position_m.z(), 0.5);
    }
    for (int s = 7; s <= kMaxStations; ++s) EXPECT_FALSE(poses[size_t(s - 1)].present);
  }
  CycleInfo past_end;
  past_end.stream_time_s = motion.num_frames() / motion.fps + 1.0;
  StationPoses poses{};
  EXPECT_FALSE((*source)(past_end, &poses));
  Motion empty;
  EXPECT_FALSE(MakeMotionPoseSource(empty, frame).ok());
}

}  // namespace
}  // namespace posecast::is900
