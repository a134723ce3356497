// Loop analysis: L, S, T, Su, margins, the 6 dB-margin I gain and the thesis 6.5 bisection.
#include "afm/control/loop_analysis.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "afm/core/units.hpp"

namespace afm::control {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
using Fn = std::function<cd(double)>;

double Nyquist(const LoopOptions& o) { return 0.5 / o.dt_s; }

// Bisection in log-frequency on a continuous scalar function with a sign change in [a, b].
double Refine(const std::function<double(double)>& g, double a, double b, int iters = 60) {
  double ga = g(a);
  for (int i = 0; i < iters; ++i) {
    const double m = std::sqrt(a * b);
    const double gm = g(m);
    if ((gm < 0) == (ga < 0)) {
      a = m;
      ga = gm;
    } else {
      b = m;
    }
    if (b / a - 1.0 < 1e-12) break;
  }
  return std::sqrt(a * b);
}

// A crossing of the negative real axis: |L| < 1 limits the gain increase, |L| > 1 the decrease
// (conditionally stable loops, e.g. a controller that inverts a lightly damped mode).
void AddPhaseCrossing(LoopMargins* m, double f, cd L) {
  const double db = 20.0 * std::log10(std::abs(L));
  if (db < 0) {
    if (-db < m->gain_margin_db) {
      m->gain_margin_db = -db;
      m->gm_freq_hz = f;
    }
  } else if (db < m->gain_reduction_margin_db) {
    m->gain_reduction_margin_db = db;
    m->gr_freq_hz = f;
  }
}

// Margins and curves from callables for C and P on a grid. su_ref <= 0: |Su| at grid[0].
LoopReport Compute(const Fn& C, const Fn& P, const std::vector<double>& grid, double su_ref, bool nyquist_endpoint_real) {
  LoopReport r;
  r.f_hz = grid;
  const size_t n = grid.size();
  r.C.resize(n);
  r.P.resize(n);
  r.L.resize(n);
  r.S.resize(n);
  r.T.resize(n);
  r.Su.resize(n);
  for (size_t i = 0; i < n; ++i) {
    r.C[i] = C(grid[i]);
    r.P[i] = P(grid[i]);
    r.L[i] = r.C[i] * r.P[i];
    r.S[i] = 1.0 / (1.0 + r.L[i]);
    r.T[i] = r.L[i] * r.S[i];
    r.Su[i] = -r.C[i] * r.S[i];
  }
  auto Lf = [&](double f) { return C(f) * P(f); };
  LoopMargins& m = r.margins;  // "no crossing found" until the grid shows one
  for (size_t i = 0; i + 1 < n; ++i) {
    const double a = grid[i], b = grid[i + 1];
    // Gain crossing.
    const double g0 = std::abs(r.L[i]) - 1.0, g1 = std::abs(r.L[i + 1]) - 1.0;
    if ((g0 < 0) != (g1 < 0)) {
      const double f = Refine([&](double x) { return std::abs(Lf(x)) - 1.0; }, a, b);
      const cd L = Lf(f);
      double pm = std::arg(L) * 180.0 / kPi + 180.0;
      while (pm > 180.0) pm -= 360.0;
      while (pm <= -180.0) pm += 360.0;
      pm = std::fabs(pm);  // angular distance of L from -1 at this crossing
      m.gain_crossings_hz.push_back(f);
      if (std::isnan(m.crossover_hz)) m.crossover_hz = f;
      if (pm < m.phase_margin_deg) {
        m.phase_margin_deg = pm;
        m.pm_freq_hz = f;
      }
    }
    // Crossing of the real axis; a phase crossing when it is on the negative side.
    const double i0 = r.L[i].imag(), i1 = r.L[i + 1].imag();
    if ((i0 < 0) != (i1 < 0) && (r.L[i].real() < 0 || r.L[i + 1].real() < 0)) {
      const double f = Refine([&](double x) { return Lf(x).imag(); }, a, b);
      const cd L = Lf(f);
      if (L.real() < 0) {
        m.phase_crossings_hz.push_back(f);
        AddPhaseCrossing(&m, f, L);
      }
    }
  }
  if (nyquist_endpoint_real && n > 0) {
    // A discrete loop's response is real at the Nyquist frequency.
    const cd L = r.L[n - 1];
    if (L.real() < 0 && std::abs(L.imag()) <= 1e-9 * std::abs(L)) {
      m.phase_crossings_hz.push_back(grid[n - 1]);
      AddPhaseCrossing(&m, grid[n - 1], L);
    }
  }
  m.su_low_freq = su_ref > 0 ? su_ref : (n ? std::abs(r.Su[0]) : 0.0);
  m.su_bandwidth_hz = kNaN;
  const double thr = m.su_low_freq / std::sqrt(2.0);
  for (size_t i = 0; i < n; ++i) {
    if (std::abs(r.Su[i]) < thr) {
      if (i == 0) {
        m.su_bandwidth_hz = grid[0];
      } else {
        m.su_bandwidth_hz = Refine(
            [&](double x) {
              const cd c = C(x), L = c * P(x);
              return std::abs(c / (1.0 + L)) - thr;
            },
            grid[i - 1], grid[i]);
      }
      break;
    }
  }
  m.s_peak_db = m.t_peak_db = -kInf;
  m.su_peak = 0;
  for (size_t i = 0; i < n; ++i) {
    const double s = 20 * std::log10(std::abs(r.S[i])), t = 20 * std::log10(std::abs(r.T[i]));
    if (s > m.s_peak_db) {
      m.s_peak_db = s;
      m.s_peak_hz = grid[i];
    }
    if (t > m.t_peak_db) {
      m.t_peak_db = t;
      m.t_peak_hz = grid[i];
    }
    if (std::abs(r.Su[i]) > m.su_peak) {
      m.su_peak = std::abs(r.Su[i]);
      m.su_peak_hz = grid[i];
    }
  }
  return r;
}

// Log-magnitude / unwrapped-phase interpolation of an FRF.
class FrfInterp {
 public:
  explicit FrfInterp(const Frf& f) : f_(f.f_hz) {
    lm_.resize(f.h.size());
    ph_.resize(f.h.size());
    double prev = 0;
    for (size_t i = 0; i < f.h.size(); ++i) {
      lm_[i] = std::log(std::max(std::abs(f.h[i]), 1e-300));
      double p = std::arg(f.h[i]);
      if (i > 0) {
        while (p - prev > kPi) p -= 2 * kPi;
        while (p - prev < -kPi) p += 2 * kPi;
      }
      ph_[i] = p;
      prev = p;
    }
  }
  cd operator()(double f) const {
    const size_t n = f_.size();
    if (f <= f_.front()) return std::polar(std::exp(lm_.front()), ph_.front());
    if (f >= f_.back()) return std::polar(std::exp(lm_.back()), ph_.back());
    const size_t j = static_cast<size_t>(std::upper_bound(f_.begin(), f_.end(), f) - f_.begin());
    const size_t i = j - 1;
    (void)n;
    const double t = std::log(f / f_[i]) / std::log(f_[j] / f_[i]);
    return std::polar(std::exp(lm_[i] + t * (lm_[j] - lm_[i])), ph_[i] + t * (ph_[j] - ph_[i]));
  }

 private:
  std::vector<double> f_, lm_, ph_;
};

Status CheckFrf(const Frf& f) {
  if (f.f_hz.size() < 2 || f.f_hz.size() != f.h.size())
    return Status::InvalidArgument("frf: need at least 2 points with as many values as frequencies");
  for (size_t i = 0; i < f.f_hz.size(); ++i) {
    if (!(f.f_hz[i] > 0) || (i > 0 && !(f.f_hz[i] > f.f_hz[i - 1])))
      return Status::InvalidArgument("frf.f_hz[" + std::to_string(i) + "]: frequencies must be > 0 and increasing");
    if (!std::isfinite(f.h[i].real()) || !std::isfinite(f.h[i].imag()))
      return Status::InvalidArgument("frf.h[" + std::to_string(i) + "]: not finite");
  }
  return Status::Ok();
}

// P(f) from an FRF with the sampling factors of the stated convention.
Fn FrfPlant(const Frf& frf, const LoopOptions& o, FrfKind kind) {
  auto interp = std::make_shared<FrfInterp>(frf);
  const double T = o.dt_s;
  const int d = o.computation_delay_samples;
  return [interp, T, d, kind](double f) {
    const cd s(0.0, TwoPi(f));
    cd h = (*interp)(f)*std::exp(-s * (d * T));
    if (kind == FrfKind::kContinuous) h *= (1.0 - std::exp(-s * T)) / (s * T);
    return h;
  };
}

}  // namespace

Status LoopOptions::Validate() const {
  if (!(dt_s > 0 && dt_s <= 1)) return Status::InvalidArgument("loop.dt_s: must be in (0, 1] s");
  if (computation_delay_samples < 0 || computation_delay_samples > 100)
    return Status::InvalidArgument("loop.computation_delay_samples: must be in [0, 100]");
  if (!(f_min_hz > 0 && f_min_hz < 0.5 / dt_s)) return Status::InvalidArgument("loop.f_min_hz: must be in (0, fs/2)");
  if (!(f_max_hz == 0 || (f_max_hz > f_min_hz && f_max_hz <= 0.5 / dt_s)))
    return Status::InvalidArgument("loop.f_max_hz: must be 0 (Nyquist) or in (f_min_hz, fs/2]");
  if (points < 10 || points > 200000) return Status::InvalidArgument("loop.points: must be in [10, 200000]");
  return Status::Ok();
}

std::vector<double> LogSpace(double f0, double f1, int n) {
  std::vector<double> f(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) f[static_cast<size_t>(i)] = f0 * std::pow(f1 / f0, n > 1 ? double(i) / (n - 1) : 0.0);
  if (n > 1) f.back() = f1;
  return f;
}

Frf FrfFromModel(const signal::ModalTf& g, const std::vector<double>& f_hz) {
  Frf r;
  r.f_hz = f_hz;
  for (double f : f_hz) r.h.push_back(g.Response(f));
  return r;
}

Result<Frf> ReadFrfCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound(path + ": cannot open");
  std::string line;
  if (!std::getline(in, line)) return Status::InvalidArgument(path + ": empty file");
  std::vector<std::string> head;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) {
      while (!c.empty() && (c.back() == '\r' || c.back() == ' ')) c.pop_back();
      while (!c.empty() && c.front() == ' ') c.erase(c.begin());
      head.push_back(c);
    }
  }
  auto col = [&](const std::string& n) {
    for (size_t i = 0; i < head.size(); ++i)
      if (head[i] == n) return static_cast<int>(i);
    return -1;
  };
  const int cf = col("f_hz"), cre = col("re"), cim = col("im"), cm = col("mag_db"), cp = col("phase_deg");
  if (cf < 0) return Status::InvalidArgument(path + ": header needs a column f_hz");
  const bool ri = cre >= 0 && cim >= 0;
  if (!ri && !(cm >= 0 && cp >= 0)) return Status::InvalidArgument(path + ": header needs columns re, im or mag_db, phase_deg");
  Frf f;
  int lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line == "\r") continue;
    std::vector<double> v;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) {
      char* end = nullptr;
      const double x = std::strtod(c.c_str(), &end);
      if (end == c.c_str()) return Status::InvalidArgument(path + ":" + std::to_string(lineno) + ": not a number: " + c);
      v.push_back(x);
    }
    const int need = std::max({cf, ri ? cre : cm, ri ? cim : cp});
    if (static_cast<int>(v.size()) <= need) return Status::InvalidArgument(path + ":" + std::to_string(lineno) + ": too few columns");
    f.f_hz.push_back(v[static_cast<size_t>(cf)]);
    if (ri) {
      f.h.emplace_back(v[static_cast<size_t>(cre)], v[static_cast<size_t>(cim)]);
    } else {
      f.h.push_back(std::polar(std::pow(10.0, v[static_cast<size_t>(cm)] / 20.0), v[static_cast<size_t>(cp)] * kPi / 180.0));
    }
  }
  Status s = CheckFrf(f);
  if (!s.ok()) return s.WithPrefix(path);
  return f;
}

Status WriteFrfCsv(const std::string& path, const Frf& frf) {
  std::ofstream out(path);
  if (!out) return Status::Io(path + ": cannot write");
  out << "f_hz,re,im,mag_db,phase_deg\n";
  out.precision(12);
  for (size_t i = 0; i < frf.f_hz.size(); ++i)
    out << frf.f_hz[i] << "," << frf.h[i].real() << "," << frf.h[i].imag() << "," << 20 * std::log10(std::abs(frf.h[i])) << ","
        << std::arg(frf.h[i]) * 180 / kPi << "\n";
  return out ? Status::Ok() : Status::Io(path + ": write failed");
}

Result<signal::DiscreteStateSpace> DiscretePlant(const signal::ModalTf& g, const LoopOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  signal::ModalTf g0 = g;
  g0.delay_s = 0.0;
  auto ss = g0.ToStateSpace();
  if (!ss.ok()) return ss.status();
  return signal::ZohDiscretize(ss.value(), o.dt_s, g.delay_s + o.computation_delay_samples * o.dt_s);
}

ControllerLti DelayFree(const signal::DiscreteStateSpace& d) {
  using signal::Mat;
  const int n = d.states();
  const int m = d.delay_samples + (d.fractional ? 1 : 0);  // stored past inputs u[k-1..k-m]
  const int N = n + m;
  Mat A = Mat::Zero(N, N), B = Mat::Zero(N, 1), C = Mat::Zero(1, N), D = Mat::Zero(1, 1);
  if (n > 0) A.topLeftCorner(n, n) = d.Ad;
  auto add_input = [&](int lag, const Mat& Bx, Mat* rowsB, Mat* rowsA) {
    // lag 0: the present input; lag j >= 1: state n + j - 1.
    if (lag == 0) {
      rowsB->topRows(n) += Bx;
    } else {
      rowsA->block(0, n + lag - 1, n, 1) += Bx;
    }
  };
  if (n > 0) {
    add_input(d.delay_samples, d.B0, &B, &A);
    if (d.fractional) add_input(d.delay_samples + 1, d.B1, &B, &A);
  }
  // Shift register.
  if (m > 0) {
    B(n, 0) = 1.0;
    for (int j = 1; j < m; ++j) A(n + j, n + j - 1) = 1.0;
  }
  if (n > 0) C.leftCols(n) = d.C;
  if (d.delay_samples == 0) {
    D = d.D;
  } else {
    C(0, n + d.delay_samples - 1) += d.D(0, 0);
  }
  return MakeLti(A, B, C, D, d.dt);
}

namespace {

// Closed loop u = C(e), e = -y, y = P(u); returns the largest eigenvalue magnitude.
double ClosedLoopRadius(const ControllerLti& c, const ControllerLti& p) {
  using signal::Mat;
  const int nc = c.states(), np = p.states();
  const double dp = p.D(0, 0), dc = c.D(0, 0);
  const double den = 1.0 + dc * dp;  // u = (Cc xc - Dc Cp xp) / den
  Mat Ku = Mat::Zero(1, np + nc);    // u as a row over [xp; xc]
  if (np > 0) Ku.leftCols(np) = -dc * p.C / den;
  if (nc > 0) Ku.rightCols(nc) = c.C / den;
  Mat Ky = Mat::Zero(1, np + nc);  // y = Cp xp + Dp u
  if (np > 0) Ky.leftCols(np) = p.C;
  Ky += dp * Ku;
  Mat A = Mat::Zero(np + nc, np + nc);
  if (np > 0) {
    A.topLeftCorner(np, np) = p.Ad;
    A.topRows(np) += p.B0 * Ku;
  }
  if (nc > 0) {
    A.bottomRightCorner(nc, nc) = c.Ad;
    A.bottomRows(nc) += -c.B0 * Ky;
  }
  if (A.rows() == 0) return 0.0;
  Eigen::EigenSolver<Mat> es(A, false);
  double r = 0;
  for (int i = 0; i < A.rows(); ++i) r = std::max(r, std::abs(es.eigenvalues()(i)));
  return r;
}

}  // namespace

Result<LoopReport> AnalyzeLoop(const ControllerLti& c, const signal::ModalTf& plant, const LoopOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  if (std::fabs(c.dt - o.dt_s) > 1e-12 * o.dt_s)
    return Status::InvalidArgument("loop: the controller's sample period differs from loop.dt_s");
  auto pd = DiscretePlant(plant, o);
  if (!pd.ok()) return pd.status();
  const signal::DiscreteStateSpace P = pd.value();
  const double fmax = o.f_max_hz > 0 ? o.f_max_hz : Nyquist(o);
  const std::vector<double> grid = LogSpace(o.f_min_hz, fmax, o.points);
  LoopReport r = Compute([&](double f) { return LtiResponse(c, f); }, [&](double f) { return P.Response(f)(0, 0); }, grid, 0.0,
                         fmax >= Nyquist(o) * (1 - 1e-12));
  r.margins.stability_known = true;
  r.margins.max_pole_radius = ClosedLoopRadius(c, DelayFree(P));
  r.margins.stable = r.margins.max_pole_radius < 1.0 - 1e-12;
  return r;
}

Result<LoopReport> AnalyzeLoopFrf(const ControllerLti& c, const Frf& plant, const LoopOptions& o, FrfKind kind) {
  AFM_RETURN_IF_ERROR(o.Validate());
  AFM_RETURN_IF_ERROR(CheckFrf(plant));
  const double f0 = std::max(o.f_min_hz, plant.f_hz.front());
  const double f1 = std::min(o.f_max_hz > 0 ? o.f_max_hz : Nyquist(o), plant.f_hz.back());
  if (!(f1 > f0)) return Status::InvalidArgument("loop: the FRF does not cover the analysis range");
  const Fn P = FrfPlant(plant, o, kind);
  return Compute([&](double f) { return LtiResponse(c, f); }, P, LogSpace(f0, f1, o.points), 0.0, false);
}

ControllerLti UnitIntegral(double dt_s) {
  using signal::Mat;
  return MakeLti(Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, dt_s), Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, dt_s), dt_s);
}

Result<GainForMargin> HighestGainForMargin(const ControllerLti& unit, const signal::ModalTf& plant, double gm_db, const LoopOptions& o) {
  if (!(gm_db >= 0 && gm_db <= 60)) return Status::InvalidArgument("gain_margin_db: must be in [0, 60] dB");
  auto r1 = AnalyzeLoop(unit, plant, o);
  if (!r1.ok()) return r1.status();
  const LoopMargins& m1 = r1->margins;
  if (!std::isfinite(m1.gain_margin_db))
    return Status::FailedPrecondition("loop: L never crosses the negative real axis: no finite highest gain");
  // The largest |L1| over all phase crossings sets the limit (its -1 crossing comes first).
  const signal::DiscreteStateSpace P = DiscretePlant(plant, o).value();
  double lmax = 0;
  for (double f : m1.phase_crossings_hz) lmax = std::max(lmax, std::abs(LtiResponse(unit, f) * P.Response(f)(0, 0)));
  const double k = std::pow(10.0, -gm_db / 20.0) / lmax;
  ControllerLti scaled = unit;
  scaled.C *= k;
  scaled.D *= k;
  auto r = AnalyzeLoop(scaled, plant, o);
  if (!r.ok()) return r.status();
  GainForMargin g;
  g.gain = k;
  g.gm_db = r->margins.gain_margin_db;
  g.gm_freq_hz = r->margins.gm_freq_hz;
  g.phase_margin_deg = r->margins.phase_margin_deg;
  g.crossover_hz = r->margins.crossover_hz;
  g.su_bandwidth_hz = r->margins.su_bandwidth_hz;
  g.stable = r->margins.stable;
  return g;
}

Result<GainForMargin> HighestIGainForMargin(const signal::ModalTf& plant, double gm_db, const LoopOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  return HighestGainForMargin(UnitIntegral(o.dt_s), plant, gm_db, o);
}

Result<BisectionResult> TuneIGainBisection(const Frf& frf, double f_r1_hz, double f_z1_hz, double dc_gain, const BisectionOptions& b,
                                           const LoopOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  AFM_RETURN_IF_ERROR(CheckFrf(frf));
  if (!(f_r1_hz > 0)) return Status::InvalidArgument("bisection.f_r1_hz: must be > 0");
  if (!(f_z1_hz > 0)) return Status::InvalidArgument("bisection.f_z1_hz: must be > 0");
  if (!(dc_gain > 0)) return Status::InvalidArgument("bisection.dc_gain: must be > 0 V/V");
  if (!(b.delta > 0 && b.delta < 10)) return Status::InvalidArgument("bisection.delta: must be in (0, 10)");
  if (!(b.rel_tol > 0 && b.rel_tol < 1)) return Status::InvalidArgument("bisection.rel_tol: must be in (0, 1)");
  const double wr = TwoPi(f_r1_hz);
  const double f0 = std::min(f_r1_hz, f_z1_hz);
  if (!(b.min_gain_margin_db >= 0 && b.min_gain_margin_db <= 40))
    return Status::InvalidArgument("bisection.min_gain_margin_db: out of range [0, 40] dB");
  const double lpc_max = std::pow(10.0, -b.min_gain_margin_db / 20.0);
  const double ref = 1.0 / dc_gain, lim = b.delta / dc_gain;
  const double fa = std::max(o.f_min_hz, frf.f_hz.front());
  const double fb = std::min(o.f_max_hz > 0 ? o.f_max_hz : 0.5 / o.dt_s, frf.f_hz.back());
  if (!(fb > f0)) return Status::InvalidArgument("bisection: the FRF must extend above w0 = min(w_z1, w_r1)");
  const std::vector<double> grid = LogSpace(fa, fb, o.points);
  const Fn P = FrfPlant(frf, o, b.kind);
  std::vector<cd> Pg(grid.size());
  for (size_t i = 0; i < grid.size(); ++i) Pg[i] = P(grid[i]);

  BisectionResult res;
  auto test = [&](double ki) {
    BisectionStep st;
    st.ki = ki;
    ControllerLti c = UnitIntegral(o.dt_s);
    c.C *= ki;
    c.D *= ki;
    const LoopReport r = Compute([&](double f) { return LtiResponse(c, f); }, P, grid, ref, false);
    st.w3db_hz = r.margins.su_bandwidth_hz;
    st.su_max_above_w0 = 0;
    for (size_t i = 0; i < grid.size(); ++i)
      if (grid[i] > f0) st.su_max_above_w0 = std::max(st.su_max_above_w0, std::abs(r.Su[i]));
    double lpc = 0;
    for (double f : r.margins.phase_crossings_hz) lpc = std::max(lpc, std::abs(LtiResponse(c, f) * P(f)));
    st.pass = true;
    if (lpc >= 1.0) {
      st.pass = false;
      st.reason = "loop encircles -1 (|L| >= 1 at a phase crossing)";
    } else if (lpc >= lpc_max) {
      st.pass = false;
      st.reason = "gain margin below the minimum (|L| >= 10^(-min_gain_margin_db/20) at a phase crossing)";
    } else if (!(std::isnan(st.w3db_hz) ? false : st.w3db_hz <= f_r1_hz)) {
      st.pass = false;
      st.reason = std::isnan(st.w3db_hz) ? "Su never drops 3 dB within the FRF range" : "w_-3dB of Su exceeds w_r1";
    } else if (!(st.su_max_above_w0 < lim)) {
      st.pass = false;
      st.reason = "|Su| >= delta/DCgain above w0";
    }
    (st.pass ? res.passing : res.failing).push_back(ki);
    res.steps.push_back(st);
    return st;
  };
  const BisectionStep lo = test(wr / (20.0 * dc_gain));
  if (!lo.pass) return Status::FailedPrecondition("bisection: even ki = w_r1/(20 DCgain) fails: " + lo.reason);
  const BisectionStep hi = test(20.0 * wr / dc_gain);
  if (hi.pass) {
    res.ki = hi.ki;
    res.w3db_hz = hi.w3db_hz;
    return res;
  }
  double k = wr / dc_gain;
  double last_pass_w3 = lo.w3db_hz;
  for (int it = 0; it < b.max_iter; ++it) {
    const BisectionStep st = test(k);
    if (st.pass) {
      const bool converged = std::fabs(st.w3db_hz - last_pass_w3) <= b.rel_tol * st.w3db_hz;
      last_pass_w3 = st.w3db_hz;
      if (converged) break;
    }
    const double kp = *std::max_element(res.passing.begin(), res.passing.end());
    const double kf = *std::min_element(res.failing.begin(), res.failing.end());
    if ((kf - kp) / kp < 1e-4) break;
    k = 0.5 * (kp + kf);
  }
  const double kbest = *std::max_element(res.passing.begin(), res.passing.end());
  res.ki = kbest;
  for (const auto& st : res.steps)
    if (st.pass && st.ki == kbest) res.w3db_hz = st.w3db_hz;
  return res;
}

Result<ScanSpeedRange> ScanSpeedRangeI(double margin_V, double a_p, double ki, double k_zp, double tip_radius_m, double f3db_hz) {
  if (!(margin_V > 0 && std::isfinite(margin_V))) return Status::InvalidArgument("speed range: margin_V must be > 0");
  if (!(a_p > 0 && a_p < 1.5707963267948966))
    return Status::InvalidArgument("speed range: tip half-angle out of range (allowed (0, 90) deg)");
  if (!(ki > 0 && std::isfinite(ki))) return Status::InvalidArgument("speed range: ki must be > 0");
  if (!(k_zp > 0 && std::isfinite(k_zp))) return Status::InvalidArgument("speed range: k_zp must be > 0");
  if (!(tip_radius_m >= 0 && f3db_hz >= 0)) return Status::InvalidArgument("speed range: tip radius and bandwidth must be >= 0");
  ScanSpeedRange r;
  r.v_max_m_s = margin_V * std::tan(a_p) * ki * k_zp;
  r.v_min_m_s = 4.0 * tip_radius_m * f3db_hz;
  return r;
}

}  // namespace afm::control
