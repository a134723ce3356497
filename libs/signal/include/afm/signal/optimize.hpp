// Small bounded optimisers for fitting model parameters to data (creep fits, the model doctor's
// effect fits). Offline code: it allocates, never runs inside the real-time loop.
//
// 1. SolveLeastSquares: bounded nonlinear least squares, minimise cost(p) = 1/2 sum_i r_i(p)^2
//    subject to lower <= p <= upper, by Levenberg-Marquardt with a numerical Jacobian.
//    Bounds are handled by projection with an active set: a parameter sitting on a bound whose
//    gradient pushes it outward is frozen for the step; the step of the free parameters solves
//      (J_F^T J_F + mu diag(J_F^T J_F)) dp_F = -J_F^T r,
//    and the trial point is projected onto the box. The damping mu follows Nielsen's rule
//    (gain ratio rho = actual / predicted reduction: accept if rho > 0, mu *= max(1/3,
//    1 - (2 rho - 1)^3); reject: mu *= nu, nu *= 2).
// 2. MinimizeNelderMead: bounded derivative-free simplex minimisation of a scalar objective
//    (every trial vertex is projected onto the box), with the dimension-adaptive coefficients of
//    Gao & Han (2012) and optional restarts from the best vertex.
//
// Residual functor contract: `void(const Vec& p, Vec& r)` sets r to the residual vector at p; it
// may resize r on the first call, but the number of residuals must not change between calls.
// A non-finite residual or objective marks the trial point as unacceptable (the optimiser backs
// off); at the starting point it is an error.
#pragma once
#include <Eigen/Dense>
#include <functional>
#include <string>

namespace afm::signal {

// Same aliases as lti.hpp (a repeated alias of the same type is allowed).
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using ResidualFn = std::function<void(const Vec& p, Vec& r)>;
using ObjectiveFn = std::function<double(const Vec& p)>;

enum class Termination {
  kGradientTolerance,   // converged: projected gradient below gradient_tolerance
  kFunctionTolerance,   // converged: relative cost change below function_tolerance
  kParameterTolerance,  // converged: step (or simplex size) below parameter_tolerance
  kMaxIterations,       // stopped: iteration budget used (result is the best point found)
  kMaxEvaluations,      // stopped: evaluation budget used (result is the best point found)
  kNoProgress,          // stopped: damping grew without bound, no descent step found
  kInvalidInput,        // failed: bad options, bounds or start point (p unchanged)
  kNonFiniteStart,      // failed: residual / objective not finite at the start point
  kResidualSizeChanged  // failed: the functor changed the number of residuals
};
const char* TerminationName(Termination t);

struct OptimizerSummary {
  Termination termination = Termination::kInvalidInput;
  std::string message;      // human-readable reason (names the offending option on failure)
  double initial_cost = 0;  // least squares: 1/2 sum r^2; Nelder-Mead: objective value
  double final_cost = 0;
  int iterations = 0;
  int evaluations = 0;    // residual / objective evaluations (including Jacobian columns)
  int num_residuals = 0;  // least squares only
  // Converged by a tolerance (kGradient/kFunction/kParameterTolerance).
  bool converged() const;
  // Result usable: converged or stopped by a budget (the best point found is returned).
  bool usable() const;
  std::string BriefReport() const;
};

// Levenberg-Marquardt options. Defaults suit problems whose parameters are scaled to O(1) or
// whose start point has the typical magnitude of each parameter (finite-difference steps are
// relative to parameter_scale, see below).
struct LeastSquaresOptions {
  int max_iterations = 200;            // accepted + rejected LM steps, >= 1
  int max_evaluations = 100000;        // residual evaluations including the Jacobian, >= 1
  double function_tolerance = 1e-12;   // stop when (cost_old - cost_new) <= tol * cost_old, in [0, 1)
  double gradient_tolerance = 1e-14;   // stop when max_i |p_i - Proj(p_i - g_i)| <= tol, >= 0
  double parameter_tolerance = 1e-12;  // stop when |dp| <= tol (|p| + tol), >= 0
  double initial_damping = 1e-3;       // mu_0 relative to max diag(J^T J), > 0
  double max_damping = 1e32;           // give up (kNoProgress) beyond this mu, > initial
  bool central_differences = true;     // central (2n evaluations) vs forward (n) Jacobian
  // Finite-difference step h_i = relative_step * s_i, s_i = parameter_scale_i if given, else
  // max(|p0_i|, 1e-12) with p0 the start point (|p0_i| = 0 uses 1). Default cbrt(eps) suits
  // central differences; use ~1e-8 for forward differences.
  double relative_step = 6e-6;  // (0, 0.1]
  Vec parameter_scale;          // empty, or one positive typical magnitude per parameter
  bool IsValid(std::string* error) const;
};

// Minimise 1/2 |r(p)|^2 over lower <= p <= upper. p: start point in, solution out (the start is
// projected onto the box). lower/upper: empty for unbounded, else one entry per parameter
// (+-infinity allowed, lower <= upper).
OptimizerSummary SolveLeastSquares(const ResidualFn& residuals, Vec& p, const Vec& lower, const Vec& upper,
                                   const LeastSquaresOptions& options = {});

// Nelder-Mead options.
struct NelderMeadOptions {
  int max_iterations = 20000;   // >= 1
  int max_evaluations = 40000;  // >= 1
  // Stop when max over vertices |f_i - f_best| <= function_tolerance * (|f_best| + 1e-300) + abs
  double function_tolerance = 1e-12;         // relative, >= 0
  double absolute_function_tolerance = 0.0;  // >= 0
  // ... and the simplex diameter (max |v_i - v_best|_inf, relative to parameter_scale) is below
  double parameter_tolerance = 1e-10;  // >= 0
  // Initial simplex: p0 + initial_step * s_j e_j, s_j = parameter_scale_j or max(|p0_j|, 1)
  // (reflected to stay inside the box).
  double initial_step = 0.1;  // (0, 10]
  bool adaptive = true;       // Gao-Han coefficients (1, 1 + 2/n, 0.75 - 1/(2n), 1 - 1/n) for n >= 2
                              // (standard 1, 2, 1/2, 1/2 otherwise)
  int restarts = 2;           // fresh simplex around the best point after convergence
  Vec parameter_scale;        // empty, or one positive magnitude per parameter
  bool IsValid(std::string* error) const;
};

OptimizerSummary MinimizeNelderMead(const ObjectiveFn& objective, Vec& p, const Vec& lower, const Vec& upper,
                                    const NelderMeadOptions& options = {});

// Numerical Jacobian (m x n) of the residual functor at p with the step rule above, one-sided
// inside the box near a bound. Returns false if a residual is non-finite. Exposed for callers
// that want parameter covariances after a fit.
bool NumericalJacobian(const ResidualFn& residuals, const Vec& p, const Vec& r0, const Vec& lower, const Vec& upper, const Vec& scale,
                       double relative_step, bool central, Mat& J, int* evaluations);

// Standard errors of least-squares parameters from the Jacobian at the solution:
// sqrt(diag((J^T J)^-1) * 2 cost / (m - n)). Unidentifiable parameters (a zero singular value of
// J) get +infinity; m <= n gives all +infinity.
Vec ParameterStdErrors(const Mat& J, double cost);

}  // namespace afm::signal
