#include "posecast/synth/local_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/alloc_counter.h"
#include "core/test_util.h"

namespace posecast::synth {
namespace {

// The options these tests' expectations were derived for: a tight prior floor and enough
// components for the synthetic subspaces (the library defaults are tuned for real motion).
LocalModelOptions TestOptions() {
  LocalModelOptions options;
  options.sigma_floor_rad = 0.01;
  options.max_components = 24;
  return options;
}

using ::posecast::testing::AllocationScope;
using ::posecast::testing::VectorNear;
using ::testing::HasSubstr;

constexpr double kExactTol = 1e-8;
constexpr LocalModelKind kAllKinds[] = {LocalModelKind::kOurs, LocalModelKind::kPaper,
                                        LocalModelKind::kLpcr, LocalModelKind::kLpca,
                                        LocalModelKind::kIk};

Eigen::MatrixXd Gaussian(int rows, int cols, std::mt19937* rng, double sigma = 1.0) {
  std::normal_distribution<double> normal(0.0, sigma);
  Eigen::MatrixXd m(rows, cols);
  for (int j = 0; j < cols; ++j) {
    for (int i = 0; i < rows; ++i) m(i, j) = normal(*rng);
  }
  return m;
}

// Orthonormal d × p basis scaled per column, so every latent direction carries clear variance.
// A dynamic vector of `values`, element by element: copied from a fixed-size Eigen temporary (or
// a Map of the list), GCC 12's -Warray-bounds misreads Eigen's 4-wide AVX copy of 2 or 3 values.
Eigen::VectorXd Values(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

Eigen::MatrixXd ScaledBasis(int d, const Eigen::VectorXd& scales, std::mt19937* rng) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(Gaussian(d, static_cast<int>(scales.size()), rng));
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(d, scales.size());
  return q * scales.asDiagonal();
}

// Inputs in a low-dimensional affine subspace of R^d_in, outputs y = W·x + b (+ noise).
struct LinearDynamics {
  Eigen::MatrixXd basis;   // d_in × p
  Eigen::VectorXd origin;  // d_in
  Eigen::MatrixXd w;       // n × d_in
  Eigen::VectorXd b;       // n

  LinearDynamics(int d_in, int n, std::mt19937* rng)
      : basis(ScaledBasis(d_in, Values({3.0, 2.0, 1.5}), rng)),
        origin(Gaussian(d_in, 1, rng)),
        w(Gaussian(n, d_in, rng, 0.5)),
        b(Gaussian(n, 1, rng)) {}

  Eigen::VectorXd Input(std::mt19937* rng) const {
    return origin + basis * Gaussian(static_cast<int>(basis.cols()), 1, rng);
  }
  Eigen::VectorXd Output(const Eigen::VectorXd& x) const { return w * x + b; }

  void Sample(int k, double noise_sigma, std::mt19937* rng, Eigen::MatrixXd* x,
              Eigen::MatrixXd* y) const {
    x->resize(k, basis.rows());
    y->resize(k, w.rows());
    for (int i = 0; i < k; ++i) {
      const Eigen::VectorXd xi = Input(rng);
      x->row(i) = xi.transpose();
      y->row(i) = Output(xi).transpose();
    }
    if (noise_sigma > 0) *y += Gaussian(k, static_cast<int>(w.rows()), rng, noise_sigma);
  }
};

std::unique_ptr<LocalModel> Create(LocalModelKind kind, int max_k, int d_in, int n,
                                   const LocalModelOptions& options = TestOptions()) {
  auto model = CreateLocalModel(kind, max_k, d_in, n, options);
  EXPECT_TRUE(model.ok()) << model.status();
  return model.ok() ? std::move(*model) : nullptr;
}

// The residual the solver minimises: [inv_sigma ⊙ (q − mean); sqrt_info · (q − mean)].
Eigen::VectorXd PriorResidual(const Prior& prior, const Eigen::VectorXd& q) {
  const int n = static_cast<int>(q.size());
  Eigen::VectorXd r(n + prior.sqrt_info_rows);
  r.head(n) = prior.inv_sigma.cwiseProduct(q - prior.mean);
  r.tail(prior.sqrt_info_rows) = prior.sqrt_info.topRows(prior.sqrt_info_rows) * (q - prior.mean);
  return r;
}

Eigen::MatrixXd PriorInformation(const Prior& prior) {
  Eigen::MatrixXd info = prior.inv_sigma.cwiseAbs2().asDiagonal();
  const auto s = prior.sqrt_info.topRows(prior.sqrt_info_rows);
  info += s.transpose() * s;
  return info;
}

double MaxAbsDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// ---------------------------------------------------------------------------------------------
// Invalid arguments.

TEST(LocalModelTest, CreateRejectsTooFewNeighbours) {
  for (LocalModelKind kind : kAllKinds) {
    for (int max_k : {1, 0, -3}) {
      auto model = CreateLocalModel(kind, max_k, 6, 3, {});
      ASSERT_FALSE(model.ok()) << LocalModelName(kind) << " max_k " << max_k;
      EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(model.status().message(), HasSubstr("max_k must be at least 2"));
    }
  }
}

TEST(LocalModelTest, CreateRejectsNonPositiveDimensions) {
  for (LocalModelKind kind : kAllKinds) {
    for (int dim : {0, -1}) {
      auto bad_input = CreateLocalModel(kind, 10, dim, 3, {});
      ASSERT_FALSE(bad_input.ok());
      EXPECT_THAT(bad_input.status().message(), HasSubstr("input_dim must be positive, got"));
      auto bad_dofs = CreateLocalModel(kind, 10, 6, dim, {});
      ASSERT_FALSE(bad_dofs.ok());
      EXPECT_THAT(bad_dofs.status().message(), HasSubstr("num_dofs must be positive, got"));
    }
  }
}

TEST(LocalModelTest, CreateRejectsInvalidOptions) {
  struct Case {
    LocalModelOptions options = TestOptions();
    const char* message;
  };
  std::vector<Case> cases;
  for (double energy : {0.0, -0.5, 1.5, std::nan("")}) {
    LocalModelOptions o = TestOptions();
    o.energy = energy;
    cases.push_back({o, "energy must be in (0, 1]"});
  }
  {
    LocalModelOptions o = TestOptions();
    o.max_components = -1;
    cases.push_back({o, "max_components must be at least 1 (or 0 for the method's default)"});
  }
  for (double ridge : {-1e-3, std::nan(""), std::numeric_limits<double>::infinity()}) {
    LocalModelOptions o = TestOptions();
    o.ridge = ridge;
    cases.push_back({o, "ridge must be finite and non-negative"});
  }
  for (double ridge : {-1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    LocalModelOptions o = TestOptions();
    o.ours_ridge = ridge;
    cases.push_back({o, "ours_ridge must be finite and non-negative"});
  }
  for (double carry : {-0.1, 1.5, std::nan("")}) {
    LocalModelOptions o = TestOptions();
    o.ours_carry = carry;
    cases.push_back({o, "ours_carry must be in [0, 1]"});
  }
  for (double sigma : {0.0, -0.1, std::nan("")}) {
    LocalModelOptions o = TestOptions();
    o.sigma_floor_rad = sigma;
    cases.push_back({o, "sigma_floor_rad must be finite and positive"});
    LocalModelOptions p = TestOptions();
    p.ik_smoothness_sigma_rad = sigma;
    cases.push_back({p, "ik_smoothness_sigma_rad must be finite and positive"});
  }
  for (const Case& c : cases) {
    for (LocalModelKind kind : kAllKinds) {
      auto model = CreateLocalModel(kind, 10, 6, 3, c.options);
      ASSERT_FALSE(model.ok()) << c.message;
      EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
      EXPECT_THAT(model.status().message(), HasSubstr(c.message));
    }
  }
}

TEST(LocalModelTest, NamesRoundTrip) {
  for (LocalModelKind kind : kAllKinds) {
    EXPECT_EQ(ParseLocalModel(LocalModelName(kind)), kind);
    auto model = Create(kind, 4, 2, 2);
    ASSERT_NE(model, nullptr);
    EXPECT_EQ(model->kind(), kind);
  }
  EXPECT_EQ(LocalModelName(LocalModelKind::kOurs), "ours");
  EXPECT_EQ(LocalModelName(LocalModelKind::kPaper), "paper");
  EXPECT_EQ(LocalModelName(LocalModelKind::kLpcr), "lpcr");
  EXPECT_EQ(LocalModelName(LocalModelKind::kLpca), "lpca");
  EXPECT_EQ(LocalModelName(LocalModelKind::kIk), "ik");
  EXPECT_FALSE(ParseLocalModel("").has_value());
  EXPECT_FALSE(ParseLocalModel("OURS").has_value());
  EXPECT_FALSE(ParseLocalModel("pca").has_value());
}

// ---------------------------------------------------------------------------------------------
// Regression models recover a known linear dynamics.

class RegressionModelTest : public ::testing::TestWithParam<LocalModelKind> {};

TEST_P(RegressionModelTest, RecoversNoiseFreeLinearDynamicsExactly) {
  constexpr int kK = 60, kDin = 12, kN = 5;
  std::mt19937 rng(7);
  const LinearDynamics dynamics(kDin, kN, &rng);
  Eigen::MatrixXd x, y;
  dynamics.Sample(kK, 0.0, &rng, &x, &y);

  LocalModelOptions options = TestOptions();
  options.energy = 1.0;  // keep every numerically non-zero component (3 here)
  options.ridge = 0.0;
  auto model = Create(GetParam(), kK, kDin, kN, options);
  ASSERT_NE(model, nullptr);
  Prior prior(kN);
  const Eigen::VectorXd previous = Eigen::VectorXd::Zero(kN);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd query = dynamics.Input(&rng);
    model->Fit(x, y, query, previous, &prior);
    EXPECT_THAT(prior.mean, VectorNear(dynamics.Output(query), kExactTol));
    EXPECT_EQ(prior.sqrt_info_rows, 0);
    for (int d = 0; d < kN; ++d) {
      EXPECT_NEAR(1.0 / prior.inv_sigma(d), options.sigma_floor_rad, 1e-9) << "dof " << d;
    }
  }
}

TEST_P(RegressionModelTest, DefaultRidgeIsANegligibleBias) {
  constexpr int kK = 40, kDin = 12, kN = 5;
  std::mt19937 rng(8);
  const LinearDynamics dynamics(kDin, kN, &rng);
  Eigen::MatrixXd x, y;
  dynamics.Sample(kK, 0.0, &rng, &x, &y);
  auto model = Create(GetParam(), kK, kDin, kN);
  ASSERT_NE(model, nullptr);
  Prior prior(kN);
  const Eigen::VectorXd query = dynamics.Input(&rng);
  model->Fit(x, y, query, Eigen::VectorXd::Zero(kN), &prior);
  EXPECT_THAT(prior.mean, VectorNear(dynamics.Output(query), 1e-4));
}

TEST_P(RegressionModelTest, EstimatesNoiseSigmaPerDof) {
  constexpr int kK = 200, kDin = 12, kN = 5;
  constexpr double kNoise = 0.05;
  std::mt19937 rng(11);
  const LinearDynamics dynamics(kDin, kN, &rng);
  Eigen::MatrixXd x, y;
  dynamics.Sample(kK, kNoise, &rng, &x, &y);

  LocalModelOptions options = TestOptions();  // default energy 0.98 keeps the 3 signal directions
  auto model = Create(GetParam(), kK, kDin, kN, options);
  ASSERT_NE(model, nullptr);
  Prior prior(kN);
  const double expected_sigma =
      std::sqrt(kNoise * kNoise + options.sigma_floor_rad * options.sigma_floor_rad);
  for (int trial = 0; trial < 3; ++trial) {
    const Eigen::VectorXd query = dynamics.Input(&rng);
    model->Fit(x, y, query, Eigen::VectorXd::Zero(kN), &prior);
    for (int d = 0; d < kN; ++d) {
      const double sigma = 1.0 / prior.inv_sigma(d);
      EXPECT_NEAR(sigma, expected_sigma, 0.2 * expected_sigma) << "dof " << d;
      EXPECT_NEAR(prior.mean(d), dynamics.Output(query)(d), 0.5 * kNoise) << "dof " << d;
    }
  }
}

TEST_P(RegressionModelTest, IdenticalNeighboursGiveTheirPoseAtTheFloor) {
  constexpr int kK = 8, kDin = 4, kN = 3;
  const Eigen::MatrixXd x = Eigen::RowVector4d(1, 2, 3, 4).replicate(kK, 1);
  const Eigen::MatrixXd y = Eigen::RowVector3d(0.1, -0.2, 0.3).replicate(kK, 1);
  auto model = Create(GetParam(), kK, kDin, kN);
  ASSERT_NE(model, nullptr);
  Prior prior(kN);
  model->Fit(x, y, Eigen::Vector4d(5, 6, 7, 8), Eigen::VectorXd::Zero(kN), &prior);
  EXPECT_THAT(prior.mean, VectorNear(Eigen::Vector3d(0.1, -0.2, 0.3), 1e-12));
  const LocalModelOptions defaults = TestOptions();
  EXPECT_THAT(prior.inv_sigma,
              VectorNear(Eigen::Vector3d::Constant(1.0 / defaults.sigma_floor_rad), 1e-6));
}

INSTANTIATE_TEST_SUITE_P(Models, RegressionModelTest,
                         ::testing::Values(LocalModelKind::kPaper, LocalModelKind::kLpcr),
                         [](const auto& info) { return std::string(LocalModelName(info.param)); });

// The joint PCA sees an input direction's effect on the outputs: an input direction with little
// variance of its own that drives an output is kept by the paper's model, truncated away by PCR's
// input-only PCA (the reason the paper prefers the joint model).
TEST(LocalModelTest, PaperKeepsLowVarianceInputsThatDriveTheOutput) {
  constexpr int kK = 80, kDin = 6, kN = 4;
  std::mt19937 rng(21);
  Eigen::MatrixXd x = Gaussian(kK, kDin, &rng);
  x.col(5) *= 0.01;  // 1e-4 of the input variance: below PCR's 0.98 energy cut
  Eigen::MatrixXd y = Eigen::MatrixXd::Zero(kK, kN);
  y.col(0) = 100.0 * x.col(5);
  y.col(1) = x.col(0);
  LocalModelOptions options = TestOptions();
  options.energy = 0.98;
  auto ours = Create(LocalModelKind::kPaper, kK, kDin, kN, options);
  auto lpcr = Create(LocalModelKind::kLpcr, kK, kDin, kN, options);
  ASSERT_NE(ours, nullptr);
  ASSERT_NE(lpcr, nullptr);
  Eigen::VectorXd query = Eigen::VectorXd::Zero(kDin);
  query(5) = 0.02;
  Prior p_ours(kN), p_lpcr(kN);
  ours->Fit(x, y, query, Eigen::VectorXd::Zero(kN), &p_ours);
  lpcr->Fit(x, y, query, Eigen::VectorXd::Zero(kN), &p_lpcr);
  const double mean0 = y.col(0).mean();
  EXPECT_NEAR(p_ours.mean(0) - mean0, 2.0, 0.3);
  EXPECT_NEAR(p_lpcr.mean(0) - mean0, 0.0, 0.3);
  // LPCR knows it cannot explain that DOF: its σ there is the DOF's whole spread.
  EXPECT_GT(1.0 / p_lpcr.inv_sigma(0), 0.5);
}

// ---------------------------------------------------------------------------------------------
// Ours: the paper's regression, shrunk, carrying the actor's own deviation, with the neighbours'
// covariance.

TEST(LocalModelTest, OursRejectsAnInputWithoutThePreviousPose) {
  auto model = CreateLocalModel(LocalModelKind::kOurs, 10, 2, 3, TestOptions());
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr("ours needs the previous pose in its input"));
}

// Random neighbours whose first n input columns play the previous pose.
struct OursFixture {
  static constexpr int kK = 40, kDin = 12, kN = 6;
  OursFixture() : rng(17) {
    const LinearDynamics dynamics(kDin, kN, &rng);
    dynamics.Sample(kK, 0.05, &rng, &x, &y);
    query = dynamics.Input(&rng) + Gaussian(kDin, 1, &rng, 0.3);  // partly off the subspace
  }
  Prior Fit(LocalModelKind kind, const LocalModelOptions& options) {
    auto model = Create(kind, kK, kDin, kN, options);
    Prior prior(kN);
    if (model) model->Fit(x, y, query, query.head(kN), &prior);
    return prior;
  }
  std::mt19937 rng;
  Eigen::MatrixXd x, y;
  Eigen::VectorXd query;
};

TEST(LocalModelTest, OursWithoutShrinkOrCarryPredictsThePapersMeanWithLpcaCovariance) {
  OursFixture f;
  LocalModelOptions options = TestOptions();
  options.ours_ridge = options.ridge;
  options.ours_carry = 0.0;
  const Prior ours = f.Fit(LocalModelKind::kOurs, options);
  const Prior paper = f.Fit(LocalModelKind::kPaper, options);
  const Prior lpca = f.Fit(LocalModelKind::kLpca, options);
  EXPECT_THAT(ours.mean, VectorNear(paper.mean, 1e-9));
  EXPECT_GT((ours.mean - lpca.mean).norm(), 1e-3);  // the regression moved it
  EXPECT_EQ(ours.sqrt_info_rows, OursFixture::kN);
  const Eigen::MatrixXd info = PriorInformation(ours);
  const Eigen::MatrixXd expected = PriorInformation(lpca);
  EXPECT_LT(MaxAbsDiff(info, expected), 1e-9 * expected.cwiseAbs().maxCoeff());
}

TEST(LocalModelTest, OursRidgeShrinksThePredictionTowardsTheNeighboursMean) {
  OursFixture f;
  LocalModelOptions options = TestOptions();
  options.ours_carry = 0.0;
  const Eigen::VectorXd mu = f.y.colwise().mean().transpose();
  double previous_distance = std::numeric_limits<double>::infinity();
  for (double ridge : {1e-6, 0.1, 1.0, 10.0, 1e8}) {
    options.ours_ridge = ridge;
    const double distance = (f.Fit(LocalModelKind::kOurs, options).mean - mu).norm();
    EXPECT_LT(distance, previous_distance) << "ridge " << ridge;
    previous_distance = distance;
  }
  EXPECT_LT(previous_distance, 1e-6);
}

TEST(LocalModelTest, OursCarriesAShareOfThePreviousPosesUnexplainedDeviation) {
  OursFixture f;
  LocalModelOptions options = TestOptions();
  options.ours_carry = 0.0;
  const Eigen::VectorXd base = f.Fit(LocalModelKind::kOurs, options).mean;
  options.ours_carry = 0.5;
  const Eigen::VectorXd half = f.Fit(LocalModelKind::kOurs, options).mean;
  options.ours_carry = 1.0;
  const Eigen::VectorXd full = f.Fit(LocalModelKind::kOurs, options).mean;
  // Linear in the carry, nothing on the root translation (the first three DOFs), something
  // elsewhere since the query is off the neighbours' subspace.
  EXPECT_THAT(Eigen::VectorXd(full - base),
              VectorNear(Eigen::VectorXd(2.0 * (half - base)), 1e-12));
  EXPECT_THAT(Eigen::VectorXd((full - base).head(3)), VectorNear(Eigen::VectorXd::Zero(3), 0.0));
  EXPECT_GT((full - base).tail(OursFixture::kN - 3).norm(), 1e-3);
  // A query that is a neighbour's own input is explained: (almost) nothing to carry.
  f.query = f.x.row(0).transpose();
  options.ours_ridge = 1e-9;
  options.max_components = OursFixture::kK;
  options.energy = 1.0;
  options.ours_carry = 0.0;
  const Eigen::VectorXd explained0 = f.Fit(LocalModelKind::kOurs, options).mean;
  options.ours_carry = 1.0;
  const Eigen::VectorXd explained1 = f.Fit(LocalModelKind::kOurs, options).mean;
  EXPECT_LT((explained1 - explained0).norm(), 1e-6);
}

// ---------------------------------------------------------------------------------------------
// LPCA.

// Neighbour poses μ + Σ_j s_j c_j b_j + small isotropic noise, with well separated variances.
Eigen::MatrixXd SubspacePoses(int k, int n, const Eigen::VectorXd& scales, double noise,
                              std::mt19937* rng, Eigen::MatrixXd* basis, Eigen::VectorXd* mu) {
  *basis = ScaledBasis(n, Eigen::VectorXd::Ones(scales.size()), rng);
  *mu = Gaussian(n, 1, rng);
  Eigen::MatrixXd y =
      Gaussian(k, static_cast<int>(scales.size()), rng) * scales.asDiagonal() * basis->transpose();
  y.rowwise() += mu->transpose();
  if (noise > 0) y += Gaussian(k, n, rng, noise);
  return y;
}

TEST(LocalModelTest, LpcaMeanIsTheNeighboursMeanAndPenalisesLeavingTheSubspace) {
  constexpr int kK = 50, kN = 10;
  std::mt19937 rng(3);
  Eigen::MatrixXd basis;
  Eigen::VectorXd mu;
  const Eigen::MatrixXd y = SubspacePoses(kK, kN, Values({1.0, 0.5}), 0.0, &rng, &basis, &mu);
  auto model = Create(LocalModelKind::kLpca, kK, 3, kN);
  ASSERT_NE(model, nullptr);
  Prior prior(kN);
  const Eigen::MatrixXd unused_x = Eigen::MatrixXd::Zero(kK, 3);
  model->Fit(unused_x, y, Eigen::Vector3d::Zero(), Eigen::VectorXd::Zero(kN), &prior);
  EXPECT_THAT(prior.mean, VectorNear(Eigen::VectorXd(y.colwise().mean().transpose()), 1e-12));

  // The same 0.1 step along the subspace and orthogonally to it.
  const Eigen::VectorXd inside = basis.col(0) * 0.1;
  Eigen::VectorXd outside = Gaussian(kN, 1, &rng);
  outside -= basis * (basis.transpose() * outside);
  outside *= 0.1 / outside.norm();
  const double r_in = PriorResidual(prior, prior.mean + inside).norm();
  const double r_out = PriorResidual(prior, prior.mean + outside).norm();
  EXPECT_LT(r_in, 0.2);                  // ≈ 0.1 / σ_component, σ_component ≈ 1
  EXPECT_NEAR(r_out, 0.1 / 0.01, 1e-6);  // held at the floor σ
  EXPECT_EQ(PriorResidual(prior, prior.mean).norm(), 0.0);
}

// Eigenvalues of the poses' covariance (rows: poses), largest first.
Eigen::VectorXd CovarianceEigenvalues(const Eigen::MatrixXd& y) {
  const Eigen::MatrixXd yc = y.rowwise() - y.colwise().mean();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(yc.transpose() * yc / y.rows());
  return eig.eigenvalues().reverse();
}

// Fits LPCA (which ignores the input) on the neighbour poses `y` alone into `prior`.
void FitLpcaOnPoses(const Eigen::MatrixXd& y, const LocalModelOptions& options, Prior* prior) {
  const int k = static_cast<int>(y.rows()), n = static_cast<int>(y.cols());
  auto model = Create(LocalModelKind::kLpca, k, 1, n, options);
  ASSERT_NE(model, nullptr);
  model->Fit(Eigen::MatrixXd::Zero(k, 1), y, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(n),
             prior);
}

// LPCA's prior information built explicitly from Eigen's full eigensolver: the leading `r`
// components with variance λ + floor², the rest of the space at floor².
Eigen::MatrixXd ExpectedLpcaInformation(const Eigen::MatrixXd& y, int r, double floor) {
  const Eigen::MatrixXd yc = y.rowwise() - y.colwise().mean();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(yc.transpose() * yc / y.rows());
  const Eigen::VectorXd lambda = eig.eigenvalues().reverse();
  const Eigen::MatrixXd u = eig.eigenvectors().rowwise().reverse().leftCols(r);
  const int n = static_cast<int>(y.cols());
  const double f2 = floor * floor;
  Eigen::MatrixXd expected = (Eigen::MatrixXd::Identity(n, n) - u * u.transpose()) / f2;
  for (int i = 0; i < r; ++i) expected += u.col(i) * u.col(i).transpose() / (lambda(i) + f2);
  return expected;
}

TEST(LocalModelTest, LpcaInformationMatchesExplicitConstruction) {
  constexpr int kK = 60, kN = 12;
  std::mt19937 rng(5);
  Eigen::MatrixXd basis;
  Eigen::VectorXd mu;
  Eigen::VectorXd scales(5);
  scales << 1.0, 0.6, 0.3, 0.05, 0.02;
  const Eigen::MatrixXd y = SubspacePoses(kK, kN, scales, 0.002, &rng, &basis, &mu);
  LocalModelOptions options = TestOptions();
  options.energy = 0.95;
  options.sigma_floor_rad = 0.02;
  Prior prior(kN);
  ASSERT_NO_FATAL_FAILURE(FitLpcaOnPoses(y, options, &prior));

  // Reference: covariance eigen-decomposition, the same energy rule.
  const Eigen::VectorXd lambda = CovarianceEigenvalues(y);
  int r = 0;
  double captured = 0;
  while (captured < options.energy * lambda.sum()) captured += lambda(r++);
  ASSERT_EQ(r, 3);  // 1 + 0.36 + 0.09 of 1.4554 passes 0.95 at the third component
  const Eigen::MatrixXd expected = ExpectedLpcaInformation(y, r, options.sigma_floor_rad);

  const Eigen::MatrixXd info = PriorInformation(prior);
  EXPECT_LT(MaxAbsDiff(info, expected), 1e-8 * expected.cwiseAbs().maxCoeff());
  // And the residual is what that information implies, for any pose.
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd q = prior.mean + Gaussian(kN, 1, &rng, 0.1);
    const Eigen::VectorXd d = q - prior.mean;
    EXPECT_NEAR(PriorResidual(prior, q).squaredNorm(), d.dot(expected * d),
                1e-8 * d.dot(expected * d));
  }
}

// The leading-eigenpair decomposition (bisection + inverse iteration) against Eigen's full
// eigensolver, at neighbour counts from tiny to beyond the real-time ones, with a nearly
// degenerate pair of components and noise components filling the rest of the budget.
TEST(LocalModelTest, LpcaInformationMatchesAFullEigensolverAtEveryK) {
  constexpr int kN = 62;
  for (int k : {3, 9, 40, 60, 100, 160}) {
    SCOPED_TRACE(k);
    std::mt19937 rng(11 + k);
    Eigen::MatrixXd basis;
    Eigen::VectorXd mu;
    Eigen::VectorXd scales(6);
    scales << 1.0, 0.7, 0.7 * (1.0 + 1e-9), 0.3, 0.1, 0.04;  // components 2 and 3 nearly equal
    const Eigen::MatrixXd y = SubspacePoses(k, kN, scales, 0.003, &rng, &basis, &mu);
    LocalModelOptions options = TestOptions();
    options.energy = 1.0;
    options.max_components = 8;
    options.sigma_floor_rad = 0.02;
    Prior prior(kN);
    ASSERT_NO_FATAL_FAILURE(FitLpcaOnPoses(y, options, &prior));

    const Eigen::MatrixXd expected =
        ExpectedLpcaInformation(y, std::min(8, k - 1), options.sigma_floor_rad);
    EXPECT_LT(MaxAbsDiff(PriorInformation(prior), expected), 1e-8 * expected.cwiseAbs().maxCoeff());
  }
}

// ---------------------------------------------------------------------------------------------
// IK.

TEST(LocalModelTest, IkFollowsThePreviousPoseWithoutData) {
  constexpr int kN = 7;
  LocalModelOptions options = TestOptions();
  options.ik_smoothness_sigma_rad = 0.25;
  auto model = Create(LocalModelKind::kIk, 10, 21, kN, options);
  ASSERT_NE(model, nullptr);
  std::mt19937 rng(1);
  const Eigen::VectorXd previous = Gaussian(kN, 1, &rng);
  Prior prior;  // unsized: Fit sizes it
  model->Fit(Eigen::MatrixXd(0, 21), Eigen::MatrixXd(0, kN), Eigen::VectorXd(21), previous, &prior);
  EXPECT_EQ(prior.mean, previous);
  EXPECT_THAT(prior.inv_sigma, VectorNear(Eigen::VectorXd::Constant(kN, 4.0), 1e-12));
  EXPECT_EQ(prior.sqrt_info_rows, 0);
  const Eigen::VectorXd q = previous + Eigen::VectorXd::Constant(kN, 0.25);
  EXPECT_NEAR(PriorResidual(prior, q).squaredNorm(), kN, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Properties shared by every model, at the real-time sizes (3 frames × 62 DOFs → 62 DOFs).

constexpr int kRealDofs = 62;
constexpr int kRealInput = 3 * kRealDofs;

struct RealSizeData {
  Eigen::MatrixXd x, y;
  Eigen::VectorXd query, previous;
};

// Smooth-ish motion-like data: a few latent trajectories mixed into every DOF, plus noise.
RealSizeData MakeRealSizeData(int k, uint32_t seed) {
  std::mt19937 rng(seed);
  RealSizeData data;
  const Eigen::MatrixXd mix = Gaussian(8, kRealDofs, &rng, 0.3);
  auto pose = [&](const Eigen::VectorXd& latent) -> Eigen::RowVectorXd {
    return latent.transpose() * mix;
  };
  data.x.resize(k, kRealInput);
  data.y.resize(k, kRealDofs);
  for (int i = 0; i < k; ++i) {
    const Eigen::VectorXd latent = Gaussian(8, 1, &rng);
    const Eigen::VectorXd velocity = Gaussian(8, 1, &rng, 0.05);
    for (int f = 0; f < 3; ++f) {
      data.x.row(i).segment(f * kRealDofs, kRealDofs) = pose(latent - (f + 1) * velocity);
    }
    data.y.row(i) = pose(latent);
  }
  data.x += Gaussian(k, kRealInput, &rng, 0.002);
  data.y += Gaussian(k, kRealDofs, &rng, 0.002);
  data.query = data.x.row(0).transpose() + Gaussian(kRealInput, 1, &rng, 0.01);
  data.previous = data.query.head(kRealDofs);
  return data;
}

class AllModelsTest : public ::testing::TestWithParam<LocalModelKind> {};

TEST_P(AllModelsTest, FitAllocatesNothingAtMaxK) {
  for (int k : {20, 80}) {
    const RealSizeData data = MakeRealSizeData(k, 100 + k);
    auto model = Create(GetParam(), k, kRealInput, kRealDofs);
    ASSERT_NE(model, nullptr);
    Prior prior(kRealDofs);
    {
      AllocationScope scope;
      model->Fit(data.x, data.y, data.query, data.previous, &prior);
      model->Fit(data.x, data.y, data.previous.replicate(3, 1), data.previous, &prior);
      EXPECT_EQ(scope.allocations(), 0u) << "K = " << k;
    }
    EXPECT_TRUE(prior.mean.allFinite());
    EXPECT_TRUE(prior.inv_sigma.allFinite());
  }
}

TEST_P(AllModelsTest, FewerNeighboursThanMaxKAllocateNothingAndMatchAnExactSizedModel) {
  const RealSizeData data = MakeRealSizeData(50, 9);
  auto big = Create(GetParam(), 80, kRealInput, kRealDofs);
  auto exact = Create(GetParam(), 50, kRealInput, kRealDofs);
  ASSERT_NE(big, nullptr);
  ASSERT_NE(exact, nullptr);
  Prior p_big(kRealDofs), p_exact(kRealDofs);
  {
    AllocationScope scope;
    big->Fit(data.x, data.y, data.query, data.previous, &p_big);
    EXPECT_EQ(scope.allocations(), 0u);
  }
  exact->Fit(data.x, data.y, data.query, data.previous, &p_exact);
  EXPECT_THAT(p_big.mean, VectorNear(p_exact.mean, 1e-10));
  EXPECT_THAT(p_big.inv_sigma, VectorNear(p_exact.inv_sigma, 1e-8));
  ASSERT_EQ(p_big.sqrt_info_rows, p_exact.sqrt_info_rows);
  EXPECT_LT(MaxAbsDiff(PriorInformation(p_big), PriorInformation(p_exact)), 1e-6);
}

TEST_P(AllModelsTest, IsDeterministic) {
  const RealSizeData data = MakeRealSizeData(40, 17);
  auto a = Create(GetParam(), 40, kRealInput, kRealDofs);
  auto b = Create(GetParam(), 40, kRealInput, kRealDofs);
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  Prior first(kRealDofs), second(kRealDofs), again(kRealDofs);
  a->Fit(data.x, data.y, data.query, data.previous, &first);
  b->Fit(data.x, data.y, data.query, data.previous, &second);
  // A different fit in between must leave no trace in the workspace.
  const RealSizeData other = MakeRealSizeData(40, 18);
  a->Fit(other.x, other.y, other.query, other.previous, &again);
  a->Fit(data.x, data.y, data.query, data.previous, &again);
  for (const Prior* p : {&second, &again}) {
    EXPECT_EQ(p->mean, first.mean);
    EXPECT_EQ(p->inv_sigma, first.inv_sigma);
    ASSERT_EQ(p->sqrt_info_rows, first.sqrt_info_rows);
    EXPECT_EQ(p->sqrt_info.topRows(p->sqrt_info_rows),
              first.sqrt_info.topRows(first.sqrt_info_rows));
  }
}

TEST_P(AllModelsTest, ResidualIsWhatTheInformationImplies) {
  const RealSizeData data = MakeRealSizeData(40, 23);
  auto model = Create(GetParam(), 40, kRealInput, kRealDofs);
  ASSERT_NE(model, nullptr);
  Prior prior(kRealDofs);
  model->Fit(data.x, data.y, data.query, data.previous, &prior);
  ASSERT_GE(prior.sqrt_info_rows, 0);
  ASSERT_LE(prior.sqrt_info_rows, kRealDofs);
  EXPECT_TRUE((prior.inv_sigma.array() >= 0).all());
  const Eigen::MatrixXd info = PriorInformation(prior);
  // Symmetric positive definite: every direction is penalised.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(info);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  std::mt19937 rng(4);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd d = Gaussian(kRealDofs, 1, &rng, 0.05);
    const double expected = d.dot(info * d);
    EXPECT_NEAR(PriorResidual(prior, prior.mean + d).squaredNorm(), expected, 1e-9 * expected);
  }
  // The prior prefers the neighbours' next poses to a pose far away from all of them.
  if (GetParam() != LocalModelKind::kIk) {
    const Eigen::VectorXd near = data.y.row(0).transpose();
    const Eigen::VectorXd far = near + Eigen::VectorXd::Constant(kRealDofs, 0.5);
    EXPECT_LT(PriorResidual(prior, near).norm(), PriorResidual(prior, far).norm());
  }
}

INSTANTIATE_TEST_SUITE_P(Models, AllModelsTest, ::testing::ValuesIn(kAllKinds),
                         [](const auto& info) { return std::string(LocalModelName(info.param)); });

TEST(LocalModelTest, DefaultComponentsAreEachMethodsValidatedSetting) {
  EXPECT_EQ(DefaultMaxComponents(LocalModelKind::kOurs), 12);
  EXPECT_EQ(DefaultMaxComponents(LocalModelKind::kLpca), 8);
  EXPECT_EQ(DefaultMaxComponents(LocalModelKind::kPaper), 4);
  EXPECT_EQ(DefaultMaxComponents(LocalModelKind::kLpcr), 4);
  // 0 picks the default: with 12 independent directions of equal variance, at most 8 (or 4)
  // are kept, visible in LPCA's information as 8 loose directions.
  constexpr int kK = 60, kN = 12;
  std::mt19937 rng(9);
  Eigen::MatrixXd basis;
  Eigen::VectorXd mu;
  const Eigen::MatrixXd y =
      SubspacePoses(kK, kN, Eigen::VectorXd::Ones(kN), 0.0, &rng, &basis, &mu);
  LocalModelOptions options = TestOptions();
  options.max_components = 0;
  options.energy = 1.0;
  Prior prior(kN);
  ASSERT_NO_FATAL_FAILURE(FitLpcaOnPoses(y, options, &prior));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(PriorInformation(prior));
  const double floor_information = 1.0 / (options.sigma_floor_rad * options.sigma_floor_rad);
  int loose = 0;
  for (int i = 0; i < kN; ++i) loose += eig.eigenvalues()(i) < 0.5 * floor_information ? 1 : 0;
  EXPECT_EQ(loose, 8);
}

}  // namespace
}  // namespace posecast::synth
