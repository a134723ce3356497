// Polish: joint Levenberg-Marquardt of the candidates' nonlinear parameters (candidates.hpp).
#include "afm/doctor/candidates.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor {

using namespace fitutil;
using Vec = Eigen::VectorXd;

void Polish(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, int max_iterations) {
  std::vector<int> sizes;
  int p = 0;
  for (auto* k : cands) {
    sizes.push_back(static_cast<int>(k->Theta().size()));
    p += sizes.back();
  }
  if (p == 0) return;
  Vec th(p), lo(p), hi(p);
  int off = 0;
  for (size_t i = 0; i < cands.size(); ++i) {
    if (sizes[i] == 0) continue;
    Vec l, h;
    cands[i]->Bounds(l, h);
    th.segment(off, sizes[i]) = cands[i]->Theta();
    lo.segment(off, sizes[i]) = l;
    hi.segment(off, sizes[i]) = h;
    off += sizes[i];
  }
  th = th.cwiseMax(lo).cwiseMin(hi);
  std::vector<double> s;
  auto set = [&](const Vec& x) {
    int o = 0;
    for (size_t i = 0; i < cands.size(); ++i) {
      if (sizes[i] == 0) continue;
      cands[i]->SetTheta(x.segment(o, sizes[i]));
      o += sizes[i];
    }
  };
  // Residuals on (at most ~20000) evenly spaced fitting samples keep the Jacobian small.
  const size_t stride = std::max<size_t>(1, c.n_fit() / 20000);
  const size_t m = (c.n_fit() + stride - 1) / stride;
  auto resid = [&](const Vec& x, Vec& r) {
    set(x);
    ModelSpec spec = base;
    for (auto* k : cands) k->Apply(spec);
    r.resize(static_cast<int>(m));
    if (!SimulateChain(spec, c.U(), c.dt, s).ok()) {
      r.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    std::vector<std::vector<double>> sr;
    if (!ExtraRegressors(c, spec, sr).ok()) {
      r.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    std::vector<const double*> ex;
    for (const auto& q : sr) ex.push_back(q.data());
    LinearPart lp = SolveLinear(c, s.data(), spec.drift_order, ex);
    size_t j = 0;
    for (size_t i = c.fit0; i < c.fit1; i += stride, ++j) r(static_cast<int>(j)) = c.Y()[i] - lp.At(c, s.data(), i, spec.drift_order, ex);
  };
  Vec start = th;
  signal::LeastSquaresOptions o;
  o.max_iterations = max_iterations;
  o.central_differences = false;
  o.relative_step = 1e-5;
  o.parameter_scale = Vec::Constant(p, 1.0);
  o.function_tolerance = 1e-7;
  auto sum = signal::SolveLeastSquares(resid, th, lo, hi, o);
  if (!sum.usable() || !(sum.final_cost <= sum.initial_cost)) th = start;
  set(th);
}

}  // namespace afm::doctor
