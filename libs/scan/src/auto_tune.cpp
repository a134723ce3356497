// Thesis 6.5 steps 2-5 as one procedure; contract in auto_tune.hpp.
#include "afm/scan/auto_tune.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <filesystem>

#include "afm/core/validate.hpp"
#include "afm/recording/recording.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/approach_run.hpp"
#include "afm/scan/sim.hpp"
#include "afm/tune/curve_file.hpp"

namespace afm::scan {

Result<ExperimentRecord> ReadExperimentRecord(const std::string& sidecar) {
  // Only the signals are read: the recording's nominal (the job's profile, physical ones too) is
  // replaced by a unit gain, which the doctor would need to be linear and this procedure ignores.
  auto doc = ReadJsonFile(sidecar);
  if (!doc.ok()) return doc.status();
  if (!doc->is_object()) return Status::InvalidArgument(sidecar + ": not a recording sidecar");
  (*doc)["nominal"] = Json{{"gain", 1.0}};
  auto r = recording::ParseRecording(*doc, std::filesystem::path(sidecar).parent_path().string(), sidecar, {"r_V"});
  if (!r.ok()) return r.status();
  ExperimentRecord er;
  er.sample_rate_hz = r->sample_rate_hz;
  er.vz_V = std::move(r->u);
  er.psd_V = std::move(r->y);
  er.r_V = std::move(r->extra[0]);
  return er;
}

namespace {
// Steps 3 (the modes) and 4-5 (the bisection, set-point, speeds) from g.frf and g.approach.
Result<GainProcedureResult> SelectFromFrf(GainProcedureResult g, double setpoint_defl_V, double k_zp_m_per_V, const Job& job,
                                          const GainProcedureOptions& o) {
  control::Frf frf = FrfWithDcGain(g.frf, g.approach.slope);
  auto modes = FirstModesOf(g.frf, g.approach.slope);
  if (!modes.ok()) return modes.status().WithPrefix("frf");
  g.modes = *modes;
  tune::GainInputs& in = g.inputs;
  in.frf = std::move(frf);
  in.frf_kind = control::FrfKind::kSampled;
  in.dc_gain_V_per_V = g.approach.slope;
  in.f_r1_hz = std::isfinite(o.air_f_r1_hz) ? o.air_f_r1_hz : modes->f_r1_hz;  // step 1's w_r1 when it ran
  in.f_z1_hz = modes->f_z1_hz;
  in.pull_off_V = std::min(0.0, g.approach.pull_off_y);
  in.noise_pp_V = g.approach.noise_pp;
  if (!o.smallest_setpoint) in.setpoint_V = setpoint_defl_V;
  // The bound is applied to the measured FRF, whose |G| carries a random error (Bendat & Piersol:
  // sqrt(1 - coh) / (sqrt(coh) sqrt(2 n_d)) per bin, n_d Welch segments): the procedure requires
  // |Su| < delta / (DCgain (1 + 2 e)) with e the median of it over [w0 / 2, 2 w0] (two standard
  // errors), and the gain margin by 20 log10(1 + 2 e) dB more, so that the gain meets the bounds
  // on the instrument, not only on its estimate.
  {
    const double w0 = std::min(modes->f_r1_hz, modes->f_z1_hz);
    std::vector<double> eps;
    for (size_t i = 0; i < g.frf.f_hz.size(); ++i) {
      if (g.frf.f_hz[i] < w0 / 2 || g.frf.f_hz[i] > 2 * w0) continue;
      eps.push_back(FrfRandomError(g.frf.coherence[i], g.frf.segments));
    }
    if (!eps.empty()) {
      std::nth_element(eps.begin(), eps.begin() + eps.size() / 2, eps.end());
      g.frf_random_error = eps[eps.size() / 2];
    }
  }
  // The FRF's calibration against the approach: its fitted DC gain and the approach's slope
  // measure one quantity in two experiments; their relative difference bounds the FRF's bias.
  if (modes->fitted && g.approach.slope > 0) g.frf_random_error += std::fabs(modes->fit_dc_gain_V_per_V / g.approach.slope - 1.0) / 2.0;
  in.delta = o.delta / (1.0 + 2.0 * g.frf_random_error);
  in.min_gain_margin_db = tune::GainInputs{}.min_gain_margin_db + 20.0 * std::log10(1.0 + 2.0 * g.frf_random_error);
  in.tip_radius_m = job.tip.radius_m;
  in.tip_half_angle_rad = job.tip.half_angle_deg * 3.14159265358979323846 / 180.0;
  in.k_zp_m_per_V = k_zp_m_per_V;
  auto sel = tune::SelectIGain(in);
  if (!sel.ok()) return sel.status();
  g.selection = *sel;
  return g;
}
}  // namespace

Result<GainProcedureResult> SelectFromMeasurements(const tune::ForceCurveAnalysis& approach, const ExperimentRecord& rec,
                                                   const InjectionSpec& spec, const Job& job, const GainProcedureOptions& o) {
  GainProcedureResult g;
  g.approach = approach;
  // Contact lost during the experiment: the measured deflection (PSD minus the engage's free
  // baseline) reached the pull-off level the approach measured.
  if (approach.adhesion && !rec.psd_V.empty()) {
    const double lowest = *std::min_element(rec.psd_V.begin(), rec.psd_V.end()) - rec.sequence.engage.baseline_V;
    if (lowest <= 0.9 * approach.pull_off_y)
      return Status::FailedPrecondition("contact lost during the experiment: the deflection reached " + FormatFixed(lowest, 3) +
                                        " V against the pull-off at " + FormatFixed(approach.pull_off_y, 3) +
                                        " V (lower injection.amplitude_V or raise the set-point); the probe is retracted");
  }
  g.frf = FrfFromInjection(rec, spec.f_min_hz, spec.f_max_hz);
  std::vector<double> coh;
  for (size_t i = 0; i < g.frf.f_hz.size(); ++i)
    if (g.frf.f_hz[i] <= 2000) coh.push_back(g.frf.coherence[i]);
  if (coh.size() < 8) return Status::FailedPrecondition("frf: fewer than 8 FRF bins below 2 kHz (widen the injection band)");
  std::nth_element(coh.begin(), coh.begin() + coh.size() / 2, coh.end());
  g.coherence_median = coh[coh.size() / 2];
  if (!(g.coherence_median >= 0.8))
    return Status::FailedPrecondition("SNR too low: the median coherence of perturbation and PSD below 2 kHz is " +
                                      FormatFixed(g.coherence_median, 3) +
                                      " (needs 0.8; raise injection.amplitude_V or injection.duration_s); the probe is retracted");
  return SelectFromFrf(std::move(g), rec.sequence.setpoint_defl_V, rec.sequence.k_zp_m_per_V, job, o);
}

Json GainProcedureResult::ToJson() const {
  Json j;
  j["schema"] = "afm-gain/1";
  j["approach"] = approach.ToJson();
  // The thesis's names (6.5 step 2), as TUNE_APPROACH reports them.
  j["approach"]["dc_gain_V_per_V"] = approach.slope;
  j["approach"]["pull_off_V"] = approach.pull_off_y;
  j["approach"]["noise_pp_V"] = approach.noise_pp;
  j["approach"]["noise_rms_V"] = approach.noise_rms;
  j["frf"] = {{"f_r1_hz", modes.f_r1_hz},
              {"f_z1_hz", modes.f_z1_hz},
              {"peak_hz", modes.peak_hz},
              {"notch_hz", modes.notch_hz},
              {"pair_fitted", modes.fitted},
              {"zeta_r1", modes.zeta_r1},
              {"zeta_z1", modes.zeta_z1},
              {"peak_V_per_V", modes.peak_V_per_V},
              {"notch_V_per_V", modes.notch_V_per_V},
              {"median_V_per_V", modes.median_V_per_V},
              {"bins", frf.f_hz.size()},
              {"segments", frf.segments},
              {"median_coherence_below_2khz", coherence_median}};
  if (open_loop_frf) j["frf"]["experiment"] = "open_loop";  // 6.5 step 3 at the set-point (else the closed-loop injection)
  j["inputs"] = {{"dc_gain_V_per_V", inputs.dc_gain_V_per_V},
                 {"pull_off_V", inputs.pull_off_V},
                 {"noise_pp_V", inputs.noise_pp_V},
                 {"f_r1_hz", inputs.f_r1_hz},
                 {"f_r1_from", air.is_null() ? "frf" : "air"},
                 {"f_z1_hz", inputs.f_z1_hz},
                 {"delta", inputs.delta},
                 {"min_gain_margin_db", inputs.min_gain_margin_db},
                 {"frf_random_error", frf_random_error},
                 {"k_zp_nm_per_V", inputs.k_zp_m_per_V * 1e9},
                 {"tip_radius_nm", inputs.tip_radius_m * 1e9},
                 {"tip_half_angle_deg", inputs.tip_half_angle_rad * 180.0 / 3.14159265358979323846}};
  j["selection"] = selection.ToJson();
  j["ki_per_s"] = selection.ki_per_s;
  j["w3db_hz"] = selection.w3db_hz;
  j["setpoint_V"] = selection.setpoint_V;
  j["v_min_um_s"] = selection.v_min_m_s * 1e6;
  j["v_max_um_s"] = selection.v_max_m_s * 1e6;
  if (!air.is_null()) j["air"] = air;
  return j;
}

control::Frf FrfWithDcGain(const MeasuredFrf& m, double dc_gain_V_per_V) {
  control::Frf frf;
  if (!m.f_hz.empty() && m.f_hz.front() > 1.0) {
    frf.f_hz.push_back(1.0);
    frf.h.push_back(dc_gain_V_per_V);
  }
  for (size_t i = 0; i < m.f_hz.size(); ++i) {
    frf.f_hz.push_back(m.f_hz[i]);
    frf.h.push_back(std::polar(m.mag[i], m.phase_deg[i] * 3.14159265358979323846 / 180.0));
  }
  return frf;
}

Result<tune::FrfModes> FirstModesOf(const MeasuredFrf& m, double dc_gain_V_per_V) {
  const control::Frf frf = FrfWithDcGain(m, dc_gain_V_per_V);
  std::vector<double> coherence(frf.f_hz.size() - m.coherence.size(), 1.0);
  coherence.insert(coherence.end(), m.coherence.begin(), m.coherence.end());
  return tune::FitFirstModes(frf, coherence, dc_gain_V_per_V);
}

Result<MeasuredApproach> MeasureApproach(const Job& job, const std::string& dir) {
  auto s1 = Configure(job);
  if (!s1.ok()) return s1.status();
  auto ap = RunApproachCurve(*s1, dir);
  if (!ap.ok()) return ap.status();
  if (!ap->triggered) return Status::FailedPrecondition("approach: the set-point was not reached");
  auto curve = tune::ReadForceCurveFile(ap->csv);
  if (!curve.ok()) return curve.status();
  auto a = tune::AnalyzeForceCurve(*curve);
  if (!a.ok()) return a.status().WithPrefix("approach");
  return MeasuredApproach{*a, ap->seconds};
}

Result<GainProcedureResult> SelectFromOpenLoop(const OpenLoopFrfResult& ol, const Job& job, const GainProcedureOptions& o) {
  GainProcedureResult g;
  g.approach = ol.approach;
  g.frf = ol.frf;
  g.coherence_median = ol.rounds.empty() ? 0.0 : ol.rounds.back().coherence_median;
  g.open_loop_frf = true;
  auto r = SelectFromFrf(std::move(g), ol.setpoint_defl_V, ol.k_zp_m_per_V, job, o);
  if (r.ok()) r->instrument_s = ol.instrument_s;
  return r;
}

Result<GainProcedureResult> RunGainProcedure(const Job& job, const Json& injection, const GainProcedureOptions& opt,
                                             const std::string& dir) {
  GainProcedureOptions o = opt;
  Json air_report;
  double air_s = 0;
  if (o.air) {  // step 1: the first bending resonance out of contact
    auto a = RunAirProcedure(job, o.air_injection, dir + "/air");
    if (!a.ok()) return a.status().WithPrefix("air");
    o.air_f_r1_hz = a->air.f_r1_hz;
    air_report = a->ToJson();
    air_report.erase("frf");
    air_s = a->instrument_s;
  }
  auto with_air = [&](Result<GainProcedureResult> r) {
    if (r.ok() && o.air) {
      r->air = air_report;
      r->instrument_s += air_s;
    }
    return r;
  };
  if (o.open_loop_frf) {
    auto ol = RunOpenLoopFrf(job, injection, o.open_loop, dir);
    if (!ol.ok()) return ol.status();
    return with_air(SelectFromOpenLoop(*ol, job, o));
  }
  auto m = MeasureApproach(job, dir);
  if (!m.ok()) return m.status();
  const tune::ForceCurveAnalysis* a = &m->analysis;
  auto spec = InjectionSpec::FromJson(GainProcedureInjection(injection), "injection");
  if (!spec.ok()) return spec.status();
  auto s2 = Configure(job);
  if (!s2.ok()) return s2.status();
  auto rec = RunInjectionExperiment(*s2, *spec, ExperimentOptions{});
  if (!rec.ok()) return rec.status();
  auto sidecar = WriteExperimentRecording(*rec, *spec, job, "gain", dir + "/frf");
  if (!sidecar.ok()) return sidecar.status();
  auto er = ReadExperimentRecord(*sidecar);
  if (!er.ok()) return er.status();
  er->sequence = rec->sequence;
  auto g = SelectFromMeasurements(*a, *er, *spec, job, o);
  if (!g.ok()) return g;
  g->instrument_s = m->seconds + static_cast<double>(rec->sequence.samples) / rec->sample_rate_hz;
  return with_air(std::move(g));
}

Json AutoTuneExperimentJob(const Job& job) {
  Json doc = job.doc;
  if (doc.is_object()) doc.erase("auto_tune");
  return doc;
}

Json AutoTuneGainRequest(const Job& job) {
  Json req{{"job", AutoTuneExperimentJob(job)},
           {"delta", job.auto_tune.delta},
           {"setpoint", "job"},
           {"frf", job.auto_tune.open_loop_frf ? "open_loop" : "closed_loop"}};
  if (job.auto_tune.injection.is_object() && !job.auto_tune.injection.empty()) req["injection"] = job.auto_tune.injection;
  if (job.auto_tune.air) req["air"] = true;
  return req;
}

Result<Job> TunedJob(const Job& job, const Json& gain_report, const PathPolicy* files) {
  auto positive = [&](const char* k, double* out) {
    const Json* v = gain_report.is_object() && gain_report.contains(k) ? &gain_report[k] : nullptr;
    if (v == nullptr || !v->is_number() || !std::isfinite(v->get<double>()) || !(v->get<double>() > 0))
      return Status::FailedPrecondition(std::string("auto_tune: the procedure's report has no finite positive ") + k);
    *out = v->get<double>();
    return Status::Ok();
  };
  double ki = 0, v_min = 0, v_max = 0;
  AFM_RETURN_IF_ERROR(positive("ki_per_s", &ki));
  AFM_RETURN_IF_ERROR(positive("v_min_um_s", &v_min));
  AFM_RETURN_IF_ERROR(positive("v_max_um_s", &v_max));
  const AutoTuneParams& p = job.auto_tune;
  Json doc = AutoTuneExperimentJob(job);
  doc["controller"] = Json{{"name", "i"}, {"params", {{"ki", ki}}}};
  Json applied{{"controller", doc["controller"]},
               {"ki_per_s", ki},
               {"v_min_um_s", v_min},
               {"v_max_um_s", v_max},
               {"speed", p.tuned_speed ? "tuned" : "job"},
               {"speed_fraction", p.speed_fraction}};
  if (p.tuned_speed) {
    if (v_min > v_max)
      return Status::FailedPrecondition("auto_tune: no scan speed is both fast enough for the noise (v_min " + FormatNumber(v_min) +
                                        " um/s, 6.26) and slow enough for the loop (v_max " + FormatNumber(v_max) +
                                        " um/s, 6.25); raise the set-point or use auto_tune.speed \"job\"");
    const double v = std::clamp(p.speed_fraction * v_max, v_min, v_max);
    doc["scan"].erase("line_rate_hz");
    doc["scan"]["speed_um_s"] = v;
    applied["speed_um_s"] = v;
  } else {
    applied["speed_um_s"] = job.scan.trace_speed() * 1e6;
  }
  auto tuned = Job::FromJson(doc, "job", files);
  if (!tuned.ok()) return tuned.status().WithPrefix("auto_tune: the tuned job");
  tuned->auto_tune_report = Json{{"schema", "afm-auto-tune/1"}, {"applied", applied}, {"procedure", gain_report}};
  return tuned;
}

Result<Job> AutoTuneInProcess(const Job& job, const std::string& dir) {
  auto base = Job::FromJson(AutoTuneExperimentJob(job), "job");
  if (!base.ok()) return base.status();
  GainProcedureOptions o;
  o.delta = job.auto_tune.delta;
  o.open_loop_frf = job.auto_tune.open_loop_frf;
  o.air = job.auto_tune.air;
  auto g = RunGainProcedure(*base, job.auto_tune.injection, o, dir);
  if (!g.ok()) return g.status().WithPrefix("auto_tune");
  Json report = g->ToJson();
  report["instrument_s"] = g->instrument_s;
  return TunedJob(job, report);
}

}  // namespace afm::scan
