#include "posecast/synth/knn.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>
#include <limits>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "posecast/core/str_cat.h"

namespace posecast::synth {
namespace {

// FLANN picks split dimensions with rand(); seeding it makes that part reproducible (the point
// shuffles use std::random_device inside FLANN and cannot be seeded).
constexpr unsigned kFlannSeed = 20140701;
// Rows per block when accumulating the covariance and projecting (bounds the double scratch).
constexpr Eigen::Index kBlockRows = 2048;
// Brute force ranks rows by their distance over the leading principal components first (a lower
// bound of the full distance, computed for every row in one vectorised pass) and completes the
// distance only for rows whose bound beats the current k-th best.
constexpr int kLeadingDims = 8;

using Neighbour = std::pair<float, int>;  // (squared distance, row); ties broken by row

}  // namespace

struct KnnIndex::Impl {
  KnnOptions options;
  int size = 0;
  int dims = 0;
  int reduced = 0;
  bool project = false;
  Eigen::VectorXd mean;                                                         // dims
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> basis;  // reduced × dims
  RowMatrix rows;  // size × reduced, centred (and projected)
  // The first min(kLeadingDims, reduced) columns of `rows`, column-major (each column contiguous
  // for the bound).
  Eigen::MatrixXf leading_cols;
  std::unique_ptr<flann::Index<flann::L2<float>>> flann;
};

struct KnnWorkspace::Impl {
  const KnnIndex::Impl* index = nullptr;
  int max_k = 0;
  Eigen::VectorXf centered;  // dims
  Eigen::VectorXf reduced;   // reduced dims
  Eigen::VectorXf bounds;    // size (brute force only): distance over the leading columns
  std::vector<Neighbour> heap;
  // Brute force: the previous query's neighbours (the next query is usually the next window, so
  // their successors seed the k best) and a per-row mark of the rows seeded this query.
  std::vector<int> previous;
  std::vector<int> seeds;
  std::vector<char> seeded;
  std::vector<size_t> flann_indices;
  std::vector<float> flann_distances;
};

std::string_view KnnBackendName(KnnBackend backend) {
  switch (backend) {
    case KnnBackend::kBruteForce:
      return "brute";
    case KnnBackend::kFlann:
      return "flann";
  }
  return "unknown";
}

std::optional<KnnBackend> ParseKnnBackend(std::string_view name) {
  if (name == "brute") return KnnBackend::kBruteForce;
  if (name == "flann") return KnnBackend::kFlann;
  return std::nullopt;
}

KnnWorkspace::KnnWorkspace(const KnnIndex& index, int max_k) : impl_(std::make_unique<Impl>()) {
  const KnnIndex::Impl& idx = *index.impl_;
  impl_->index = &idx;
  impl_->max_k = std::max(0, max_k);
  impl_->centered.setZero(idx.dims);
  impl_->reduced.setZero(idx.reduced);
  if (idx.options.backend == KnnBackend::kBruteForce) {
    impl_->bounds.setZero(idx.size);
    impl_->heap.reserve(impl_->max_k);
    impl_->previous.reserve(impl_->max_k);
    impl_->seeds.reserve(impl_->max_k);
    impl_->seeded.assign(idx.size, 0);
  } else {
    impl_->flann_indices.resize(impl_->max_k);
    impl_->flann_distances.resize(impl_->max_k);
  }
}
KnnWorkspace::~KnnWorkspace() = default;
KnnWorkspace::KnnWorkspace(KnnWorkspace&&) noexcept = default;
KnnWorkspace& KnnWorkspace::operator=(KnnWorkspace&&) noexcept = default;

KnnIndex::KnnIndex(KnnIndex&&) noexcept = default;
KnnIndex& KnnIndex::operator=(KnnIndex&&) noexcept = default;
KnnIndex::~KnnIndex() = default;

int KnnIndex::size() const { return impl_->size; }
int KnnIndex::dims() const { return impl_->dims; }
int KnnIndex::reduced_dims() const { return impl_->reduced; }
const KnnOptions& KnnIndex::options() const { return impl_->options; }

absl::StatusOr<KnnIndex> KnnIndex::Build(const RowMatrix& rows, const KnnOptions& options) {
  if (rows.rows() == 0 || rows.cols() == 0) {
    return absl::InvalidArgumentError(
        StrCat("KNN index: the row matrix is empty (", rows.rows(), " x ", rows.cols(), ")"));
  }
  if (rows.rows() > std::numeric_limits<int>::max()) {
    return absl::InvalidArgumentError(
        StrCat("KNN index: too many rows (", rows.rows(), "); at most 2^31-1 are supported"));
  }
  for (Eigen::Index r = 0; r < rows.rows(); ++r) {
    for (Eigen::Index c = 0; c < rows.cols(); ++c) {
      if (!std::isfinite(rows(r, c))) {
        return absl::InvalidArgumentError(
            StrCat("KNN index: row ", r, " column ", c, " is not finite (", rows(r, c), ")"));
      }
    }
  }
  if (options.pca_dims < 0) {
    return absl::InvalidArgumentError(
        StrCat("KNN index: pca_dims must be >= 0 (0: no reduction), got ", options.pca_dims));
  }
  if (options.backend == KnnBackend::kFlann) {
    if (options.flann_trees < 1) {
      return absl::InvalidArgumentError(
          StrCat("KNN index: flann_trees must be >= 1, got ", options.flann_trees));
    }
    if (options.flann_checks < 1 && options.flann_checks != flann::FLANN_CHECKS_UNLIMITED) {
      return absl::InvalidArgumentError(
          StrCat("KNN index: flann_checks must be >= 1 (or -1 for unlimited), got ",
                 options.flann_checks));
    }
  }

  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->size = static_cast<int>(rows.rows());
  impl->dims = static_cast<int>(rows.cols());
  const int d = impl->dims;
  const int n = impl->size;
  const int target = options.pca_dims == 0 ? d : std::min(options.pca_dims, d);
  // Keeping every component is a rotation, which changes no distance: skip it.
  impl->project = target < d;
  impl->reduced = target;

  impl->mean = rows.cast<double>().colwise().mean().transpose();
  Eigen::MatrixXd block;
  if (impl->project) {
    Eigen::MatrixXd covariance = Eigen::MatrixXd::Zero(d, d);
    for (Eigen::Index start = 0; start < n; start += kBlockRows) {
      const Eigen::Index count = std::min<Eigen::Index>(kBlockRows, n - start);
      block = rows.middleRows(start, count).cast<double>().rowwise() - impl->mean.transpose();
      covariance.selfadjointView<Eigen::Lower>().rankUpdate(block.transpose());
    }
    covariance = covariance.selfadjointView<Eigen::Lower>();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(covariance);
    if (eigen.info() != Eigen::Success) {
      return absl::InternalError("KNN index: PCA eigen-decomposition did not converge");
    }
    impl->basis.resize(target, d);
    for (int i = 0; i < target; ++i) {
      // Eigenvalues ascend; the sign is fixed (largest entry positive) so builds agree.
      Eigen::VectorXd axis = eigen.eigenvectors().col(d - 1 - i);
      Eigen::Index largest = 0;
      axis.cwiseAbs().maxCoeff(&largest);
      if (axis[largest] < 0) axis = -axis;
      impl->basis.row(i) = axis.transpose().cast<float>();
    }
  }
  impl->rows.resize(n, target);
  const Eigen::MatrixXd basis_d = impl->basis.cast<double>();
  for (Eigen::Index start = 0; start < n; start += kBlockRows) {
    const Eigen::Index count = std::min<Eigen::Index>(kBlockRows, n - start);
    block = rows.middleRows(start, count).cast<double>().rowwise() - impl->mean.transpose();
    if (impl->project) {
      impl->rows.middleRows(start, count) = (block * basis_d.transpose()).cast<float>();
    } else {
      impl->rows.middleRows(start, count) = block.cast<float>();
    }
  }
  impl->leading_cols = impl->rows.leftCols(std::min(kLeadingDims, target));

  if (options.backend == KnnBackend::kFlann) {
    flann::seed_random(kFlannSeed);
    const flann::Matrix<float> dataset(impl->rows.data(), n, target);
    impl->flann = std::make_unique<flann::Index<flann::L2<float>>>(
        dataset, flann::KDTreeIndexParams(options.flann_trees));
    impl->flann->buildIndex();
  }
  KnnIndex index;
  index.impl_ = std::move(impl);
  return index;
}

int KnnIndex::Search(std::span<const double> query, int k, KnnWorkspace* workspace,
                     std::span<int> out_rows, std::span<float> out_sq_distances) const {
  if (workspace == nullptr || workspace->impl() == nullptr) return 0;
  KnnWorkspace::Impl& ws = *workspace->impl();
  const Impl& idx = *impl_;
  if (ws.index != &idx || static_cast<int>(query.size()) != idx.dims) return 0;
  k = std::min({k, ws.max_k, idx.size, static_cast<int>(out_rows.size()),
                static_cast<int>(out_sq_distances.size())});
  if (k <= 0) return 0;

  for (int i = 0; i < idx.dims; ++i) {
    ws.centered[i] = static_cast<float>(query[i] - idx.mean[i]);
  }
  if (idx.project) {
    ws.reduced.noalias() = idx.basis * ws.centered;
  } else {
    ws.reduced = ws.centered;
  }

  if (idx.options.backend == KnnBackend::kFlann) {
    flann::Matrix<float> queries(ws.reduced.data(), 1, idx.reduced);
    flann::Matrix<size_t> indices(ws.flann_indices.data(), 1, k);
    flann::Matrix<float> distances(ws.flann_distances.data(), 1, k);
    const int found = idx.flann->knnSearch(queries, indices, distances, k,
                                           flann::SearchParams(idx.options.flann_checks));
    const int count = std::clamp(found, 0, k);
    for (int i = 0; i < count; ++i) {
      out_rows[i] = static_cast<int>(ws.flann_indices[i]);
      out_sq_distances[i] = ws.flann_distances[i];
    }
    return count;
  }

  // Every row's distance over the leading components bounds its full distance from below, so a
  // row whose bound is not below the k-th best so far cannot enter; the others are completed.
  const int leading = static_cast<int>(idx.leading_cols.cols());
  const int rest = idx.reduced - leading;
  auto bounds = ws.bounds.array();
  bounds = (idx.leading_cols.col(0).array() - ws.reduced[0]).square();
  for (int c = 1; c < leading; ++c) {
    bounds += (idx.leading_cols.col(c).array() - ws.reduced[c]).square();
  }
  const auto query_rest = ws.reduced.tail(rest);
  auto distance = [&](int i) {
    return bounds[i] + (idx.rows.row(i).tail(rest).transpose() - query_rest).squaredNorm();
  };
  // Seed the k best with the successors of the previous query's neighbours (any rows would do:
  // they only set the starting threshold), topped up with the first rows; then every other row
  // competes on the full (distance, row) order, so the result does not depend on the seeds.
  std::vector<Neighbour>& heap = ws.heap;  // max-heap of the k best so far
  heap.clear();
  ws.seeds.clear();
  auto seed = [&](int row) {
    if (row < 0 || row >= idx.size || ws.seeded[row]) return;
    ws.seeded[row] = 1;
    ws.seeds.push_back(row);
    heap.emplace_back(distance(row), row);
  };
  for (int row : ws.previous) {
    if (static_cast<int>(heap.size()) == k) break;
    seed(row + 1);
  }
  for (int row = 0; static_cast<int>(heap.size()) < k; ++row) seed(row);
  std::make_heap(heap.begin(), heap.end());
  const float* bound = ws.bounds.data();
  for (int i = 0; i < idx.size; ++i) {
    if (bound[i] > heap.front().first || ws.seeded[i]) continue;
    const Neighbour candidate(distance(i), i);
    if (candidate < heap.front()) {
      std::pop_heap(heap.begin(), heap.end());
      heap.back() = candidate;
      std::push_heap(heap.begin(), heap.end());
    }
  }
  for (int row : ws.seeds) ws.seeded[row] = 0;
  std::sort(heap.begin(), heap.end());
  ws.previous.clear();
  for (int i = 0; i < k; ++i) {
    out_rows[i] = heap[i].second;
    out_sq_distances[i] = heap[i].first;
    ws.previous.push_back(heap[i].second);
  }
  return k;
}

}  // namespace posecast::synth
