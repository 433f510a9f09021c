// Local models: from the K nearest database windows, a Gaussian prior over the next normalised
// pose (docs/synthesis.md). Five implementations behind one interface:
//   kPaper — Liu et al. 2014 eqs. 4–8 as published: PCA of the joint input–output matrix [X Y],
//            regression in the principal subspace, residual σ per DOF.
//   kOurs  — the product's model: the same joint-PCA regression, shrunk towards the neighbours'
//            mean (ridge), fed the current sensor features next to the history (the synthesiser
//            appends them to X and x), carrying part of the previous pose's deviation from the
//            neighbours' subspace, with the neighbours' output covariance as the prior's
//            covariance instead of a diagonal (docs/synthesis.md, "Our model").
//   kLpcr  — Liu et al. 2011: principal component regression (PCA of X, least squares to Y).
//   kLpca  — Chai & Hodgins 2005: PCA of the neighbours' poses, prior in that subspace (dense
//            square-root information), no regression.
//   kIk    — no database: a weak smoothness prior around the previous pose.
// Fit() allocates nothing once the workspace was made for (max_k, d_in, n).
#ifndef POSECAST_SYNTH_LOCAL_MODEL_H_
#define POSECAST_SYNTH_LOCAL_MODEL_H_

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string_view>

#include "absl/status/statusor.h"

namespace posecast::synth {

enum class LocalModelKind { kOurs, kPaper, kLpcr, kLpca, kIk };
std::string_view LocalModelName(LocalModelKind kind);  // "ours", "paper", "lpcr", "lpca", "ik"
std::optional<LocalModelKind> ParseLocalModel(std::string_view name);

// prior residual = [inv_sigma ⊙ (q − mean); sqrt_info.topRows(sqrt_info_rows) · (q − mean)].
struct Prior {
  Prior() = default;
  explicit Prior(int num_dofs);
  Eigen::VectorXd mean;
  Eigen::VectorXd inv_sigma;
  Eigen::MatrixXd sqrt_info;  // capacity num_dofs × num_dofs
  int sqrt_info_rows = 0;
};

// Principal components each method keeps by default, each chosen on the validation motions
// (docs/evaluation.md): ours 12 (with its 60 neighbours), lpca 8, paper and lpcr 4 (ik has no
// subspace: 1).
int DefaultMaxComponents(LocalModelKind kind);
// Neighbours K each method uses by default, chosen on the validation motions: ours 60, paper,
// lpcr and lpca 40 (K 60 made those no better), ik none (it reads no database; 40 keeps the
// shared KNN workspace sizing uniform).
int DefaultNeighbours(LocalModelKind kind);

struct LocalModelOptions {
  // Principal components kept: the smallest number explaining `energy` of the variance, at most
  // max_components.
  double energy = 0.98;
  // 0 = the method's validated default, DefaultMaxComponents(kind).
  int max_components = 0;
  double ridge = 1e-6;  // Tikhonov term in the subspace regressions (kPaper, kLpcr)
  // kOurs: Tikhonov term of its subspace regression. The normal matrix VₓᵀVₓ has entries ≤ 1 (the
  // joint directions are orthonormal), so 1 shrinks the prediction well towards the neighbours'
  // mean where the query is poorly explained.
  double ours_ridge = 1.0;
  // kOurs: fraction of the previous pose's deviation from its reconstruction in the neighbours'
  // subspace that is added to the prediction (an actor's own style persists from frame to
  // frame). Applies to the joint angles and root rotation, not to the root translation. Requires
  // the input's first n entries to be the previous normalised pose (WindowDatabase's layout).
  double ours_carry = 0.4;
  double sigma_floor_rad = 0.105;        // lower bound on every per-DOF σ (6°; metres for root)
  double ik_smoothness_sigma_rad = 0.2;  // kIk: σ of the smoothness prior around the previous pose
};

class LocalModel {
 public:
  virtual ~LocalModel() = default;
  virtual LocalModelKind kind() const = 0;
  // X: K × d_in inputs, Y: K × n outputs (rows are neighbours, 1 ≤ K ≤ max_k), x: the query input,
  // previous: the previous normalised pose (used by kIk only; kIk ignores X, Y, x). Fills `prior`
  // (resized once if it was not made for n DOFs). No allocation for any K ≤ max_k, provided the
  // arguments are plain column-major storage (an Eigen::Ref to a strided expression copies).
  // kPaper/kLpcr/kIk: diagonal inv_sigma only. kOurs/kLpca: inv_sigma = 0 and n dense rows (the
  // symmetric square root of the subspace information, docs in local_model.cc).
  virtual void Fit(const Eigen::Ref<const Eigen::MatrixXd>& X,
                   const Eigen::Ref<const Eigen::MatrixXd>& Y,
                   const Eigen::Ref<const Eigen::VectorXd>& x,
                   const Eigen::Ref<const Eigen::VectorXd>& previous, Prior* prior) = 0;
};

// Creates a model with its workspace preallocated for up to max_k neighbours.
absl::StatusOr<std::unique_ptr<LocalModel>> CreateLocalModel(LocalModelKind kind, int max_k,
                                                             int input_dim, int num_dofs,
                                                             const LocalModelOptions& options);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_LOCAL_MODEL_H_
