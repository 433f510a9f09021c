#include "posecast/core/procedural.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "posecast/core/asf.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/rotation.h"

namespace posecast {
namespace {

// ---------------------------------------------------------------------------------------------
// The default skeleton, written as ASF text so that it goes through the same reader (and hence
// the same bone-direction, axis, DOF and limit conventions) as every real CMU skeleton.

struct BoneSpec {
  const char* name;
  Eigen::Vector3d direction;  // global, at rest (normalised when written)
  double length_m;
  Eigen::Vector3d axis_deg;  // ASF `axis`, application order XYZ
  const char* dofs;          // "" for none
  std::vector<std::pair<double, double>> limits_deg;
};

// Typical adult proportions (about 1.75 m tall), Y up, facing +Z, left = +X, arms in a T-pose.
// Limits follow the CMU conventions, including their left/right asymmetries.
std::vector<BoneSpec> DefaultBones() {
  using V = Eigen::Vector3d;
  const std::vector<std::pair<double, double>> spine = {{-20, 45}, {-30, 30}, {-30, 30}};
  return {
      {"lhipjoint", V(0.62, -0.74, 0.26), 0.135, V(0, 0, 0), "", {}},
      {"lfemur",
       V(0.342, -0.94, 0),
       0.43,
       V(0, 0, 20),
       "rx ry rz",
       {{-160, 20}, {-70, 70}, {-60, 70}}},
      {"ltibia", V(0.342, -0.94, 0), 0.42, V(0, 0, 20), "rx", {{-10, 170}}},
      {"lfoot", V(0.09, -0.25, 0.96), 0.13, V(-90, 0, 20), "rx rz", {{-45, 90}, {-70, 20}}},
      {"ltoes", V(0, 0, 1), 0.065, V(-90, 0, 20), "rx", {{-90, 20}}},
      {"rhipjoint", V(-0.62, -0.74, 0.26), 0.135, V(0, 0, 0), "", {}},
      {"rfemur",
       V(-0.342, -0.94, 0),
       0.43,
       V(0, 0, -20),
       "rx ry rz",
       {{-160, 20}, {-70, 70}, {-70, 60}}},
      {"rtibia", V(-0.342, -0.94, 0), 0.42, V(0, 0, -20), "rx", {{-10, 170}}},
      {"rfoot", V(-0.09, -0.25, 0.96), 0.13, V(-90, 0, -20), "rx rz", {{-45, 90}, {-20, 70}}},
      {"rtoes", V(0, 0, 1), 0.065, V(-90, 0, -20), "rx", {{-90, 20}}},
      {"lowerback", V(0, 1, -0.05), 0.115, V(0, 0, 0), "rx ry rz", spine},
      {"upperback", V(0, 1, -0.02), 0.117, V(0, 0, 0), "rx ry rz", spine},
      {"thorax", V(0, 1, 0), 0.117, V(0, 0, 0), "rx ry rz", spine},
      {"lowerneck", V(0, 0.99, 0.09), 0.088, V(0, 0, 0), "rx ry rz", spine},
      {"upperneck", V(0, 1, -0.04), 0.086, V(0, 0, 0), "rx ry rz", spine},
      {"head", V(0, 1, -0.03), 0.092, V(0, 0, 0), "rx ry rz", spine},
      {"lclavicle", V(0.96, 0.26, -0.05), 0.195, V(0, 0, 0), "ry rz", {{-20, 10}, {0, 20}}},
      {"lhumerus",
       V(1, 0, 0),
       0.28,
       V(180, -30, -90),
       "rx ry rz",
       {{-60, 90}, {-90, 90}, {-90, 90}}},
      {"lradius", V(1, 0, 0), 0.19, V(180, -30, -90), "rx", {{-10, 170}}},
      {"lwrist", V(1, 0, 0), 0.095, V(0, 90, 90), "ry", {{-180, 0}}},
      {"lhand", V(1, 0, 0), 0.037, V(0, 90, 90), "rx rz", {{-90, 90}, {-45, 45}}},
      {"lfingers", V(1, 0, 0), 0.03, V(0, 90, 90), "rx", {{0, 90}}},
      {"lthumb", V(0.707107, 0, 0.707107), 0.043, V(-90, 45, 0), "rx rz", {{-45, 45}, {-45, 45}}},
      {"rclavicle", V(-0.96, 0.26, -0.05), 0.195, V(0, 0, 0), "ry rz", {{-10, 20}, {-20, 0}}},
      {"rhumerus",
       V(-1, 0, 0),
       0.28,
       V(180, 30, 90),
       "rx ry rz",
       {{-90, 60}, {-90, 90}, {-90, 90}}},
      {"rradius", V(-1, 0, 0), 0.19, V(180, 30, 90), "rx", {{-10, 170}}},
      {"rwrist", V(-1, 0, 0), 0.095, V(0, -90, -90), "ry", {{-180, 0}}},
      {"rhand", V(-1, 0, 0), 0.037, V(0, -90, -90), "rx rz", {{-90, 90}, {-45, 45}}},
      {"rfingers", V(-1, 0, 0), 0.03, V(0, -90, -90), "rx", {{0, 90}}},
      {"rthumb", V(-0.707107, 0, 0.707107), 0.043, V(-90, -45, 0), "rx rz", {{-45, 45}, {-45, 45}}},
  };
}

constexpr char kDefaultHierarchy[] =
    "    root lhipjoint rhipjoint lowerback\n"
    "    lhipjoint lfemur\n"
    "    lfemur ltibia\n"
    "    ltibia lfoot\n"
    "    lfoot ltoes\n"
    "    rhipjoint rfemur\n"
    "    rfemur rtibia\n"
    "    rtibia rfoot\n"
    "    rfoot rtoes\n"
    "    lowerback upperback\n"
    "    upperback thorax\n"
    "    thorax lowerneck lclavicle rclavicle\n"
    "    lowerneck upperneck\n"
    "    upperneck head\n"
    "    lclavicle lhumerus\n"
    "    lhumerus lradius\n"
    "    lradius lwrist\n"
    "    lwrist lhand lthumb\n"
    "    lhand lfingers\n"
    "    rclavicle rhumerus\n"
    "    rhumerus rradius\n"
    "    rradius rwrist\n"
    "    rwrist rhand rthumb\n"
    "    rhand rfingers\n";

std::string DefaultSkeletonAsf() {
  // `length 0.0254` makes one file unit one metre (the reader scales by 0.0254 / length).
  std::string asf =
      ":version 1.10\n"
      ":name posecast-default-adult\n"
      ":units\n"
      "  mass 1.0\n"
      "  length 0.0254\n"
      "  angle deg\n"
      ":documentation\n"
      "  posecast procedural default skeleton (synthetic, CMU topology)\n"
      ":root\n"
      "  order TX TY TZ RX RY RZ\n"
      "  axis XYZ\n"
      "  position 0 0 0\n"
      "  orientation 0 0 0\n"
      ":bonedata\n";
  int id = 1;
  for (const BoneSpec& bone : DefaultBones()) {
    const Eigen::Vector3d dir = bone.direction.normalized();
    absl::StrAppendFormat(&asf,
                          "  begin\n    id %d\n    name %s\n    direction %.9g %.9g %.9g\n"
                          "    length %.9g\n    axis %.9g %.9g %.9g XYZ\n",
                          id++, bone.name, dir.x(), dir.y(), dir.z(), bone.length_m,
                          bone.axis_deg.x(), bone.axis_deg.y(), bone.axis_deg.z());
    if (bone.dofs[0] != '\0') {
      absl::StrAppend(&asf, "    dof ", bone.dofs, "\n");
      for (size_t i = 0; i < bone.limits_deg.size(); ++i) {
        absl::StrAppendFormat(&asf, "    %s(%.9g %.9g)\n", i == 0 ? "limits " : "       ",
                              bone.limits_deg[i].first, bone.limits_deg[i].second);
      }
    }
    absl::StrAppend(&asf, "  end\n");
  }
  absl::StrAppend(&asf, ":hierarchy\n  begin\n", kDefaultHierarchy, "  end\n");
  return asf;
}

// The ASF `axis` rotation C of a bone (application order XYZ = matrix order ZYX).
Eigen::Quaterniond AxisRotationOf(const Eigen::Vector3d& axis_deg) {
  return EulerToQuaternion(
      EulerOrder::kZYX,
      Eigen::Vector3d(DegToRad(axis_deg.z()), DegToRad(axis_deg.y()), DegToRad(axis_deg.x())));
}

// ---------------------------------------------------------------------------------------------
// Deterministic randomness: splitmix64 (std distributions differ between library versions).

class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform(double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(Next() >> 11) * 0x1.0p-53;
  }

 private:
  uint64_t state_;
};

// ---------------------------------------------------------------------------------------------
// Smooth periodic building blocks. Phases are in radians; `center` and `width` in cycles.

constexpr double kTwoPi = 2.0 * kPi;

// A periodic bump (von Mises shape) peaking at 1 at `center`.
double Bump(double phase, double center, double width) {
  const double kappa = 1.0 / ((kTwoPi * width) * (kTwoPi * width));
  return std::exp(kappa * (std::cos(phase - kTwoPi * center) - 1.0));
}

double SmoothStep(double e0, double e1, double x) {
  const double u = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return u * u * (3.0 - 2.0 * u);
}

// sin² pulse over [start, start + width) of a cycle fraction u, else 0.
double Pulse(double u, double start, double width) {
  const double v = (u - start) / width;
  if (v <= 0.0 || v >= 1.0) return 0.0;
  const double s = std::sin(kPi * v);
  return s * s;
}

double Frac(double x) { return x - std::floor(x); }

// ---------------------------------------------------------------------------------------------
// An anatomical description of one frame; angles in degrees. Side values are designed for the
// left side (abduction = outward, flexion = forward) and mirrored for the right.

struct Side {
  double hip_flex = 0, hip_abd = -20, hip_twist = 0;
  double knee = 0, ankle = 0, foot_rz = 0, toe = 0;
  double clav_ry = 0, clav_rz = 4;
  // The arm starts along the T-pose; `sh_down` lowers it, `sh_flex` raises it forward, `sh_add`
  // brings it toward the midline, `sh_twist` turns it about its own axis.
  double sh_down = 78, sh_flex = 0, sh_add = 0, sh_twist = 20;
  double elbow = 15, wrist = -10, hand_rx = 0, hand_rz = 0, fingers = 15;
  double thumb_rx = 0, thumb_rz = 0;
};

struct Body {
  Side left, right;
  double yaw = 0, pitch = 0, roll = 0;                       // pelvis, relative to the heading
  std::array<double, 3> spine_rx{}, spine_ry{}, spine_rz{};  // lowerback, upperback, thorax
  std::array<double, 3> neck_rx{}, neck_ry{}, neck_rz{};     // lowerneck, upperneck, head
  double lift_m = 0;                // extra pelvis height (flight phase of a run)
  Eigen::Vector2d sway_m = {0, 0};  // pelvis offset (x left, z forward) for in-place motions
};

// The foot pitch (toes down positive) that keeps a foot level with the floor.
double FlatAnkle(const Side& s, double pelvis_pitch) { return s.hip_flex - pelvis_pitch - s.knee; }

enum class Behaviour { kWalk, kRun, kBoxing, kGolf, kBasketball };
constexpr std::array<Behaviour, 5> kBehaviours = {Behaviour::kWalk, Behaviour::kRun,
                                                  Behaviour::kBoxing, Behaviour::kGolf,
                                                  Behaviour::kBasketball};
const char* BehaviourLabel(Behaviour b) {
  switch (b) {
    case Behaviour::kWalk:
      return "walk";
    case Behaviour::kRun:
      return "run";
    case Behaviour::kBoxing:
      return "boxing";
    case Behaviour::kGolf:
      return "golf";
    case Behaviour::kBasketball:
      return "basketball";
  }
  return "";
}
bool IsLocomotion(Behaviour b) {
  return b == Behaviour::kWalk || b == Behaviour::kRun || b == Behaviour::kBasketball;
}

struct Variation {
  double cycle_hz = 1.0;  // gait cycles (two steps) or action cycles per second
  double amplitude = 1.0;
  double heading_rad = 0.0;
  double phase = 0.0;     // radians
  double style = 0.0;     // behaviour-specific, in [-1, 1]
  bool in_place = false;  // basketball: stepping in place
};

// Gait legs for walk-like motions at left-leg phase p.
void WalkLeg(double p, double amp, Side* s) {
  s->hip_flex = 8.0 + 20.0 * amp * std::cos(p) + 2.0 * std::cos(2.0 * p);
  s->knee = 5.0 + 14.0 * amp * Bump(p, 0.12, 0.06) + 55.0 * amp * Bump(p, 0.72, 0.11);
  s->toe = -22.0 * Bump(p, 0.58, 0.06);
  s->hip_abd = -20.0 + 1.5 * std::sin(p);
}

void WalkArm(double p, double amp, Side* s) {
  s->sh_down = 78.0;
  s->sh_flex = 6.0 + 18.0 * amp * std::cos(p);
  s->elbow = 14.0 + 14.0 * amp * (0.5 + 0.5 * std::cos(p));
}

Body PoseWalk(double t, const Variation& v) {
  Body b;
  const double p = kTwoPi * v.cycle_hz * t + v.phase;
  const double a = v.amplitude;
  WalkLeg(p, a, &b.left);
  WalkLeg(p + kPi, a, &b.right);
  WalkArm(p + kPi, a, &b.left);  // arms counter-swing their own side's leg
  WalkArm(p, a, &b.right);
  b.yaw = 4.0 * a * std::sin(p);
  b.roll = 2.5 * std::sin(2.0 * p);
  b.pitch = 2.0 + 1.0 * std::cos(2.0 * p);
  for (int i = 0; i < 3; ++i) {
    b.spine_rx[i] = 1.5 + 0.8 * v.style;
    b.spine_ry[i] = -2.0 * a * std::sin(p);
    b.spine_rz[i] = -1.0 * std::sin(2.0 * p);
  }
  b.neck_rx = {-2.0, 0.0, 2.0};
  b.neck_ry = {1.0 * std::sin(p), 1.0 * std::sin(p), 0.0};
  for (auto [s, q] : {std::pair{&b.left, p}, std::pair{&b.right, p + kPi}}) {
    s->ankle = 0.55 * FlatAnkle(*s, b.pitch) + 14.0 * Bump(q, 0.62, 0.06) - 2.0;
  }
  return b;
}

void RunLeg(double p, double amp, Side* s) {
  s->hip_flex = 15.0 + 28.0 * amp * std::cos(p);
  s->knee = 14.0 + 24.0 * amp * Bump(p, 0.15, 0.07) + 85.0 * amp * Bump(p, 0.7, 0.12);
  s->toe = -18.0 * Bump(p, 0.42, 0.06);
  s->hip_abd = -19.5 + 2.0 * std::sin(p);
}

Body PoseRun(double t, const Variation& v) {
  Body b;
  const double p = kTwoPi * v.cycle_hz * t + v.phase;
  const double a = v.amplitude;
  RunLeg(p, a, &b.left);
  RunLeg(p + kPi, a, &b.right);
  for (auto [s, q] : {std::pair{&b.left, p + kPi}, std::pair{&b.right, p}}) {
    s->sh_down = 76.0;
    s->sh_flex = 12.0 + 30.0 * a * std::cos(q);
    s->sh_add = 8.0;
    s->elbow = 80.0 + 15.0 * std::cos(q) + 8.0 * v.style;
    s->fingers = 35.0;
  }
  b.yaw = 6.0 * a * std::sin(p);
  b.roll = 3.0 * std::sin(2.0 * p);
  b.pitch = 6.0 + 1.5 * std::cos(2.0 * p);
  for (int i = 0; i < 3; ++i) {
    b.spine_rx[i] = 2.5 + 1.0 * v.style;
    b.spine_ry[i] = -3.5 * a * std::sin(p);
  }
  b.neck_rx = {-6.0, -3.0, 0.0};
  // The foot lands flat-ish, pushes off with the toes down, and stays near neutral in swing.
  for (auto [s, q] : {std::pair{&b.left, p}, std::pair{&b.right, p + kPi}}) {
    s->ankle = 0.6 * Bump(q, 0.18, 0.1) * FlatAnkle(*s, b.pitch) + 18.0 * Bump(q, 0.42, 0.07) - 6.0;
  }
  // Flight: both feet off the floor around each mid-step.
  b.lift_m = 0.035 * a * std::pow(std::max(0.0, std::sin(2.0 * p - 0.9)), 2.0);
  return b;
}

// Boxing: a fighting stance, bouncing, with a left jab then a right cross each cycle.
Body PoseBoxing(double t, const Variation& v) {
  Body b;
  const double u = Frac(v.cycle_hz * t + v.phase / kTwoPi);
  const double bounce = std::sin(kTwoPi * 2.0 * v.cycle_hz * t + v.phase);
  const double jab = Pulse(u, 0.05, 0.28) * v.amplitude;
  const double cross = Pulse(u, 0.52, 0.32) * v.amplitude;
  b.pitch = 4.0;
  b.yaw = -12.0 + 16.0 * cross - 4.0 * jab;  // the stance turns the right side back
  b.left.hip_flex = 20.0 - b.yaw * 0.2;
  b.right.hip_flex = -4.0;
  b.left.hip_abd = b.right.hip_abd = -14.0;
  b.left.hip_twist = b.right.hip_twist = -b.yaw;  // feet stay planted while the pelvis turns
  b.left.knee = 22.0 + 4.0 * bounce;
  b.right.knee = 24.0 + 4.0 * bounce + 6.0 * cross;
  for (Side* s : {&b.left, &b.right}) s->ankle = FlatAnkle(*s, b.pitch);
  // Guard: upper arms down and forward, elbows bent, fists at the chin.
  for (Side* s : {&b.left, &b.right}) {
    s->sh_down = 72.0;
    s->sh_flex = 38.0;
    s->sh_add = 22.0;
    s->elbow = 122.0 + 3.0 * v.style;
    s->fingers = 80.0;
    s->thumb_rx = 20.0;
    s->clav_rz = 8.0;
  }
  auto punch = [](double w, Side* s) {
    s->sh_down += (88.0 - s->sh_down) * w;
    s->sh_flex += (84.0 - s->sh_flex) * w;
    s->sh_add += (12.0 - s->sh_add) * w;
    s->elbow += (8.0 - s->elbow) * w;
    s->clav_rz += 8.0 * w;
  };
  punch(jab, &b.left);
  punch(cross, &b.right);
  for (int i = 0; i < 3; ++i) {
    b.spine_rx[i] = 4.0 + 2.0 * bounce * 0.3;
    b.spine_ry[i] = -4.0 + 10.0 * cross - 4.0 * jab;
  }
  b.neck_rx = {-4.0, -2.0, 2.0};
  b.neck_ry = {-b.spine_ry[0] * 0.6, -b.spine_ry[0] * 0.6, -b.spine_ry[0] * 0.6};
  b.sway_m = {0.01 * bounce, 0.02 * (cross - jab)};
  b.lift_m = 0.0;
  return b;
}

// Golf: address, backswing, downswing, follow-through, return to address. s(u) is the swing
// position: 0 at address, -1 at the top of the backswing, +1 at the finish.
double GolfSwing(double u) {
  if (u < 0.15) return 0.0;
  if (u < 0.50) return -SmoothStep(0.15, 0.50, u);
  if (u < 0.70) return -1.0 + 2.0 * SmoothStep(0.50, 0.70, u);
  if (u < 0.80) return 1.0;
  return 1.0 - SmoothStep(0.80, 1.0, u);
}

Body PoseGolf(double t, const Variation& v) {
  Body b;
  const double u = Frac(v.cycle_hz * t + v.phase / kTwoPi);
  const double s = GolfSwing(u) * v.amplitude;
  const double back = std::max(0.0, -s), through = std::max(0.0, s);
  b.pitch = 18.0;
  b.yaw = 28.0 * s;
  b.roll = -3.0 * s;
  for (Side* side : {&b.left, &b.right}) {
    side->hip_flex = 30.0;
    side->hip_abd = -13.0;
    side->hip_twist = -b.yaw;  // feet stay planted while the hips turn
  }
  b.left.knee = 20.0 + 10.0 * back;
  b.right.knee = 20.0 + 12.0 * through;
  for (Side* side : {&b.left, &b.right}) side->ankle = FlatAnkle(*side, b.pitch);
  for (int i = 0; i < 3; ++i) {
    b.spine_rx[i] = 12.0 + 2.0 * v.style;
    b.spine_ry[i] = 22.0 * s;
    b.spine_rz[i] = -3.0 * s;
  }
  // The head keeps looking at the ball.
  b.neck_rx = {-8.0, -6.0, -4.0};
  b.neck_ry = {-12.0 * s, -12.0 * s, -10.0 * s};
  // Arms hang toward the ball with the hands together, then swing across the chest.
  b.left.sh_down = b.right.sh_down = 80.0;
  b.left.sh_flex = 45.0 + 30.0 * std::abs(s);
  b.right.sh_flex = 45.0 + 30.0 * std::abs(s);
  b.left.sh_add = 20.0 + 20.0 * back - 10.0 * through;
  b.right.sh_add = 20.0 + 20.0 * through - 10.0 * back;
  b.left.elbow = 6.0 + 75.0 * through;
  b.right.elbow = 12.0 + 85.0 * back;
  b.left.fingers = b.right.fingers = 70.0;
  b.left.wrist = b.right.wrist = -20.0;
  b.sway_m = {-0.04 * s, 0.0};
  return b;
}

// Basketball: a forward dribble with the right hand while walking slowly or stepping in place.
Body PoseBasketball(double t, const Variation& v) {
  Body b;
  const double p = kTwoPi * v.cycle_hz * t + v.phase;
  const double d = 2.0 * p;  // one bounce per step
  const double a = v.amplitude;
  if (v.in_place) {
    for (auto [s, q] : {std::pair{&b.left, p}, std::pair{&b.right, p + kPi}}) {
      const double lift = Bump(q, 0.75, 0.12);
      s->hip_flex = 16.0 + 16.0 * a * lift;
      s->knee = 22.0 + 34.0 * a * lift;
      s->hip_abd = -16.0;
    }
  } else {
    WalkLeg(p, 0.55 * a, &b.left);
    WalkLeg(p + kPi, 0.55 * a, &b.right);
    b.left.hip_flex += 10.0;
    b.right.hip_flex += 10.0;
    b.left.knee += 14.0;
    b.right.knee += 14.0;
  }
  b.pitch = 8.0;
  b.yaw = 3.0 * std::sin(p);
  for (Side* s : {&b.left, &b.right}) s->ankle = 0.8 * FlatAnkle(*s, b.pitch);
  for (int i = 0; i < 3; ++i) {
    b.spine_rx[i] = 5.0 + 1.5 * v.style;
    b.spine_ry[i] = 3.0;
  }
  b.neck_rx = {-8.0, -4.0, 0.0};
  // Right arm dribbles: the forearm and hand push down as the ball comes up.
  b.right.sh_down = 76.0;
  b.right.sh_flex = 32.0 + 8.0 * std::sin(d);
  b.right.sh_add = -6.0;
  b.right.elbow = 48.0 + 24.0 * a * std::sin(d);
  b.right.hand_rx = 25.0 * std::sin(d + 0.6);
  b.right.fingers = 20.0;
  // Left arm guards the ball.
  b.left.sh_down = 66.0;
  b.left.sh_flex = 28.0;
  b.left.sh_add = 4.0;
  b.left.elbow = 70.0;
  return b;
}

Body PoseOf(Behaviour behaviour, double t, const Variation& v) {
  switch (behaviour) {
    case Behaviour::kWalk:
      return PoseWalk(t, v);
    case Behaviour::kRun:
      return PoseRun(t, v);
    case Behaviour::kBoxing:
      return PoseBoxing(t, v);
    case Behaviour::kGolf:
      return PoseGolf(t, v);
    case Behaviour::kBasketball:
      return PoseBasketball(t, v);
  }
  return Body{};
}

Variation MakeVariation(Behaviour behaviour, int index, uint64_t seed) {
  SplitMix64 rng(seed * 0x100000001B3ull + static_cast<uint64_t>(behaviour) * 7919u +
                 static_cast<uint64_t>(index) * 104729u);
  Variation v;
  const double speed = rng.Uniform(0.88, 1.14);
  v.amplitude = rng.Uniform(0.82, 1.15);
  // Headings stay within ±80° so that the root's ZYX Euler angles stay away from gimbal lock;
  // successive variations are spread over that range.
  const double slot = (index % 4) / 4.0;
  v.heading_rad = DegToRad(-80.0 + 160.0 * Frac(slot + rng.Uniform(0.0, 0.25) + 0.05 * index));
  v.phase = rng.Uniform(0.0, kTwoPi);
  v.style = rng.Uniform(-1.0, 1.0);
  switch (behaviour) {
    case Behaviour::kWalk:
      v.cycle_hz = 0.92 * speed;
      break;
    case Behaviour::kRun:
      v.cycle_hz = 1.38 * speed;
      break;
    case Behaviour::kBoxing:
      v.cycle_hz = 0.55 * speed;
      break;
    case Behaviour::kGolf:
      v.cycle_hz = 0.22 * speed;
      break;
    case Behaviour::kBasketball:
      v.cycle_hz = 0.8 * speed;
      v.in_place = index % 2 == 1;
      break;
  }
  return v;
}

// ---------------------------------------------------------------------------------------------
// Turning a Body into the skeleton's DOF values.

// Per foot: ankle, ball and toe tip, with the lowest of all six at height 0.
using FootPoints = std::array<std::array<Eigen::Vector3d, 3>, 2>;

class PoseWriter {
 public:
  explicit PoseWriter(const Skeleton& skeleton) : skeleton_(skeleton), fk_(skeleton) {
    for (const BoneSpec& bone : DefaultBones()) axis_[bone.name] = AxisRotationOf(bone.axis_deg);
    for (const char* foot : {"lfoot", "ltoes", "rfoot", "rtoes"}) {
      foot_joints_.push_back(*skeleton.FindJoint(foot));
    }
    foot_ends_ = {skeleton.FindEndSite("ltoes_end").value_or(-1),
                  skeleton.FindEndSite("rtoes_end").value_or(-1)};
  }

  // Writes `body` at the given heading into `pose` (previous values are the continuity
  // reference), root horizontal position zero and root height putting the lowest foot point on
  // the floor. `feet` receives each foot's points (ankle, ball, toe tip) relative to the root's
  // floor projection.
  void Write(const Body& body, double heading_rad, std::span<double> pose, FootPoints* feet) {
    using Eigen::Quaterniond;
    const Quaterniond root_q = AxisRotation(Axis::kY, heading_rad + DegToRad(body.yaw)) *
                               AxisRotation(Axis::kX, DegToRad(body.pitch)) *
                               AxisRotation(Axis::kZ, DegToRad(body.roll));
    SetRotation("root", root_q, pose);
    Set("root.tx", 0.0, pose);
    Set("root.ty", 0.0, pose);
    Set("root.tz", 0.0, pose);
    WriteSide(body.left, 'l', pose);
    WriteSide(body.right, 'r', pose);
    static constexpr const char* kSpine[3] = {"lowerback", "upperback", "thorax"};
    static constexpr const char* kNeck[3] = {"lowerneck", "upperneck", "head"};
    for (int i = 0; i < 3; ++i) {
      SetDeg(absl::StrCat(kSpine[i], ".rx"), body.spine_rx[i], pose);
      SetDeg(absl::StrCat(kSpine[i], ".ry"), body.spine_ry[i], pose);
      SetDeg(absl::StrCat(kSpine[i], ".rz"), body.spine_rz[i], pose);
      SetDeg(absl::StrCat(kNeck[i], ".rx"), body.neck_rx[i], pose);
      SetDeg(absl::StrCat(kNeck[i], ".ry"), body.neck_ry[i], pose);
      SetDeg(absl::StrCat(kNeck[i], ".rz"), body.neck_rz[i], pose);
    }
    ClampToLimits(pose);

    ForwardKinematics(skeleton_, std::span<const double>(pose.data(), pose.size()), &fk_);
    double min_y = std::numeric_limits<double>::infinity();
    for (int side = 0; side < 2; ++side) {
      (*feet)[side][0] = fk_.joints[foot_joints_[2 * side]].translation_m;
      (*feet)[side][1] = fk_.joints[foot_joints_[2 * side + 1]].translation_m;
      (*feet)[side][2] =
          foot_ends_[side] >= 0 ? fk_.end_sites_m[foot_ends_[side]] : (*feet)[side][1];
      for (const Eigen::Vector3d& point : (*feet)[side]) min_y = std::min(min_y, point.y());
    }
    for (auto& side : *feet) {
      for (Eigen::Vector3d& point : side) point.y() -= min_y;
    }
    const Eigen::Vector3d sway =
        AxisRotation(Axis::kY, heading_rad) * Eigen::Vector3d(body.sway_m.x(), 0, body.sway_m.y());
    Set("root.tx", sway.x(), pose);
    Set("root.ty", -min_y + body.lift_m, pose);
    Set("root.tz", sway.z(), pose);
  }

 private:
  int Index(const std::string& dof_name) {
    auto it = index_.find(dof_name);
    if (it != index_.end()) return it->second;
    const int index = skeleton_.FindDof(dof_name).value_or(-1);
    index_.emplace(dof_name, index);
    return index;
  }
  void Set(const std::string& dof_name, double value, std::span<double> pose) {
    const int index = Index(dof_name);
    if (index >= 0) pose[index] = value;
  }
  void SetDeg(const std::string& dof_name, double deg, std::span<double> pose) {
    Set(dof_name, DegToRad(deg), pose);
  }

  // Sets a 3-DOF joint so that its rotation relative to its parent (in rest-pose global axes) is
  // `relative`: the DOF rotation is M = C⁻¹ · relative · C (asf.h).
  void SetRotation(const std::string& joint_name, const Eigen::Quaterniond& relative,
                   std::span<double> pose) {
    const int j = *skeleton_.FindJoint(joint_name);
    auto it = axis_.find(joint_name);
    const Eigen::Quaterniond c = it == axis_.end() ? Eigen::Quaterniond::Identity() : it->second;
    const Eigen::Quaterniond m = c.conjugate() * relative * c;
    const auto& slots = skeleton_.rotation_dofs(j);
    Eigen::Vector3d reference;
    for (int k = 0; k < 3; ++k) reference[k] = slots[k] >= 0 ? pose[slots[k]] : 0.0;
    const Eigen::Vector3d angles =
        QuaternionToEulerNear(skeleton_.joint(j).rotation_order, m, reference);
    for (int k = 0; k < 3; ++k) {
      if (slots[k] >= 0) pose[slots[k]] = angles[k];
    }
  }

  void WriteSide(const Side& s, char side, std::span<double> pose) {
    using Eigen::Quaterniond;
    const std::string p(1, side);
    // Right-side rotations are the left design reflected through the sagittal plane x = 0:
    // R → S·R·S with S = diag(-1, 1, 1), which keeps angles about X and negates those about Y, Z.
    const double m = side == 'l' ? 1.0 : -1.0;
    const Quaterniond hip = AxisRotation(Axis::kX, DegToRad(-s.hip_flex)) *
                            AxisRotation(Axis::kZ, DegToRad(m * s.hip_abd)) *
                            AxisRotation(Axis::kY, DegToRad(m * s.hip_twist));
    SetRotation(p + "femur", hip, pose);
    SetDeg(p + "tibia.rx", s.knee, pose);
    SetDeg(p + "foot.rx", s.ankle, pose);
    SetDeg(p + "foot.rz", m * s.foot_rz, pose);
    SetDeg(p + "toes.rx", s.toe, pose);
    SetDeg(p + "clavicle.ry", m * s.clav_ry, pose);
    SetDeg(p + "clavicle.rz", m * s.clav_rz, pose);
    // The CMU humerus range is tight (its rz reaches ±90° with the arm at the side), so the
    // arm's twist about its own axis, which leaves the upper arm's direction unchanged, is
    // adjusted by the smallest amount that keeps all three angles inside the limits.
    const Quaterniond swing = AxisRotation(Axis::kY, DegToRad(-m * s.sh_add)) *
                              AxisRotation(Axis::kX, DegToRad(-s.sh_flex)) *
                              AxisRotation(Axis::kZ, DegToRad(-m * s.sh_down));
    const int humerus = *skeleton_.FindJoint(p + "humerus");
    for (int k = 0; k <= 360; ++k) {
      const double shift = (k % 2 == 1 ? 1.0 : -1.0) * ((k + 1) / 2);
      SetRotation(p + "humerus", swing * AxisRotation(Axis::kX, DegToRad(m * (s.sh_twist + shift))),
                  pose);
      if (WithinLimits(humerus, pose, DegToRad(1.0))) break;
    }
    SetDeg(p + "radius.rx", s.elbow, pose);
    // Both CMU wrists share the range [-180°, 0°], so this one is not mirrored.
    SetDeg(p + "wrist.ry", s.wrist, pose);
    SetDeg(p + "hand.rx", s.hand_rx, pose);
    SetDeg(p + "hand.rz", m * s.hand_rz, pose);
    SetDeg(p + "fingers.rx", s.fingers, pose);
    SetDeg(p + "thumb.rx", s.thumb_rx, pose);
    SetDeg(p + "thumb.rz", m * s.thumb_rz, pose);
  }

  bool WithinLimits(int joint, std::span<const double> pose, double margin_rad) const {
    const int first = skeleton_.first_dof(joint);
    for (int d = first; d < first + skeleton_.dof_count(joint); ++d) {
      const Dof& dof = skeleton_.dofs()[d];
      if (pose[d] < dof.limit_min + margin_rad || pose[d] > dof.limit_max - margin_rad) {
        return false;
      }
    }
    return true;
  }

  void ClampToLimits(std::span<double> pose) const {
    const auto dofs = skeleton_.dofs();
    for (size_t d = 0; d < dofs.size(); ++d) {
      pose[d] = std::clamp(pose[d], dofs[d].limit_min, dofs[d].limit_max);
    }
  }

  const Skeleton& skeleton_;
  GlobalPose fk_;
  std::map<std::string, Eigen::Quaterniond, std::less<>> axis_;
  std::map<std::string, int, std::less<>> index_;
  std::vector<int> foot_joints_;
  std::array<int, 2> foot_ends_{};
};

Motion GenerateOne(const Skeleton& skeleton, Behaviour behaviour, int index,
                   const ProceduralOptions& options) {
  const Variation v = MakeVariation(behaviour, index, options.seed);
  Motion motion;
  motion.name = absl::StrFormat("synthetic_%s_%02d", BehaviourLabel(behaviour), index + 1);
  motion.skeleton = skeleton;
  motion.fps = options.fps;
  const int num_dofs = skeleton.num_dofs();
  const int num_frames =
      std::max(1, static_cast<int>(std::lround(options.seconds_per_sequence * options.fps)));
  motion.poses.assign(static_cast<size_t>(num_frames) * num_dofs, 0.0);

  PoseWriter writer(skeleton);
  const Eigen::Vector3d forward(std::sin(v.heading_rad), 0.0, std::cos(v.heading_rad));
  const int tx = *skeleton.FindDof("root.tx");
  const int tz = *skeleton.FindDof("root.tz");
  std::vector<double> previous(num_dofs, 0.0);
  FootPoints feet, previous_feet;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double step_m = 0.0;  // last frame's advance, carried through flight phases
  for (int f = 0; f < num_frames; ++f) {
    const double t = f / options.fps;
    std::span<double> pose = motion.mutable_frame(f);
    std::copy(previous.begin(), previous.end(), pose.begin());
    const Body body = PoseOf(behaviour, t, v);
    writer.Write(body, v.heading_rad, pose, &feet);
    if (IsLocomotion(behaviour) && f > 0) {
      // The body advances by as much as its supporting foot slides back relative to the root,
      // which keeps that foot planted. The support is the lower foot, softly weighted; each
      // foot is tracked by its currently lowest point.
      double weight_sum = 0.0, advance = 0.0;
      for (int side = 0; side < 2; ++side) {
        int k = 0;
        for (int i = 1; i < 3; ++i) {
          if (feet[side][i].y() < feet[side][k].y()) k = i;
        }
        const double w = std::exp(-feet[side][k].y() / 0.01);
        advance += w * (previous_feet[side][k] - feet[side][k]).dot(forward);
        weight_sum += w;
      }
      advance /= weight_sum;
      if (advance > 0.0 && body.lift_m < 0.003) step_m = advance;
      position += step_m * forward;
    }
    previous_feet = feet;
    pose[tx] += position.x();
    pose[tz] += position.z();
    std::copy(pose.begin(), pose.end(), previous.begin());
  }
  return motion;
}

}  // namespace

Skeleton MakeDefaultSkeleton() {
  static const Skeleton* const kSkeleton = [] {
    absl::StatusOr<Skeleton> skeleton = ParseAsf(DefaultSkeletonAsf(), "<posecast-default-adult>");
    if (!skeleton.ok()) {
      // The text is built in code; failing to parse it is a programming error.
      std::fprintf(stderr, "posecast: default skeleton does not parse: %s\n",
                   std::string(skeleton.status().message()).c_str());
      std::abort();
    }
    return new Skeleton(*std::move(skeleton));
  }();
  return *kSkeleton;
}

std::vector<LabelledMotion> GenerateDefaultMotions(const ProceduralOptions& options) {
  std::vector<LabelledMotion> motions;
  if (!(options.fps > 0.0) || !std::isfinite(options.fps) ||
      !(options.seconds_per_sequence > 0.0) || options.variations_per_behaviour <= 0) {
    return motions;
  }
  const Skeleton skeleton = MakeDefaultSkeleton();
  for (Behaviour behaviour : kBehaviours) {
    for (int i = 0; i < options.variations_per_behaviour; ++i) {
      motions.push_back({GenerateOne(skeleton, behaviour, i, options), BehaviourLabel(behaviour)});
    }
  }
  return motions;
}

std::vector<std::string> DefaultBehaviourLabels() {
  std::vector<std::string> labels;
  for (Behaviour behaviour : kBehaviours) labels.push_back(BehaviourLabel(behaviour));
  return labels;
}

std::optional<Motion> GenerateDefaultMotion(const std::string& label,
                                            const ProceduralOptions& options) {
  if (!(options.fps > 0.0) || !std::isfinite(options.fps) ||
      !(options.seconds_per_sequence > 0.0)) {
    return std::nullopt;
  }
  for (Behaviour behaviour : kBehaviours) {
    if (label == BehaviourLabel(behaviour)) {
      return GenerateOne(MakeDefaultSkeleton(), behaviour, 0, options);
    }
  }
  return std::nullopt;
}

absl::StatusOr<MotionDatabaseBuilder> DefaultDatabaseBuilder(const ProceduralOptions& options) {
  if (!(options.fps > 0.0) || !std::isfinite(options.fps)) {
    return absl::InvalidArgumentError(
        absl::StrCat("procedural: fps must be positive, got ", options.fps));
  }
  if (!(options.seconds_per_sequence > 0.0) || !std::isfinite(options.seconds_per_sequence)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "procedural: seconds per sequence must be positive, got ", options.seconds_per_sequence));
  }
  if (options.variations_per_behaviour <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("procedural: variations per behaviour must be at least 1, got ",
                     options.variations_per_behaviour));
  }
  MotionDatabaseBuilder builder;
  for (const LabelledMotion& m : GenerateDefaultMotions(options)) {
    absl::Status status = builder.Add(m.motion, m.label, kSyntheticSubject, "procedural");
    if (!status.ok()) return status;
  }
  return builder;
}

absl::StatusOr<MotionDatabase> BuildDefaultDatabase(const ProceduralOptions& options) {
  absl::StatusOr<MotionDatabaseBuilder> builder = DefaultDatabaseBuilder(options);
  if (!builder.ok()) return builder.status();
  absl::StatusOr<std::string> bytes = builder->Serialize();
  if (!bytes.ok()) return bytes.status();
  return MotionDatabase::FromBytes(*std::move(bytes), "<default database>");
}

}  // namespace posecast
