// The four local models behind LocalModel (docs/synthesis.md, "Local models").
//
// Every data-driven model works in the K-dimensional "kernel" space of the neighbours: with the
// neighbour rows centred, the K×K Gram matrix of the rows has the same non-zero spectrum as the
// (much larger) covariance, and all projections onto principal directions V = Dᵀ·U·Λ^{-1/2} can be
// expressed through Gram matrices and the query's inner products with the K rows. This keeps the
// work at O(K²·(d_in + n) + K³) and every buffer sized by (max_k, d_in, n) up front.
//
// The leading eigenpairs of the Gram matrix come from Eigen's building blocks (Householder
// tridiagonalisation, implicit symmetric QR for the eigenvalues only) plus inverse iteration for
// the few kept eigenvectors (GramPca), all on caller-owned buffers:
// Eigen::SelfAdjointEigenSolver::compute allocates a Householder workspace on every call (and
// resizes to the problem size), which would break the no-allocation-per-frame guarantee.
#include "posecast/synth/local_model.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Householder>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {

std::string_view LocalModelName(LocalModelKind kind) {
  switch (kind) {
    case LocalModelKind::kOurs:
      return "ours";
    case LocalModelKind::kPaper:
      return "paper";
    case LocalModelKind::kLpcr:
      return "lpcr";
    case LocalModelKind::kLpca:
      return "lpca";
    case LocalModelKind::kIk:
      return "ik";
  }
  return "unknown";
}

std::optional<LocalModelKind> ParseLocalModel(std::string_view name) {
  for (LocalModelKind kind : {LocalModelKind::kOurs, LocalModelKind::kPaper, LocalModelKind::kLpcr,
                              LocalModelKind::kLpca, LocalModelKind::kIk}) {
    if (name == LocalModelName(kind)) return kind;
  }
  return std::nullopt;
}

int DefaultMaxComponents(LocalModelKind kind) {
  switch (kind) {
    case LocalModelKind::kOurs:
      return 12;
    case LocalModelKind::kLpca:
      return 8;
    case LocalModelKind::kPaper:
    case LocalModelKind::kLpcr:
      return 4;
    case LocalModelKind::kIk:
      return 1;
  }
  return 1;
}

int DefaultNeighbours(LocalModelKind kind) { return kind == LocalModelKind::kOurs ? 60 : 40; }

Prior::Prior(int num_dofs)
    : mean(Eigen::VectorXd::Zero(num_dofs)),
      inv_sigma(Eigen::VectorXd::Zero(num_dofs)),
      sqrt_info(Eigen::MatrixXd::Zero(num_dofs, num_dofs)) {}

namespace {

using MapMatrix = Eigen::Map<Eigen::MatrixXd>;
using MapVector = Eigen::Map<Eigen::VectorXd>;

// Components whose Gram eigenvalue is below this fraction of the largest are numerical noise
// (their directions, divided by sqrt(λ), would be dominated by rounding errors).
constexpr double kRelativeEigenvalueFloor = 1e-10;

// Bisection brackets an eigenvalue to this relative width; inverse iteration from there converges
// in a few sweeps and the Rayleigh quotient gives the eigenvalue to rounding.
constexpr double kBisectionTolerance = 1e-6;
// Inverse-iteration sweeps per eigenvector. The shift is an eigenvalue accurate to rounding, so
// one solve already amplifies its direction by ~1/ε over the rest; the others polish it.
constexpr int kInverseIterations = 3;

// PCA of K centred rows through their K×K Gram matrix, on buffers sized for max_k rows.
//
// Only the r ≤ max_components leading eigenpairs are needed, so instead of the full symmetric QR
// with eigenvector accumulation (O(K³) with a large constant, and most of a local model's time at
// K ≥ 40) the Gram matrix is tridiagonalised (T = QᵀGQ, Householder), T's leading eigenvalues
// come from bisection on Sturm counts, each kept eigenvalue's vector of T from inverse iteration on
// T − λI (a pivoted tridiagonal LU, LAPACK dgttrf/dgtts2, re-orthogonalised against the vectors
// before it, as dstein does within clusters), and the K-vectors are Q applied to those.
class GramPca {
 public:
  GramPca(int max_k, int max_components)
      : max_r_(std::max(1, std::min(max_components, max_k - 1))),
        gram_(max_k * max_k),
        tridiag_diag_(max_k),
        tridiag_sub_(max_k),
        hcoeffs_(max_k),
        sub_squared_(max_k),
        bisect_low_(max_r_),
        bisect_high_(max_r_),
        bisect_mid_(max_r_),
        pivots_(max_r_),
        below_(max_r_),
        lu_d_(max_k),
        lu_dl_(max_k),
        lu_du_(max_k),
        lu_du2_(max_k),
        lu_inv_d_(max_k),
        pivot_swapped_(max_k),
        tridiag_vectors_(max_k, max_r_),
        weights_(max_k, max_r_),
        eigenvalues_(max_r_) {}

  // The K×K Gram matrix; the caller fills its lower triangle before Decompose(k, ...). Contiguous
  // (stride K), as Eigen's tridiagonalisation requires.
  MapMatrix gram(int k) { return MapMatrix(gram_.data(), k, k); }

  // Decomposes gram(k) (destroyed) and keeps the smallest number of leading components that
  // reaches `energy` of the total variance, at most max_components and K − 1. Returns that number
  // r; 0 when the rows have no variance or the decomposition failed (non-finite input).
  int Decompose(int k, double energy) {
    r_ = 0;
    if (k < 2) return 0;
    MapMatrix a = gram(k);
    // A Gram matrix is positive semi-definite: its largest entry is on the diagonal.
    const double total = a.diagonal().sum();
    const double scale = a.diagonal().maxCoeff();
    if (!std::isfinite(total) || !(total > 0.0) || !(scale > 0.0)) return 0;
    for (int j = 0; j < k; ++j) a.col(j).tail(k - j) /= scale;

    MapVector hcoeffs(hcoeffs_.data(), k - 1);
    Eigen::internal::tridiagonalization_inplace(a, hcoeffs);
    tridiag_diag_.head(k) = a.diagonal();
    tridiag_sub_.head(k - 1) = a.diagonal<-1>();
    // Gershgorin bounds of the spectrum.
    double low = std::numeric_limits<double>::infinity();
    double high = -low;
    for (int i = 0; i < k; ++i) {
      const double radius = (i > 0 ? std::abs(tridiag_sub_(i - 1)) : 0.0) +
                            (i + 1 < k ? std::abs(tridiag_sub_(i)) : 0.0);
      low = std::min(low, tridiag_diag_(i) - radius);
      high = std::max(high, tridiag_diag_(i) + radius);
    }
    if (!std::isfinite(low) || !std::isfinite(high)) return 0;
    const double norm = std::max(std::abs(low), std::abs(high));
    // The leading eigenvalues by bisection, descending; then the energy rule picks r.
    const int max_r = std::min(max_r_, k - 1);
    BisectLeading(k, max_r, low, high, norm);
    double captured = 0.0;
    const double largest = bisect_low_(0);
    while (r_ < max_r) {
      const double lambda = 0.5 * (bisect_low_(r_) + bisect_high_(r_));
      if (!(largest > 0.0) || lambda <= kRelativeEigenvalueFloor * largest) break;
      eigenvalues_(r_) = lambda;
      captured += lambda * scale;
      ++r_;
      if (captured >= energy * total) break;
    }
    if (r_ == 0) return 0;

    for (int i = 0; i < r_; ++i) {
      if (!TridiagonalEigenvector(k, norm, i, &eigenvalues_(i))) {
        r_ = 0;
        return 0;
      }
    }
    // K-vectors: Q·v, Q = H_0·H_1·…·H_{K−2}, H_j = I − τ_j u_j u_jᵀ acting on rows j+1..K−1 with
    // u_j = [1; a(j+2.., j)] (Eigen's tridiagonalization_inplace layout).
    auto v = tridiag_vectors_.topLeftCorner(k, r_);
    for (int j = k - 2; j >= 0; --j) {
      const double tau = hcoeffs(j);
      if (tau == 0.0) continue;
      const int tail = k - j - 2;
      for (int c = 0; c < r_; ++c) {
        double dot = v(j + 1, c);
        if (tail > 0) dot += a.col(j).segment(j + 2, tail).dot(v.col(c).segment(j + 2, tail));
        dot *= tau;
        v(j + 1, c) -= dot;
        if (tail > 0) v.col(c).segment(j + 2, tail) -= dot * a.col(j).segment(j + 2, tail);
      }
    }
    for (int i = 0; i < r_; ++i) {
      eigenvalues_(i) *= scale;
      weights_.col(i).head(k) = v.col(i) / std::sqrt(eigenvalues_(i));
    }
    return r_;
  }

  int max_components() const { return max_r_; }
  // K × r, column i = u_i / sqrt(λ_i): Dᵀ·weights are the orthonormal principal directions of the
  // centred rows D, and D·x projected on them is weightsᵀ·(D·x).
  auto weights(int k) const { return weights_.topLeftCorner(k, r_); }
  // The kept Gram eigenvalues λ_i (K × the variance along component i), descending.
  auto eigenvalues() const { return eigenvalues_.head(r_); }

 private:
  // Brackets the `count` largest eigenvalues of the tridiagonal matrix (all in [low, high]) to a
  // relative kBisectionTolerance: [bisect_low_(j), bisect_high_(j)] holds the j-th largest. The
  // brackets are bisected in lockstep on Sturm counts (the number of negative pivots of the LDLᵀ
  // factorisation of T − xI is the number of eigenvalues below x), so the divisions of the
  // `count` independent recurrences overlap instead of waiting on each other.
  void BisectLeading(int k, int count, double low, double high, double norm) {
    const double floor = 4.0 * std::numeric_limits<double>::epsilon() * norm;
    const double tiny = std::numeric_limits<double>::min() / std::numeric_limits<double>::epsilon();
    const double pivot_floor = tiny * std::max(1.0, norm);
    for (int j = 0; j < count; ++j) {
      bisect_low_(j) = low;
      bisect_high_(j) = high;
    }
    for (int i = 0; i + 1 < k; ++i) sub_squared_(i) = tridiag_sub_(i) * tridiag_sub_(i);
    while (true) {
      bool open = false;
      for (int j = 0; j < count; ++j) {
        bisect_mid_(j) = 0.5 * (bisect_low_(j) + bisect_high_(j));
        open = open || bisect_high_(j) - bisect_low_(j) >
                           std::max(floor, kBisectionTolerance * std::abs(bisect_high_(j)));
        pivots_(j) = tridiag_diag_(0) - bisect_mid_(j);
        below_(j) = 0;
      }
      if (!open) return;
      for (int i = 0;; ++i) {
        for (int j = 0; j < count; ++j) {
          double q = pivots_(j);
          if (std::abs(q) < pivot_floor) q = -pivot_floor;
          below_(j) += q < 0.0 ? 1 : 0;
          pivots_(j) = q;
        }
        if (i + 1 >= k) break;
        for (int j = 0; j < count; ++j) {
          pivots_(j) = tridiag_diag_(i + 1) - bisect_mid_(j) - sub_squared_(i) / pivots_(j);
        }
      }
      for (int j = 0; j < count; ++j) {
        // Ascending index of the j-th largest eigenvalue: k − 1 − j.
        if (below_(j) > k - 1 - j) {
          bisect_high_(j) = bisect_mid_(j);
        } else {
          bisect_low_(j) = bisect_mid_(j);
        }
      }
    }
  }

  // Column `index` of tridiag_vectors_: the unit eigenvector of the tridiagonal matrix
  // (tridiag_diag_, tridiag_sub_) for the eigenvalue near *lambda_in_out, orthogonal to the
  // columns before it; *lambda_in_out becomes its Rayleigh quotient. `norm` bounds the matrix's
  // norm (for the pivot guard). False on non-finite values.
  bool TridiagonalEigenvector(int k, double norm, int index, double* lambda_in_out) {
    const double lambda = *lambda_in_out;
    // LU of T − λI with partial pivoting (dgttrf): U has two superdiagonals.
    const double tiny = std::numeric_limits<double>::epsilon() * norm;
    for (int i = 0; i < k; ++i) lu_d_(i) = tridiag_diag_(i) - lambda;
    for (int i = 0; i + 1 < k; ++i) {
      lu_dl_(i) = tridiag_sub_(i);
      lu_du_(i) = tridiag_sub_(i);
      lu_du2_(i) = 0.0;
    }
    for (int i = 0; i + 1 < k; ++i) {
      if (std::abs(lu_d_(i)) >= std::abs(lu_dl_(i))) {
        pivot_swapped_[i] = 0;
        if (lu_d_(i) == 0.0) lu_d_(i) = tiny;
        const double fact = lu_dl_(i) / lu_d_(i);
        lu_dl_(i) = fact;
        lu_d_(i + 1) -= fact * lu_du_(i);
      } else {
        pivot_swapped_[i] = 1;
        const double fact = lu_d_(i) / lu_dl_(i);
        lu_d_(i) = lu_dl_(i);
        lu_dl_(i) = fact;
        const double temp = lu_du_(i);
        lu_du_(i) = lu_d_(i + 1);
        lu_d_(i + 1) = temp - fact * lu_d_(i + 1);
        if (i + 2 < k) {
          lu_du2_(i) = lu_du_(i + 1);
          lu_du_(i + 1) = -fact * lu_du_(i + 1);
        }
      }
    }
    // A (near) zero pivot means λ is (near) exact: perturbing it keeps the solve finite and
    // still amplifies the eigenvector.
    for (int i = 0; i < k; ++i) {
      if (std::abs(lu_d_(i)) < tiny) lu_d_(i) = std::copysign(tiny, lu_d_(i));
      // The back substitution is one dependent chain per sweep: multiply, not divide.
      lu_inv_d_(i) = 1.0 / lu_d_(i);
    }
    auto x = tridiag_vectors_.col(index).head(k);
    // A fixed start with a component along every eigenvector (in practice).
    for (int i = 0; i < k; ++i)
      x(i) = 1.0 + 0.5 * static_cast<double>((7 * i + 3 * index) % 11) / 11;
    for (int sweep = 0; sweep < kInverseIterations; ++sweep) {
      for (int i = 0; i + 1 < k; ++i) {  // forward: L and the row interchanges
        if (pivot_swapped_[i]) {
          const double temp = x(i);
          x(i) = x(i + 1);
          x(i + 1) = temp - lu_dl_(i) * x(i);
        } else {
          x(i + 1) -= lu_dl_(i) * x(i);
        }
      }
      x(k - 1) *= lu_inv_d_(k - 1);
      if (k > 1) x(k - 2) = (x(k - 2) - lu_du_(k - 2) * x(k - 1)) * lu_inv_d_(k - 2);
      for (int i = k - 3; i >= 0; --i) {
        x(i) = (x(i) - lu_du_(i) * x(i + 1) - lu_du2_(i) * x(i + 2)) * lu_inv_d_(i);
      }
      for (int j = 0; j < index; ++j) {
        const auto previous = tridiag_vectors_.col(j).head(k);
        x -= previous.dot(x) * previous;
      }
      const double length = x.norm();
      if (!std::isfinite(length) || !(length > 0.0)) return false;
      x /= length;
    }
    // Rayleigh quotient xᵀTx: the eigenvalue to second order in the vector's error.
    double rayleigh = tridiag_diag_(0) * x(0) * x(0);
    for (int i = 1; i < k; ++i) {
      rayleigh += tridiag_diag_(i) * x(i) * x(i) + 2.0 * tridiag_sub_(i - 1) * x(i - 1) * x(i);
    }
    *lambda_in_out = rayleigh;
    return std::isfinite(rayleigh);
  }

  int max_r_;
  int r_ = 0;
  Eigen::VectorXd gram_;          // max_k² storage so that gram(k) is contiguous for every k
  Eigen::VectorXd tridiag_diag_;  // T
  Eigen::VectorXd tridiag_sub_;
  Eigen::VectorXd hcoeffs_;
  Eigen::VectorXd sub_squared_;                                     // T's subdiagonal, squared
  Eigen::VectorXd bisect_low_, bisect_high_, bisect_mid_, pivots_;  // per bracket
  Eigen::VectorXi below_;
  Eigen::VectorXd lu_d_, lu_dl_, lu_du_, lu_du2_;  // LU of T − λI
  Eigen::VectorXd lu_inv_d_;                       // 1 / lu_d_
  std::vector<char> pivot_swapped_;
  Eigen::MatrixXd tridiag_vectors_;  // T's eigenvectors, then Q times them
  Eigen::MatrixXd weights_;
  Eigen::VectorXd eigenvalues_;
};

// Shared state of the data-driven models: centred neighbours and residual bookkeeping.
class DataModel : public LocalModel {
 public:
  DataModel(int max_k, int input_dim, int num_dofs, const LocalModelOptions& options,
            bool needs_inputs)
      : max_k_(max_k),
        d_in_(input_dim),
        n_(num_dofs),
        options_(options),
        mu_x_(needs_inputs ? input_dim : 0),
        mu_y_(num_dofs),
        xc_(needs_inputs ? max_k : 0, needs_inputs ? input_dim : 0),
        yc_(max_k, num_dofs),
        query_(needs_inputs ? input_dim : 0),
        query_gram_(max_k),
        query_scores_(std::max(1, std::min(options.max_components, max_k - 1))),
        residual_(max_k, num_dofs),
        pca_(max_k, options.max_components),
        directions_(num_dofs, pca_.max_components()),
        scaled_directions_(num_dofs, pca_.max_components()) {}

 protected:
  // Checks shapes (programmer errors), makes `prior` the right size (allocates only when it was
  // not), centres the neighbours and returns K.
  int Prepare(const Eigen::Ref<const Eigen::MatrixXd>& X,
              const Eigen::Ref<const Eigen::MatrixXd>& Y,
              const Eigen::Ref<const Eigen::VectorXd>& x, bool use_inputs, Prior* prior) {
    const int k = static_cast<int>(Y.rows());
    assert(k >= 1 && k <= max_k_);
    assert(Y.cols() == n_);
    if (use_inputs) {
      assert(X.rows() == k && X.cols() == d_in_ && x.size() == d_in_);
    }
    if (prior->mean.size() != n_ || prior->inv_sigma.size() != n_ ||
        prior->sqrt_info.rows() != n_ || prior->sqrt_info.cols() != n_) {
      *prior = Prior(n_);
    }
    mu_y_.noalias() = Y.colwise().mean().transpose();
    yc_.topRows(k) = Y.rowwise() - mu_y_.transpose();
    if (use_inputs) {
      mu_x_.noalias() = X.colwise().mean().transpose();
      xc_.topRows(k) = X.rowwise() - mu_x_.transpose();
      query_ = x - mu_x_;
      // Inner products of the query with the centred neighbour inputs: every projection of the
      // query onto a principal direction V_x = X_cᵀ·W is Wᵀ·(X_c·x).
      query_gram_.head(k).noalias() = xc_.topRows(k) * query_;
    }
    return k;
  }

  // σ_d = sqrt(RMS_k(residual_kd)² + floor²) for the first k rows of residual_.
  void WriteResidualSigma(int k, Prior* prior) const {
    const double floor2 = options_.sigma_floor_rad * options_.sigma_floor_rad;
    for (int d = 0; d < n_; ++d) {
      const double mean_square = residual_.col(d).head(k).squaredNorm() / k;
      prior->inv_sigma(d) = 1.0 / std::sqrt(mean_square + floor2);
    }
    prior->sqrt_info_rows = 0;
  }

  // A Gaussian prior whose covariance is the spread of the first k rows of `rows` (centred, n
  // columns) plus σ_f²·I: information = U·diag(1/(λ_i/K + σ_f²))·Uᵀ + (1/σ_f²)·(I − UUᵀ) with U the
  // rows' principal directions. In-subspace information is the smaller, so it is written as the
  // exact symmetric square root S = (1/σ_f)·I + U·diag(1/sqrt(λ_i/K + σ_f²) − 1/σ_f)·Uᵀ in all n
  // dense rows, and inv_sigma is 0. The mean is left to the caller.
  void WriteSubspaceInformation(const Eigen::Ref<const Eigen::MatrixXd>& rows, int k,
                                Prior* prior) {
    MapMatrix gram = pca_.gram(k);
    gram.triangularView<Eigen::Lower>().setZero();
    gram.selfadjointView<Eigen::Lower>().rankUpdate(rows);
    const int r = pca_.Decompose(k, options_.energy);
    const double inv_sigma_perp = 1.0 / options_.sigma_floor_rad;
    const double floor2 = options_.sigma_floor_rad * options_.sigma_floor_rad;
    prior->inv_sigma.setZero();
    prior->sqrt_info_rows = n_;
    auto sqrt_info = prior->sqrt_info.topRows(n_);
    if (r == 0) {
      sqrt_info.setZero();
    } else {
      auto u = directions_.leftCols(r);
      u.noalias() = rows.transpose() * pca_.weights(k);
      auto scaled = scaled_directions_.leftCols(r);
      const auto lambda = pca_.eigenvalues();
      for (int i = 0; i < r; ++i) {
        const double variance = lambda(i) / k;
        scaled.col(i) = (1.0 / std::sqrt(variance + floor2) - inv_sigma_perp) * u.col(i);
      }
      sqrt_info.noalias() = scaled * u.transpose();
    }
    sqrt_info.diagonal().array() += inv_sigma_perp;
  }

  // No usable subspace (identical neighbours, K = 1, non-finite data): the neighbours' mean with
  // their spread as σ.
  void FitMeanOnly(int k, Prior* prior) {
    prior->mean = mu_y_;
    residual_.topRows(k) = yc_.topRows(k);
    WriteResidualSigma(k, prior);
  }

  int max_k_;
  int d_in_;
  int n_;
  LocalModelOptions options_;
  Eigen::VectorXd mu_x_;
  Eigen::VectorXd mu_y_;
  Eigen::MatrixXd xc_;            // centred inputs X − μ_x (first K rows)
  Eigen::MatrixXd yc_;            // centred outputs Y − μ_y (first K rows)
  Eigen::VectorXd query_;         // x − μ_x
  Eigen::VectorXd query_gram_;    // X_c·(x − μ_x)
  Eigen::VectorXd query_scores_;  // the query's coordinates in the principal subspace
  Eigen::MatrixXd residual_;      // training residuals (first K rows)
  GramPca pca_;
  Eigen::MatrixXd directions_;  // principal directions for WriteSubspaceInformation
  Eigen::MatrixXd scaled_directions_;
};

// Liu et al. 2014 eqs. 4–8: PCA of the joint matrix [X Y], regression in the principal subspace.
// With the principal directions V = [V_x; V_y] (orthonormal columns), a query x is explained by the
// subspace coordinates z minimising ‖V_x·z − (x − μ_x)‖² + ridge·‖z‖², and the prediction is
// μ_y + V_y·z. kPaper: σ per DOF is the RMS of the same mapping's error on the K training rows.
// kOurs: ridge = ours_ridge, the part of the previous pose that V_x·z does not reconstruct is
// carried (ours_carry), and the covariance is the neighbours' output spread (as kLpca's) around
// that prediction.
class JointRegressionModel final : public DataModel {
 public:
  JointRegressionModel(LocalModelKind kind, int max_k, int input_dim, int num_dofs,
                       const LocalModelOptions& options)
      : DataModel(max_k, input_dim, num_dofs, options, /*needs_inputs=*/true),
        kind_(kind),
        gram_x_(max_k, max_k),
        train_scores_(max_k, pca_.max_components()),
        normal_(pca_.max_components(), pca_.max_components()),
        solved_scores_(pca_.max_components(), max_k),
        v_y_(num_dofs, pca_.max_components()),
        neighbour_weights_(max_k),
        reconstruction_(kind == LocalModelKind::kOurs ? num_dofs : 0) {
    assert(kind == LocalModelKind::kOurs || kind == LocalModelKind::kPaper);
    assert(kind == LocalModelKind::kPaper || input_dim >= num_dofs);
  }

  LocalModelKind kind() const override { return kind_; }

  void Fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& Y,
           const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& previous, Prior* prior) override {
    const bool ours = kind_ == LocalModelKind::kOurs;
    const int k = Prepare(X, Y, x, /*use_inputs=*/true, prior);
    auto xc = xc_.topRows(k);
    auto yc = yc_.topRows(k);
    // G = X_c X_cᵀ + Y_c Y_cᵀ; the input part is kept to map training inputs into the subspace.
    auto gram_x = gram_x_.topLeftCorner(k, k);
    gram_x.triangularView<Eigen::Lower>().setZero();
    gram_x.selfadjointView<Eigen::Lower>().rankUpdate(xc);
    MapMatrix gram = pca_.gram(k);
    gram.triangularView<Eigen::Lower>() = gram_x;
    gram.selfadjointView<Eigen::Lower>().rankUpdate(yc);
    const int r = pca_.Decompose(k, options_.energy);
    if (r == 0) return ours ? FitNeighbourSpread(k, prior) : FitMeanOnly(k, prior);
    const auto w = pca_.weights(k);

    // Rows of T are V_xᵀ·(x_k − μ_x) = Wᵀ·X_c·(x_k − μ_x): T = G_x·W. VᵀV_x = Wᵀ·G_x·W.
    auto t = train_scores_.topLeftCorner(k, r);
    t.noalias() = gram_x.selfadjointView<Eigen::Lower>() * w;
    auto normal = normal_.topLeftCorner(r, r);
    normal.noalias() = w.transpose() * t;
    normal.diagonal().array() += ours ? options_.ours_ridge : options_.ridge;
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(normal);
    if (llt.info() != Eigen::Success) {
      return ours ? FitNeighbourSpread(k, prior) : FitMeanOnly(k, prior);
    }
    auto v_y = v_y_.leftCols(r);
    v_y.noalias() = yc.transpose() * w;

    auto s = query_scores_.head(r);
    s.noalias() = w.transpose() * query_gram_.head(k);
    llt.solveInPlace(s);
    prior->mean = mu_y_;
    prior->mean.noalias() += v_y * s;

    if (ours) {
      // V_x·z = X_cᵀ·(W·z): the previous pose's reconstruction from the subspace coordinates.
      auto combination = neighbour_weights_.head(k);
      combination.noalias() = w * s;
      reconstruction_.noalias() = xc.leftCols(n_).transpose() * combination;
      for (int d = kFirstCarriedDof; d < n_; ++d) {
        prior->mean(d) += options_.ours_carry * (query_(d) - reconstruction_(d));
      }
      // The covariance of the neighbours' outputs (this reuses pca_, which is no longer needed).
      WriteSubspaceInformation(yc, k, prior);
      return;
    }

    // Subspace coordinates of every training row (columns), then the training predictions.
    auto z = solved_scores_.topLeftCorner(r, k);
    z = t.transpose();
    llt.solveInPlace(z);
    residual_.topRows(k) = yc;
    residual_.topRows(k).noalias() -= z.transpose() * v_y.transpose();
    WriteResidualSigma(k, prior);
  }

 private:
  // Canonical poses start with the root translation (docs/synthesis.md): not carried.
  static constexpr int kFirstCarriedDof = 3;

  // No usable regression: the neighbours' mean with their covariance.
  void FitNeighbourSpread(int k, Prior* prior) {
    prior->mean = mu_y_;
    WriteSubspaceInformation(yc_.topRows(k), k, prior);
  }

  LocalModelKind kind_;
  Eigen::MatrixXd gram_x_;
  Eigen::MatrixXd train_scores_;
  Eigen::MatrixXd normal_;
  Eigen::MatrixXd solved_scores_;
  Eigen::MatrixXd v_y_;
  Eigen::VectorXd neighbour_weights_;
  Eigen::VectorXd reconstruction_;
};

// Liu et al. 2011: principal component regression. PCA of the centred inputs; the training scores
// are S = X_c·V_x = U·Λ^{1/2} (so SᵀS = Λ), B = (SᵀS + ridge·I)⁻¹·SᵀY_c, prediction
// μ_y + Bᵀ·V_xᵀ·(x − μ_x).
class LpcrModel final : public DataModel {
 public:
  LpcrModel(int max_k, int input_dim, int num_dofs, const LocalModelOptions& options)
      : DataModel(max_k, input_dim, num_dofs, options, /*needs_inputs=*/true),
        scores_(max_k, pca_.max_components()),
        coefficients_(pca_.max_components(), num_dofs) {}

  LocalModelKind kind() const override { return LocalModelKind::kLpcr; }

  void Fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& Y,
           const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& previous, Prior* prior) override {
    const int k = Prepare(X, Y, x, /*use_inputs=*/true, prior);
    auto yc = yc_.topRows(k);
    MapMatrix gram = pca_.gram(k);
    gram.triangularView<Eigen::Lower>().setZero();
    gram.selfadjointView<Eigen::Lower>().rankUpdate(xc_.topRows(k));
    const int r = pca_.Decompose(k, options_.energy);
    if (r == 0) return FitMeanOnly(k, prior);
    const auto w = pca_.weights(k);
    const auto lambda = pca_.eigenvalues();

    auto scores = scores_.topLeftCorner(k, r);
    scores = w * lambda.asDiagonal();
    auto b = coefficients_.topRows(r);
    b.noalias() = scores.transpose() * yc;
    b = (lambda.array() + options_.ridge).inverse().matrix().asDiagonal() * b;
    residual_.topRows(k) = yc;
    residual_.topRows(k).noalias() -= scores * b;
    WriteResidualSigma(k, prior);

    auto s = query_scores_.head(r);
    s.noalias() = w.transpose() * query_gram_.head(k);
    prior->mean = mu_y_;
    prior->mean.noalias() += b.transpose() * s;
  }

 private:
  Eigen::MatrixXd scores_;
  Eigen::MatrixXd coefficients_;
};

// Chai & Hodgins 2005: the pose should stay in the principal subspace U (n × r) of the neighbours'
// poses. Information = U·diag(1/(λ_i/K + σ_f²))·Uᵀ + (1/σ_⊥²)·(I − UUᵀ) with σ_⊥ = σ_f: each
// component is as loose as its own spread, everything outside the subspace is held at the floor.
// In-subspace information is the smaller of the two, so it cannot be written as a diagonal
// 1/σ_⊥ plus r real rows; the exact symmetric square root
// S = (1/σ_⊥)·I + U·diag(1/sqrt(λ_i/K + σ_f²) − 1/σ_⊥)·Uᵀ (SᵀS = information) fills all n dense
// rows and inv_sigma is 0.
class LpcaModel final : public DataModel {
 public:
  LpcaModel(int max_k, int input_dim, int num_dofs, const LocalModelOptions& options)
      : DataModel(max_k, input_dim, num_dofs, options, /*needs_inputs=*/false) {}

  LocalModelKind kind() const override { return LocalModelKind::kLpca; }

  void Fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& Y,
           const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& previous, Prior* prior) override {
    const int k = Prepare(X, Y, x, /*use_inputs=*/false, prior);
    prior->mean = mu_y_;
    WriteSubspaceInformation(yc_.topRows(k), k, prior);
  }
};

// The IK-only baseline: no database, a weak isotropic smoothness prior around the previous pose.
class IkModel final : public LocalModel {
 public:
  IkModel(int num_dofs, const LocalModelOptions& options)
      : n_(num_dofs), inv_sigma_(1.0 / options.ik_smoothness_sigma_rad) {}

  LocalModelKind kind() const override { return LocalModelKind::kIk; }

  void Fit(const Eigen::Ref<const Eigen::MatrixXd>& X, const Eigen::Ref<const Eigen::MatrixXd>& Y,
           const Eigen::Ref<const Eigen::VectorXd>& x,
           const Eigen::Ref<const Eigen::VectorXd>& previous, Prior* prior) override {
    assert(previous.size() == n_);
    if (prior->mean.size() != n_ || prior->inv_sigma.size() != n_ ||
        prior->sqrt_info.rows() != n_ || prior->sqrt_info.cols() != n_) {
      *prior = Prior(n_);
    }
    prior->mean = previous;
    prior->inv_sigma.setConstant(inv_sigma_);
    prior->sqrt_info_rows = 0;
  }

 private:
  int n_;
  double inv_sigma_;
};

absl::Status ValidateOptions(const LocalModelOptions& options) {
  if (!(options.energy > 0.0 && options.energy <= 1.0)) {
    return absl::InvalidArgumentError(
        StrCat("local model: energy must be in (0, 1], got ", options.energy));
  }
  if (options.max_components < 0) {
    return absl::InvalidArgumentError(StrCat(
        "local model: max_components must be at least 1 (or 0 for the method's default), got ",
        options.max_components));
  }
  if (!(options.ours_ridge >= 0.0) || !std::isfinite(options.ours_ridge)) {
    return absl::InvalidArgumentError(StrCat(
        "local model: ours_ridge must be finite and non-negative, got ", options.ours_ridge));
  }
  if (!(options.ours_carry >= 0.0 && options.ours_carry <= 1.0)) {
    return absl::InvalidArgumentError(
        StrCat("local model: ours_carry must be in [0, 1], got ", options.ours_carry));
  }
  if (!(options.ridge >= 0.0) || !std::isfinite(options.ridge)) {
    return absl::InvalidArgumentError(
        StrCat("local model: ridge must be finite and non-negative, got ", options.ridge));
  }
  if (!(options.sigma_floor_rad > 0.0) || !std::isfinite(options.sigma_floor_rad)) {
    return absl::InvalidArgumentError(StrCat(
        "local model: sigma_floor_rad must be finite and positive, got ", options.sigma_floor_rad));
  }
  if (!(options.ik_smoothness_sigma_rad > 0.0) || !std::isfinite(options.ik_smoothness_sigma_rad)) {
    return absl::InvalidArgumentError(
        StrCat("local model: ik_smoothness_sigma_rad must be finite and positive, got ",
               options.ik_smoothness_sigma_rad));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<LocalModel>> CreateLocalModel(
    LocalModelKind kind, int max_k, int input_dim, int num_dofs,
    const LocalModelOptions& given_options) {
  if (max_k < 2) {
    return absl::InvalidArgumentError(
        StrCat("local model: max_k must be at least 2 (PCA of centred neighbours), got ", max_k));
  }
  if (input_dim <= 0) {
    return absl::InvalidArgumentError(
        StrCat("local model: input_dim must be positive, got ", input_dim));
  }
  if (num_dofs <= 0) {
    return absl::InvalidArgumentError(
        StrCat("local model: num_dofs must be positive, got ", num_dofs));
  }
  if (absl::Status status = ValidateOptions(given_options); !status.ok()) return status;
  LocalModelOptions options = given_options;
  if (options.max_components == 0) options.max_components = DefaultMaxComponents(kind);
  switch (kind) {
    case LocalModelKind::kOurs:
      if (input_dim < num_dofs) {
        return absl::InvalidArgumentError(
            StrCat("local model: ours needs the previous pose in its input (input_dim ", input_dim,
                   " < num_dofs ", num_dofs, ")"));
      }
      [[fallthrough]];
    case LocalModelKind::kPaper:
      return std::make_unique<JointRegressionModel>(kind, max_k, input_dim, num_dofs, options);
    case LocalModelKind::kLpcr:
      return std::make_unique<LpcrModel>(max_k, input_dim, num_dofs, options);
    case LocalModelKind::kLpca:
      return std::make_unique<LpcaModel>(max_k, input_dim, num_dofs, options);
    case LocalModelKind::kIk:
      return std::make_unique<IkModel>(num_dofs, options);
  }
  return absl::InvalidArgumentError("local model: unknown kind");
}

}  // namespace posecast::synth
