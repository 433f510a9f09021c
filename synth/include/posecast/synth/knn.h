// K-nearest-neighbour search over feature rows (window inputs or sensor features).
// Rows are optionally reduced by PCA (fitted on the rows themselves) before indexing.
// Backends: kBruteForce — exact over the reduced rows, allocation-free per query (the real-time
// default): a vectorised pass bounds every row's distance by its leading principal components,
// and only rows whose bound beats the k best so far (seeded with the successors of the previous
// query's neighbours) are completed; kFlann — FLANN randomised kd-trees
// (approximate; FLANN allocates inside each query, and FLANN 1.9 seeds its tree shuffles from
// std::random_device, so two builds of the same rows may answer differently; one built index
// always answers the same). Both return neighbours sorted by distance.
#ifndef POSECAST_SYNTH_KNN_H_
#define POSECAST_SYNTH_KNN_H_

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <span>
#include <string_view>

#include "absl/status/statusor.h"

namespace posecast::synth {

enum class KnnBackend { kBruteForce, kFlann };
std::string_view KnnBackendName(KnnBackend backend);  // "brute", "flann"
std::optional<KnnBackend> ParseKnnBackend(std::string_view name);

struct KnnOptions {
  KnnBackend backend = KnnBackend::kBruteForce;
  int pca_dims = 32;  // 0: no reduction; else min(pca_dims, dims)
  int flann_trees = 4;
  // Leaves FLANN visits per query (-1: unlimited). For k = 40 on 32-D rows with a decaying
  // spectrum, 128 checks give recall@40 ≈ 0.73 and 512 give ≈ 0.98 (knn_test measures it).
  int flann_checks = 512;
};

class KnnIndex;

// Per-query scratch; make one per actor/thread.
class KnnWorkspace {
 public:
  KnnWorkspace(const KnnIndex& index, int max_k);
  ~KnnWorkspace();
  KnnWorkspace(KnnWorkspace&&) noexcept;
  KnnWorkspace& operator=(KnnWorkspace&&) noexcept;
  struct Impl;
  Impl* impl() { return impl_.get(); }

 private:
  std::unique_ptr<Impl> impl_;
};

class KnnIndex {
 public:
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  // Fails on an empty matrix or non-finite values.
  static absl::StatusOr<KnnIndex> Build(const RowMatrix& rows, const KnnOptions& options);
  KnnIndex(KnnIndex&&) noexcept;
  KnnIndex& operator=(KnnIndex&&) noexcept;
  ~KnnIndex();

  int size() const;
  int dims() const;          // input dimension
  int reduced_dims() const;  // after PCA
  const KnnOptions& options() const;

  // Up to k ≤ max_k neighbours of `query` (dims() values), nearest first (ties by row). Returns
  // the count found: min(k, max_k, size(), output sizes) for brute force, possibly fewer for
  // FLANN when `flann_checks` stops it early; 0 when the query size or the workspace does not
  // belong to this index. Distances are squared, in the reduced (centred, projected) space.
  int Search(std::span<const double> query, int k, KnnWorkspace* workspace, std::span<int> out_rows,
             std::span<float> out_sq_distances) const;

  struct Impl;

 private:
  friend class KnnWorkspace;
  KnnIndex() = default;
  std::unique_ptr<Impl> impl_;
};

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_KNN_H_
