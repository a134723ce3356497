// Generators of nonlinear-oscillator recordings (benchmarks.hpp).
#include "afm/doctor/benchmarks.hpp"

#include <cmath>

#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "fit_util.hpp"

namespace afm::doctor {

using fitutil::Fmt;

Status OscillatorParams::Validate() const {
  auto bad = [](const char* f, double v, const char* range) {
    return Status::InvalidArgument(std::string("oscillator: ") + f + " = " + Fmt(v) + " out of range " + range);
  };
  if (!(m_kg > 0 && m_kg <= 1e6)) return bad("m_kg", m_kg, "(0, 1e6]");
  if (!(c_N_s_per_m >= 0 && c_N_s_per_m <= 1e9)) return bad("c_N_s_per_m", c_N_s_per_m, "[0, 1e9]");
  if (!(k_N_per_m > 0 && k_N_per_m <= 1e12)) return bad("k_N_per_m", k_N_per_m, "(0, 1e12]");
  if (!(alpha_N_per_m >= 0 && alpha_N_per_m <= 1e12)) return bad("alpha_N_per_m", alpha_N_per_m, "[0, 1e12]");
  if (!(beta_per_m >= 0 && beta_per_m <= 1e12)) return bad("beta_per_m", beta_per_m, "[0, 1e12]");
  if (!(std::fabs(gamma) <= 1e3)) return bad("gamma", gamma, "[-1e3, 1e3]");
  if (!(std::fabs(delta) <= 1e3)) return bad("delta", delta, "[-1e3, 1e3]");
  if (!(std::fabs(k3_N_per_m3) <= 1e20)) return bad("k3_N_per_m3", k3_N_per_m3, "[-1e20, 1e20]");
  return Status::Ok();
}

physics::RestoringForceParams OscillatorParams::Normalised() const {
  physics::RestoringForceParams p;
  const double K = K0();
  p.f_hz = std::sqrt(K / m_kg) / TwoPi(1.0);
  p.zeta = c_N_s_per_m / (2.0 * std::sqrt(m_kg * K));
  p.rho = alpha_N_per_m / K;
  p.bg_per_u = beta_per_m * gamma / K;
  p.bd_per_u = beta_per_m * delta / K;
  p.k3_per_u2 = k3_N_per_m3 / (K * K * K);
  return p;
}

OscillatorParams BoucWenBenchmark() { return OscillatorParams{}; }

OscillatorParams SilverboxLike() {
  OscillatorParams p;
  p.m_kg = 1.0;
  p.k_N_per_m = std::pow(TwoPi(60.0), 2);
  p.c_N_s_per_m = 2.0 * 0.03 * std::sqrt(p.k_N_per_m);
  p.alpha_N_per_m = 0.0;
  p.beta_per_m = 0.0;
  p.k3_N_per_m3 = 0.5 * p.k_N_per_m / (1e-3 * 1e-3);
  return p;
}

Status MultisineOptions::Validate() const {
  if (!(fs_hz >= 1 && fs_hz <= 1e7)) return Status::InvalidArgument("multisine: fs_hz = " + Fmt(fs_hz) + " out of range [1, 1e7]");
  if (period_samples < 64 || period_samples > 10000000)
    return Status::InvalidArgument("multisine: period_samples = " + std::to_string(period_samples) + " out of range [64, 1e7]");
  if (periods < 1 || periods > 1000)
    return Status::InvalidArgument("multisine: periods = " + std::to_string(periods) + " out of range [1, 1000]");
  if (!(f_lo_hz > 0 && f_lo_hz < f_hi_hz && f_hi_hz < 0.5 * fs_hz))
    return Status::InvalidArgument("multisine: need 0 < f_lo_hz < f_hi_hz < fs_hz / 2 (got " + Fmt(f_lo_hz) + ", " + Fmt(f_hi_hz) + ")");
  if (!(rms > 0)) return Status::InvalidArgument("multisine: rms = " + Fmt(rms) + " must be > 0");
  return Status::Ok();
}

Result<std::vector<double>> Multisine(const MultisineOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  const size_t N = o.period_samples;
  const double df = o.fs_hz / N;
  Rng rng(o.seed, "benchmarks.multisine");
  std::vector<int> lines;
  std::vector<double> ph;
  int skip = -1;  // odd_only: the odd line of the current group of 4 that is left out
  for (size_t j = 1; j < N / 2; ++j) {
    if (!(j * df >= o.f_lo_hz && j * df <= o.f_hi_hz)) continue;
    if (o.odd_only) {
      if (j % 2 == 0) continue;
      const int pos = static_cast<int>((j / 2) % 4);
      if (pos == 0) skip = static_cast<int>(4.0 * rng.Uniform()) % 4;
      if (pos == skip) continue;
    }
    lines.push_back(static_cast<int>(j));
    ph.push_back(TwoPi(1.0) * rng.Uniform());
  }
  if (lines.empty()) return Status::InvalidArgument("multisine: no frequency line within the band");
  std::vector<double> one(N, 0.0);
  for (size_t i = 0; i < N; ++i)
    for (size_t l = 0; l < lines.size(); ++l) one[i] += std::cos(TwoPi(1.0) * lines[l] * static_cast<double>(i) / N + ph[l]);
  double s = 0;
  for (double v : one) s += v * v;
  const double sc = o.rms / std::sqrt(s / N);
  std::vector<double> u;
  u.reserve(N * o.periods);
  for (int p = 0; p < o.periods; ++p)
    for (double v : one) u.push_back(sc * v);
  return u;
}

std::vector<double> SweptSine(double fs_hz, size_t n, double f0_hz, double f1_hz, double amplitude) {
  std::vector<double> u(n);
  const double T = n / fs_hz;
  for (size_t i = 0; i < n; ++i) {
    const double t = i / fs_hz;
    u[i] = amplitude * std::sin(TwoPi(1.0) * (f0_hz * t + (f1_hz - f0_hz) * t * t / (2.0 * T)));
  }
  return u;
}

Status OscillatorRecordingOptions::Validate() const {
  if (!(fs_hz >= 1 && fs_hz <= 1e7))
    return Status::InvalidArgument("oscillator recording: fs_hz = " + Fmt(fs_hz) + " out of range [1, 1e7]");
  if (oversample < 1 || oversample > 1000)
    return Status::InvalidArgument("oscillator recording: oversample = " + std::to_string(oversample) + " out of range [1, 1000]");
  if (!(noise_rms_m >= 0)) return Status::InvalidArgument("oscillator recording: noise_rms_m = " + Fmt(noise_rms_m) + " must be >= 0");
  return Status::Ok();
}

Result<recording::Recording> OscillatorRecording(const OscillatorParams& p0, const std::vector<double>& u_N,
                                                 const OscillatorRecordingOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  AFM_RETURN_IF_ERROR(p0.Validate());
  if (u_N.size() < 2) return Status::InvalidArgument("oscillator recording: the input needs 2 samples or more");
  OscillatorParams p = p0;
  if (o.linear) {
    p.k_N_per_m += p.alpha_N_per_m;  // the same small-signal stiffness, all of it elastic
    p.alpha_N_per_m = 0;
    p.k3_N_per_m3 = 0;
  }
  physics::RestoringForceParams np = p.Normalised();
  auto mode = physics::RestoringForceMode::Create(np, 1.0 / o.fs_hz, o.oversample);
  if (!mode.ok()) return mode.status();
  const double K = p.K0();
  recording::Recording rec;
  rec.sample_rate_hz = o.fs_hz;
  rec.input_name = "force_N";
  rec.output_name = "displacement_m";
  rec.experiment = std::string(o.linear ? "linear" : "nonlinear") + " oscillator m = " + Fmt(p.m_kg) + " kg, c = " + Fmt(p.c_N_s_per_m) +
                   " N s/m, k = " + Fmt(p.k_N_per_m) + " N/m, alpha = " + Fmt(p.alpha_N_per_m) + " N/m, beta = " + Fmt(p.beta_per_m) +
                   " 1/m, gamma = " + Fmt(p.gamma) + ", delta = " + Fmt(p.delta) + ", k3 = " + Fmt(p.k3_N_per_m3) + " N/m^3";
  rec.u = u_N;
  rec.y.resize(u_N.size());
  mode->SetSteadyState(u_N[0]);
  rec.y[0] = mode->position() / K;
  for (size_t k = 1; k < u_N.size(); ++k) {
    rec.y[k] = mode->Step({u_N[k - 1]}) / K;
    if (!std::isfinite(rec.y[k])) return Status::FailedPrecondition("oscillator recording: diverged at sample " + std::to_string(k));
  }
  if (o.noise_rms_m > 0) {
    Rng rng(o.seed, "benchmarks.noise");
    for (double& v : rec.y) v += o.noise_rms_m * rng.Normal();
  }
  rec.nominal.gain = 1.0 / K;
  rec.nominal.poles = {{np.f_hz, np.zeta}};
  rec.nominal_form = "modal";
  rec.nominal_json = rec.nominal.ToJson();
  return rec;
}

}  // namespace afm::doctor
