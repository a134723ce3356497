// Contracts of the bounded optimisers: they find known optima (Rosenbrock, an exponential fit),
// stop on a bound with the KKT sign condition when the optimum lies outside the box, report
// invalid options by name and fail cleanly on bad residual functors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "afm/signal/optimize.hpp"

using namespace afm::signal;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

void RosenbrockResiduals(const Vec& p, Vec& r) {
  r.resize(2);
  r[0] = 10.0 * (p[1] - p[0] * p[0]);
  r[1] = 1.0 - p[0];
}

double Rosenbrock(const Vec& p) {  // extended (chained) Rosenbrock, minimum 0 at all ones
  double f = 0;
  for (int i = 0; i + 1 < p.size(); ++i) f += 100.0 * std::pow(p[i + 1] - p[i] * p[i], 2) + std::pow(1.0 - p[i], 2);
  return f;
}

Vec V2(double a, double b) {
  Vec v(2);
  v << a, b;
  return v;
}
}  // namespace

TEST(LeastSquares, RosenbrockFromClassicStart) {
  Vec p = V2(-1.2, 1.0);
  const OptimizerSummary s = SolveLeastSquares(RosenbrockResiduals, p, Vec(), Vec());
  EXPECT_TRUE(s.converged()) << s.BriefReport();
  EXPECT_NEAR(p[0], 1.0, 1e-8);
  EXPECT_NEAR(p[1], 1.0, 1e-8);
  EXPECT_LT(s.final_cost, 1e-20);
  EXPECT_GT(s.initial_cost, 10.0);  // 1/2 (4.84 + 4.84^2 ...) : the start is far from the optimum
  EXPECT_LT(s.iterations, 100);
}

TEST(LeastSquares, ForwardDifferencesAlsoConverge) {
  Vec p = V2(-1.2, 1.0);
  LeastSquaresOptions o;
  o.central_differences = false;
  o.relative_step = 1e-8;
  const OptimizerSummary s = SolveLeastSquares(RosenbrockResiduals, p, Vec(), Vec(), o);
  EXPECT_TRUE(s.converged()) << s.BriefReport();
  EXPECT_NEAR(p[0], 1.0, 1e-6);
  EXPECT_NEAR(p[1], 1.0, 1e-6);
}

TEST(LeastSquares, OptimumOnUpperBound) {
  // Rosenbrock with x <= 0.5: the constrained optimum is x = 0.5, y = x^2 = 0.25 (the first
  // residual vanishes, the second cannot), and the gradient there pushes x outward (up).
  Vec p = V2(-1.2, 1.0);
  const Vec lo = V2(-2.0, -kInf), hi = V2(0.5, kInf);
  const OptimizerSummary s = SolveLeastSquares(RosenbrockResiduals, p, lo, hi);
  EXPECT_TRUE(s.converged()) << s.BriefReport();
  EXPECT_DOUBLE_EQ(p[0], 0.5);
  EXPECT_NEAR(p[1], 0.25, 1e-9);
  EXPECT_NEAR(s.final_cost, 0.5 * 0.25, 1e-12);
  // KKT: d cost / dx = -(1 - x) < 0 at the solution, i.e. the unconstrained descent is outward.
  Vec r;
  RosenbrockResiduals(p, r);
  EXPECT_LT(-r[1], 0.0);
}

TEST(LeastSquares, ExponentialFitWithRateBound) {
  // Data y = 2 exp(-3 t); the decay rate is bounded to b <= 2, so the best fit has b = 2 and a
  // (free) amplitude below 2 that compensates the slower decay.
  const int m = 50;
  auto res = [&](const Vec& p, Vec& r) {
    r.resize(m);
    for (int i = 0; i < m; ++i) {
      const double t = 0.02 * i;
      r[i] = p[0] * std::exp(-p[1] * t) - 2.0 * std::exp(-3.0 * t);
    }
  };
  Vec p = V2(1.0, 0.5);
  const OptimizerSummary s = SolveLeastSquares(res, p, V2(0.0, 0.1), V2(10.0, 2.0));
  ASSERT_TRUE(s.converged()) << s.BriefReport();
  EXPECT_DOUBLE_EQ(p[1], 2.0);
  // Optimal amplitude for fixed b = 2: a = sum(e^{-2t} y) / sum(e^{-4t}).
  double num = 0, den = 0;
  for (int i = 0; i < m; ++i) {
    const double t = 0.02 * i;
    num += std::exp(-2 * t) * 2.0 * std::exp(-3 * t);
    den += std::exp(-4 * t);
  }
  EXPECT_NEAR(p[0], num / den, 1e-7);
  // Unbounded, the same problem recovers the true rate.
  Vec q = V2(1.0, 0.5);
  ASSERT_TRUE(SolveLeastSquares(res, q, Vec(), Vec()).converged());
  EXPECT_NEAR(q[0], 2.0, 1e-8);
  EXPECT_NEAR(q[1], 3.0, 1e-8);
}

TEST(LeastSquares, StdErrorsOfLinearRegressionMatchTheClosedForm) {
  // y = a + b t + noise (deterministic pseudo-noise); compare with sigma^2 (X^T X)^-1.
  const int m = 40;
  Vec t(m), y(m);
  for (int i = 0; i < m; ++i) {
    t[i] = i * 0.1;
    y[i] = 1.0 + 0.5 * t[i] + 0.01 * std::sin(7.3 * i);
  }
  auto res = [&](const Vec& p, Vec& r) { r = (p[0] + p[1] * t.array()).matrix() - y; };
  Vec p = V2(0.0, 0.0);
  LeastSquaresOptions o;
  o.parameter_scale = V2(1.0, 1.0);
  const OptimizerSummary s = SolveLeastSquares(res, p, Vec(), Vec(), o);
  ASSERT_TRUE(s.converged());
  Mat X(m, 2);
  X.col(0).setOnes();
  X.col(1) = t;
  const Vec exact = (X.transpose() * X).ldlt().solve(X.transpose() * y);
  EXPECT_NEAR(p[0], exact[0], 1e-10);
  EXPECT_NEAR(p[1], exact[1], 1e-10);
  Mat J;
  Vec r;
  res(p, r);
  ASSERT_TRUE(NumericalJacobian(res, p, r, Vec(), Vec(), o.parameter_scale, 1e-6, true, J, nullptr));
  const Vec se = ParameterStdErrors(J, s.final_cost);
  const double sigma2 = r.squaredNorm() / (m - 2);
  const Mat cov = sigma2 * (X.transpose() * X).inverse();
  EXPECT_NEAR(se[0], std::sqrt(cov(0, 0)), 1e-6 * std::sqrt(cov(0, 0)));
  EXPECT_NEAR(se[1], std::sqrt(cov(1, 1)), 1e-6 * std::sqrt(cov(1, 1)));
}

TEST(LeastSquares, InvalidOptionsNameTheField) {
  LeastSquaresOptions o;
  std::string err;
  EXPECT_TRUE(o.IsValid(&err));
  o.relative_step = 0.0;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("relative_step"), std::string::npos) << err;
  o = LeastSquaresOptions();
  o.function_tolerance = 1.5;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("function_tolerance"), std::string::npos) << err;
  Vec p = V2(0, 0);
  const OptimizerSummary s = SolveLeastSquares(RosenbrockResiduals, p, Vec(), Vec(), o);
  EXPECT_EQ(s.termination, Termination::kInvalidInput);
  EXPECT_NE(s.message.find("function_tolerance"), std::string::npos) << s.message;
  // Crossed bounds name the entry.
  const OptimizerSummary b = SolveLeastSquares(RosenbrockResiduals, p, V2(0, 1), V2(1, 0), LeastSquaresOptions());
  EXPECT_EQ(b.termination, Termination::kInvalidInput);
  EXPECT_NE(b.message.find("lower[1]"), std::string::npos) << b.message;
}

TEST(LeastSquares, BadFunctorsFailCleanly) {
  Vec p = V2(0.5, 0.5);
  auto nan_start = [](const Vec&, Vec& r) { r = Vec::Constant(2, std::nan("")); };
  EXPECT_EQ(SolveLeastSquares(nan_start, p, Vec(), Vec()).termination, Termination::kNonFiniteStart);
  int calls = 0;
  auto grows = [&](const Vec& q, Vec& r) { r = Vec::Constant(2 + (calls++ > 5 ? 1 : 0), q.sum()); };
  const OptimizerSummary s = SolveLeastSquares(grows, p, Vec(), Vec());
  EXPECT_FALSE(s.converged());
  EXPECT_FALSE(s.usable());
}

TEST(NelderMead, ChainedRosenbrock2And4D) {
  for (int n : {2, 4}) {
    Vec p = Vec::Constant(n, -1.0);
    p[0] = -1.2;
    NelderMeadOptions o;
    o.function_tolerance = 0;
    o.absolute_function_tolerance = 1e-20;
    o.parameter_tolerance = 1e-10;
    const OptimizerSummary s = MinimizeNelderMead(Rosenbrock, p, Vec(), Vec(), o);
    EXPECT_TRUE(s.converged()) << n << ": " << s.BriefReport();
    for (int i = 0; i < n; ++i) EXPECT_NEAR(p[i], 1.0, 1e-6) << "n=" << n << " i=" << i;
  }
}

TEST(NelderMead, OptimumOnLowerBound) {
  // f = (x + 1)^2 + (y - 2)^2 + x y with x >= 0: the constrained minimum has x = 0 (the
  // x-derivative there, 2 + y = 4 > 0, pushes outward), y = 2.
  auto f = [](const Vec& p) { return std::pow(p[0] + 1.0, 2) + std::pow(p[1] - 2.0, 2) + p[0] * p[1]; };
  Vec p = V2(3.0, -1.0);
  const OptimizerSummary s = MinimizeNelderMead(f, p, V2(0.0, -10.0), V2(10.0, 10.0));
  EXPECT_TRUE(s.converged()) << s.BriefReport();
  EXPECT_NEAR(p[0], 0.0, 1e-8);
  EXPECT_NEAR(p[1], 2.0, 1e-5);
  EXPECT_NEAR(s.final_cost, 1.0, 1e-9);
}

TEST(NelderMead, InvalidOptionsNameTheField) {
  NelderMeadOptions o;
  o.initial_step = -1;
  std::string err;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("initial_step"), std::string::npos) << err;
  Vec p = V2(0, 0);
  EXPECT_EQ(MinimizeNelderMead(Rosenbrock, p, Vec(), Vec(), o).termination, Termination::kInvalidInput);
}
