// JointRefit: variable-projection refit of a combination of effects (candidates.hpp).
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

bool JointRefit(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, double* sse_out) {
  using Role = Candidate::JointRole;
  std::vector<Candidate*> maps, facs;
  ModelSpec jb = base;
  for (auto* k : cands) {
    switch (k->joint_role()) {
      case Role::kInputMap:
        maps.push_back(k);
        break;
      case Role::kLtiFactor:
        facs.push_back(k);
        break;
      case Role::kOutput:
        k->Apply(jb);
        break;
      default:
        return false;
    }
  }
  if (maps.empty() || cands.size() < 2) return false;
  // Chain outputs of u and of every basis function (simulated once).
  std::vector<std::vector<double>> q(1);
  if (!SimulateChain(jb, c.U(), c.dt, q[0]).ok()) return false;
  auto tf = jb.ChainTf();
  if (!tf.ok()) return false;
  auto sim = signal::LtiBatch::Create(*tf, c.dt);
  if (!sim.ok()) return false;
  std::vector<int> nonneg;                       // indices into the extra regressors
  std::vector<char> gain_part;                   // per extra regressor
  std::vector<std::pair<size_t, size_t>> slice;  // per map: [first, last) extra regressor
  for (auto* m : maps) {
    std::vector<std::vector<double>> phi;
    bool nn = false, pg = false;
    m->InputBasis(c, phi, &nn, &pg);
    const size_t first = q.size() - 1;
    for (auto& f : phi) {
      if (f.size() != c.n) return false;
      std::vector<double> out(c.n);
      sim->Run(f.data(), c.n, out.data());
      if (nn) nonneg.push_back(static_cast<int>(q.size() - 1));
      gain_part.push_back(pg);
      q.push_back(std::move(out));
    }
    slice.push_back({first, q.size() - 1});
  }
  const double sign = SignOf(SolveLinear(c, q[0].data(), jb.drift_order).a());
  // Nonlinear parameters of the factors.
  std::vector<int> sizes;
  int p = 0;
  for (auto* k : facs) {
    sizes.push_back(static_cast<int>(k->Theta().size()));
    p += sizes.back();
  }
  Vec th(p), lo(p), hi(p);
  {
    int off = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      if (sizes[i] == 0) continue;
      Vec l, h;
      facs[i]->Bounds(l, h);
      th.segment(off, sizes[i]) = facs[i]->Theta();
      lo.segment(off, sizes[i]) = l;
      hi.segment(off, sizes[i]) = h;
      off += sizes[i];
    }
  }
  auto set = [&](const Vec& x) {
    int o = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      if (sizes[i] == 0) continue;
      facs[i]->SetTheta(x.segment(o, sizes[i]));
      o += sizes[i];
    }
  };
  std::vector<std::vector<double>> r(q.size(), std::vector<double>(c.n));
  std::vector<double> tmp(c.n);
  auto solve = [&](const Vec& x) {
    set(x);
    for (size_t j = 0; j < q.size(); ++j) {
      r[j] = q[j];
      for (auto* f : facs) {
        f->FilterFactor(c, r[j].data(), tmp.data());
        r[j].swap(tmp);
      }
    }
    std::vector<const double*> ex;
    for (size_t j = 1; j < r.size(); ++j) ex.push_back(r[j].data());
    return SolveLinear(c, r[0].data(), jb.drift_order, ex, nonneg, sign);
  };
  const size_t stride = std::max<size_t>(1, c.n_fit() / 20000);
  const size_t m = (c.n_fit() + stride - 1) / stride;
  auto resid = [&](const Vec& x, Vec& res) {
    res.resize(static_cast<int>(m));
    const LinearPart lp = solve(x);
    if (!lp.ok) {
      res.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    const int nd = jb.drift_order;
    const double invT = 1.0 / c.duration_s;
    size_t j = 0;
    for (size_t i = c.fit0; i < c.fit1; i += stride, ++j) {
      double v = lp.a() * r[0][i] + lp.o();
      const double tn = static_cast<double>(i) * c.dt * invT;
      double pw = 1.0;
      for (int d = 0; d < nd; ++d) {
        pw *= tn;
        v += lp.coef[2 + d] * pw;
      }
      for (size_t e = 1; e < r.size(); ++e) v += lp.coef[2 + nd + e - 1] * r[e][i];
      res(static_cast<int>(j)) = c.Y()[i] - v;
    }
  };
  std::vector<Vec> starts = {th.cwiseMax(lo).cwiseMin(hi)};
  {
    int off = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      for (const Vec& s : facs[i]->JointStarts()) {
        if (s.size() != sizes[i]) continue;
        Vec t = starts[0];
        t.segment(off, sizes[i]) = s;
        starts.push_back(t.cwiseMax(lo).cwiseMin(hi));
      }
      off += sizes[i];
    }
  }
  double best = std::numeric_limits<double>::infinity();
  Vec best_th = starts[0];
  for (Vec t : starts) {
    if (p > 0) {
      signal::LeastSquaresOptions o;
      o.max_iterations = 20;
      o.central_differences = false;
      o.relative_step = 1e-5;
      o.parameter_scale = Vec::Constant(p, 1.0);
      o.function_tolerance = 1e-8;
      signal::SolveLeastSquares(resid, t, lo, hi, o);
    }
    const LinearPart lp = solve(t);
    if (lp.ok && lp.sse_fit < best) {
      best = lp.sse_fit;
      best_th = t;
    }
  }
  if (!std::isfinite(best)) {
    set(th);
    return false;
  }
  const LinearPart lp = solve(best_th);
  const int nd = jb.drift_order;
  double gain = lp.a();
  for (size_t e = 0; e < gain_part.size(); ++e)
    if (gain_part[e]) gain += lp.coef[2 + nd + e];
  for (size_t k = 0; k < maps.size(); ++k) {
    std::vector<double> cf(lp.coef.begin() + 2 + nd + slice[k].first, lp.coef.begin() + 2 + nd + slice[k].second);
    maps[k]->SetInputWeights(cf, gain);
  }
  if (sse_out) *sse_out = lp.sse_fit;
  return true;
}

}  // namespace afm::doctor
