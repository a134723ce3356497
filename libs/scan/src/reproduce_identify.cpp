// Identification (thesis 6.5 step 3, 5.2.3): IdentifyPlant, IdentifyCreep (contracts in
// reproduce.hpp) and the plant identification the reproduction items start from.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "afm/control/series.hpp"
#include "afm/core/rng.hpp"
#include "afm/scan/reproduce.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"
#include "afm/tune/pair_fit.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan {

using repro::cdd;
using tune::PairModel;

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
    if (f >= 5 && f <= 30) {
      dc += id.frf.h[i].real();
      ++ndc;
    }
    if (f >= 50 && f <= 2000 && (ipk == 0 || std::abs(id.frf.h[i]) > std::abs(id.frf.h[ipk]))) ipk = i;
  }
  if (ndc == 0 || ipk == 0) return Status::FailedPrecondition("identify plant: FRF too coarse (no bins in 5-30 Hz or 50 Hz-2 kHz)");
  dc /= ndc;
  for (size_t i = ipk + 1; i < id.frf.f_hz.size() && id.frf.f_hz[i] <= 2.5 * id.frf.f_hz[ipk]; ++i)
    if (inotch == 0 || std::abs(id.frf.h[i]) < std::abs(id.frf.h[inotch])) inotch = i;
  if (inotch == 0) return Status::FailedPrecondition("identify plant: no zero pair found above the first resonance");
  const double fpk = id.frf.f_hz[ipk], fnt = id.frf.f_hz[inotch];
  auto fit = tune::FitFirstPair(id.frf, id.coherence, dc, fpk, fnt);
  if (!fit.ok()) return fit.status().WithPrefix("identify plant");
  id.ch = fit->ch;
  id.fit_rms_rel = fit->fit_rms_rel;
  id.delay_s = fit->delay_s;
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
    if (id.ki_6db * std::abs(rep->L[i]) < 1.0) {
      id.crossover_6db_hz = rep->f_hz[i];
      break;
    }
  control::BisectionOptions bo;
  bo.delta = o.bisection_delta;
  bo.kind = control::FrfKind::kSampled;
  auto bis = control::TuneIGainBisection(id.frf, id.ch.f_r1_hz, id.ch.f_z1_hz, id.ch.dc_gain_V_per_V, bo, lo_opt);
  if (!bis.ok()) return bis.status().WithPrefix("identify plant: 6.5 bisection");
  id.ki_bisection = bis->ki;
  id.w3db_bisection_hz = bis->w3db_hz;
  std::ostringstream m;
  m << "open loop in contact at Vz = " << o.vz_offset_V << " V + white noise " << o.excitation_rms_V * 1e3 << " mV RMS, "
    << o.record_samples << " samples (" << FormatFixed(o.record_samples / fs, 1) << " s); Welch FRF (segments of " << o.segment_length
    << ", " << FormatFixed(fs / o.segment_length, 2) << " Hz); least-squares fit of one pole-zero pair + delay on [20 Hz, "
    << FormatFixed(std::min(1.6 * fnt, 2500.0), 0) << " Hz] (RMS relative misfit " << FormatFixed(id.fit_rms_rel, 3) << ")";
  id.method = m.str();
  return id;
}

// ---------------------------------------------------------------------------------------------
Result<CreepId> IdentifyCreep(const physics::Profile& profile, const CreepIdOptions& o) {
  if (!(o.drift_hold_s >= 0 && o.drift_hold_s <= 3600)) return Status::InvalidArgument("identify creep: drift_hold_s out of [0, 3600] s");
  auto plant = physics::CreatePlant(profile, nullptr);
  if (!plant.ok()) return plant.status().WithPrefix("identify creep");
  physics::Plant& pl = **plant;
  pl.Reset(o.seed);
  (void)pl.Preset(o.vz_before_V, true);  // a plant without a preset starts at rest at Vz = 0
  const double dt = pl.sample_period_s();
  const int block = std::max(1, static_cast<int>(std::lround(1e-3 / dt)));  // 1 kHz record
  // The step follows the drift hold (at least 0.1 s of baseline without one).
  const double t_step = std::max(0.1, o.drift_hold_s);
  const long n = static_cast<long>((t_step + o.record_s) / dt);
  physics::PlantInput in;
  physics::PlantOutput out;
  CreepId id;
  id.t_step_s = t_step;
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
  // Drift: least-squares line through the hold's means (before the step, 2 ms margin), removed
  // from the whole record as psd - rate (t - t_step). What the hold cannot see (creep slower than
  // the record, drift that is not a line) stays in the data and in the fit, as on an instrument.
  if (o.drift_hold_s > 0) {
    double s1 = 0, st = 0, sz = 0, stt = 0, stz = 0;
    for (size_t i = 0; i < id.t_s.size() && id.t_s[i] < t_step - 2e-3; ++i) {
      s1 += 1;
      st += id.t_s[i];
      sz += id.psd_V[i];
      stt += id.t_s[i] * id.t_s[i];
      stz += id.t_s[i] * id.psd_V[i];
    }
    const double den = s1 * stt - st * st;
    if (!(s1 >= 10 && den > 0)) return Status::InvalidArgument("identify creep: drift hold too short (< 10 ms)");
    id.drift_V_per_s = (s1 * stz - st * sz) / den;
    for (size_t i = 0; i < id.t_s.size(); ++i) id.psd_V[i] -= id.drift_V_per_s * (id.t_s[i] - t_step);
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
  // Misfit from 0.1 s: past the fast dynamics (5 time constants of thesis-rig's 380 Hz, zeta 0.02
  // mode, 21 ms), which the creep model does not describe.
  constexpr double kMisfitFrom = 0.1;
  for (size_t i = 0; i < id.t_s.size(); ++i) {
    const double t = id.t_s[i];
    id.fit_V.push_back(t < t_step ? fit->initial_value : fit->initial_value + fit->final_value * id.model.StepResponse(t - t_step));
    if (t >= t_step + std::max(o.fit_start_s, kMisfitFrom) && t <= t_step + 1.0)
      id.misfit_first_second_rel = std::max(id.misfit_first_second_rel, std::fabs(id.fit_V[i] - id.psd_V[i]) / std::fabs(fit->final_value));
  }
  std::ostringstream m;
  m << "open-loop Vz step " << o.vz_before_V << " -> " << o.vz_before_V + o.vz_step_V << " V in contact";
  if (o.drift_hold_s > 0)
    m << " after a " << FormatNumber(o.drift_hold_s, 3) << " s hold (drift estimated from it: " << FormatNumber(id.drift_V_per_s * 1e3, 3)
      << " mV/s, removed from the record)";
  m << ", PSD recorded " << o.record_s << " s at 60 kHz, block-averaged to 1 kHz; physics::FitCreepLti order " << o.order << " from "
    << o.fit_start_s * 1e3 << " ms after the step (RMS residual " << FormatNumber(id.rms_residual_V * 1e3, 2)
    << " mV; largest misfit from 0.1 s to 1 s after the step " << FormatFixed(100 * id.misfit_first_second_rel, 2) << " % of the step)";
  id.method = m.str();
  return id;
}

namespace repro {

Status ReproContext::Identify() {
  PlantIdOptions pio;
  pio.seed = o.seed;
  if (o.quick) {
    pio.record_samples = 1 << 20;
  }
  const bool need_plant = Wanted(o, "raoc") || Wanted(o, "pid") || Wanted(o, "ff") || Wanted(o, "vs") || Wanted(o, "creep");
  if (need_plant) {
    const double t0 = Now();
    auto r = IdentifyPlant(prof, pio);
    if (!r.ok()) return r.status();
    pid = std::move(*r);
    if (v) std::fprintf(stderr, "identify plant: %.1f s\n", Now() - t0);
    std::ostringstream m;
    m << pid.method << ": DC gain " << FormatFixed(pid.ch.dc_gain_V_per_V, 4) << " V/V, f_r1 " << FormatFixed(pid.ch.f_r1_hz, 1)
      << " Hz (zeta " << FormatFixed(pid.ch.zeta_r1, 4) << "), f_z1 " << FormatFixed(pid.ch.f_z1_hz, 1) << " Hz (zeta "
      << FormatFixed(pid.ch.zeta_z1, 4) << "), delay " << FormatFixed(pid.delay_s * 1e6, 1) << " us; highest I gain with 6 dB gain margin "
      << FormatFixed(pid.ki_6db, 1) << " 1/s (crossover " << FormatFixed(pid.crossover_6db_hz, 1)
      << " Hz); thesis 6.5 bisection (delta 0.4) ki " << FormatFixed(pid.ki_bisection, 1) << " 1/s (Su -3 dB "
      << FormatFixed(pid.w3db_bisection_hz, 1) << " Hz)";
    rep.identification.push_back({"thesis-rig plant (thesis 6.5 step 3; 6.9.1 characteristics)", m.str()});
    rep.details["identification"]["plant"] = {{"dc_gain_V_per_V", pid.ch.dc_gain_V_per_V},
                                              {"f_r1_hz", pid.ch.f_r1_hz},
                                              {"zeta_r1", pid.ch.zeta_r1},
                                              {"f_z1_hz", pid.ch.f_z1_hz},
                                              {"zeta_z1", pid.ch.zeta_z1},
                                              {"delay_s", pid.delay_s},
                                              {"fit_rms_rel", pid.fit_rms_rel},
                                              {"ki_6db_per_s", pid.ki_6db},
                                              {"crossover_6db_hz", pid.crossover_6db_hz},
                                              {"ki_bisection_per_s", pid.ki_bisection},
                                              {"w3db_bisection_hz", pid.w3db_bisection_hz},
                                              {"method", pid.method}};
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
    const double q[6] = {std::log(pid.ch.dc_gain_V_per_V), std::log(pid.ch.f_r1_hz), pid.ch.zeta_r1,
                         std::log(pid.ch.f_z1_hz),         pid.ch.zeta_z1,           pid.delay_s * 1e6};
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
  i6 = {{"name", "i"}, {"params", {{"ki", pid.ki_6db}}}};
  return Status::Ok();
}

}  // namespace repro
}  // namespace afm::scan
