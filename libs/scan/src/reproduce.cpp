// Reproduction of the thesis's control and scanning results (see reproduce.hpp for the contract).
#include "afm/scan/reproduce.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/control/registry.hpp"
#include "afm/control/series.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/validate.hpp"
#include "afm/frames.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/raster_consumer.hpp"
#include "afm/scan/sim.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::scan {
namespace {

Json Num(double x) { return std::isfinite(x) ? Json(x) : Json(nullptr); }
constexpr double kPiR = 3.14159265358979323846;
using cdd = std::complex<double>;

double Now() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// ---- FRF fit: K (s^2/wz^2 + 2 zz s/wz + 1) / (s^2/wp^2 + 2 zp s/wp + 1) e^{-s tau} --------------
cdd PairModel(double f, const signal::Vec& p) {
  const double K = std::exp(p[0]), fp = std::exp(p[1]), zp = p[2], fz = std::exp(p[3]), zz = p[4];
  const double tau = p[5] * 1e-6;
  const cdd s(0.0, 2 * kPiR * f);
  const double wp = 2 * kPiR * fp, wz = 2 * kPiR * fz;
  const cdd num = s * s / (wz * wz) + 2.0 * zz * s / wz + 1.0;
  const cdd den = s * s / (wp * wp) + 2.0 * zp * s / wp + 1.0;
  return K * num / den * std::exp(-s * tau);
}

}  // namespace

// ---------------------------------------------------------------------------------------------
Result<PlantId> IdentifyPlant(const physics::Profile& profile, const PlantIdOptions& o) {
  if (!(o.record_samples >= 4 * o.segment_length && o.segment_length >= 1024))
    return Status::InvalidArgument("identify plant: record_samples must be >= 4 segment_length >= 4096");
  auto plant = physics::CreatePlant(profile, nullptr);
  if (!plant.ok()) return plant.status().WithPrefix("identify plant");
  physics::Plant& pl = **plant;
  pl.Reset(o.seed);
  // At rest in contact at the operating point (as after a long wait there).
  (void)pl.Preset(o.vz_offset_V, true);  // a plant without a preset starts at rest at Vz = 0
  const double fs = 1.0 / pl.sample_period_s();
  Rng rng(o.seed, "reproduce.identify_plant");
  physics::PlantInput in;
  physics::PlantOutput out;
  in.vz_V = o.vz_offset_V;
  double y_prev = 0;
  for (int k = 0; k < static_cast<int>(0.1 * fs); ++k) {
    pl.Step(in, &out);
    y_prev = out.psd_V;
  }
  // y[k]: the sample the controller has when it writes u[k] (lockstep: the answer to u[k-1]).
  std::vector<double> u(o.record_samples), y(o.record_samples);
  size_t lost = 0;
  for (int k = 0; k < o.record_samples; ++k) {
    in.vz_V = o.vz_offset_V + o.excitation_rms_V * rng.Normal();
    u[k] = in.vz_V;
    y[k] = y_prev;
    pl.Step(in, &out);
    y_prev = out.psd_V;
    if (!out.in_contact) ++lost;
  }
  if (lost) return Status::FailedPrecondition("identify plant: contact lost during the excitation (" + std::to_string(lost) + " samples)");
  signal::WelchOptions wo;
  wo.segment_length = o.segment_length;
  const signal::FrfEstimate fe = signal::EstimateFrf(u.data(), y.data(), u.size(), fs, wo);
  PlantId id;
  for (size_t i = 1; i < fe.f_hz.size(); ++i) {
    if (fe.f_hz[i] > 0.45 * fs) break;
    id.frf.f_hz.push_back(fe.f_hz[i]);
    id.frf.h.push_back(fe.h[i]);
    id.coherence.push_back(fe.coherence[i]);
  }
  // Starting values: DC gain (5-30 Hz), resonance peak (50 Hz - 2 kHz), notch above it.
  double dc = 0;
  int ndc = 0;
  size_t ipk = 0, inotch = 0;
  for (size_t i = 0; i < id.frf.f_hz.size(); ++i) {
    const double f = id.frf.f_hz[i];
    if (f >= 5 && f <= 30) { dc += id.frf.h[i].real(); ++ndc; }
    if (f >= 50 && f <= 2000 && (ipk == 0 || std::abs(id.frf.h[i]) > std::abs(id.frf.h[ipk]))) ipk = i;
  }
  if (ndc == 0 || ipk == 0) return Status::FailedPrecondition("identify plant: FRF too coarse (no bins in 5-30 Hz or 50 Hz-2 kHz)");
  dc /= ndc;
  for (size_t i = ipk + 1; i < id.frf.f_hz.size() && id.frf.f_hz[i] <= 2.5 * id.frf.f_hz[ipk]; ++i)
    if (inotch == 0 || std::abs(id.frf.h[i]) < std::abs(id.frf.h[inotch])) inotch = i;
  if (inotch == 0) return Status::FailedPrecondition("identify plant: no zero pair found above the first resonance");
  const double fpk = id.frf.f_hz[ipk], fnt = id.frf.f_hz[inotch];
  std::vector<size_t> band;
  for (size_t i = 0; i < id.frf.f_hz.size(); ++i)
    if (id.frf.f_hz[i] >= 20 && id.frf.f_hz[i] <= std::min(1.6 * fnt, 2500.0)) band.push_back(i);
  signal::Vec p(6), lo(6), hi(6);
  p << std::log(std::max(dc, 1e-6)), std::log(fpk), 0.05, std::log(fnt), 0.05, 10.0;
  lo << std::log(std::max(dc, 1e-6) / 3), std::log(fpk / 1.3), 1e-4, std::log(fnt / 1.3), 1e-4, 0.0;
  hi << std::log(std::max(dc, 1e-6) * 3), std::log(fpk * 1.3), 0.5, std::log(fnt * 1.3), 0.5, 300.0;
  auto res = [&](const signal::Vec& q, signal::Vec& r) {
    r.resize(2 * band.size());
    for (size_t j = 0; j < band.size(); ++j) {
      const size_t i = band[j];
      const cdd e = (PairModel(id.frf.f_hz[i], q) - id.frf.h[i]) / std::abs(id.frf.h[i]) *
                    std::sqrt(std::max(id.coherence[i], 0.0));
      r[2 * j] = e.real();
      r[2 * j + 1] = e.imag();
    }
  };
  signal::LeastSquaresOptions lso;
  lso.max_iterations = 400;
  lso.parameter_scale = signal::Vec::Constant(6, 1.0);
  lso.parameter_scale[2] = 0.01;
  lso.parameter_scale[4] = 0.01;
  lso.parameter_scale[5] = 10.0;
  const auto sum = signal::SolveLeastSquares(res, p, lo, hi, lso);
  if (!sum.usable()) return Status::FailedPrecondition("identify plant: FRF fit failed: " + sum.message);
  signal::Vec r;
  res(p, r);
  id.fit_rms_rel = std::sqrt(r.squaredNorm() / std::max<size_t>(band.size(), 1));
  id.ch.dc_gain_V_per_V = std::exp(p[0]);
  id.ch.f_r1_hz = std::exp(p[1]);
  id.ch.zeta_r1 = p[2];
  id.ch.f_z1_hz = std::exp(p[3]);
  id.ch.zeta_z1 = p[4];
  id.delay_s = p[5] * 1e-6;
  // Highest I gain with the gain margin, on the measured (sampled) FRF, lockstep (d = 0).
  control::LoopOptions lo_opt;
  lo_opt.dt_s = 1.0 / fs;
  lo_opt.computation_delay_samples = 0;
  auto rep = control::AnalyzeLoopFrf(control::UnitIntegral(lo_opt.dt_s), id.frf, lo_opt, control::FrfKind::kSampled);
  if (!rep.ok()) return rep.status().WithPrefix("identify plant: loop analysis");
  if (!std::isfinite(rep->margins.gain_margin_db)) return Status::FailedPrecondition("identify plant: no phase crossing in the FRF");
  id.ki_6db = std::pow(10.0, (rep->margins.gain_margin_db - o.gm_db) / 20.0);
  // Crossover at ki_6db: |L| = ki |L1| = 1.
  for (size_t i = 0; i < rep->f_hz.size(); ++i)
    if (id.ki_6db * std::abs(rep->L[i]) < 1.0) { id.crossover_6db_hz = rep->f_hz[i]; break; }
  control::BisectionOptions bo;
  bo.delta = o.bisection_delta;
  bo.kind = control::FrfKind::kSampled;
  auto bis = control::TuneIGainBisection(id.frf, id.ch.f_r1_hz, id.ch.f_z1_hz, id.ch.dc_gain_V_per_V, bo, lo_opt);
  if (!bis.ok()) return bis.status().WithPrefix("identify plant: 6.5 bisection");
  id.ki_bisection = bis->ki;
  id.w3db_bisection_hz = bis->w3db_hz;
  std::ostringstream m;
  m << "open loop in contact at Vz = " << o.vz_offset_V << " V + white noise " << o.excitation_rms_V * 1e3
    << " mV RMS, " << o.record_samples << " samples (" << FormatFixed(o.record_samples / fs, 1)
    << " s); Welch FRF (segments of " << o.segment_length << ", " << FormatFixed(fs / o.segment_length, 2)
    << " Hz); least-squares fit of one pole-zero pair + delay on [20 Hz, " << FormatFixed(std::min(1.6 * fnt, 2500.0), 0)
    << " Hz] (RMS relative misfit " << FormatFixed(id.fit_rms_rel, 3) << ")";
  id.method = m.str();
  return id;
}

// ---------------------------------------------------------------------------------------------
Result<CreepId> IdentifyCreep(const physics::Profile& profile, const CreepIdOptions& o) {
  auto plant = physics::CreatePlant(profile, nullptr);
  if (!plant.ok()) return plant.status().WithPrefix("identify creep");
  physics::Plant& pl = **plant;
  pl.Reset(o.seed);
  (void)pl.Preset(o.vz_before_V, true);  // a plant without a preset starts at rest at Vz = 0
  const double dt = pl.sample_period_s();
  const int block = std::max(1, static_cast<int>(std::lround(1e-3 / dt)));  // 1 kHz record
  const double t_step = 0.1;
  const long n = static_cast<long>((t_step + o.record_s) / dt);
  physics::PlantInput in;
  physics::PlantOutput out;
  CreepId id;
  double acc = 0;
  int cnt = 0;
  long k0 = 0;
  for (long k = 0; k < n; ++k) {
    in.vz_V = k * dt < t_step ? o.vz_before_V : o.vz_before_V + o.vz_step_V;
    pl.Step(in, &out);
    if (!out.in_contact) return Status::FailedPrecondition("identify creep: contact lost during the step");
    if (cnt == 0) k0 = k;
    acc += out.psd_V;
    if (++cnt == block) {
      // Block mean of samples k0..k (psd at t_{j+1}); time stamp at the block centre.
      id.t_s.push_back((0.5 * (k0 + k) + 1.0) * dt);
      id.psd_V.push_back(acc / cnt);
      acc = 0;
      cnt = 0;
    }
  }
  std::vector<double> tf, zf;
  for (size_t i = 0; i < id.t_s.size(); ++i)
    if (id.t_s[i] < t_step - 2e-3 || id.t_s[i] >= t_step + o.fit_start_s) {
      tf.push_back(id.t_s[i]);
      zf.push_back(id.psd_V[i]);
    }
  physics::CreepFitOptions fo;
  fo.t_step_s = t_step;
  fo.max_pole_hz = 20.0;  // creep: slower than the scanner's ms dynamics (excluded by fit_start_s)
  auto fit = physics::FitCreepLti(tf, zf, o.order, fo);
  if (!fit.ok()) return fit.status().WithPrefix("identify creep");
  id.model = fit->model;
  id.dc_gain_V_per_V = fit->final_value / o.vz_step_V;
  id.rms_residual_V = fit->rms_residual;
  for (double t : id.t_s)
    id.fit_V.push_back(t < t_step ? fit->initial_value
                                  : fit->initial_value + fit->final_value * id.model.StepResponse(t - t_step));
  std::ostringstream m;
  m << "open-loop Vz step " << o.vz_before_V << " -> " << o.vz_before_V + o.vz_step_V << " V in contact, PSD recorded "
    << o.record_s << " s at 60 kHz, block-averaged to 1 kHz; physics::FitCreepLti order " << o.order
    << " from " << o.fit_start_s * 1e3 << " ms after the step (RMS residual " << FormatNumber(id.rms_residual_V * 1e3, 2)
    << " mV)";
  id.method = m.str();
  return id;
}

// ---------------------------------------------------------------------------------------------
namespace {

struct Run {
  SimResult r;
  double spm = 0;     // PSD V per m
  double k_zp = 0;
  double seconds = 0;
  double MaxErrA(int d) const { return r.stats[d].max_abs_error_V / spm * 1e10; }
  double MaxErrAllA() const { return std::max(MaxErrA(0), MaxErrA(1)); }
};

struct JobSpec {
  std::string profile = "thesis-rig";
  Json sample;
  double size_um = 10;
  int lines = 1, pixels = 256;
  double speed_um_s = 10;
  double setpoint_psd_V = 0.1;
  Json controller;
  Json options = Json::object();
  double start_gap_nm = 20, settle_s = 0.05;
  std::string kind = "triangle";
  double flyback = 10;
  uint64_t seed = 1;
  Json ToJson() const {
    Json scan = {{"size_um", size_um}, {"lines", lines}, {"pixels", pixels}, {"speed_um_s", speed_um_s},
                 {"angle_deg", 0}, {"kind", kind}};
    if (kind == "ramp") scan["flyback_factor"] = flyback;
    Json opt = {{"tip_dilation", "profile"}};
    for (auto it = options.begin(); it != options.end(); ++it) opt[it.key()] = it.value();
    return Json{{"schema", kJobSchema}, {"profile", profile}, {"sample", sample}, {"scan", scan},
                {"setpoint", {{"psd_V", setpoint_psd_V}}},
                {"engage", {{"start_gap_nm", start_gap_nm}, {"speed_um_s", 2}, {"settle_s", settle_s}}},
                {"controller", controller}, {"options", opt}, {"seed", seed}};
  }
};


Result<Run> RunJob(const JobSpec& js, bool verbose, const std::string& label) {
  const double t0 = Now();
  auto job = Job::FromJson(js.ToJson(), "job");
  if (!job.ok()) return job.status().WithPrefix(label);
  auto setup = Configure(*job);
  if (!setup.ok()) return setup.status().WithPrefix(label);
  RasterConsumer obs(setup->job);  // images exactly as RunSim's
  SequenceOptions so;
  so.observer = &obs;
  auto q = RunSequence(*setup, so);
  if (!q.ok()) return q.status().WithPrefix(label);
  if (!obs.started()) return Status::FailedPrecondition(label + ": the raster did not start");
  Run run;
  run.r = AssembleResult(setup->job, *q, obs.image());
  run.spm = setup->plant->psd_V_per_m();
  run.k_zp = setup->plant->k_zp_m_per_V();
  run.seconds = Now() - t0;
  if (verbose)
    std::fprintf(stderr, "  %-34s %6.1f s  %9llu samples  max err trace %.1f A retrace %.1f A\n", label.c_str(),
                 run.seconds, static_cast<unsigned long long>(run.r.samples), run.MaxErrA(0), run.MaxErrA(1));
  return run;
}

// Pixel positions (um) and one row of an image.
std::vector<double> RowX(const Image& im) {
  std::vector<double> x(im.nx);
  for (int i = 0; i < im.nx; ++i) x[i] = (i + 0.5) / im.nx * im.x_real_m * 1e6;
  return x;
}
std::vector<double> RowOf(const Image& im, int r, double scale) {
  std::vector<double> v(im.nx);
  for (int i = 0; i < im.nx; ++i) v[i] = im.at(i, r) * scale;
  return v;
}
// Height image minus the truth on a row, the row's mean difference removed (nm).
std::vector<double> HeightErrRow(const Run& run, int d, int r) {
  const Image& h = run.r.images[d][kHeightVz];
  const Image& t = run.r.images[d][kTruth];
  std::vector<double> e(h.nx);
  double m = 0;
  for (int i = 0; i < h.nx; ++i) m += (e[i] = h.at(i, r) - t.at(i, r));
  m /= h.nx;
  for (double& v : e) v = (v - m) * 1e9;
  return e;
}
// RMS over all rows of the height error (per-row mean removed), m.
double HeightErrRms(const Run& run, int d) {
  const Image& h = run.r.images[d][kHeightVz];
  double s = 0;
  size_t n = 0;
  for (int r = 0; r < h.ny; ++r)
    for (double v : HeightErrRow(run, d, r)) { s += v * v * 1e-18; ++n; }
  return n ? std::sqrt(s / n) : 0.0;
}

Series MkSeries(const std::string& label, std::vector<double> x, std::vector<double> y, const std::string& color = "",
                bool dashed = false) {
  Series s;
  s.label = label;
  s.x = std::move(x);
  s.y = std::move(y);
  s.color = color;
  s.dashed = dashed;
  return s;
}

bool Wanted(const ReproduceOptions& o, const std::string& e) {
  return o.only.empty() || std::find(o.only.begin(), o.only.end(), e) != o.only.end();
}

ReproRow Row(const std::string& id, const std::string& q, const std::string& unit, double thesis, double ours,
             const std::string& thr, const std::string& note) {
  ReproRow r;
  r.id = id;
  r.quantity = q;
  r.unit = unit;
  r.thesis = thesis;
  r.ours = ours;
  r.threshold = thr;
  r.has_threshold = !thr.empty();
  r.note = note;
  if (r.has_threshold) {
    std::istringstream is(thr);
    std::string op;
    double v = 0;
    is >> op >> v;
    if (op == ">=") r.pass = ours >= v;
    else if (op == ">") r.pass = ours > v;
    else if (op == "<=") r.pass = ours <= v;
    else if (op == "<") r.pass = ours < v;
    else r.pass = false;
    if (!std::isfinite(ours)) r.pass = false;
  }
  return r;
}

// Calibration steps, 10 um pitch, duty 0.5, vertical sidewalls (the tip dilation limits the slope
// to cot 20 deg = 2.75). phase_um 0: a 10 um line centred at 0 has a bottom plateau, the rising
// edge at x = 0 and a top plateau (creep); -2.5: a 5 um wide step in the middle with both sides
// (slopes, "image of a step", thesis Fig. 6-27).
Json SampleSteps(double height_nm, double phase_um = 0, double pitch_um = 10) {
  return Json{{"type", "steps"}, {"height_nm", height_nm}, {"pitch_um", pitch_um}, {"duty", 0.5}, {"phase_um", phase_um}};
}

}  // namespace

const ReproRow* Reproduction::Find(const std::string& id) const {
  for (const auto& r : rows)
    if (r.id == id) return &r;
  return nullptr;
}

// ---------------------------------------------------------------------------------------------
Result<Reproduction> Reproduce(const ReproduceOptions& o) {
  const double t_start = Now();
  Reproduction rep;
  rep.quick = o.quick;
  const bool v = o.verbose;
  auto prof = physics::LoadProfile("thesis-rig");
  if (!prof.ok()) return prof.status();

  // Identification on thesis-rig (items 1, 3, 4).
  PlantIdOptions pio;
  pio.seed = o.seed;
  if (o.quick) {
    pio.record_samples = 1 << 20;
  }
  const bool need_plant = Wanted(o, "raoc") || Wanted(o, "pid") || Wanted(o, "ff") || Wanted(o, "vs") || Wanted(o, "creep");
  PlantId pid;
  if (need_plant) {
    const double t0 = Now();
    auto r = IdentifyPlant(*prof, pio);
    if (!r.ok()) return r.status();
    pid = std::move(*r);
    if (v) std::fprintf(stderr, "identify plant: %.1f s\n", Now() - t0);
    std::ostringstream m;
    m << pid.method << ": DC gain " << FormatFixed(pid.ch.dc_gain_V_per_V, 4) << " V/V, f_r1 " << FormatFixed(pid.ch.f_r1_hz, 1)
      << " Hz (zeta " << FormatFixed(pid.ch.zeta_r1, 4) << "), f_z1 " << FormatFixed(pid.ch.f_z1_hz, 1) << " Hz (zeta "
      << FormatFixed(pid.ch.zeta_z1, 4) << "), delay " << FormatFixed(pid.delay_s * 1e6, 1) << " us; highest I gain with 6 dB gain margin "
      << FormatFixed(pid.ki_6db, 1) << " 1/s (crossover " << FormatFixed(pid.crossover_6db_hz, 1) << " Hz); thesis 6.5 bisection (delta 0.4) ki "
      << FormatFixed(pid.ki_bisection, 1) << " 1/s (Su -3 dB " << FormatFixed(pid.w3db_bisection_hz, 1) << " Hz)";
    rep.identification.push_back({"thesis-rig plant (thesis 6.5 step 3; 6.9.1 characteristics)", m.str()});
    rep.details["identification"]["plant"] = {
        {"dc_gain_V_per_V", pid.ch.dc_gain_V_per_V}, {"f_r1_hz", pid.ch.f_r1_hz}, {"zeta_r1", pid.ch.zeta_r1},
        {"f_z1_hz", pid.ch.f_z1_hz}, {"zeta_z1", pid.ch.zeta_z1}, {"delay_s", pid.delay_s},
        {"fit_rms_rel", pid.fit_rms_rel}, {"ki_6db_per_s", pid.ki_6db}, {"crossover_6db_hz", pid.crossover_6db_hz},
        {"ki_bisection_per_s", pid.ki_bisection}, {"w3db_bisection_hz", pid.w3db_bisection_hz}, {"method", pid.method}};
    // FRF figure: measured vs fitted pair.
    Figure f;
    f.title = "thesis-rig: measured FRF (open loop in contact) and the identified pole-zero pair";
    Panel pm, pp;
    pm.title = "magnitude";
    pm.xlabel = "f (Hz)";
    pm.ylabel = "|G| (V/V)";
    pm.logx = pm.logy = true;
    pp.title = "phase";
    pp.xlabel = "f (Hz)";
    pp.ylabel = "deg";
    pp.logx = true;
    std::vector<double> fx, mm, ph, mf, pf;
    signal::Vec q(6);
    q << std::log(pid.ch.dc_gain_V_per_V), std::log(pid.ch.f_r1_hz), pid.ch.zeta_r1, std::log(pid.ch.f_z1_hz),
        pid.ch.zeta_z1, pid.delay_s * 1e6;
    double unw = 0, prev = 0, unwf = 0, prevf = 0;
    for (size_t i = 0; i < pid.frf.f_hz.size(); ++i) {
      const double fr = pid.frf.f_hz[i];
      if (fr < 5 || fr > 5000) continue;
      fx.push_back(fr);
      mm.push_back(std::abs(pid.frf.h[i]));
      const cdd hm = PairModel(fr, q);
      mf.push_back(std::abs(hm));
      double a = std::arg(pid.frf.h[i]) * 180 / kPiR, af = std::arg(hm) * 180 / kPiR;
      if (!ph.empty()) {
        while (a + unw - prev > 180) unw -= 360;
        while (a + unw - prev < -180) unw += 360;
        while (af + unwf - prevf > 180) unwf -= 360;
        while (af + unwf - prevf < -180) unwf += 360;
      }
      ph.push_back(prev = a + unw);
      pf.push_back(prevf = af + unwf);
    }
    pm.series = {MkSeries("measured", fx, mm), MkSeries("identified pair + delay", fx, mf, "", true)};
    pp.series = {MkSeries("measured", fx, ph), MkSeries("identified pair + delay", fx, pf, "", true)};
    f.panels = {pm, pp};
    rep.figures.push_back({"identified_frf.svg", f});
  }
  const Json i6 = {{"name", "i"}, {"params", {{"ki", pid.ki_6db}}}};

  // ---- Item 1: RAOC vs I --------------------------------------------------------------------
  if (Wanted(o, "raoc")) {
    auto design = control::RaocDesignFromCharacteristics(pid.ch, o.raoc_widths, o.raoc_tuning);
    if (!design.ok()) return design.status().WithPrefix("raoc design");
    const Json raoc = {{"name", "raoc"}, {"params", *design}};
    rep.details["raoc"]["design"] = *design;
    {
      // Frozen-estimate loop of the design on the measured FRF (lockstep, d = 0).
      auto c = control::ControllerRegistry::Create("raoc", *design, control::ControllerContext{});
      if (!c.ok()) return c.status().WithPrefix("raoc design");
      auto lin = (*c)->Linearize();
      if (!lin.ok()) return lin.status().WithPrefix("raoc linearisation");
      control::LoopOptions lo;
      lo.computation_delay_samples = 0;
      auto lr = control::AnalyzeLoopFrf(*lin, pid.frf, lo, control::FrfKind::kSampled);
      if (!lr.ok()) return lr.status().WithPrefix("raoc loop analysis");
      const auto& m = lr->margins;
      const auto& t = o.raoc_tuning;
      std::ostringstream d;
      d << "RaocDesignFromCharacteristics on the identified characteristics above; tuning p " << FormatFixed(t.p_over_fr1, 2)
        << " f_r1, observer triple pole " << FormatFixed(t.observer_over_fr1, 2) << " f_r1 (" << FormatFixed(t.observer_over_fr1 * pid.ch.f_r1_hz, 0)
        << " Hz), damping rate " << FormatFixed(t.rate_over_wr1, 2) << " w_r1, robust share " << t.robust_share << ", integral ratio "
        << t.integral_ratio << ", adaptation rate " << t.adaptation_rate_over_wr1 << " w_r1; bounds: frequencies x/" << o.raoc_widths.freq_factor
        << ", damping " << o.raoc_widths.zeta_min << "-" << o.raoc_widths.zeta_max << ", DC gain x/" << o.raoc_widths.dc_gain_factor
        << ". Frozen loop on the measured FRF: gain margin " << FormatFixed(m.gain_margin_db, 1) << " dB, gain reduction margin "
        << FormatFixed(m.gain_reduction_margin_db, 1) << " dB, phase margin " << FormatFixed(m.phase_margin_deg, 0) << " deg at "
        << FormatFixed(m.pm_freq_hz, 0) << " Hz, peak |S| " << FormatFixed(m.s_peak_db, 1) << " dB at " << FormatFixed(m.s_peak_hz, 0) << " Hz";
      rep.identification.push_back({"RAOC design (thesis 6.9.1)", d.str()});
      rep.details["raoc"]["frozen_loop"] = {{"gain_margin_db", Num(m.gain_margin_db)}, {"gain_reduction_margin_db", Num(m.gain_reduction_margin_db)},
                                            {"phase_margin_deg", Num(m.phase_margin_deg)}, {"s_peak_db", m.s_peak_db}, {"s_peak_hz", m.s_peak_hz}};
    }
    Figure fig;
    fig.title = "Retrace set-point error, I (6 dB margin) vs RAOC, 530 nm steps (thesis Figs. 6-28, 6-33)";
    struct Thesis { double speed, i_A, raoc_A; };
    for (const Thesis th : {Thesis{30, 329, 4.7}, Thesis{70, 574.7, 11.7}}) {
      JobSpec js;
      js.sample = SampleSteps(530, -2.5);
      js.size_um = 10;
      js.lines = std::max(1, o.raoc_lines);
      js.pixels = 512;
      js.speed_um_s = th.speed;
      js.seed = o.seed;
      js.controller = i6;
      const std::string sp = FormatFixed(th.speed, 0);
      auto ri = RunJob(js, v, "I " + sp + " um/s");
      if (!ri.ok()) return ri.status();
      js.controller = raoc;
      auto rr = RunJob(js, v, "RAOC " + sp + " um/s");
      if (!rr.ok()) return rr.status();
      const double ei = ri->MaxErrA(kRetrace), er = rr->MaxErrA(kRetrace);
      const double ratio = ei / er;
      const std::string id = "raoc_vs_i_" + sp;
      std::ostringstream note;
      note << "I " << FormatFixed(ei, 1) << " A vs RAOC " << FormatFixed(er, 1) << " A (thesis " << th.i_A << " A vs " << th.raoc_A
           << " A). ";
      if (ri->r.contact_losses > 0)
        note << "The I loses contact after the falling edges (" << ri->r.contact_losses << " losses, "
             << FormatFixed(ri->r.contact_lost_s * 1e3, 1) << " ms). ";
      note << "The I's maximum is the lag on the climbing sidewall (steady ramp error v cot(a_p)/(ki k_zp) = "
           << FormatFixed(th.speed * 1e-6 / std::tan(20.0 * kPiR / 180.0) / (pid.ki_6db * ri->k_zp) / ri->spm * 1e10, 0)
           << " A; the 193 nm sidewall is climbed in " << FormatFixed(530e-9 * std::tan(20.0 * kPiR / 180.0) / (th.speed * 1e-6) * 1e3, 1)
           << " ms): our steps have vertical walls seen through a 20 deg tip, the thesis's simulated step was apparently gentler "
              "(its I error is 10 times smaller). ";
      note << "Our I has the 6 dB-margin gain " << FormatFixed(pid.ki_6db, 0)
           << " 1/s; the thesis raised its gain until the image oscillated; the RAOC is limited by the dynamics its design "
              "model leaves out (3.4 kHz mode, 8 kHz amplifier, 11.5 kHz cantilever) and by its frozen-loop robustness "
              "(see docs/controllers.md).";
      if (th.speed == 30)
        note << " Scored on one line (trace + retrace) as the thesis; the RAOC tuning is faster than the library default "
                "(observer 2.2 f_r1, damping rate 5 w_r1; frozen-loop gain margin about 4.6 dB, less than the I's 6 dB): with the "
                "default tuning the ratio is about 3.4 (row raoc_vs_i_30_default_tuning), and over a 16-line image, where the "
                "adaptation has drifted, about 14 (row raoc_vs_i_30_16_lines, full run only).";
      rep.rows.push_back(Row(id, "I / RAOC maximum retrace set-point error at " + sp + " um/s", "ratio", th.i_A / th.raoc_A,
                             ratio, th.speed == 30 ? ">= 20" : "", note.str()));
      rep.rows.push_back(Row(id + "_i_max_A", "I maximum retrace set-point error at " + sp + " um/s", "A", th.i_A, ei, "", ""));
      rep.rows.push_back(Row(id + "_raoc_max_A", "RAOC maximum retrace set-point error at " + sp + " um/s", "A", th.raoc_A, er, "", ""));
      if (th.speed == 30) {
        auto dd = control::RaocDesignFromCharacteristics(pid.ch, o.raoc_widths, control::RaocTuning{});
        if (!dd.ok()) return dd.status().WithPrefix("raoc default design");
        js.controller = {{"name", "raoc"}, {"params", *dd}};
        auto rd = RunJob(js, v, "RAOC default tuning 30 um/s");
        if (!rd.ok()) return rd.status();
        if (!o.quick) {
          JobSpec jl = js;
          jl.lines = 16;
          jl.controller = i6;
          auto li = RunJob(jl, v, "I 30 um/s, 16 lines");
          if (!li.ok()) return li.status();
          jl.controller = raoc;
          auto lr = RunJob(jl, v, "RAOC 30 um/s, 16 lines");
          if (!lr.ok()) return lr.status();
          rep.rows.push_back(Row("raoc_vs_i_30_16_lines", "I / RAOC maximum retrace set-point error at 30 um/s over a 16-line image", "ratio",
                                 th.i_A / th.raoc_A, li->MaxErrA(kRetrace) / lr->MaxErrA(kRetrace), "",
                                 "I " + FormatFixed(li->MaxErrA(kRetrace), 1) + " A, RAOC " + FormatFixed(lr->MaxErrA(kRetrace), 1) +
                                     " A. With gradient adaptation and projection only (as in the thesis) the estimates drift from line to "
                                     "line and the RAOC's maximum error grows until it settles after a few lines; the thesis scores a "
                                     "single line."));
          rep.details["raoc"]["30_16_lines"] = {{"i", li->r.summary}, {"raoc", lr->r.summary}};
        }
        rep.rows.push_back(Row("raoc_vs_i_30_default_tuning", "I / RAOC maximum retrace set-point error at 30 um/s, RAOC with the library's default tuning (observer 1.8 f_r1, rate 4 w_r1)",
                               "ratio", th.i_A / th.raoc_A, ei / rd->MaxErrA(kRetrace), "",
                               "RAOC " + FormatFixed(rd->MaxErrA(kRetrace), 1) + " A, trace " + FormatFixed(rd->MaxErrA(kTrace), 1) + " A"));
      }
      const auto& si = ri->r.steps[kRetrace];
      const auto& sr = rr->r.steps[kRetrace];
      if (th.speed == 30) {
        rep.rows.push_back(Row("slope_right_i_30", "I: slope error of the step's right (falling) side, retrace, 30 um/s", "%",
                               10.4, 100 * std::fabs(si.slope_fall_rel_error), "",
                               "the I loses contact after the falling edge, so the imaged right side is far too shallow"));
        rep.rows.push_back(Row("slope_right_raoc_30", "RAOC: slope error of the step's right (falling) side, retrace, 30 um/s",
                               "%", NAN, 100 * std::fabs(sr.slope_fall_rel_error), "", ""));
        rep.rows.push_back(Row("raoc_trace_vs_retrace_30", "RAOC maximum set-point error, trace / retrace, 30 um/s", "ratio",
                               24.0 / 2.3, rr->MaxErrA(kTrace) / er,
                               "", "trace " + FormatFixed(rr->MaxErrA(kTrace), 1) + " A, retrace " + FormatFixed(er, 1) +
                                       " A (thesis 24 A vs 2.3 A). No retrace gain here: the estimates start at the identified "
                                       "values, which are accurate, so adaptation has little to improve and mostly drifts"));
      } else {
        rep.rows.push_back(Row("slope_left_i_70", "I: slope error of the step's left (rising) side, retrace, 70 um/s", "%", 22.7,
                               100 * std::fabs(si.slope_rise_rel_error), "", ""));
        rep.rows.push_back(Row("slope_left_raoc_70", "RAOC: slope error of the step's left (rising) side, retrace, 70 um/s", "%",
                               2.6, 100 * std::fabs(sr.slope_rise_rel_error), "", ""));
      }
      rep.details["raoc"][sp] = {{"i", ri->r.summary}, {"raoc", rr->r.summary}};
      Panel p;
      p.title = sp + " um/s, middle line, retrace (pixel means)";
      p.xlabel = "x (um)";
      p.ylabel = "set-point error (A)";
      const int row = ri->r.images[kRetrace][kError].ny / 2;
      const double toA = 1e10 / ri->spm;
      p.series = {MkSeries("I, ki " + FormatFixed(pid.ki_6db, 0) + " 1/s", RowX(ri->r.images[kRetrace][kError]),
                           RowOf(ri->r.images[kRetrace][kError], row, toA), "#d62728"),
                  MkSeries("RAOC", RowX(rr->r.images[kRetrace][kError]), RowOf(rr->r.images[kRetrace][kError], row, toA),
                           "#1f77b4")};
      fig.panels.push_back(p);
      Panel pz = p;
      pz.title = sp + " um/s, RAOC alone (trace dashed, retrace solid)";
      pz.series = {MkSeries("RAOC retrace", RowX(rr->r.images[kRetrace][kError]),
                            RowOf(rr->r.images[kRetrace][kError], row, toA), "#1f77b4"),
                   MkSeries("RAOC trace", RowX(rr->r.images[kTrace][kError]), RowOf(rr->r.images[kTrace][kError], row, toA),
                            "#9467bd", true)};
      fig.panels.push_back(pz);
    }
    rep.figures.push_back({"raoc_vs_i.svg", fig});
  }

  // ---- Item 2: creep compensation ----------------------------------------------------------
  if (Wanted(o, "creep")) {
    auto cprof = physics::LoadProfile("thesis-rig-creep");
    if (!cprof.ok()) return cprof.status();
    CreepIdOptions cio;
    cio.seed = o.seed;
    if (o.quick) cio.record_s = 30.0;
    const double t0 = Now();
    auto cid = IdentifyCreep(*cprof, cio);
    if (!cid.ok() && cio.order > 1) {
      cio.order -= 1;
      cid = IdentifyCreep(*cprof, cio);
    }
    if (!cid.ok()) return cid.status();
    if (v) std::fprintf(stderr, "identify creep: %.1f s\n", Now() - t0);
    {
      std::ostringstream m;
      m << cid->method << ": poles";
      for (double f : cid->model.pole_hz) m << " " << FormatNumber(f, 4);
      m << " Hz, zeros";
      for (double f : cid->model.zero_hz) m << " " << FormatNumber(f, 4);
      m << " Hz (fast fraction " << FormatFixed(cid->model.FastGain(), 4) << ", DC gain " << FormatFixed(cid->dc_gain_V_per_V, 4) << " V/V)";
      rep.identification.push_back({"thesis-rig-creep creep model (thesis 5.2.3)", m.str()});
      rep.details["identification"]["creep"] = {{"model", cid->model.ToJson()}, {"method", cid->method},
                                                {"fast_gain", cid->model.FastGain()}, {"rms_residual_V", cid->rms_residual_V}};
      Figure f;
      f.title = "thesis-rig-creep: open-loop Vz step in contact and the identified creep model";
      Panel p;
      p.xlabel = "time after the step (s)";
      p.ylabel = "PSD (V)";
      p.logx = true;
      std::vector<double> t, y, yf;
      for (size_t i = 0; i < cid->t_s.size(); ++i)
        if (cid->t_s[i] > 0.1 + 1e-3) {
          t.push_back(cid->t_s[i] - 0.1);
          y.push_back(cid->psd_V[i]);
          yf.push_back(cid->fit_V[i]);
        }
      p.series = {MkSeries("recorded (1 kHz means)", t, y), MkSeries("fit", t, yf, "", true)};
      f.panels = {p};
      rep.figures.push_back({"creep_identification.svg", f});
    }
    auto cc = [](const physics::LtiCreepParams& m, double tc_factor) {
      Json pz = Json::array(), zz = Json::array();
      for (double f : m.pole_hz) pz.push_back(f / tc_factor);
      for (double f : m.zero_hz) zz.push_back(f / tc_factor);
      return Json{{"pole_hz", pz}, {"zero_hz", zz}, {"rolloff_hz", 1e4}};
    };
    struct Case { double height, speed_um_s; bool slow; double th_top, th_top_c, th_bot, th_bot_c; };
    // Thesis Ch. 5 numbers (nm): without / with the filter.
    const std::vector<Case> cases = {{530, 2.8, false, 9.5, 2.2, 30, 4.5},
                                     {530, 0.0175, true, 14.1, 2.9, 48.5, 13.7},
                                     {1590, 10, false, NAN, 6.0, NAN, 8.3},
                                     {1590, 0.04167, true, 135, 35, 143, 41.6}};
    Figure fig;
    fig.title = "Creep in the height image: I alone vs I + creep compensation (identified model), trace";
    for (double H : {530.0, 1590.0}) {
      double min_red = 1e300, th_min = 1e300;
      const size_t pos = rep.rows.size();
      std::ostringstream note;
      std::vector<double> robust;
      for (const Case& c : cases) {
        if (c.height != H) continue;
        if (c.slow && o.quick) continue;
        JobSpec js;
        js.profile = "thesis-rig-creep";
        js.sample = SampleSteps(H);
        js.seed = o.seed;
        js.controller = i6;
        js.pixels = 256;
        js.lines = 1;
        js.start_gap_nm = 10;
        js.settle_s = 1.0;
        js.speed_um_s = c.speed_um_s;
        if (c.slow) {
          // Narrower steps (pitch 2 um for 530 nm, 4 um for 1590 nm; the dilated sidewalls take
          // 2 x 0.58 um of a 1590 nm step) in a line of 1.25 pitches: bottom, rising edge, top
          // plateau, falling edge, bottom plateau; fast flyback retrace (not scored).
          const double pitch = H > 1000 ? 4.0 : 2.0;
          js.sample = SampleSteps(H, -0.25 * pitch, pitch);
          js.size_um = 1.25 * pitch;
          js.kind = "ramp";
          js.flyback = 100;
        } else {
          js.size_um = 10;
        }
        const std::string lab = FormatFixed(H, 0) + " nm, " + FormatNumber(c.speed_um_s, 4) + " um/s";
        auto r0 = RunJob(js, v, "creep " + lab + " I");
        if (!r0.ok()) return r0.status();
        js.options = {{"creep_compensation", cc(cid->model, 1.0)}};
        auto r1 = RunJob(js, v, "creep " + lab + " I+comp");
        if (!r1.ok()) return r1.status();
        // Plateaus exclude the dilated sidewall (half its run on each side of the mid-level edge)
        // and five time constants of the I loop's ramp lag, 1/(ki DC gain).
        const double px = js.size_um * 1e-6 / js.pixels;
        const double run = H * 1e-9 * std::tan(20.0 * kPiR / 180.0);
        const int margin = static_cast<int>(std::ceil((0.5 * run + c.speed_um_s * 1e-6 * 5.0 / (pid.ki_6db * pid.ch.dc_gain_V_per_V)) / px)) + 1;
        auto measure = [&](const Run& rr) {
          return MeasureSteps(rr.r.images[kTrace][kHeightVz], rr.r.images[kTrace][kTruth], false, margin);
        };
        const StepMetrics s0 = measure(*r0);
        const StepMetrics s1 = measure(*r1);
        const double rt = s0.creep_top_m / s1.creep_top_m, rb = s0.creep_bottom_m / s1.creep_bottom_m;
        min_red = std::min({min_red, rt, rb});
        if (std::isfinite(c.th_top) && std::isfinite(c.th_top_c)) th_min = std::min({th_min, c.th_top / c.th_top_c, c.th_bot / c.th_bot_c});
        note << lab << ": top " << FormatFixed(s0.creep_top_m * 1e9, 1) << " -> " << FormatFixed(s1.creep_top_m * 1e9, 1)
             << " nm, bottom " << FormatFixed(s0.creep_bottom_m * 1e9, 1) << " -> " << FormatFixed(s1.creep_bottom_m * 1e9, 1) << " nm";
        if (std::isfinite(c.th_top_c))
          note << " (thesis top " << c.th_top << " -> " << c.th_top_c << ", bottom " << c.th_bot << " -> " << c.th_bot_c << ")";
        note << "; ";
        const std::string key = FormatFixed(H, 0) + "_" + FormatNumber(c.speed_um_s, 4);
        rep.details["creep"][key] = {{"without", s0.ToJson()}, {"with", s1.ToJson()}, {"reduction_top", rt},
                                     {"reduction_bottom", rb}, {"scan_size_um", js.size_um}, {"plateau_margin_px", margin}};
        rep.rows.push_back(Row("creep_" + key + "_top_nm", "creep at the top, " + lab + ", without / with filter", "nm",
                               c.th_top, s0.creep_top_m * 1e9, "", "with filter " + FormatFixed(s1.creep_top_m * 1e9, 2) + " nm (thesis " + FormatNumber(c.th_top_c, 4) + ")"));
        rep.rows.push_back(Row("creep_" + key + "_bottom_nm", "creep at the bottom, " + lab + ", without / with filter", "nm",
                               c.th_bot, s0.creep_bottom_m * 1e9, "", "with filter " + FormatFixed(s1.creep_bottom_m * 1e9, 2) + " nm (thesis " + FormatNumber(c.th_bot_c, 4) + ")"));
        if (!c.slow) {
          Panel p;
          p.title = lab + ": height image - truth (middle line, per-line mean removed)";
          p.xlabel = "x (um)";
          p.ylabel = "nm";
          p.series = {MkSeries("I alone", RowX(r0->r.images[kTrace][kHeightVz]), HeightErrRow(*r0, kTrace, 0), "#d62728"),
                      MkSeries("I + creep compensation", RowX(r1->r.images[kTrace][kHeightVz]), HeightErrRow(*r1, kTrace, 0), "#1f77b4")};
          // Robustness: identified time constants off by +-10 %.
          for (double fct : {1.1, 0.9}) {
            js.options = {{"creep_compensation", cc(cid->model, fct)}};
            auto r2 = RunJob(js, v, "creep " + lab + " tc x" + FormatFixed(fct, 1));
            if (!r2.ok()) return r2.status();
            const StepMetrics s2 = measure(*r2);
            const double red = std::min(s0.creep_top_m / s2.creep_top_m, s0.creep_bottom_m / s2.creep_bottom_m);
            robust.push_back(red);
            rep.rows.push_back(Row("creep_" + key + "_tc_" + (fct > 1 ? "plus" : "minus") + "10",
                                   "creep reduction (min of top, bottom), " + lab + ", time constants x" + FormatFixed(fct, 1),
                                   "ratio", NAN, red, "",
                                   "top " + FormatFixed(s2.creep_top_m * 1e9, 1) + " nm, bottom " + FormatFixed(s2.creep_bottom_m * 1e9, 1) + " nm"));
            p.series.push_back(MkSeries("comp., time constants x" + FormatFixed(fct, 1), RowX(r2->r.images[kTrace][kHeightVz]),
                                        HeightErrRow(*r2, kTrace, 0), fct > 1 ? "#2ca02c" : "#ff7f0e", true));
          }
          fig.panels.push_back(p);
        }
      }
      std::string nt = note.str();
      nt += "The identified model is the plant's within the fit accuracy, so the residual creep is what the fit leaves and what "
            "the loop's finite gain adds; our LTI creep is symmetric (top and bottom alike), the thesis's Si steps were not, "
            "and the thesis's slow-scan plateaus are not stated (530 nm at 17.5 nm/s: 35 s, i.e. 0.6 um; ours: steps of 2 um pitch for 530 nm and 4 um for 1590 nm at the slow speeds, 1 um / 2 um plateaus).";
      if (o.quick) nt += " Quick run: the slow speeds are left out and the creep record is 30 s.";
      rep.rows.insert(rep.rows.begin() + static_cast<std::ptrdiff_t>(pos),
                      Row("creep_" + FormatFixed(H, 0), "creep reduction by the filter, " + FormatFixed(H, 0) +
                          " nm steps (min over speeds, top and bottom)", "ratio", th_min < 1e299 ? th_min : NAN, min_red, ">= 3", nt));
    }
    rep.figures.push_back({"creep_compensation.svg", fig});
  }

  // ---- Item 3: vendor PID vs tuned I -------------------------------------------------------
  if (Wanted(o, "pid")) {
    const Json vendor_pid = {{"name", "pid"}, {"params", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}}}};
    JobSpec js;
    js.sample = SampleSteps(530, -2.5);
    js.size_um = 10;
    js.lines = o.quick ? 2 : 8;
    js.pixels = 256;
    js.seed = o.seed;
    // Vendor: 4 Hz line rate (80 um/s), large set-point.
    js.speed_um_s = 2 * 10 * 4.0;
    js.setpoint_psd_V = 1.0;
    js.controller = vendor_pid;
    auto rv = RunJob(js, v, "vendor PID 4 Hz");
    if (!rv.ok()) return rv.status();
    // Thesis 6.5 steps 2 and 5 for the tuned I: the pull-off deflection y_po from an approach at
    // the small set-point and a retract past pull-off, then the scan-speed range (6.25, 6.26).
    js.setpoint_psd_V = 0.02;
    js.controller = {{"name", "i"}, {"params", {{"ki", pid.ki_bisection}}}};
    JobSpec probe = js;
    probe.lines = 1;
    probe.size_um = 0.5;
    probe.pixels = 16;
    probe.speed_um_s = 1.0;
    auto rp = RunJob(probe, v, "tuned I: pull-off probe");
    if (!rp.ok()) return rp.status();
    auto tprof = physics::LoadProfile("thesis-rig");
    if (!tprof.ok()) return tprof.status();
    const double y_po = rp->r.retract.pull_off_defl_V;
    const double margin_V = js.setpoint_psd_V - y_po;
    auto range = control::ScanSpeedRangeI(margin_V, tprof->tip_half_angle_rad, pid.ki_bisection, rp->k_zp,
                                          tprof->tip_radius_m, pid.w3db_bisection_hz);
    if (!range.ok()) return range.status();
    // Speed: the thesis's 2 Hz (40 um/s) or half of v_max, whichever is slower (a factor 2 between
    // the steady ramp error and the pull-off margin, for the I loop's transient at the edges).
    const double v_thesis_um_s = 2 * 10 * 2.0;
    const double v_tuned_um_s = std::min(v_thesis_um_s, 0.5 * range->v_max_m_s * 1e6);
    js.speed_um_s = v_tuned_um_s;
    const double line_hz = v_tuned_um_s / (2 * 10);
    auto rt = RunJob(js, v, "tuned I " + FormatFixed(line_hz, 2) + " Hz");
    if (!rt.ok()) return rt.status();
    // The same tuned I at the thesis's 2 Hz, outside our speed range (information row).
    js.speed_um_s = v_thesis_um_s;
    auto r2 = RunJob(js, v, "tuned I 2 Hz");
    if (!r2.ok()) return r2.status();
    // And the vendor PID at the tuned I's speed (information row: how much is speed alone).
    JobSpec jv = js;
    jv.speed_um_s = v_tuned_um_s;
    jv.setpoint_psd_V = 1.0;
    jv.controller = vendor_pid;
    auto rvs = RunJob(jv, v, "vendor PID at the tuned I's speed");
    if (!rvs.ok()) return rvs.status();
    const double hv = HeightErrRms(*rv, kTrace), ht = HeightErrRms(*rt, kTrace), h2 = HeightErrRms(*r2, kTrace);
    const double hvs = HeightErrRms(*rvs, kTrace);
    const double fv = rv->r.max_force_N, ft = rt->r.max_force_N;
    const double ratio = std::min(hv / ht, fv / ft);
    const double t_vendor = rv->r.scan_time_s, t_tuned = rt->r.scan_time_s;
    std::ostringstream n;
    n << "RMS height error " << FormatFixed(hv * 1e9, 1) << " nm (vendor PID, 4 Hz) vs " << FormatFixed(ht * 1e9, 1)
      << " nm (tuned I, " << FormatFixed(line_hz, 2) << " Hz), maximum contact force " << FormatFixed(fv * 1e9, 1) << " vs "
      << FormatFixed(ft * 1e9, 1)
      << " nN. The thesis gives no numbers (\"more faithfully with far less force\"). Vendor gains mapped as in "
         "docs/controllers.md (2^-14 per sample at 60 kHz: ki 549.3 1/s, kp 9.2e-3, kd 5.1e-8 s, 500 Hz roll-off, eq. 6.20); "
         "its 1.7 uN set-point would be 45 um of deflection on the 0.038 N/m cantilever, so we use 1 V (437 nm, 16.6 nN), "
         "the tuned I 0.02 V (8.7 nm, 0.33 nN). The tuned I follows 6.5 throughout: ki "
      << FormatFixed(pid.ki_bisection, 0) << " 1/s (bisection on the measured FRF), pull-off y_po " << FormatFixed(y_po, 3)
      << " V measured on approach and retract (thesis -0.42 V), speed range " << FormatFixed(range->v_min_m_s * 1e6, 1) << " - "
      << FormatFixed(range->v_max_m_s * 1e6, 1) << " um/s (6.25 with a_p = 20 deg, 6.26 with R_p = 20 nm and the Su bandwidth "
      << FormatFixed(pid.w3db_bisection_hz, 0) << " Hz; thesis 9.2 - 307 um/s with ki 4600 1/s), scanned at half v_max, "
      << FormatFixed(v_tuned_um_s, 1) << " um/s. The thesis ran its I at 2 Hz (40 um/s), inside its range; ours is 5 times "
         "narrower because thesis-rig's assumed 2 % damped 380 Hz mode limits ki to about 1000 1/s, and at 40 um/s our tuned I "
         "loses contact after the falling edges (row pid_vs_i_2hz_height_ratio). The price is scan time: "
      << FormatFixed(t_tuned, 2) << " s against the vendor's " << FormatFixed(t_vendor, 2) << " s for the same lines.";
    rep.rows.push_back(Row("pid_vs_i", "vendor PID / tuned I: min of (RMS image height error ratio, maximum force ratio)", "ratio",
                           NAN, ratio, "> 1", n.str()));
    rep.rows.push_back(Row("pid_vs_i_height_ratio", "RMS image height error, vendor PID / tuned I", "ratio", NAN, hv / ht, "", ""));
    rep.rows.push_back(Row("pid_vs_i_force_ratio", "maximum contact force, vendor PID / tuned I", "ratio", NAN, fv / ft, "", ""));
    rep.rows.push_back(Row("pid_vs_i_height_nm", "RMS image height error, vendor PID (tuned I in the note)", "nm", NAN, hv * 1e9, "",
                           "tuned I " + FormatFixed(ht * 1e9, 2) + " nm"));
    rep.rows.push_back(Row("pid_vs_i_force_nN", "maximum contact force, vendor PID (tuned I in the note)", "nN", NAN, fv * 1e9, "",
                           "tuned I " + FormatFixed(ft * 1e9, 2) + " nN"));
    rep.rows.push_back(Row("pid_vs_i_step_height_pct", "step height error in the image (plateau means), vendor PID", "%", NAN,
                           100 * std::fabs(rv->r.steps[kTrace].height_rel_error), "",
                           "tuned I " + FormatFixed(100 * std::fabs(rt->r.steps[kTrace].height_rel_error), 3) + " %"));
    rep.rows.push_back(Row("pid_vs_i_contact_losses", "contact losses, vendor PID (tuned I in the note)", "count", NAN,
                           static_cast<double>(rv->r.contact_losses), "",
                           "tuned I " + std::to_string(rt->r.contact_losses) + " (" + FormatFixed(rt->r.contact_lost_s * 1e3, 1) + " ms)"));
    rep.rows.push_back(Row("pid_vs_i_pull_off_V", "pull-off deflection y_po (6.5 step 2), relative to the free baseline", "V",
                           -0.42, y_po, "", ""));
    rep.rows.push_back(Row("pid_vs_i_v_max", "tuned I: upper scan speed (6.25, steepest slope at 20 deg)", "um/s", 307,
                           range->v_max_m_s * 1e6, "", "ki " + FormatFixed(pid.ki_bisection, 0) + " 1/s (thesis 4600)"));
    rep.rows.push_back(Row("pid_vs_i_v_min", "tuned I: lower scan speed (6.26, 4 R_p f)", "um/s", 9.2, range->v_min_m_s * 1e6, "",
                           "f = Su -3 dB bandwidth " + FormatFixed(pid.w3db_bisection_hz, 0) + " Hz (thesis 115 Hz)"));
    rep.rows.push_back(Row("pid_vs_i_2hz_height_ratio", "RMS image height error, vendor PID / tuned I at the thesis's 2 Hz (outside our range)",
                           "ratio", NAN, hv / h2, "",
                           "tuned I at 40 um/s: " + FormatFixed(h2 * 1e9, 1) + " nm, " + std::to_string(r2->r.contact_losses) +
                               " contact losses (" + FormatFixed(r2->r.contact_lost_s * 1e3, 0) + " ms): its ramp error v cot(a_p)/(ki k_zp) "
                               "exceeds the margin to pull-off"));
    rep.rows.push_back(Row("pid_vs_i_same_speed_height_ratio", "RMS image height error, vendor PID / tuned I, both at the tuned I's speed",
                           "ratio", NAN, hvs / ht, "",
                           "vendor PID at " + FormatFixed(v_tuned_um_s, 1) + " um/s: " + FormatFixed(hvs * 1e9, 1) + " nm, maximum force " +
                               FormatFixed(rvs->r.max_force_N * 1e9, 1) + " nN"));
    rep.details["pid_vs_i"] = {{"vendor", rv->r.summary}, {"tuned_i", rt->r.summary}};
    Figure f;
    f.title = "Vendor PID (4 Hz, 1 V set-point) vs tuned I (6.5: " + FormatFixed(line_hz, 2) +
              " Hz, 0.02 V): height image - truth, middle line";
    Panel p;
    p.xlabel = "x (um)";
    p.ylabel = "nm";
    const int row = rv->r.images[kTrace][kHeightVz].ny / 2;
    p.series = {MkSeries("vendor PID", RowX(rv->r.images[kTrace][kHeightVz]), HeightErrRow(*rv, kTrace, row), "#d62728"),
                MkSeries("tuned I", RowX(rt->r.images[kTrace][kHeightVz]), HeightErrRow(*rt, kTrace, row), "#1f77b4")};
    f.panels = {p};
    rep.figures.push_back({"pid_vs_i.svg", f});
  }

  // ---- Item 4a: feedforward ----------------------------------------------------------------
  if (Wanted(o, "ff")) {
    Figure f;
    f.title = "Retrace set-point error with and without feedforward (I, 6 dB margin), middle line";
    struct FfCase { std::string id, label; Json sample; double speed; };
    const std::vector<FfCase> cases = {
        {"feedforward", "sinusoidal grating 100 nm, 2 um pitch, 10 um/s", Json{{"builtin", "grating_sin"}}, 10.0},
        {"feedforward_steps", "530 nm steps, 10 um/s", SampleSteps(530, -2.5), 10.0}};
    for (const auto& c : cases) {
      JobSpec js;
      js.sample = c.sample;
      js.size_um = 10;
      js.lines = o.quick ? 2 : 4;
      js.pixels = 512;
      js.speed_um_s = c.speed;
      js.seed = o.seed;
      js.controller = i6;
      auto r0 = RunJob(js, v, "ff off " + c.id);
      if (!r0.ok()) return r0.status();
      js.options = {{"feedforward", true}};
      auto r1 = RunJob(js, v, "ff on " + c.id);
      if (!r1.ok()) return r1.status();
      const double e0 = r0->MaxErrA(kRetrace), e1 = r1->MaxErrA(kRetrace);
      const bool main = c.id == "feedforward";
      rep.rows.push_back(Row(c.id, "retrace maximum set-point error without / with feedforward, " + c.label, "ratio", NAN,
                             e0 / e1, main ? ">= 2" : "",
                             "without " + FormatFixed(e0, 1) + " A, with " + FormatFixed(e1, 1) +
                                 " A. The thesis states no number (6.6: useful when the trace response is well behaved)." +
                                 (main ? "" : " Sharp edges have content near the crossover, where the replay cannot help "
                                              "(error S (1 - conj T) d).")));
      rep.details[c.id] = {{"without", r0->r.summary}, {"with", r1->r.summary}};
      Panel p;
      p.title = c.label;
      p.xlabel = "x (um)";
      p.ylabel = "set-point error (A)";
      const int row = r0->r.images[kRetrace][kError].ny / 2;
      const double toA = 1e10 / r0->spm;
      p.series = {MkSeries("without feedforward", RowX(r0->r.images[kRetrace][kError]), RowOf(r0->r.images[kRetrace][kError], row, toA), "#d62728"),
                  MkSeries("with feedforward", RowX(r1->r.images[kRetrace][kError]), RowOf(r1->r.images[kRetrace][kError], row, toA), "#1f77b4")};
      f.panels.push_back(p);
    }
    rep.figures.push_back({"feedforward.svg", f});
  }

  // ---- Item 4b: variable scan speed --------------------------------------------------------
  if (Wanted(o, "vs")) {
    JobSpec js;
    js.sample = SampleSteps(530, -2.5);
    js.size_um = 10;
    js.lines = o.quick ? 4 : 16;
    js.pixels = 256;
    js.speed_um_s = 30;
    js.seed = o.seed;
    js.controller = i6;
    js.options = {{"variable_speed", true}};
    auto rv = RunJob(js, v, "variable speed");
    if (!rv.ok()) return rv.status();
    // Mean speed = distance / moving time (harmonic mean of the pass speeds): the constant-speed
    // scan of that speed covers the raster in the variable scan's moving time, so the scan-time
    // difference is the holds' (thesis 6.7: 1 + line_rate (dt1 + dt2)).
    double inv = 0;
    for (double s : rv->r.pass_speeds_m_s) inv += 1.0 / s;
    const double mean = rv->r.pass_speeds_m_s.empty() ? js.speed_um_s * 1e-6 : rv->r.pass_speeds_m_s.size() / inv;
    JobSpec jc = js;
    jc.options = Json::object();
    jc.speed_um_s = mean * 1e6;
    auto rc = RunJob(jc, v, "constant speed (same mean)");
    if (!rc.ok()) return rc.status();
    const double overhead = rc->r.scan_time_s > 0 ? rv->r.scan_time_s / rc->r.scan_time_s - 1.0 : 0.0;
    const double ev = rv->MaxErrAllA(), ec = rc->MaxErrAllA();
    rep.rows.push_back(Row("variable_speed", "variable-speed scan-time overhead (holds dt1 + dt2 per line)", "%", 2.0,
                           100 * overhead, "< 2",
                           "thesis: under 2 % of a 3-minute image; ours " + FormatFixed(100 * overhead, 2) + " % at mean speed " +
                               FormatFixed(mean * 1e6, 1) + " um/s (" + std::to_string(js.lines) + " lines of 10 um)"));
    rep.rows.push_back(Row("variable_speed_error", "maximum set-point error, constant speed / variable speed (same mean speed)",
                           "ratio", NAN, ec / ev, "",
                           "variable " + FormatFixed(ev, 1) + " A vs constant " + FormatFixed(ec, 1) + " A at " +
                               FormatFixed(mean * 1e6, 1) + " um/s; the thesis states no number"));
    rep.details["variable_speed"] = {{"variable", rv->r.summary}, {"constant", rc->r.summary}, {"mean_speed_um_s", mean * 1e6}};
    Figure f;
    f.title = "Variable speed (6.7): speed per pass and the set-point error";
    Panel p;
    p.xlabel = "pass";
    p.ylabel = "speed (um/s)";
    std::vector<double> xi, sv;
    for (size_t i = 0; i < rv->r.pass_speeds_m_s.size(); ++i) {
      xi.push_back(static_cast<double>(i));
      sv.push_back(rv->r.pass_speeds_m_s[i] * 1e6);
    }
    p.series = {MkSeries("variable speed", xi, sv, "#1f77b4")};
    p.hlines = {mean * 1e6};
    Panel pe;
    pe.xlabel = "x (um)";
    pe.ylabel = "trace set-point error (A), middle line";
    const int row = rv->r.images[kTrace][kError].ny / 2;
    const double toA = 1e10 / rv->spm;
    pe.series = {MkSeries("variable speed", RowX(rv->r.images[kTrace][kError]), RowOf(rv->r.images[kTrace][kError], row, toA), "#1f77b4"),
                 MkSeries("constant speed", RowX(rc->r.images[kTrace][kError]), RowOf(rc->r.images[kTrace][kError], row, toA), "#d62728", true)};
    f.panels = {p, pe};
    rep.figures.push_back({"variable_speed.svg", f});
  }
  rep.seconds = Now() - t_start;
  return rep;
}

// ---------------------------------------------------------------------------------------------
namespace {
std::string Cell(double x) {
  if (!std::isfinite(x)) return "-";
  const double a = std::fabs(x);
  return a >= 100 ? FormatFixed(x, 1) : a >= 10 ? FormatFixed(x, 2) : FormatNumber(x, 3);
}
const char* kRequired[] = {"raoc_vs_i_30", "raoc_vs_i_70", "creep_530", "creep_1590", "pid_vs_i", "feedforward", "variable_speed"};
}  // namespace

Json RowsToJson(const Reproduction& r) {
  Json a = Json::array();
  for (const auto& row : r.rows)
    a.push_back(Json{{"id", row.id}, {"quantity", row.quantity}, {"unit", row.unit}, {"thesis", Num(row.thesis)},
                     {"ours", Num(row.ours)}, {"threshold", row.has_threshold ? Json(row.threshold) : Json(nullptr)},
                     {"pass", row.has_threshold ? Json(row.pass) : Json(nullptr)}});
  return a;
}

Status WriteReproduction(const Reproduction& r, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir + "/reproduction", ec);
  if (ec) return Status::Io("cannot create " + dir + "/reproduction: " + ec.message());
  for (const auto& [name, fig] : r.figures) AFM_RETURN_IF_ERROR(WriteSvg(dir + "/reproduction/" + name, fig));
  AFM_RETURN_IF_ERROR(WriteJsonFile(dir + "/reproduction.json", RowsToJson(r)));
  std::ofstream md(dir + "/reproduction.md");
  if (!md) return Status::Io("cannot write " + dir + "/reproduction.md");
  md << "# Reproduction of the thesis's control and scanning results\n\n"
     << "Generated by `afm reproduce" << (r.quick ? " --quick" : "") << "` (" << FormatFixed(r.seconds, 0)
     << " s). Do not edit by hand: rerun the command. Instruments: `thesis-rig` (thesis 6.9.2 plant) and "
        "`thesis-rig-creep` (the same with the thesis's 3rd-order LTI creep, 4.9; `profiles/thesis-rig-creep.json`). "
        "Every run is an `afm-job/1` scan through `afm sim`'s code (Configure, RunSequence, AssembleResult); with creep "
        "compensation the height image is, as in every `afm sim` and instrument image, taken from the command before "
        "the filter (the inner controller's, ActuatorFrame::vz_height_V; z = creep(Gcomp u) ~ u), since the applied "
        "Vz is creep^-1(z) with or without the filter. Errors in A use the PSD sensitivity "
        "(DC gain / k_zp = 2.29 mV/A on thesis-rig). The library is `afm/scan/reproduce.hpp`, the threshold tests "
        "`tests/scan/reproduction_test.cpp` (they run `--quick`: fewer lines, 30 s creep record, slow creep speeds left out).\n\n";
  md << "## Identification (what the controllers were given)\n\n"
     << "No controller number is copied from a profile: each one was identified from a recording of the simulated "
        "instrument.\n\n";
  for (const auto& [what, how] : r.identification) md << "* **" << what << "**: " << how << ".\n";
  md << "\n## Results\n\n"
     << "Rows with an id in bold are the issue's rows; the others give the numbers behind them. Every row is also in "
        "`docs/reproduction.json` (threshold and pass null where the issue states no threshold). `pass` compares ours "
        "with the threshold; `-`: no number.\n\n"
     << "| id | quantity | unit | thesis | ours | threshold | pass |\n|---|---|---|---|---|---|---|\n";
  auto required = [](const std::string& id) {
    for (const char* k : kRequired)
      if (id == k) return true;
    return false;
  };
  for (const auto& row : r.rows) {
    md << "| " << (required(row.id) ? "**" + row.id + "**" : row.id) << " | " << row.quantity << " | " << row.unit << " | "
       << Cell(row.thesis) << " | " << Cell(row.ours) << " | " << (row.has_threshold ? row.threshold : "") << " | "
       << (row.has_threshold ? (row.pass ? "yes" : "**no**") : "") << " |\n";
  }
  md << "\n## Where ours and the thesis differ, and why\n\n";
  for (const auto& row : r.rows)
    if (!row.note.empty()) md << "* `" << row.id << "`" << (row.has_threshold && !row.pass ? " (**threshold not met**)" : "")
                              << ": " << row.note << "\n";
  md << "\n## Plots\n\n";
  for (const auto& [name, fig] : r.figures) md << "* [" << fig.title << "](reproduction/" << name << ")\n";
  md << "\n";
  for (const auto& [name, fig] : r.figures) md << "![" << name << "](reproduction/" << name << ")\n\n";
  return md ? Status::Ok() : Status::Io("write failed: " + dir + "/reproduction.md");
}

}  // namespace afm::scan
