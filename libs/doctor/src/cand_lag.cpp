#include "afm/doctor/candidates.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor {
namespace {

using namespace fitutil;
using Vec = Eigen::VectorXd;

// The exact chain's fitting-block error for many input delays at the cost of about one
// simulation.
//
// Why it is needed: a pole pair of the chain (frequency f) whose ringing has not died out at the
// next sample instant makes the output at the sample instants depend on where the delayed input
// step falls within the sample. The error against the delay then oscillates with period
// 1 / (f dt) samples, and the true delay is one narrow dip among these (a 380 Hz resonance at
// fs = 111 Hz: dips every 0.29 samples; with the 11.5 kHz pair at fs = 271 Hz a dip 0.008
// samples wide). A search of the error by simulation cannot resolve that.
//
// The contract used: for a total delay (D + f) dt (D whole samples, 0 <= f < 1) the exact ZOH
// chain (signal::LtiBatch) is
//   y[k] = Dd v[k-D] + C x[k],  x[k+1] = Ad x[k] + B0(f) v[k-D] + B1(f) v[k-D-1],
// started at the steady state of v[0] (v held at v[0] before the record). Ad, C and Dd do not
// depend on the delay, B0(f) = int_0^{(1-f)dt} e^{As} B ds and B1(f) = e^{A(1-f)dt} int_0^{f dt}
// e^{As} B ds (B0 + B1 = the whole-sample ZOH input vector). Hence
//   y[k] = Dd v[k-D] + g[k-D] . B0(f) + g[k-D-1] . B1(f),   g[m] = sum_{j<m} v[j] C Ad^(m-1-j),
// a row of n responses with g[m+1] = g[m] Ad + v[m] C (v[j] = v[0] for j < 0, so
// g[m <= 0] = v[0] C (I - Ad)^-1). The least-squares error of the recording against
// a y + o + drift on the fitting block is then yy - b' G^-1 b with G and b quadratic and linear
// in beta = [B0; B1; Dd], from the Gram matrices of the 2n + 1 columns (one set per D).
class DelayScan {
 public:
  // False when the chain cannot be written this way (a restoring-force mode, no states).
  bool Init(const FitContext& c, const ModelSpec& base, int drift_order, int grid_per_sample) {
    c_ = &c;
    if (base.restoring_pair >= 0) return false;
    auto tf = base.ChainTf();
    if (!tf.ok()) return false;
    base_delay_s_ = tf->delay_s;
    signal::ModalTf t0 = *tf;
    t0.delay_s = 0;
    t0.offset = 0;
    auto ss = t0.ToStateSpace();
    if (!ss.ok() || ss->states() == 0) return false;
    ss_ = *ss;
    n_ = ss_.states();
    const signal::DiscreteStateSpace d = signal::ZohDiscretize(ss_, c.dt, 0.0);
    Ad_ = d.Ad;
    C_ = d.C;
    Dd_ = d.D(0, 0);
    // The chain's input (SimulateChain): the recorded input through hysteresis and sensitivity.
    v_.assign(c.U().begin(), c.U().end());
    if (base.hysteresis.enabled() || base.sensitivity.enabled()) {
      base.hysteresis.AddTo(c.U().data(), c.n, v_.data());
      base.sensitivity.AddTo(c.U().data(), c.n, v_.data());
    }
    // g[m] for the record's samples m = 0 .. c.n - 1 (row-major, n_ states per row).
    const Eigen::MatrixXd IA = Eigen::MatrixXd::Identity(n_, n_) - Ad_;
    Eigen::RowVectorXd gr = v_[0] * (C_ * IA.inverse());
    if (!gr.allFinite()) return false;
    g_.resize(c.n * n_);
    Eigen::RowVectorXd nx(n_);
    for (size_t m = 0; m < c.n; ++m) {
      for (int i = 0; i < n_; ++i) g_[m * n_ + i] = gr(i);
      nx.noalias() = gr * Ad_;
      nx += v_[m] * C_;
      gr.swap(nx);
    }
    drift_order_ = std::max(0, drift_order);
    // B0, B1 on the grid f = j / M: Phi(i dt / M) = expm([[A, B], [0, 0]] i dt / M) by products.
    M_ = std::max(1, grid_per_sample);
    Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(n_ + 1, n_ + 1);
    Z.topLeftCorner(n_, n_) = ss_.A * (c.dt / M_);
    Z.topRightCorner(n_, 1) = ss_.B * (c.dt / M_);
    const Eigen::MatrixXd Ph = signal::Expm(Z);
    const Eigen::MatrixXd Eh = Ph.topLeftCorner(n_, n_);
    const Eigen::VectorXd Fh = Ph.topRightCorner(n_, 1);
    phiA_.assign(M_ + 1, Eigen::MatrixXd::Identity(n_, n_));
    phiB_.assign(M_ + 1, Eigen::VectorXd::Zero(n_));
    for (int i = 1; i <= M_; ++i) {
      phiB_[i] = phiA_[i - 1] * Fh + phiB_[i - 1];
      phiA_[i] = phiA_[i - 1] * Eh;
    }
    return true;
  }
  int grid_per_sample() const { return M_; }
  double base_delay_s() const { return base_delay_s_; }
  // SSE on the fitting block at the chain's total delay (D + j / M) dt.
  double GridSse(int D, int j) {
    Eigen::VectorXd beta(2 * n_ + 1);
    beta.head(n_) = phiB_[M_ - j];
    beta.segment(n_, n_) = phiA_[M_ - j] * phiB_[j];
    beta(2 * n_) = Dd_;
    return Sse(D, beta);
  }
  // SSE at any total delay (s) of the chain.
  double SseAt(double total_delay_s) {
    if (!(total_delay_s >= 0)) return std::numeric_limits<double>::infinity();
    const signal::DiscreteStateSpace d = signal::ZohDiscretize(ss_, c_->dt, total_delay_s);
    Eigen::VectorXd beta(2 * n_ + 1);
    beta.head(n_) = d.B0.col(0);
    beta.segment(n_, n_) = d.fractional ? Eigen::VectorXd(d.B1.col(0)) : Eigen::VectorXd::Zero(n_);
    beta(2 * n_) = Dd_;
    return Sse(d.delay_samples, beta);
  }

 private:
  // Centred Gram matrices of the columns [g[k-D] (n), g[k-D-1] (n), v[k-D], (t/T)^1.. (drift),
  // y] over the fitting samples k.
  struct Gram {
    Eigen::MatrixXd XX, XT, TT;
    Eigen::VectorXd Xy, Ty;
    double yy = 0;
  };
  const Gram& GramFor(int D) {
    auto it = grams_.find(D);
    if (it != grams_.end()) return it->second;
    const FitContext& c = *c_;
    const int p = 2 * n_ + 1, J = drift_order_, q = p + J;
    const double invT = 1.0 / std::max(c.duration_s, 1e-300);
    std::vector<double> x(q + 1), mean(q + 1, 0.0);
    auto row = [&](size_t k) {
      const long m0 = static_cast<long>(k) - D, m1 = m0 - 1;
      const double* g0 = &g_[static_cast<size_t>(std::max(0L, m0)) * n_];
      const double* g1 = &g_[static_cast<size_t>(std::max(0L, m1)) * n_];
      for (int i = 0; i < n_; ++i) {
        x[i] = g0[i];
        x[n_ + i] = g1[i];
      }
      x[2 * n_] = v_[static_cast<size_t>(std::max(0L, m0))];
      const double tn = static_cast<double>(k) * c.dt * invT;
      double pw = 1.0;
      for (int j = 0; j < J; ++j) {
        pw *= tn;
        x[p + j] = pw;
      }
      x[q] = c.Y()[k];
    };
    const double N = static_cast<double>(c.n_fit());
    for (size_t k = c.fit0; k < c.fit1; ++k) {
      row(k);
      for (int a = 0; a <= q; ++a) mean[a] += x[a];
    }
    for (auto& m : mean) m /= N;
    Eigen::MatrixXd S = Eigen::MatrixXd::Zero(q + 1, q + 1);
    for (size_t k = c.fit0; k < c.fit1; ++k) {
      row(k);
      for (int a = 0; a <= q; ++a) x[a] -= mean[a];
      for (int a = 0; a <= q; ++a) {
        const double xa = x[a];
        for (int b = a; b <= q; ++b) S(a, b) += xa * x[b];
      }
    }
    S = S.selfadjointView<Eigen::Upper>();
    Gram G;
    G.XX = S.topLeftCorner(p, p);
    G.XT = S.block(0, p, p, J);
    G.TT = S.block(p, p, J, J);
    G.Xy = S.block(0, q, p, 1);
    G.Ty = S.block(p, q, J, 1);
    G.yy = S(q, q);
    return grams_.emplace(D, std::move(G)).first->second;
  }
  // yy - b' G^-1 b for the regressors [X beta, drift] (the constant by the centring).
  double Sse(int D, const Eigen::VectorXd& beta) {
    const Gram& G = GramFor(D);
    const int J = drift_order_;
    Eigen::MatrixXd A(1 + J, 1 + J);
    Eigen::VectorXd b(1 + J);
    A(0, 0) = beta.dot(G.XX * beta);
    b(0) = beta.dot(G.Xy);
    if (J > 0) {
      const Eigen::VectorXd xt = G.XT.transpose() * beta;
      A.block(0, 1, 1, J) = xt.transpose();
      A.block(1, 0, J, 1) = xt;
      A.bottomRightCorner(J, J) = G.TT;
      b.tail(J) = G.Ty;
    }
    if (!(A(0, 0) > 0)) return std::numeric_limits<double>::infinity();
    const Eigen::VectorXd th = A.ldlt().solve(b);
    const double sse = G.yy - b.dot(th);
    return std::isfinite(sse) ? std::max(0.0, sse) : std::numeric_limits<double>::infinity();
  }
  const FitContext* c_ = nullptr;
  signal::StateSpace ss_;
  int n_ = 0, M_ = 1, drift_order_ = 0;
  double base_delay_s_ = 0, Dd_ = 0;
  Eigen::MatrixXd Ad_, C_;
  std::vector<double> v_, g_;
  std::vector<Eigen::MatrixXd> phiA_;
  std::vector<Eigen::VectorXd> phiB_;
  std::map<int, Gram> grams_;
};

// The extra delay tau (s) on [a, b] that minimises the exact chain's error `exact` (a simulation
// per call). The grid resolves the shortest time scale of the chain: 1 / kGridPerPeriod of the
// period of its fastest pole (pairs: 1 / f; real poles: 1 / p), at least 8 and at most
// kMaxGridPerSample points per sample; the error on it comes from DelayScan. The kDelayStarts
// lowest grid minima are refined by golden section (DelayScan at any delay) and the one with
// the lowest `exact` error is returned (*fbest that error). Without a DelayScan (a
// restoring-force chain) a grid of 13 simulations.
template <class F>
double ExactDelaySearch(const FitContext& c, const ModelSpec& base, F exact, double a, double b, double* fbest) {
  constexpr int kDelayStarts = 4, kGridPerPeriod = 20, kMaxGridPerSample = 4000;
  double fmax = 0;
  auto tf = base.ChainTf();
  if (tf.ok()) {
    for (const auto& p : tf->poles) fmax = std::max(fmax, p.f_hz);
    for (double p : tf->real_poles_hz) fmax = std::max(fmax, p);
  }
  const int M = std::clamp(static_cast<int>(std::ceil(kGridPerPeriod * fmax * c.dt)), 8, kMaxGridPerSample);
  DelayScan scan;
  if (!(b > a) || !scan.Init(c, base, base.drift_order, M)) return GridThenGolden(exact, a, b, 13, 8, fbest);
  const double d0 = scan.base_delay_s();
  // Grid points (D + j / M) dt of the total delay within [d0 + a, d0 + b].
  const double lo = std::max(0.0, d0 + a) / c.dt, hi = (d0 + b) / c.dt;
  const long i0 = static_cast<long>(std::ceil(lo * M - 1e-9)), i1 = static_cast<long>(std::floor(hi * M + 1e-9));
  if (i1 - i0 < 2) return GridThenGolden(exact, a, b, 13, 8, fbest);
  std::vector<double> fs(i1 - i0 + 1);
  for (long i = i0; i <= i1; ++i) fs[i - i0] = scan.GridSse(static_cast<int>(i / M), static_cast<int>(i % M));
  std::vector<std::pair<double, long>> minima;  // local minima of the grid, lowest first
  const long G = static_cast<long>(fs.size());
  for (long i = 0; i < G; ++i)
    if ((i == 0 || fs[i] <= fs[i - 1]) && (i + 1 == G || fs[i] <= fs[i + 1])) minima.push_back({fs[i], i});
  std::sort(minima.begin(), minima.end());
  const double step = c.dt / M;                                                     // s
  auto at = [&](long i) { return (static_cast<double>(i0 + i) / M) * c.dt - d0; };  // extra delay of grid point i
  double best = at(minima.empty() ? 0 : minima[0].second), fb = std::numeric_limits<double>::infinity();
  for (size_t m = 0; m < minima.size() && m < static_cast<size_t>(kDelayStarts); ++m) {
    const long i = minima[m].second;
    const double xl = at(std::max(0L, i - 1)), xh = at(std::min(G - 1, i + 1));
    // Golden section to 1e-3 of the grid step.
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double l = xl, h = xh, x1 = h - g * (h - l), x2 = l + g * (h - l);
    double f1 = scan.SseAt(d0 + x1), f2 = scan.SseAt(d0 + x2);
    while (h - l > 1e-3 * step) {
      if (f1 < f2) {
        h = x2;
        x2 = x1;
        f2 = f1;
        x1 = h - g * (h - l);
        f1 = scan.SseAt(d0 + x1);
      } else {
        l = x1;
        x1 = x2;
        f1 = f2;
        x2 = l + g * (h - l);
        f2 = scan.SseAt(d0 + x2);
      }
    }
    double x = f1 < f2 ? x1 : x2;
    if (minima[m].first < std::min(f1, f2)) x = at(i);
    const double fx = exact(x);
    if (fx < fb) {
      fb = fx;
      best = x;
    }
  }
  *fbest = fb;
  return best;
}

// ------------------------------------------------------------------------------------------
// Actuator lag: an extra delay tau or an extra first-order lag between the input and the response.
class LagCandidate final : public Candidate {
 public:
  std::string effect() const override { return "actuator_lag"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<LagCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    Limits(c, base);
    std::vector<double> w(c.n);
    // Delay: surrogate by interpolation, then exact polish.
    double sse_d = 0;
    const double tau = GridThenGolden(
        [&](double t) {
          Shift(s.data(), c.n, t / c.dt, w.data());
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        },
        tlo_, thi_, 41, 14, &sse_d);
    double sse_l = 0;
    const double lf = GridThenGolden(
        [&](double l10) {
          Lowpass1(s.data(), c.n, std::pow(10.0, l10), c.dt, w.data());
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        },
        std::log10(flo_), std::log10(fhi_), 31, 14, &sse_l);
    // The surrogates (interpolated shift, discrete low-pass of the chain output) are close to
    // the exact chain when the chain's output is smooth on the scale of a sample. When it is not
    // (a nominal whose dynamics are faster than the sampling: its output follows the held input
    // step by step), a fractional delay of the exact chain is not an interpolation, so each
    // form is refined and compared with the exact chain near its surrogate optimum: the delay
    // within +-1.5 samples of it on a grid finer than the chain's fastest pole
    // (ExactDelaySearch), the lag within +-0.3 decades.
    auto exact = [&](bool delay, double p) {
      ModelSpec m = base;
      if (delay)
        m.extra_delay_s += p;
      else
        m.lag_hz = p;
      if (!SimulateChain(m, c.U(), c.dt, w).ok()) return std::numeric_limits<double>::infinity();
      LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
      return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
    };
    const double tau_x = ExactDelaySearch(
        c, base, [&](double t) { return exact(true, t); }, std::max(tlo_, tau - 1.5 * c.dt), std::min(thi_, tau + 1.5 * c.dt), &sse_d);
    const double lf_x = GridThenGolden([&](double l10) { return exact(false, std::pow(10.0, l10)); }, std::max(std::log10(flo_), lf - 0.3),
                                       std::min(std::log10(fhi_), lf + 0.3), 7, 8, &sse_l);
    const double tau_final = tau_x, lf_final = lf_x;
    if (sse_d <= sse_l) {
      delay_ = true;
      tau_ = tau_final;
      variant_ = "delay";
    } else {
      delay_ = false;
      lag_hz_ = std::pow(10.0, lf_final);
      variant_ = "first-order lag";
    }
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    if (delay_)
      spec.extra_delay_s += tau_;
    else
      spec.lag_hz = lag_hz_;
  }
  int params() const override { return 1; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["kind"] = delay_ ? "delay" : "first_order_lag";
    if (delay_) {
      j["delay_s"] = tau_;
      j["delay_samples"] = tau_ / c.dt;
    } else {
      j["corner_hz"] = lag_hz_;
      j["time_constant_s"] = 1.0 / TwoPi(lag_hz_);
    }
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    if (delay_)
      return "The response comes " + Fmt(tau_ * 1e6, 3) + " us (" + Fmt(tau_ / c.dt, 3) +
             " samples) later than the nominal model predicts: an extra delay between the input and the "
             "response (converter latency, transport).";
    return "The response lags the nominal model's like a first-order low-pass with corner " + Fmt(lag_hz_, 4) + " Hz (time constant " +
           Fmt(1e6 / TwoPi(lag_hz_), 3) + " us) between the input and the response (amplifier or actuator bandwidth).";
  }
  Vec Theta() const override {
    Vec t(1);
    t(0) = delay_ ? tau_ / c_dt_ : std::log10(lag_hz_);
    return t;
  }
  void SetTheta(const Vec& t) override {
    if (delay_)
      tau_ = t(0) * c_dt_;
    else
      lag_hz_ = std::pow(10.0, t(0));
  }
  JointRole joint_role() const override { return JointRole::kLtiFactor; }
  void FilterFactor(const FitContext& c, const double* x, double* out) const override {
    if (delay_)
      Shift(x, c.n, tau_ / c.dt, out);
    else
      Lowpass1(x, c.n, lag_hz_, c.dt, out);
  }
  void Bounds(Vec& lo, Vec& hi) const override {
    lo.resize(1);
    hi.resize(1);
    if (delay_) {
      lo(0) = tlo_ / c_dt_;
      hi(0) = thi_ / c_dt_;
    } else {
      lo(0) = std::log10(flo_);
      hi(0) = std::log10(fhi_);
    }
  }

 private:
  void Limits(const FitContext& c, const ModelSpec& base) {
    c_dt_ = c.dt;
    tlo_ = -std::max(0.0, base.nominal.delay_s + base.extra_delay_s);
    thi_ = std::max(30.0 * c.dt, c.lowest_pole_hz > 0 ? 0.25 / c.lowest_pole_hz : 0.0);
    thi_ = std::min(thi_, c.duration_s / 20.0);
    flo_ = std::max(10.0 / c.duration_s, 1e-3 / c.dt);
    if (c.lowest_pole_hz > 0) flo_ = std::max(flo_, 0.2 * c.lowest_pole_hz);
    fhi_ = 0.45 / c.dt;
    // The search always reaches time constants of kMaxLagSamples (a converter or amplifier
    // bandwidth down to fs / (2 pi kMaxLagSamples)), also when that is below 0.2 x the lowest pole.
    constexpr double kMaxLagSamples = 10.0;
    flo_ = std::min(flo_, 1.0 / (TwoPi(1.0) * kMaxLagSamples * c.dt));
  }
  bool delay_ = true;
  double tau_ = 0, lag_hz_ = 0, c_dt_ = 1;
  double tlo_ = 0, thi_ = 1, flo_ = 1, fhi_ = 2;
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeLagCandidate() { return std::make_unique<LagCandidate>(); }

}  // namespace afm::doctor
