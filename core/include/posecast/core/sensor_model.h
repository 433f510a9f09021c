// The sensor model f(q; s, L): six body-worn trackers (IS-900 stations) rigidly attached to
// bones. A site's sensor frame is its bone's (joint's) global frame composed with the site's
// local offset (rotation + translation, in the joint frame). Given a pose q (and a skeleton
// carrying the bone lengths s), PredictSites() gives each sensor's global position (metres) and
// orientation (unit quaternion, sensor frame → world). The Jacobian path gives, per site, the
// 3×n position Jacobian and the 3×n angular Jacobian (world-frame angular velocity per unit DOF
// rate) for all n pose DOFs, analytically and without allocation.
//
// Orientation residuals: r = Log(q_measured⁻¹ · q_predicted) (rotation vector, radians,
// expressed in the measured sensor frame) — see OrientationResidual().
#ifndef POSECAST_CORE_SENSOR_MODEL_H_
#define POSECAST_CORE_SENSOR_MODEL_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/forward_kinematics.h"
#include "posecast/core/skeleton.h"

namespace posecast {

enum class SensorSite : uint8_t {
  kHead = 0,
  kTorso = 1,
  kLeftHand = 2,
  kRightHand = 3,
  kLeftAnkle = 4,
  kRightAnkle = 5,
};
inline constexpr int kNumSensorSites = 6;
inline constexpr std::array<SensorSite, kNumSensorSites> kAllSensorSites = {
    SensorSite::kHead,      SensorSite::kTorso,     SensorSite::kLeftHand,
    SensorSite::kRightHand, SensorSite::kLeftAnkle, SensorSite::kRightAnkle};

// "head", "torso", "left_hand", "right_hand", "left_ankle", "right_ankle".
std::string_view SensorSiteName(SensorSite site);
std::optional<SensorSite> ParseSensorSite(std::string_view name);

struct SiteAttachment {
  std::string joint_name;  // the bone (joint) the sensor is strapped to
  RigidTransform offset;   // sensor frame in the joint's frame
};

// Which joint each site is on, and where. Immutable once created for a skeleton.
class SensorLayout {
 public:
  // Fails naming the site when a joint name is not in the skeleton or an offset is not finite /
  // not a unit quaternion.
  static absl::StatusOr<SensorLayout> Create(const Skeleton& skeleton,
                                             std::array<SiteAttachment, kNumSensorSites> sites);
  // Defaults for CMU-topology skeletons (documented in the .cc): head on "head", torso centre on
  // "thorax", hands on "lhand"/"rhand", ankles on "ltibia"/"rtibia" at the ankle end. Fails when
  // the skeleton lacks those joints.
  static absl::StatusOr<SensorLayout> DefaultFor(const Skeleton& skeleton);

  const SiteAttachment& site(SensorSite s) const { return sites_[static_cast<int>(s)]; }
  int joint(SensorSite s) const { return joints_[static_cast<int>(s)]; }
  const std::array<SiteAttachment, kNumSensorSites>& sites() const { return sites_; }
  // Shape of the skeleton the layout was created for; the predictors refuse other skeletons.
  int num_joints() const { return num_joints_; }
  int num_dofs() const { return num_dofs_; }

 private:
  std::array<SiteAttachment, kNumSensorSites> sites_;
  std::array<int, kNumSensorSites> joints_{};
  int num_joints_ = 0;
  int num_dofs_ = 0;
};

struct SiteReading {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // sensor → world
  bool position_valid = true;
  bool orientation_valid = true;
};

// How far |q| of a reading may be from 1 before the reading is refused (it is renormalised).
inline constexpr double kUnitQuaternionTolerance = 1e-3;

enum class ReadingProblem {
  kNone,
  kNonFinitePosition,
  kNonFiniteOrientation,
  kNonUnitQuaternion,  // |q| off 1 by more than kUnitQuaternionTolerance
};

// One site's reading as the synthesis takes it — posecast-server's frame validation and
// posecast-db solve share this: a site that is not tracking is invalid; a component flagged valid
// must be finite, and a valid orientation unit within the tolerance (then renormalised); invalid
// components become zero / identity. Fills *out and returns kNone, or returns what is wrong
// (*out then undefined). No allocation.
ReadingProblem AcceptSiteReading(bool tracking, bool position_valid,
                                 const Eigen::Vector3d& position_m, bool orientation_valid,
                                 const Eigen::Quaterniond& orientation, SiteReading* out);
// "site 0 (head): orientation |q| = 2, expected 1 within 0.001" (`orientation` as given).
std::string DescribeReadingProblem(int site, ReadingProblem problem,
                                   const Eigen::Quaterniond& orientation);

// One frame of all six sites.
struct SensorFrame {
  std::array<SiteReading, kNumSensorSites> sites;
  double time_s = 0.0;
};

// Per-site Jacobians w.r.t. every pose DOF. Construct once per skeleton (allocates).
struct SiteJacobians {
  SiteJacobians() = default;
  explicit SiteJacobians(int num_dofs);
  // position[s] and angular[s] are 3 × num_dofs.
  std::array<Eigen::Matrix<double, 3, Eigen::Dynamic>, kNumSensorSites> position;
  std::array<Eigen::Matrix<double, 3, Eigen::Dynamic>, kNumSensorSites> angular;
};

// Scratch for the sensor model: FK output plus per-joint DOF axes. Construct once per skeleton.
struct SensorModelWorkspace {
  SensorModelWorkspace() = default;
  explicit SensorModelWorkspace(const Skeleton& skeleton);
  GlobalPose global;
  std::vector<Eigen::Vector3d> dof_axis_world;    // per DOF: its axis in world coordinates
  std::vector<Eigen::Vector3d> dof_origin_world;  // per DOF: the joint origin it moves about
};

// f(q): fills `out` (validity flags set true). Returns false when sizes mismatch (pose, layout or
// workspace made for another skeleton). No allocation.
bool PredictSites(const Skeleton& skeleton, const SensorLayout& layout,
                  std::span<const double> pose, SensorModelWorkspace* workspace, SensorFrame* out);

// f(q) and its Jacobians (see header comment). Returns false when sizes mismatch. No allocation.
// The angular Jacobian is in world coordinates; the derivative of OrientationResidual(m, f(q))
// near a match is R_m⁻¹ · angular (R_m the measured orientation's rotation).
bool PredictSitesWithJacobians(const Skeleton& skeleton, const SensorLayout& layout,
                               std::span<const double> pose, SensorModelWorkspace* workspace,
                               SensorFrame* out, SiteJacobians* jacobians);

// Rotation vector Log(measured⁻¹ · predicted), with the sign chosen so the angle is ≤ π.
Eigen::Vector3d OrientationResidual(const Eigen::Quaterniond& measured,
                                    const Eigen::Quaterniond& predicted);

}  // namespace posecast

#endif  // POSECAST_CORE_SENSOR_MODEL_H_
