#include "posecast/core/resample.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/test_util.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

using testing::QuaternionNear;

// Status messages are absl::string_view (not std::string_view with Debian's abseil); the
// matchers below accept both.
auto AsString() {
  return [](absl::string_view v) { return std::string(v); };
}
auto HasSubstr(const std::string& s) {
  return ::testing::ResultOf(AsString(), ::testing::HasSubstr(s));
}

constexpr double kTol = 1e-10;

// root (6 DOFs), "ball" (3 rotations, ZXY), "hinge" (rx only), "saddle" (rz, ry of order XZY:
// slots 1 and 2, the X slot missing).
Skeleton TestSkeleton() {
  RawSkeleton raw;
  raw.name = "resample";
  RawJoint root;
  root.name = "root";
  root.rotation_order = EulerOrder::kZYX;
  root.dofs = {{DofType::kTx}, {DofType::kTy}, {DofType::kTz},
               {DofType::kRz}, {DofType::kRy}, {DofType::kRx}};
  RawJoint ball;
  ball.name = "ball";
  ball.parent = 0;
  ball.offset_m = {0, 0.5, 0};
  ball.rotation_order = EulerOrder::kZXY;
  ball.dofs = {{DofType::kRz}, {DofType::kRx}, {DofType::kRy}};
  RawJoint hinge;
  hinge.name = "hinge";
  hinge.parent = 1;
  hinge.offset_m = {0, 0.3, 0};
  hinge.rotation_order = EulerOrder::kYXZ;
  hinge.dofs = {{DofType::kRx}};
  RawJoint saddle;
  saddle.name = "saddle";
  saddle.parent = 2;
  saddle.offset_m = {0.2, 0, 0};
  saddle.rotation_order = EulerOrder::kXZY;
  saddle.dofs = {{DofType::kRz}, {DofType::kRy}};
  raw.joints = {root, ball, hinge, saddle};
  return *BuildSkeleton(raw);
}

// Constant velocities, evaluated analytically at time t.
struct Analytic {
  Eigen::Vector3d velocity_mps{0.5, -0.1, 0.25};
  Eigen::Vector3d ball_axis = Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  double ball_rate = 2.0;      // rad/s about ball_axis
  double hinge_rate = 7.0;     // rad/s: crosses ±pi within a second
  double saddle_z_rate = 1.3;  // rad/s on the outer (Z) slot
  double saddle_y = 0.4;       // the inner (Y) slot held still
  double hinge_start = 3.0;    // just below pi

  Eigen::Quaterniond Ball(double t) const {
    return Eigen::Quaterniond(Eigen::AngleAxisd(0.2 + ball_rate * t, ball_axis));
  }
  double Hinge(double t) const { return WrapAngle(hinge_start + hinge_rate * t); }
};

Motion AnalyticMotion(const Analytic& a, double fps, int frames) {
  Motion m;
  m.name = "analytic";
  m.skeleton = TestSkeleton();
  m.fps = fps;
  const Skeleton& s = m.skeleton;
  Eigen::Vector3d ball_angles = Eigen::Vector3d::Zero();
  for (int f = 0; f < frames; ++f) {
    const double t = f / fps;
    std::vector<double> pose(s.num_dofs(), 0.0);
    for (int i = 0; i < 3; ++i) pose[i] = a.velocity_mps[i] * t;
    ball_angles = QuaternionToEulerNear(EulerOrder::kZXY, a.Ball(t), ball_angles);
    const auto& slots = s.rotation_dofs(1);
    for (int k = 0; k < 3; ++k) pose[slots[k]] = ball_angles[k];
    pose[*s.FindDof("hinge.rx")] = a.Hinge(t);  // stored wrapped to (-pi, pi]
    pose[*s.FindDof("saddle.rz")] = a.saddle_z_rate * t;
    pose[*s.FindDof("saddle.ry")] = a.saddle_y;
    m.poses.insert(m.poses.end(), pose.begin(), pose.end());
  }
  return m;
}

void ExpectMatchesAnalytic(const Analytic& a, const Motion& out) {
  const Skeleton& s = out.skeleton;
  for (int k = 0; k < out.num_frames(); ++k) {
    SCOPED_TRACE(k);
    const double t = k / out.fps;
    const std::span<const double> pose = out.frame(k);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(pose[i], a.velocity_mps[i] * t, kTol);
    const auto& slots = s.rotation_dofs(1);
    const Eigen::Vector3d angles(pose[slots[0]], pose[slots[1]], pose[slots[2]]);
    EXPECT_THAT(EulerToQuaternion(EulerOrder::kZXY, angles), QuaternionNear(a.Ball(t), 1e-12));
    EXPECT_NEAR(AngleDifference(pose[*s.FindDof("hinge.rx")], a.Hinge(t)), 0.0, kTol);
    EXPECT_NEAR(pose[*s.FindDof("saddle.rz")], a.saddle_z_rate * t, kTol);
    EXPECT_NEAR(pose[*s.FindDof("saddle.ry")], a.saddle_y, kTol);
  }
}

// ---------------------------------------------------------------------------------------------

TEST(ResampleTest, RejectsBadRatesAndEmptyMotions) {
  Motion m = AnalyticMotion(Analytic(), 30.0, 4);
  for (double bad : {0.0, -40.0, std::numeric_limits<double>::infinity(), std::nan("")}) {
    EXPECT_THAT(Resample(m, bad).status().message(),
                HasSubstr("resample 'analytic': target frame rate"));
  }
  Motion bad_source = m;
  bad_source.fps = 0.0;
  EXPECT_THAT(Resample(bad_source, 40.0).status().message(),
              HasSubstr("resample 'analytic': frame rate 0 is not positive and finite"));
  Motion empty = m;
  empty.poses.clear();
  EXPECT_THAT(Resample(empty, 40.0).status().message(), HasSubstr("the motion has no frames"));
}

TEST(ResampleTest, IntegerRatioDecimatesExactly) {
  const Motion m = AnalyticMotion(Analytic(), 120.0, 10);
  absl::StatusOr<Motion> out = Resample(m, 40.0);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->fps, 40.0);
  ASSERT_EQ(out->num_frames(), 4);  // frames 0, 3, 6, 9
  for (int k = 0; k < 4; ++k) {
    const std::span<const double> got = out->frame(k);
    const std::span<const double> want = m.frame(3 * k);
    EXPECT_TRUE(std::equal(got.begin(), got.end(), want.begin())) << k;
  }
  absl::StatusOr<Motion> half = Resample(m, 60.0);
  ASSERT_TRUE(half.ok());
  EXPECT_EQ(half->num_frames(), 5);
  EXPECT_EQ(half->poses[4 * m.num_dofs() + 7], m.poses[8 * m.num_dofs() + 7]);
}

TEST(ResampleTest, SameRateIsACopy) {
  const Motion m = AnalyticMotion(Analytic(), 30.0, 7);
  absl::StatusOr<Motion> out = Resample(m, 30.0);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->poses, m.poses);
  EXPECT_EQ(out->name, m.name);
}

TEST(ResampleTest, UpsampleThirtyToFortyReproducesConstantVelocity) {
  const Analytic a;
  absl::StatusOr<Motion> out = Resample(AnalyticMotion(a, 30.0, 31), 40.0);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->fps, 40.0);
  EXPECT_EQ(out->num_frames(), 41);  // 1 s at both rates
  ExpectMatchesAnalytic(a, *out);
}

TEST(ResampleTest, DownsampleOneTwentyToFiftyReproducesConstantVelocity) {
  Analytic a;
  a.hinge_rate = -9.0;  // the other direction across ±pi
  absl::StatusOr<Motion> out = Resample(AnalyticMotion(a, 120.0, 121), 50.0);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->num_frames(), 51);
  ExpectMatchesAnalytic(a, *out);
}

TEST(ResampleTest, SaddleJointWithOnlyTheInnerAngleMovingIsExact) {
  Motion m = AnalyticMotion(Analytic(), 30.0, 10);
  const int z = *m.skeleton.FindDof("saddle.rz");
  const int y = *m.skeleton.FindDof("saddle.ry");
  for (int f = 0; f < m.num_frames(); ++f) {
    m.mutable_frame(f)[z] = -0.7;
    m.mutable_frame(f)[y] = 0.2 + 1.5 * f / 30.0;
  }
  absl::StatusOr<Motion> out = Resample(m, 40.0);
  ASSERT_TRUE(out.ok());
  for (int k = 0; k < out->num_frames(); ++k) {
    EXPECT_NEAR(out->frame(k)[z], -0.7, kTol);
    EXPECT_NEAR(out->frame(k)[y], 0.2 + 1.5 * k / 40.0, kTol);
  }
}

TEST(ResampleTest, SaddleJointWithBothAnglesMovingStaysNearTheSlerp) {
  Motion m = AnalyticMotion(Analytic(), 30.0, 10);
  const Skeleton& s = m.skeleton;
  const int z = *s.FindDof("saddle.rz");
  const int y = *s.FindDof("saddle.ry");
  for (int f = 0; f < m.num_frames(); ++f) {
    m.mutable_frame(f)[z] = 0.3 * f;
    m.mutable_frame(f)[y] = -0.25 * f;
  }
  absl::StatusOr<Motion> out = Resample(m, 40.0);
  ASSERT_TRUE(out.ok());
  for (int k = 0; k < out->num_frames(); ++k) {
    const double src = k * 30.0 / 40.0;
    const int i0 = static_cast<int>(src);
    const double alpha = src - i0;
    if (alpha == 0.0) continue;
    auto q = [&](const std::span<const double> p) {
      return EulerToQuaternion(EulerOrder::kXZY, Eigen::Vector3d(0.0, p[z], p[y]));
    };
    const Eigen::Quaterniond slerp = q(m.frame(i0)).slerp(alpha, q(m.frame(i0 + 1)));
    // The projection is at least as close to the slerp as interpolating the angles, and the
    // unreachable remainder is second order in the step (about 0.5° for these 17° steps).
    const double lerp_z = m.frame(i0)[z] + alpha * (m.frame(i0 + 1)[z] - m.frame(i0)[z]);
    const double lerp_y = m.frame(i0)[y] + alpha * (m.frame(i0 + 1)[y] - m.frame(i0)[y]);
    const Eigen::Quaterniond lerp = EulerToQuaternion(EulerOrder::kXZY, {0.0, lerp_z, lerp_y});
    const double projected = GeodesicAngle(q(out->frame(k)), slerp);
    EXPECT_LE(projected, GeodesicAngle(lerp, slerp) + 1e-12) << k;
    EXPECT_LT(projected, DegToRad(0.6)) << k;
    EXPECT_GT(out->frame(k)[z], m.frame(i0)[z]);
    EXPECT_LT(out->frame(k)[z], m.frame(i0 + 1)[z]);
  }
}

TEST(ResampleTest, ThreeDofJointCrossingPlusMinusPiStaysContinuous) {
  Motion m = AnalyticMotion(Analytic(), 30.0, 3);
  const auto& slots = m.skeleton.rotation_dofs(1);  // Z, X, Y of "ball"
  // Yaw 170°, then -170° (wrapped), then -150°: 20° steps through 180°.
  const double yaw[] = {DegToRad(170), DegToRad(-170), DegToRad(-150)};
  for (int f = 0; f < 3; ++f) {
    m.mutable_frame(f)[slots[0]] = yaw[f];
    m.mutable_frame(f)[slots[1]] = 0.0;
    m.mutable_frame(f)[slots[2]] = 0.0;
  }
  absl::StatusOr<Motion> out = Resample(m, 45.0);  // ratio 1.5: t = 0, 2/3, 4/3 frames
  ASSERT_TRUE(out.ok());
  ASSERT_EQ(out->num_frames(), 4);
  const double expected_deg[] = {170.0, 170.0 + 20.0 * 2 / 3, 170.0 + 20.0 * 4 / 3, 210.0};
  for (int k = 0; k < 4; ++k) {
    const std::span<const double> p = out->frame(k);
    EXPECT_NEAR(AngleDifference(p[slots[0]], DegToRad(expected_deg[k])), 0.0, 1e-9) << k;
    EXPECT_NEAR(p[slots[1]], 0.0, 1e-9);
    EXPECT_NEAR(p[slots[2]], 0.0, 1e-9);
  }
  // Continuous with the source frame it starts from, not a jump of 2*pi.
  EXPECT_NEAR(out->frame(1)[slots[0]], DegToRad(170.0 + 20.0 * 2 / 3), 1e-9);
}

TEST(ResampleTest, DurationIsKeptAndNeverExceeded) {
  struct Case {
    double fps;
    int frames;
    double target;
    int expected;
  };
  for (const Case& c : {Case{30, 100, 40, 133}, Case{120, 121, 50, 51}, Case{120, 7, 40, 3},
                        Case{120, 1, 50, 1}, Case{29.97, 30, 120, 117}, Case{50, 2, 120, 3}}) {
    absl::StatusOr<Motion> out = Resample(AnalyticMotion(Analytic(), c.fps, c.frames), c.target);
    ASSERT_TRUE(out.ok());
    EXPECT_EQ(out->num_frames(), c.expected) << c.fps << " -> " << c.target;
    EXPECT_LE((out->num_frames() - 1) / c.target, (c.frames - 1) / c.fps + 1e-12);
  }
}

}  // namespace
}  // namespace posecast
