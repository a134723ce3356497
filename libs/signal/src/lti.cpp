#include "afm/signal/lti.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "afm/core/units.hpp"

namespace afm::signal {

Eigen::MatrixXcd StateSpace::Response(cd s) const {
  const int n = states();
  Eigen::MatrixXcd M = s * Eigen::MatrixXcd::Identity(n, n) - A.cast<cd>();
  Eigen::MatrixXcd H = D.cast<cd>();
  if (n > 0) H += C.cast<cd>() * M.partialPivLu().solve(B.cast<cd>());
  return H;
}

StateSpace Gain(double k) {
  StateSpace g;
  g.A = Mat::Zero(0, 0);
  g.B = Mat::Zero(0, 1);
  g.C = Mat::Zero(1, 0);
  g.D = Mat::Constant(1, 1, k);
  return g;
}

StateSpace Gain(const Mat& K) {
  StateSpace g;
  g.A = Mat::Zero(0, 0);
  g.B = Mat::Zero(0, K.cols());
  g.C = Mat::Zero(K.rows(), 0);
  g.D = K;
  return g;
}

StateSpace BlockDiag(const std::vector<StateSpace>& v) {
  int n = 0, m = 0, p = 0;
  for (const auto& s : v) {
    n += s.states();
    m += s.inputs();
    p += s.outputs();
  }
  StateSpace r;
  r.A = Mat::Zero(n, n);
  r.B = Mat::Zero(n, m);
  r.C = Mat::Zero(p, n);
  r.D = Mat::Zero(p, m);
  int i = 0, j = 0, k = 0;
  for (const auto& s : v) {
    r.A.block(i, i, s.states(), s.states()) = s.A;
    r.B.block(i, j, s.states(), s.inputs()) = s.B;
    r.C.block(k, i, s.outputs(), s.states()) = s.C;
    r.D.block(k, j, s.outputs(), s.inputs()) = s.D;
    i += s.states();
    j += s.inputs();
    k += s.outputs();
  }
  return r;
}

namespace {
// Two blocks with stacked states x = [xa; xb]: A = [a.A 0; A21 b.A], B = [a.B; Bb], C = [Ca b.C],
// D; the coupling terms A21, Bb, Ca and D say how the blocks are connected.
StateSpace Stacked(const StateSpace& a, const StateSpace& b, const Mat& A21, const Mat& Bb, const Mat& Ca, const Mat& D) {
  const int na = a.states(), nb = b.states();
  StateSpace s;
  s.A = Mat::Zero(na + nb, na + nb);
  s.A.topLeftCorner(na, na) = a.A;
  s.A.bottomRightCorner(nb, nb) = b.A;
  s.A.bottomLeftCorner(nb, na) = A21;
  s.B = Mat::Zero(na + nb, a.inputs());
  s.B.topRows(na) = a.B;
  s.B.bottomRows(nb) = Bb;
  s.C = Mat::Zero(Ca.rows(), na + nb);
  s.C.leftCols(na) = Ca;
  s.C.rightCols(nb) = b.C;
  s.D = D;
  return s;
}
}  // namespace

StateSpace Series(const StateSpace& a, const StateSpace& b) {
  // u -> a -> b -> y.
  return Stacked(a, b, b.B * a.C, b.B * a.D, b.D * a.C, b.D * a.D);
}

StateSpace Parallel(const StateSpace& a, const StateSpace& b) {
  return Stacked(a, b, Mat::Zero(b.states(), a.states()), b.B, a.C, a.D + b.D);
}

cd ModalTf::Response(double f_hz) const {
  const cd s(0.0, TwoPi(f_hz));
  cd h = gain;
  for (const auto& z : zeros) {
    const double w = TwoPi(z.f_hz);
    h *= s * s / (w * w) + 2.0 * z.zeta * s / w + 1.0;
  }
  for (const auto& p : poles) {
    const double w = TwoPi(p.f_hz);
    h /= s * s / (w * w) + 2.0 * p.zeta * s / w + 1.0;
  }
  for (double f : real_zeros_hz) h *= s / TwoPi(f) + 1.0;
  for (double f : real_poles_hz) h /= s / TwoPi(f) + 1.0;
  if (delay_s > 0) h *= std::exp(-s * delay_s);
  return h;
}

namespace {

// Second-order section with unit DC gain: N(s) / (s^2 + 2 zeta wp s + wp^2), N = n2 s^2 + n1 s + n0,
// n0 = wp^2. Balanced coordinates: x1' = wp x2, x2' = -wp x1 - 2 zeta wp x2 + wp u, so that
// x1 = wp^2/den u and A has entries of order wp (well conditioned for the matrix exponential).
StateSpace Section2(double wp, double zeta, double n2, double n1, double n0) {
  StateSpace s;
  s.A.resize(2, 2);
  s.A << 0.0, wp, -wp, -2.0 * zeta * wp;
  s.B.resize(2, 1);
  s.B << 0.0, wp;
  s.C.resize(1, 2);
  s.C << (n0 - n2 * wp * wp) / (wp * wp), (n1 - 2.0 * zeta * wp * n2) / wp;
  s.D = Mat::Constant(1, 1, n2);
  return s;
}

// First-order section: (n1 s + n0)/(s + w), x' = -w x + w u.
StateSpace Section1(double w, double n1, double n0) {
  StateSpace s;
  s.A = Mat::Constant(1, 1, -w);
  s.B = Mat::Constant(1, 1, w);
  s.C = Mat::Constant(1, 1, (n0 - n1 * w) / w);
  s.D = Mat::Constant(1, 1, n1);
  return s;
}

}  // namespace

Result<StateSpace> ModalTf::ToStateSpace() const {
  if (relative_degree() < 0)
    return Status::InvalidArgument("modal model is improper: " + std::to_string(2 * zeros.size() + real_zeros_hz.size()) + " zeros > " +
                                   std::to_string(order()) + " poles");
  // Denominator sections: complex pairs (w, zeta) and real poles; merge pairs of real poles into
  // second-order sections when there are more complex zero pairs than complex pole pairs.
  struct Den2 {
    double w, zeta;
  };
  std::vector<Den2> d2;
  for (const auto& p : poles) d2.push_back({TwoPi(p.f_hz), p.zeta});
  std::vector<double> d1;
  for (double f : real_poles_hz) d1.push_back(TwoPi(f));
  std::sort(d1.begin(), d1.end());
  std::vector<ModalPair> zc = zeros;
  std::vector<double> zr;
  for (double f : real_zeros_hz) zr.push_back(TwoPi(f));
  while (zc.size() > d2.size() && d1.size() >= 2) {
    const double w1 = d1.back();
    d1.pop_back();
    const double w2 = d1.back();
    d1.pop_back();
    // (s/w1 + 1)(s/w2 + 1) = (s^2 + (w1+w2) s + w1 w2)/(w1 w2): wn = sqrt(w1 w2), zeta = (w1+w2)/(2 wn).
    const double wn = std::sqrt(w1 * w2);
    d2.push_back({wn, (w1 + w2) / (2.0 * wn)});
  }
  if (zc.size() > d2.size()) return Status::InvalidArgument("modal model: cannot pair complex zeros with poles");
  // Pair each complex zero pair with the pole pair nearest in frequency.
  std::sort(d2.begin(), d2.end(), [](const Den2& a, const Den2& b) { return a.w < b.w; });
  std::sort(zc.begin(), zc.end(), [](const ModalPair& a, const ModalPair& b) { return a.f_hz < b.f_hz; });
  std::vector<int> zc_of(d2.size(), -1);
  for (size_t k = 0; k < zc.size(); ++k) {
    const double wz = TwoPi(zc[k].f_hz);
    int best = -1;
    for (size_t i = 0; i < d2.size(); ++i) {
      if (zc_of[i] >= 0) continue;
      if (best < 0 || std::fabs(std::log(d2[i].w / wz)) < std::fabs(std::log(d2[best].w / wz))) best = static_cast<int>(i);
    }
    zc_of[best] = static_cast<int>(k);
  }
  StateSpace sys = Gain(gain);
  bool first = true;
  auto chain = [&](const StateSpace& s) {
    sys = first ? Series(Gain(gain), s) : Series(sys, s);
    first = false;
  };
  size_t zr_used = 0;
  for (size_t i = 0; i < d2.size(); ++i) {
    const double wp = d2[i].w, wp2 = wp * wp;
    double n2 = 0, n1 = 0, n0 = wp2;
    if (zc_of[i] >= 0) {
      const double wz = TwoPi(zc[zc_of[i]].f_hz), zz = zc[zc_of[i]].zeta;
      n2 = wp2 / (wz * wz);
      n1 = wp2 * 2.0 * zz / wz;
    } else if (zr_used + 2 <= zr.size() && d1.empty()) {
      const double a = zr[zr_used++], b = zr[zr_used++];
      n2 = wp2 / (a * b);
      n1 = wp2 * (1.0 / a + 1.0 / b);
    } else if (zr_used < zr.size() && zr.size() - zr_used > d1.size()) {
      n1 = wp2 / zr[zr_used++];
    }
    chain(Section2(wp, d2[i].zeta, n2, n1, n0));
  }
  for (double w : d1) {
    double n1 = 0;
    if (zr_used < zr.size()) n1 = w / zr[zr_used++];
    chain(Section1(w, n1, w));
  }
  if (zr_used != zr.size()) return Status::InvalidArgument("modal model: could not realise all real zeros");
  return sys;
}

Json ModalTf::ToJson() const {
  Json j;
  j["gain"] = gain;
  j["offset"] = offset;
  j["delay_s"] = delay_s;
  j["poles"] = Json::array();
  for (const auto& p : poles) j["poles"].push_back({{"f_hz", p.f_hz}, {"zeta", p.zeta}});
  j["zeros"] = Json::array();
  for (const auto& z : zeros) j["zeros"].push_back({{"f_hz", z.f_hz}, {"zeta", z.zeta}});
  j["real_poles_hz"] = real_poles_hz;
  j["real_zeros_hz"] = real_zeros_hz;
  return j;
}

Result<ModalTf> ModalTf::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ModalTf m;
  m.gain = r.number("gain", -1e12, 1e12);
  m.offset = r.number_or("offset", 0.0, -1e12, 1e12);
  m.delay_s = r.number_or("delay_s", 0.0, 0.0, 10.0);
  auto pairs = [&](const std::string& key, std::vector<ModalPair>& out, double zmin) {
    const Json* a = r.array(key, false);
    if (!a) return;
    for (size_t i = 0; i < a->size(); ++i) {
      JsonReader pr((*a)[i], r.path_of(key) + "[" + std::to_string(i) + "]");
      ModalPair p;
      p.f_hz = pr.number("f_hz", 1e-9, 1e9);
      p.zeta = pr.number("zeta", zmin, 100.0);
      pr.reject_unknown();
      r.merge(pr.status());
      out.push_back(p);
    }
  };
  pairs("poles", m.poles, 0.0);
  pairs("zeros", m.zeros, -100.0);
  m.real_poles_hz = r.numbers_or("real_poles_hz", 1e-9, 1e9);
  m.real_zeros_hz = r.numbers_or("real_zeros_hz", -1e9, 1e9);
  for (size_t i = 0; i < m.real_zeros_hz.size(); ++i)
    if (m.real_zeros_hz[i] == 0.0)
      r.fail("real_zeros_hz[" + std::to_string(i) + "]", "must be nonzero (Hz; negative = right-half-plane zero)");
  r.reject_unknown();
  if (r.ok() && m.relative_degree() < 0) r.fail("zeros", "more zeros than poles (the model must be proper)");
  if (!r.ok()) return r.status();
  return m;
}

Mat Expm(const Mat& M) { return M.exp(); }

DiscreteStateSpace ZohDiscretize(const StateSpace& sys, double dt, double delay_s) {
  const int n = sys.states(), m = sys.inputs();
  DiscreteStateSpace d;
  d.dt = dt;
  d.C = sys.C;
  d.D = sys.D;
  const double nd = delay_s / dt;
  d.delay_samples = static_cast<int>(std::floor(nd + 1e-12));
  double frac = nd - d.delay_samples;
  if (frac < 1e-12) frac = 0.0;
  d.fractional = frac > 0.0;
  // Phi(t) = [[e^{At}, int_0^t e^{As} ds B], [0, I]] from expm([[A, B], [0, 0]] t).
  auto vanloan = [&](double t, Mat& Ad, Mat& Bd) {
    Mat M = Mat::Zero(n + m, n + m);
    M.topLeftCorner(n, n) = sys.A * t;
    M.topRightCorner(n, m) = sys.B * t;
    Mat E = Expm(M);
    Ad = E.topLeftCorner(n, n);
    Bd = E.topRightCorner(n, m);
  };
  if (n == 0) {
    d.Ad = Mat::Zero(0, 0);
    d.B0 = Mat::Zero(0, m);
    d.B1 = Mat::Zero(0, m);
    return d;
  }
  Mat Ad, Bfull;
  vanloan(dt, Ad, Bfull);
  d.Ad = Ad;
  if (!d.fractional) {
    d.B0 = Bfull;
    d.B1 = Mat::Zero(n, m);
  } else {
    // Input u[k-d] acts over the last (1-f)T of the interval, u[k-d-1] over the first fT.
    Mat A1, B1a, A0, B0a;
    vanloan((1.0 - frac) * dt, A0, B0a);
    vanloan(frac * dt, A1, B1a);
    d.B0 = B0a;
    d.B1 = A0 * B1a;
  }
  return d;
}

DiscreteStateSpace FohDiscretize(const StateSpace& sys, double dt) {
  const int n = sys.states(), m = sys.inputs();
  DiscreteStateSpace d;
  d.dt = dt;
  d.C = sys.C;
  d.D = sys.D;
  Mat M = Mat::Zero(n + 2 * m, n + 2 * m);
  M.topLeftCorner(n, n) = sys.A * dt;
  M.block(0, n, n, m) = sys.B * dt;
  M.block(n, n + m, m, m) = Mat::Identity(m, m);  // (I/T) * T
  Mat E = Expm(M);
  d.Ad = E.topLeftCorner(n, n);
  const Mat E12 = E.block(0, n, n, m), E13 = E.block(0, n + m, n, m);
  d.B0 = E12 - E13;
  d.B1 = E13;
  return d;
}

Eigen::MatrixXcd DiscreteStateSpace::Response(double f_hz) const {
  const cd z = std::exp(cd(0.0, TwoPi(f_hz) * dt));
  const int n = states();
  const cd zd = std::pow(z, -static_cast<double>(delay_samples));
  Eigen::MatrixXcd H = D.cast<cd>() * zd;
  if (n > 0) {
    Eigen::MatrixXcd M = z * Eigen::MatrixXcd::Identity(n, n) - Ad.cast<cd>();
    Eigen::MatrixXcd Bz = B0.cast<cd>() + B1.cast<cd>() / z;
    H += C.cast<cd>() * M.partialPivLu().solve(Bz) * zd;
  }
  return H;
}

void LtiStepper::Configure(const DiscreteStateSpace& d) {
  d_ = d;
  const int n = d.states(), m = static_cast<int>(d.B0.cols()), p = static_cast<int>(d.C.rows());
  x_ = Vec::Zero(n);
  xn_ = Vec::Zero(n);
  u_ = Vec::Zero(m);
  ud_ = Vec::Zero(m);
  ud1_ = Vec::Zero(m);
  y_ = Vec::Zero(p);
  hist_.assign(static_cast<size_t>(m) * (d.delay_samples + 2), 0.0);
  head_ = 0;
}

void LtiStepper::Reset() {
  x_.setZero();
  std::fill(hist_.begin(), hist_.end(), 0.0);
  head_ = 0;
}

void LtiStepper::SetSteadyState(const Vec& u0) {
  const int n = d_.states();
  const int m = inputs();
  for (size_t k = 0; k < hist_.size(); ++k) hist_[k] = u0(static_cast<int>(k % m));
  if (n == 0) return;
  x_ = (Mat::Identity(n, n) - d_.Ad).partialPivLu().solve((d_.B0 + d_.B1) * u0);
}

void LtiStepper::SetSteadyState(double u0) { SetSteadyState(Vec::Constant(1, u0)); }

// Pushes u[k] into the delay line and selects the delayed inputs u[k-d], u[k-d-1].
void LtiStepper::PushInput(const double* u) {
  const int m = inputs();
  const int slots = d_.delay_samples + 2;
  // Ring buffer: slot head_ holds u[k]; u[k-j] at (head_ - j) mod slots.
  for (int i = 0; i < m; ++i) hist_[static_cast<size_t>(head_) * m + i] = u[i];
  const int i0 = (head_ - d_.delay_samples + slots) % slots;
  const int i1 = (head_ - d_.delay_samples - 1 + 2 * slots) % slots;
  for (int i = 0; i < m; ++i) {
    ud_(i) = hist_[static_cast<size_t>(i0) * m + i];
    ud1_(i) = hist_[static_cast<size_t>(i1) * m + i];
  }
  head_ = (head_ + 1) % slots;
}

void LtiStepper::UpdateState() {
  xn_.noalias() = d_.Ad * x_;
  xn_.noalias() += d_.B0 * ud_;
  if (d_.fractional) xn_.noalias() += d_.B1 * ud1_;
  x_.swap(xn_);
}

void LtiStepper::Step(const double* u, double* y) {
  PushInput(u);
  y_.noalias() = d_.C * x_;
  y_.noalias() += d_.D * ud_;
  if (y != nullptr)
    for (int i = 0; i < y_.size(); ++i) y[i] = y_(i);
  UpdateState();
}

void LtiStepper::Advance(const double* u, double* y) {
  PushInput(u);
  UpdateState();
  y_.noalias() = d_.C * x_;
  y_.noalias() += d_.D * ud_;
  if (y != nullptr)
    for (int i = 0; i < y_.size(); ++i) y[i] = y_(i);
}

double LtiStepper::Advance(double u) {
  Advance(&u, nullptr);
  return y_(0);
}

double LtiStepper::Step(double u) {
  Step(&u, nullptr);
  return y_(0);
}

Result<LtiBatch> LtiBatch::Create(const ModalTf& tf_in, double dt) {
  ModalTf tf = tf_in;
  const double delay = tf.delay_s;
  tf.delay_s = 0;
  tf.offset = 0;
  auto ss = tf.ToStateSpace();
  if (!ss.ok()) return ss.status();
  const DiscreteStateSpace d = ZohDiscretize(*ss, dt, delay);
  LtiBatch s;
  s.n_ = d.states();
  s.delay_ = d.delay_samples;
  s.frac_ = d.fractional;
  s.d_ = d.D(0, 0);
  const int n = s.n_;
  s.ad_.resize(static_cast<size_t>(n) * n);
  s.b0_.resize(n);
  s.b1_.resize(n);
  s.c_.resize(n);
  s.x0_.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) s.ad_[static_cast<size_t>(i) * n + j] = d.Ad(i, j);
    s.b0_[i] = d.B0(i, 0);
    s.b1_[i] = d.B1(i, 0);
    s.c_[i] = d.C(0, i);
  }
  if (n > 0) {
    const Mat IA = Mat::Identity(n, n) - d.Ad;
    const signal::Vec x0 = IA.fullPivLu().solve(d.B0.col(0) + d.B1.col(0));
    for (int i = 0; i < n; ++i) s.x0_[i] = x0(i);
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(s.x0_[i])) return Status::InvalidArgument("lti batch: unstable or marginal chain (no steady state)");
  }
  return s;
}

void LtiBatch::Run(const double* v, size_t N, double* y) const {
  if (N == 0) return;
  const int n = n_;
  const double v0 = v[0];
  std::vector<double> xa(n), xb(n);
  for (int i = 0; i < n; ++i) xa[i] = x0_[i] * v0;
  double* x = xa.data();
  double* xn = xb.data();
  const double* A = ad_.data();
  const double* B0 = b0_.data();
  const double* B1 = b1_.data();
  const double* C = c_.data();
  const long d = delay_;
  for (size_t k = 0; k < N; ++k) {
    const long i0 = static_cast<long>(k) - d;
    const double ud = i0 >= 0 ? v[i0] : v0;
    const double ud1 = i0 - 1 >= 0 ? v[i0 - 1] : v0;
    double acc = d_ * ud;
    for (int i = 0; i < n; ++i) acc += C[i] * x[i];
    y[k] = acc;
    for (int i = 0; i < n; ++i) {
      const double* Ai = A + static_cast<size_t>(i) * n;
      double s = B0[i] * ud;
      if (frac_) s += B1[i] * ud1;
      for (int j = 0; j < n; ++j) s += Ai[j] * x[j];
      xn[i] = s;
    }
    std::swap(x, xn);
  }
}

}  // namespace afm::signal
