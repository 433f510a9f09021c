#include "posecast/synth/knn.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "core/alloc_counter.h"

namespace posecast::synth {
namespace {

using ::posecast::testing::AllocationScope;
using ::testing::HasSubstr;
using RowMatrix = KnnIndex::RowMatrix;

// Correlated Gaussian rows with a decaying spectrum in a random basis, like motion features:
// a few directions carry most of the variance, and PCA axes are not the coordinate axes.
RowMatrix RandomRows(int rows, int dims, uint32_t seed, double decay = 4.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd g(dims, dims);
  for (int i = 0; i < dims * dims; ++i) g.data()[i] = normal(rng);
  const Eigen::MatrixXd basis = Eigen::HouseholderQR<Eigen::MatrixXd>(g).householderQ();
  Eigen::VectorXd scale(dims);
  for (int j = 0; j < dims; ++j) scale[j] = std::exp(-j / decay);
  RowMatrix out(rows, dims);
  Eigen::VectorXd z(dims);
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < dims; ++j) z[j] = scale[j] * normal(rng);
    out.row(r) = (basis * z + Eigen::VectorXd::Constant(dims, 3.0)).transpose().cast<float>();
  }
  return out;
}

// Rows and held-out queries drawn from the same distribution.
struct Data {
  RowMatrix rows;
  RowMatrix queries;
};
constexpr int kNumQueries = 128;

Data MakeData(int rows, int dims, uint32_t seed) {
  const RowMatrix all = RandomRows(rows + kNumQueries, dims, seed);
  return {all.topRows(rows), all.bottomRows(kNumQueries)};
}

std::vector<double> Query(const Data& data, int q) {
  const auto row = data.queries.row(q % kNumQueries);
  return std::vector<double>(row.data(), row.data() + row.size());
}

// Exact search in the space spanned by `basis` rows (all dimensions when empty), in double.
std::vector<std::pair<double, int>> NaiveSearch(const RowMatrix& rows, const Eigen::MatrixXd& basis,
                                                std::span<const double> query, int k) {
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(query.data(), query.size());
  std::vector<std::pair<double, int>> all;
  for (int r = 0; r < rows.rows(); ++r) {
    const Eigen::VectorXd diff = rows.row(r).transpose().cast<double>() - q;
    const double d = basis.size() == 0 ? diff.squaredNorm() : (basis * diff).squaredNorm();
    all.emplace_back(d, r);
  }
  std::sort(all.begin(), all.end());
  all.resize(std::min<size_t>(k, all.size()));
  return all;
}

// The top `r` principal directions of `rows`, computed independently of the index.
Eigen::MatrixXd PrincipalAxes(const RowMatrix& rows, int r) {
  const Eigen::MatrixXd x = rows.cast<double>();
  const Eigen::MatrixXd centred = x.rowwise() - x.colwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(centred.transpose() * centred);
  return eigen.eigenvectors().rightCols(r).transpose();
}

struct Result {
  std::vector<int> rows;
  std::vector<float> distances;
};

Result Search(const KnnIndex& index, KnnWorkspace& workspace, std::span<const double> query,
              int k) {
  Result result{std::vector<int>(k, -1), std::vector<float>(k, -1.0f)};
  const int found = index.Search(query, k, &workspace, result.rows, result.distances);
  result.rows.resize(found);
  result.distances.resize(found);
  return result;
}

// Compares with the naive search; a neighbour may differ only where two distances tie to
// float precision.
void ExpectMatchesNaive(const Result& got, const std::vector<std::pair<double, int>>& naive,
                        const std::vector<std::pair<double, int>>& naive_all) {
  ASSERT_EQ(got.rows.size(), naive.size());
  for (size_t i = 0; i < naive.size(); ++i) {
    const double tol = 1e-4 * (1.0 + naive[i].first);
    EXPECT_NEAR(got.distances[i], naive[i].first, tol) << "rank " << i;
    if (got.rows[i] != naive[i].second) {
      const auto it = std::find_if(naive_all.begin(), naive_all.end(),
                                   [&](const auto& p) { return p.second == got.rows[i]; });
      ASSERT_NE(it, naive_all.end());
      EXPECT_NEAR(it->first, naive[i].first, tol) << "rank " << i << " is not a tie";
    }
  }
}

// --- Invalid input -----------------------------------------------------------------------

TEST(KnnIndexTest, RefusesEmptyMatrix) {
  for (const auto& [r, c] : {std::pair{0, 4}, std::pair{4, 0}, std::pair{0, 0}}) {
    const auto index = KnnIndex::Build(RowMatrix(r, c), {});
    ASSERT_FALSE(index.ok());
    EXPECT_EQ(index.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(index.status().message(), HasSubstr("the row matrix is empty"));
  }
}

TEST(KnnIndexTest, RefusesNonFiniteValues) {
  for (const float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
        -std::numeric_limits<float>::infinity()}) {
    RowMatrix rows = RandomRows(10, 4, 1);
    rows(7, 2) = bad;
    for (const KnnBackend backend : {KnnBackend::kBruteForce, KnnBackend::kFlann}) {
      KnnOptions options;
      options.backend = backend;
      const auto index = KnnIndex::Build(rows, options);
      ASSERT_FALSE(index.ok());
      EXPECT_THAT(index.status().message(), HasSubstr("row 7 column 2 is not finite"));
    }
  }
}

TEST(KnnIndexTest, RefusesBadOptions) {
  const Data data = MakeData(10, 4, 1);
  const RowMatrix& rows = data.rows;
  KnnOptions options;
  options.pca_dims = -1;
  EXPECT_THAT(KnnIndex::Build(rows, options).status().message(),
              HasSubstr("pca_dims must be >= 0"));
  options = {};
  options.backend = KnnBackend::kFlann;
  options.flann_trees = 0;
  EXPECT_THAT(KnnIndex::Build(rows, options).status().message(),
              HasSubstr("flann_trees must be >= 1, got 0"));
  options.flann_trees = 1;
  for (const int checks : {0, -2}) {
    options.flann_checks = checks;
    EXPECT_THAT(KnnIndex::Build(rows, options).status().message(),
                HasSubstr("flann_checks must be >= 1 (or -1 for unlimited)"));
  }
  options.flann_checks = -1;
  EXPECT_TRUE(KnnIndex::Build(rows, options).ok());
}

TEST(KnnIndexTest, BackendNames) {
  for (const KnnBackend backend : {KnnBackend::kBruteForce, KnnBackend::kFlann}) {
    EXPECT_EQ(ParseKnnBackend(KnnBackendName(backend)), backend);
  }
  EXPECT_EQ(KnnBackendName(KnnBackend::kBruteForce), "brute");
  EXPECT_EQ(KnnBackendName(KnnBackend::kFlann), "flann");
  EXPECT_FALSE(ParseKnnBackend("kdtree").has_value());
  EXPECT_FALSE(ParseKnnBackend("").has_value());
}

TEST(KnnIndexTest, BadQueryOrWorkspaceFindsNothing) {
  const Data data = MakeData(50, 6, 2);
  const RowMatrix& rows = data.rows;
  const auto index = KnnIndex::Build(rows, {});
  const auto other = KnnIndex::Build(rows, {});
  ASSERT_TRUE(index.ok() && other.ok());
  KnnWorkspace workspace(*index, 5);
  KnnWorkspace foreign(*other, 5);
  std::vector<int> out(5);
  std::vector<float> dist(5);
  const std::vector<double> query = Query(data, 3);
  const std::vector<double> short_query(5, 0.0);
  EXPECT_EQ(index->Search(short_query, 5, &workspace, out, dist), 0);
  EXPECT_EQ(index->Search(query, 5, &foreign, out, dist), 0);
  EXPECT_EQ(index->Search(query, 5, nullptr, out, dist), 0);
  EXPECT_EQ(index->Search(query, 0, &workspace, out, dist), 0);
  EXPECT_EQ(index->Search(query, -3, &workspace, out, dist), 0);
  EXPECT_EQ(index->Search(query, 5, &workspace, out, dist), 5);
}

// --- Valid input -------------------------------------------------------------------------

TEST(KnnIndexTest, ReportsSizes) {
  const Data data = MakeData(100, 20, 4);
  const RowMatrix& rows = data.rows;
  KnnOptions options;
  for (const auto& [pca, expected] :
       {std::pair{0, 20}, std::pair{8, 8}, std::pair{20, 20}, std::pair{64, 20}}) {
    options.pca_dims = pca;
    const auto index = KnnIndex::Build(rows, options);
    ASSERT_TRUE(index.ok()) << index.status();
    EXPECT_EQ(index->size(), 100);
    EXPECT_EQ(index->dims(), 20);
    EXPECT_EQ(index->reduced_dims(), expected) << pca;
    EXPECT_EQ(index->options().pca_dims, pca);
  }
}

TEST(KnnIndexTest, BruteForceEqualsNaiveSearchWithoutPca) {
  const Data data = MakeData(3000, 24, 5);
  const RowMatrix& rows = data.rows;
  KnnOptions options;
  options.pca_dims = 0;
  const auto index = KnnIndex::Build(rows, options);
  ASSERT_TRUE(index.ok()) << index.status();
  KnnWorkspace workspace(*index, 40);
  for (uint32_t q = 0; q < 30; ++q) {
    const std::vector<double> query = Query(data, 100 + q);
    const auto naive_all = NaiveSearch(rows, {}, query, static_cast<int>(rows.rows()));
    const std::vector<std::pair<double, int>> naive(naive_all.begin(), naive_all.begin() + 40);
    ExpectMatchesNaive(Search(*index, workspace, query, 40), naive, naive_all);
  }
}

TEST(KnnIndexTest, BruteForceEqualsNaiveSearchWithPca) {
  const Data data = MakeData(3000, 24, 6);
  const RowMatrix& rows = data.rows;
  KnnOptions options;
  options.pca_dims = 8;
  const auto index = KnnIndex::Build(rows, options);
  ASSERT_TRUE(index.ok()) << index.status();
  ASSERT_EQ(index->reduced_dims(), 8);
  const Eigen::MatrixXd axes = PrincipalAxes(rows, 8);
  KnnWorkspace workspace(*index, 25);
  for (uint32_t q = 0; q < 30; ++q) {
    const std::vector<double> query = Query(data, 200 + q);
    const auto naive_all = NaiveSearch(rows, axes, query, static_cast<int>(rows.rows()));
    const std::vector<std::pair<double, int>> naive(naive_all.begin(), naive_all.begin() + 25);
    ExpectMatchesNaive(Search(*index, workspace, query, 25), naive, naive_all);
  }
  // PCA really reduced: the full-space ranking differs for some query.
  bool differs = false;
  for (uint32_t q = 0; q < 30 && !differs; ++q) {
    const std::vector<double> query = Query(data, 200 + q);
    differs = NaiveSearch(rows, {}, query, 25) != NaiveSearch(rows, axes, query, 25);
  }
  EXPECT_TRUE(differs);
}

TEST(KnnIndexTest, FindsADatabaseRowAtDistanceZero) {
  const Data data = MakeData(500, 12, 7);
  const RowMatrix& rows = data.rows;
  for (const KnnBackend backend : {KnnBackend::kBruteForce, KnnBackend::kFlann}) {
    KnnOptions options;
    options.backend = backend;
    options.pca_dims = 0;
    const auto index = KnnIndex::Build(rows, options);
    ASSERT_TRUE(index.ok()) << index.status();
    KnnWorkspace workspace(*index, 3);
    for (const int r : {0, 123, 499}) {
      const std::vector<double> query(rows.row(r).data(), rows.row(r).data() + rows.cols());
      const Result result = Search(*index, workspace, query, 3);
      ASSERT_EQ(result.rows.size(), 3u);
      EXPECT_EQ(result.rows[0], r) << KnnBackendName(backend);
      EXPECT_NEAR(result.distances[0], 0.0f, 1e-6f);
      EXPECT_TRUE(std::is_sorted(result.distances.begin(), result.distances.end()));
    }
  }
}

TEST(KnnIndexTest, KLargerThanSizeReturnsEveryRowSorted) {
  const Data data = MakeData(6, 5, 8);
  const RowMatrix& rows = data.rows;
  for (const KnnBackend backend : {KnnBackend::kBruteForce, KnnBackend::kFlann}) {
    KnnOptions options;
    options.backend = backend;
    const auto index = KnnIndex::Build(rows, options);
    ASSERT_TRUE(index.ok()) << index.status();
    KnnWorkspace workspace(*index, 20);
    const std::vector<double> query = Query(data, 9);
    const Result result = Search(*index, workspace, query, 20);
    ASSERT_EQ(result.rows.size(), 6u) << KnnBackendName(backend);
    EXPECT_EQ(std::set<int>(result.rows.begin(), result.rows.end()).size(), 6u);
    EXPECT_TRUE(std::is_sorted(result.distances.begin(), result.distances.end()));
    const auto naive = NaiveSearch(rows, {}, query, 6);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(result.rows[i], naive[i].second);
  }
}

TEST(KnnIndexTest, KIsClampedToWorkspaceAndOutputs) {
  const Data data = MakeData(100, 5, 10);
  const RowMatrix& rows = data.rows;
  const auto index = KnnIndex::Build(rows, {});
  ASSERT_TRUE(index.ok());
  KnnWorkspace workspace(*index, 4);
  std::vector<int> out(10);
  std::vector<float> dist(10);
  const std::vector<double> query = Query(data, 11);
  EXPECT_EQ(index->Search(query, 10, &workspace, out, dist), 4);
  EXPECT_EQ(index->Search(query, 3, &workspace, std::span<int>(out).first(2), dist), 2);
}

TEST(KnnIndexTest, BruteForceSearchDoesNotAllocate) {
  const Data data = MakeData(5000, 40, 12);
  const RowMatrix& rows = data.rows;
  for (const int pca : {0, 16}) {
    KnnOptions options;
    options.pca_dims = pca;
    const auto index = KnnIndex::Build(rows, options);
    ASSERT_TRUE(index.ok()) << index.status();
    KnnWorkspace workspace(*index, 40);
    std::vector<int> out(40);
    std::vector<float> dist(40);
    const std::vector<double> query = Query(data, 13);
    const AllocationScope scope;
    for (int i = 0; i < 5; ++i) ASSERT_EQ(index->Search(query, 40, &workspace, out, dist), 40);
    EXPECT_EQ(scope.allocations(), 0u) << "pca " << pca;
  }
}

TEST(KnnIndexTest, FlannRecallAgainstBruteForce) {
  const Data data = MakeData(20000, 32, 14);
  const RowMatrix& rows = data.rows;
  KnnOptions brute_options;
  KnnOptions flann_options;
  flann_options.backend = KnnBackend::kFlann;
  const auto brute = KnnIndex::Build(rows, brute_options);
  const auto flann = KnnIndex::Build(rows, flann_options);
  ASSERT_TRUE(brute.ok() && flann.ok());
  constexpr int kK = 40;
  KnnWorkspace brute_ws(*brute, kK);
  KnnWorkspace flann_ws(*flann, kK);
  int hits = 0, total = 0;
  for (uint32_t q = 0; q < 100; ++q) {
    const std::vector<double> query = Query(data, 1000 + q);
    const Result exact = Search(*brute, brute_ws, query, kK);
    const Result approx = Search(*flann, flann_ws, query, kK);
    ASSERT_EQ(exact.rows.size(), static_cast<size_t>(kK));
    EXPECT_TRUE(std::is_sorted(approx.distances.begin(), approx.distances.end()));
    const std::set<int> truth(exact.rows.begin(), exact.rows.end());
    for (const int r : approx.rows) hits += truth.count(r);
    total += kK;
    // FLANN's distances are exact squared distances of the rows it returns.
    for (size_t i = 0; i < approx.rows.size(); ++i) {
      const Eigen::VectorXd diff = rows.row(approx.rows[i]).transpose().cast<double>() -
                                   Eigen::Map<const Eigen::VectorXd>(query.data(), query.size());
      EXPECT_NEAR(approx.distances[i], diff.squaredNorm(), 1e-4 * (1.0 + diff.squaredNorm()));
    }
  }
  const double recall = static_cast<double>(hits) / total;
  EXPECT_GE(recall, 0.9) << "recall@" << kK;
  RecordProperty("recall", std::to_string(recall));
}

TEST(KnnIndexTest, BruteForceBuildsAndSearchesAreDeterministic) {
  const Data data = MakeData(4000, 30, 15);
  KnnOptions options;
  options.pca_dims = 12;
  const auto a = KnnIndex::Build(data.rows, options);
  const auto b = KnnIndex::Build(data.rows, options);
  ASSERT_TRUE(a.ok() && b.ok());
  KnnWorkspace wa(*a, 20), wb(*b, 20);
  for (int q = 0; q < 20; ++q) {
    const std::vector<double> query = Query(data, q);
    const Result ra = Search(*a, wa, query, 20);
    const Result rb = Search(*b, wb, query, 20);
    const Result again = Search(*a, wa, query, 20);
    EXPECT_EQ(ra.rows, rb.rows);
    EXPECT_EQ(ra.distances, rb.distances);
    EXPECT_EQ(ra.rows, again.rows);
    EXPECT_EQ(ra.distances, again.distances);
  }
}

// Brute force starts each search from the successors of the previous query's neighbours; the
// answer must not depend on them: a workspace that walked a trajectory of queries agrees bit for
// bit with a fresh one at every step, also when rows tie exactly (every row is here three
// times, so equal distances are broken by row number).
TEST(KnnIndexTest, BruteForceResultsDoNotDependOnThePreviousQuery) {
  const Data data = MakeData(1500, 20, 18);
  RowMatrix rows(3 * data.rows.rows(), data.rows.cols());
  for (Eigen::Index r = 0; r < data.rows.rows(); ++r) {
    for (int copy = 0; copy < 3; ++copy) rows.row(3 * r + copy) = data.rows.row(r);
  }
  for (const int pca : {0, 12}) {
    KnnOptions options;
    options.pca_dims = pca;
    const auto index = KnnIndex::Build(rows, options);
    ASSERT_TRUE(index.ok()) << index.status();
    // k = 29: the last triple is split, so which of its copies win is decided by row number.
    KnnWorkspace walked(*index, 29);
    // A trajectory: consecutive database rows (the seeds then hit), then unrelated queries.
    for (int step = 0; step < 40; ++step) {
      const std::vector<double> query =
          step < 25 ? std::vector<double>(rows.row(600 + step).data(),
                                          rows.row(600 + step).data() + rows.cols())
                    : Query(data, step);
      KnnWorkspace fresh(*index, 29);
      const Result a = Search(*index, walked, query, 29);
      const Result b = Search(*index, fresh, query, 29);
      EXPECT_EQ(a.rows, b.rows) << "pca " << pca << " step " << step;
      EXPECT_EQ(a.distances, b.distances) << "pca " << pca << " step " << step;
      // Ties come out in row order.
      for (size_t i = 1; i < a.rows.size(); ++i) {
        if (a.distances[i] == a.distances[i - 1]) {
          EXPECT_LT(a.rows[i - 1], a.rows[i]);
        }
      }
    }
  }
}

// FLANN 1.9 shuffles with std::random_device, so only one built index is reproducible.
TEST(KnnIndexTest, FlannSearchesOfOneIndexAreDeterministic) {
  const Data data = MakeData(4000, 30, 15);
  KnnOptions options;
  options.backend = KnnBackend::kFlann;
  options.pca_dims = 12;
  options.flann_checks = 32;
  const auto index = KnnIndex::Build(data.rows, options);
  ASSERT_TRUE(index.ok());
  KnnWorkspace wa(*index, 20), wb(*index, 20);
  for (int q = 0; q < 20; ++q) {
    const std::vector<double> query = Query(data, q);
    const Result ra = Search(*index, wa, query, 20);
    const Result rb = Search(*index, wb, query, 20);
    const Result again = Search(*index, wa, query, 20);
    EXPECT_EQ(ra.rows, rb.rows);
    EXPECT_EQ(ra.distances, rb.distances);
    EXPECT_EQ(ra.rows, again.rows);
  }
}

TEST(KnnIndexTest, MovedIndexKeepsItsWorkspaces) {
  const Data data = MakeData(300, 8, 16);
  const RowMatrix& rows = data.rows;
  auto built = KnnIndex::Build(rows, {});
  ASSERT_TRUE(built.ok());
  KnnWorkspace workspace(*built, 5);
  const std::vector<double> query = Query(data, 17);
  const Result before = Search(*built, workspace, query, 5);
  const KnnIndex moved = *std::move(built);
  const Result after = Search(moved, workspace, query, 5);
  EXPECT_EQ(before.rows, after.rows);
  EXPECT_EQ(before.distances, after.distances);
}

}  // namespace
}  // namespace posecast::synth
