// Bone lengths of ASF-derived skeletons and a low-dimensional statistical model of them.
//
// A skeleton's "bone lengths" s are the AsfBone::length_m of its non-root joints, in joint order
// (depth-first), named by ASF bone name. WithBoneLengths() rebuilds a skeleton for new lengths
// exactly as ReadAsf would for an ASF with those lengths: every child of bone b sits at
// C_b⁻¹·d_b·l_b in b's frame (C_b the bone's `axis` rotation, d_b its direction), end sites alike.
//
// SkeletonModel is the calibration prior (paper §4: s ≈ e_0 + Σ λ_h e_h): probabilistic PCA of
// relative bone lengths x_b = l_b / mean_b over many subjects. Symmetric left/right bones
// ("l<name>"/"r<name>") are tied: the PCA runs over the pair averages, and each pair's relative
// difference x_l − x_r gets its own zero-mean Gaussian whose σ is learnt from the same subjects.
//
// Bone directions: each bone's ASF `direction` (the unit vector from its joint to its end in the
// skeleton's global rest frame, which is what ASF files store) also differs between subjects (CMU:
// up to 15° at the hip joints, clavicles and neck). The model keeps the mean direction d̄_b (the
// template's) and the spread of the subjects' directions in gnomonic coordinates
// w = Eᵀd / (d̄ᵀd) on a per-bone tangent basis E_b (BoneDirectionBasis), so that the calibration
// can correct each direction by d = normalize(d̄ + E w) with the Gaussian prior on w. Left/right
// pairs are tied as lengths are: the bases are mirror images (w_r = S w_l, S = diag(−1, 1), for
// mirrored directions), the pair average (w_l + S w_r)/2 and the difference w_l − S w_r get their
// own σ per axis.
// Units: metres, radians (≈ gnomonic units for small corrections).
#ifndef POSECAST_SYNTH_SKELETON_MODEL_H_
#define POSECAST_SYNTH_SKELETON_MODEL_H_

#include <Eigen/Core>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/skeleton.h"

namespace posecast::synth {

// Names of the joints that carry RawJoint::asf (every non-root joint of an ASF skeleton), in
// joint order. Fails naming the first non-root joint without ASF data.
absl::StatusOr<std::vector<std::string>> BoneNames(const Skeleton& skeleton);
// Their AsfBone::length_m, same order.
absl::StatusOr<std::vector<double>> BoneLengths(const Skeleton& skeleton);

// The skeleton with bone i (BoneNames order) of length lengths_m[i]. Fails when the skeleton is
// not ASF-derived, a bone has translation DOFs, the count differs or a length is not positive
// and finite (naming the bone).
absl::StatusOr<Skeleton> WithBoneLengths(const Skeleton& skeleton,
                                         std::span<const double> lengths_m);

// The bones' ASF directions (unit, global rest frame), BoneNames order.
absl::StatusOr<std::vector<Eigen::Vector3d>> BoneDirections(const Skeleton& skeleton);
// The skeleton with bone i of length lengths_m[i] and direction directions[i] (normalised), so
// that ReadAsf of WriteAsf of the result reproduces it. Fails as WithBoneLengths does and on a
// zero or non-finite direction (naming the bone).
absl::StatusOr<Skeleton> WithBoneGeometry(const Skeleton& skeleton,
                                          std::span<const double> lengths_m,
                                          std::span<const Eigen::Vector3d> directions);

// Tangent basis [e1 e2] of a unit bone direction d: e1 = normalize(ref × d), e2 = d × e1, with
// ref = +Y unless |d_y| > 0.9 (then +Z). Both references are mirror-invariant (x → −x), so
// mirrored directions get bases with e1_r = −M e1_l, e2_r = M e2_l.
Eigen::Matrix<double, 3, 2> BoneDirectionBasis(const Eigen::Vector3d& direction);
// d = normalize(mean + E·w) (w: 2 gnomonic coordinates) and back, w = Eᵀd / (meanᵀd).
Eigen::Vector3d CorrectedBoneDirection(const Eigen::Vector3d& mean, const Eigen::Vector2d& w);
Eigen::Vector2d BoneDirectionCoordinates(const Eigen::Vector3d& mean,
                                         const Eigen::Vector3d& direction);

struct SkeletonModelOptions {
  // Principal components kept: the fewest explaining this fraction of the variance …
  double explained_variance = 0.95;
  // … but at most this many.
  int max_components = 6;
  // Floors on the learnt σ (relative length units), so that a small corpus never yields a prior
  // that forbids what it has not seen.
  double min_residual_sd = 0.01;
  double min_asymmetry_sd = 0.01;
  // Floors on the learnt direction σ (radians, per gnomonic axis), pair average and difference.
  double min_direction_sd_rad = 0.0175;  // 1°
  double min_direction_asymmetry_sd_rad = 0.0175;
};

class SkeletonModel {
 public:
  // Learns from skeletons of one topology (SameTopology with the first); the template skeleton
  // (topology, axes, DOFs, limits) is the first one with its bone directions replaced by the
  // normalised mean directions and its lengths by the mean lengths. Fails with fewer than two
  // subjects, on a topology mismatch (naming the subject) or a non-ASF skeleton.
  static absl::StatusOr<SkeletonModel> Learn(std::span<const Skeleton> subjects,
                                             const SkeletonModelOptions& options = {});

  // JSON text (see docs/calibration.md) and back. `source` names the text in errors.
  std::string Serialize() const;
  static absl::StatusOr<SkeletonModel> Parse(std::string_view text, std::string_view source);
  absl::Status Save(const std::string& path) const;
  static absl::StatusOr<SkeletonModel> Load(const std::string& path);

  // The mean skeleton (bone lengths = mean_lengths()).
  const Skeleton& template_skeleton() const { return template_; }
  const std::vector<std::string>& bone_names() const { return bone_names_; }
  const std::vector<double>& mean_lengths() const { return mean_; }
  int num_bones() const { return static_cast<int>(mean_.size()); }
  // Tied groups: group_of(b) for each bone; a group has one or two (left/right) bones.
  const std::vector<int>& group_of() const { return group_of_; }
  const std::vector<std::string>& group_names() const { return group_names_; }
  int num_groups() const { return static_cast<int>(group_names_.size()); }
  // Principal components over the groups' relative lengths (num_components × num_groups rows
  // orthonormal) and their standard deviations; the isotropic residual σ outside them.
  const Eigen::MatrixXd& components() const { return components_; }
  const Eigen::VectorXd& component_sd() const { return component_sd_; }
  double residual_sd() const { return residual_sd_; }
  // σ of x_l − x_r per group (0 for unpaired groups).
  const Eigen::VectorXd& asymmetry_sd() const { return asymmetry_sd_; }
  int num_subjects() const { return num_subjects_; }

  // Direction statistics (absent in version-1 model files: then has_direction_prior() is false
  // and calibration keeps the template's directions). Per group and gnomonic axis: σ of the
  // direction (pair average for pairs) and σ of the pair difference (0 for unpaired groups).
  bool has_direction_prior() const { return direction_sd_.rows() > 0; }
  const Eigen::MatrixX2d& direction_sd() const { return direction_sd_; }
  const Eigen::MatrixX2d& direction_asymmetry_sd() const { return direction_asymmetry_sd_; }
  // The direction prior as a whitened linear residual r = A_w·w over the corrections w (2 per
  // bone, BoneNames order, bone-major) on the template's bases; empty without a direction prior.
  const Eigen::MatrixXd& direction_prior_matrix() const { return direction_prior_a_; }

  // The prior as a linear whitened residual r = A·s + b (s in metres, BoneNames order) whose
  // squared norm is the negative log-density up to a constant: PCA coefficients / σ_h, the
  // residual outside the subspace / σ_res, and each pair's asymmetry / σ_asym.
  const Eigen::MatrixXd& prior_matrix() const { return prior_a_; }
  const Eigen::VectorXd& prior_offset() const { return prior_b_; }
  // Model coefficients λ of a length vector (projection onto the components).
  Eigen::VectorXd Coefficients(std::span<const double> lengths_m) const;

 private:
  absl::Status Finish();  // builds group tables and the prior from the stored fields

  Skeleton template_;
  std::vector<std::string> bone_names_;
  std::vector<double> mean_;
  std::vector<int> group_of_;
  std::vector<std::string> group_names_;
  Eigen::MatrixXd components_;
  Eigen::VectorXd component_sd_;
  double residual_sd_ = 0.01;
  Eigen::VectorXd asymmetry_sd_;
  int num_subjects_ = 0;
  Eigen::MatrixX2d direction_sd_;
  Eigen::MatrixX2d direction_asymmetry_sd_;
  Eigen::MatrixXd direction_prior_a_;
  Eigen::MatrixXd prior_a_;
  Eigen::VectorXd prior_b_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_SKELETON_MODEL_H_
