// Thesis 5.2.3, the creep procedure; contract in creep_procedure.hpp.
#include "afm/scan/creep_procedure.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/validate.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/scan/open_loop_frf.hpp"

namespace afm::scan {

namespace {
constexpr double kRecordRateHz = 1000;  // the records' block means (thesis-like 1 kHz; creep is slower than 20 Hz)

int BlockOf(double fs_hz) { return std::max(1, static_cast<int>(std::lround(fs_hz / kRecordRateHz))); }

// Least-squares slope of y over t (both non-empty, equal length); 0 when t does not vary.
double Slope(const std::vector<double>& t, const std::vector<double>& y) {
  double s1 = 0, st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    s1 += 1;
    st += t[i];
    sy += y[i];
    stt += t[i] * t[i];
    sty += t[i] * y[i];
  }
  const double den = s1 * stt - st * st;
  return den > 0 ? (s1 * sty - st * sy) / den : 0.0;
}

// The rows' times from the record's start: row i is the mean of samples i B .. i B + B - 1 (B =
// fs / the record's rate), centred at (i B + (B - 1) / 2) / fs; the file's time column is not needed.
std::vector<double> RowTimes(const ExperimentRecord& r, double fs_hz) {
  std::vector<double> t(r.psd_V.size());
  const double B = fs_hz / r.sample_rate_hz;
  for (size_t i = 0; i < t.size(); ++i) t[i] = (static_cast<double>(i) * B + 0.5 * (B - 1.0)) / fs_hz;
  return t;
}

Status ContactKept(const tune::ForceCurveAnalysis& a, const ExperimentRecord& rec, const char* which) {
  if (rec.psd_V.empty()) return Status::FailedPrecondition(std::string("creep: the ") + which + " record has no samples");
  const double lowest = *std::min_element(rec.psd_V.begin(), rec.psd_V.end()) - rec.sequence.engage.baseline_V;
  const double pull_off = a.adhesion ? std::min(0.0, a.pull_off_y) : 0.0;
  if (lowest <= 0.9 * pull_off)
    return Status::FailedPrecondition(std::string("contact lost during the experiment: in the ") + which +
                                      " record the deflection reached " + FormatFixed(lowest, 4) + " V against the pull-off at " +
                                      FormatFixed(pull_off, 4) + " V (raise the job's set-point); the probe is retracted");
  return Status::Ok();
}
}  // namespace

bool CreepProcedureOptions::IsValid(std::string* why) const {
  auto bad = [&](const char* f, const char* range) {
    if (why) *why = std::string(f) + ": out of range (allowed " + range + ")";
    return false;
  };
  if (!(snr >= 5 && snr <= 1000)) return bad("snr", "[5, 1000]");
  if (!(min_snr >= 0 && min_snr <= snr)) return bad("min_snr", "[0, snr]");
  if (!(creep_fraction > 0 && creep_fraction < 1)) return bad("creep_fraction", "(0, 1)");
  if (!(ramp_s >= 0 && ramp_s <= 1)) return bad("ramp_s", "[0, 1] s");
  if (!(drift_hold_s >= 0.5 && drift_hold_s <= 600)) return bad("drift_hold_s", "[0.5, 600] s");
  if (!(baseline_s >= 0.1 && baseline_s <= 60)) return bad("baseline_s", "[0.1, 60] s");
  if (!(drift_budget > 0 && drift_budget <= 100)) return bad("drift_budget", "(0, 100]");
  if (!(max_record_s >= 1 && max_record_s <= 600)) return bad("max_record_s", "[min_record_s, 600] s");
  if (!(min_record_s >= 1 && min_record_s <= max_record_s)) return bad("min_record_s", "[1, max_record_s] s");
  if (!(fit_start_s >= 0 && fit_start_s <= 10 && fit_start_s < min_record_s)) return bad("fit_start_s", "[0, 10] s and below min_record_s");
  if (min_order < 1 || min_order > 8) return bad("min_order", "[1, 8]");
  if (max_order < min_order || max_order > 8) return bad("max_order", "[min_order, 8]");
  if (!(rolloff_hz >= 10 && rolloff_hz <= 1e6)) return bad("rolloff_hz", "[10, 1e6] Hz");
  if (!(max_pole_hz >= 0.01 && max_pole_hz <= 1000)) return bad("max_pole_hz", "[0.01, 1000] Hz");
  return true;
}

Result<CreepProcedureOptions> CreepProcedureOptions::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  CreepProcedureOptions o;
  JsonReader r(j, path);
  o.snr = r.number_or("snr", o.snr, 5, 1000);
  o.min_snr = r.number_or("min_snr", o.min_snr, 0, 1000);
  o.creep_fraction = r.number_or("creep_fraction", o.creep_fraction, 1e-6, 0.999999);
  o.ramp_s = r.number_or("ramp_s", o.ramp_s, 0, 1);
  o.drift_hold_s = r.number_or("drift_hold_s", o.drift_hold_s, 0.5, 600);
  o.baseline_s = r.number_or("baseline_s", o.baseline_s, 0.1, 60);
  o.drift_budget = r.number_or("drift_budget", o.drift_budget, 1e-9, 100);
  o.min_record_s = r.number_or("min_record_s", o.min_record_s, 1, 600);
  o.max_record_s = r.number_or("max_record_s", o.max_record_s, 1, 600);
  o.fit_start_s = r.number_or("fit_start_s", o.fit_start_s, 0, 10);
  o.min_order = r.integer_or("min_order", o.min_order, 1, 8);
  o.max_order = r.integer_or("max_order", o.max_order, 1, 8);
  o.rolloff_hz = r.number_or("rolloff_hz", o.rolloff_hz, 10, 1e6);
  o.max_pole_hz = r.number_or("max_pole_hz", o.max_pole_hz, 0.01, 1000);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (std::string why; !o.IsValid(&why)) return Status::InvalidArgument(path + "." + why);
  return o;
}

Json CreepDriftInjection(const CreepProcedureOptions& o, double fs_hz) {
  return Json{{"kind", "hold"}, {"duration_s", o.drift_hold_s}, {"settle_s", 0.0}, {"record_block", BlockOf(fs_hz)}};
}

Json CreepStepInjection(const CreepProcedureOptions& o, double step_V, double record_s, double fs_hz) {
  return Json{{"kind", "step"},
              {"amplitude_V", step_V},
              {"step_at_s", o.baseline_s},
              {"ramp_s", o.ramp_s},
              {"duration_s", std::min(600.0, o.baseline_s + o.ramp_s + record_s)},
              {"settle_s", 0.0},
              {"record_block", BlockOf(fs_hz)}};
}

Json CreepProcedureResult::CreepCompensation(double rolloff_hz) const {
  return Json{{"pole_hz", model.pole_hz}, {"zero_hz", model.zero_hz}, {"rolloff_hz", rolloff_hz}};
}

Json CreepProcedureResult::ToJson(double rolloff_hz) const {
  Json os = Json::array();
  for (const auto& f : orders) {
    Json e{{"order", f.order}, {"ok", f.ok}};
    if (f.ok) {
      e["rms_residual_V"] = f.rms_residual_V;
      e["bic"] = f.bic;
      e["model"] = f.model.ToJson();
    } else {
      e["why"] = f.why;
    }
    os.push_back(e);
  }
  Json j;
  j["schema"] = "afm-creep/1";
  j["approach"] = approach.ToJson();
  j["approach"]["dc_gain_V_per_V"] = approach.slope;
  j["approach"]["pull_off_V"] = approach.pull_off_y;
  j["approach"]["noise_pp_V"] = approach.noise_pp;
  j["setpoint_defl_V"] = setpoint_defl_V;
  j["target_defl_V"] = target_defl_V;
  j["step_V"] = step_V;
  j["step_defl_V"] = step_defl_V;
  j["held_vz_V"] = held_vz_V;
  j["drift"] = {{"rate_V_per_s", drift_V_per_s}, {"rate_m_per_s", drift_m_per_s}, {"rate_A_per_s", drift_m_per_s * 1e10}};
  j["record_s"] = record_s;
  j["expected_creep_V"] = expected_creep_V;
  j["creep_V"] = creep_V;
  j["measured_snr"] = measured_snr;
  j["dc_gain_V_per_V"] = dc_gain_V_per_V;
  j["misfit_first_second_rel"] = misfit_first_second_rel;
  j["orders"] = os;
  j["chosen_order"] = chosen_order;
  j["model"] = model.ToJson();
  j["model"]["fast_fraction"] = model.FastGain();
  j["k_zp_m_per_V"] = k_zp_m_per_V;
  j["instrument_s"] = instrument_s;
  j["injections"] = {{"drift", drift_injection}, {"step", step_injection}};
  j["creep_compensation"] = CreepCompensation(rolloff_hz);
  j["approach_tail_V"] = tail_V;
  j["record"] = {{"t_step_s", t_step_s}, {"t_s", t_s}, {"psd_detrended_V", psd_V}, {"fit_V", fit_V}};
  return j;
}

Result<CreepProcedureResult> CreepFromApproach(const tune::ForceCurveAnalysis& approach, double approach_s, const Job& job,
                                               const CreepProcedureOptions& o, const CreepRecordRunner& run) {
  if (std::string why; !o.IsValid(&why)) return Status::InvalidArgument("creep_options." + why);
  auto setup = Configure(job);
  if (!setup.ok()) return setup.status();
  const double fs = 1.0 / setup->plant->sample_period_s();
  CreepProcedureResult out;
  out.approach = approach;
  out.setpoint_defl_V = setup->setpoint_defl_V;
  out.instrument_s = approach_s;
  // Step 2: the step's size from the approach.
  const double g0 = approach.slope, y_n = approach.noise_pp;
  const double y_po = approach.adhesion ? std::min(0.0, approach.pull_off_y) : 0.0;
  if (!(std::fabs(g0) > 0) || !(y_n > 0))
    return Status::FailedPrecondition("creep: the approach gave no DC gain or no noise to size the step from; the probe is retracted");
  out.expected_creep_V = o.snr * y_n;
  out.target_defl_V = y_po + o.snr * y_n / o.creep_fraction;
  out.step_defl_V = std::fabs(out.target_defl_V - y_po);
  out.step_V = out.step_defl_V / std::fabs(g0);
  const Json xjob = OpenLoopExperimentJob(job.doc);
  // Step 3: the drift, out of contact.
  out.drift_injection = CreepDriftInjection(o, fs);
  auto drift = run(xjob, out.drift_injection, "drift");
  if (!drift.ok()) return drift.status().WithPrefix("creep (drift record)");
  out.instrument_s += drift->seconds;
  if (drift->rec.psd_V.size() < 10)
    return Status::FailedPrecondition("creep: the drift record has fewer than 10 rows (raise drift_hold_s)");
  out.drift_V_per_s = Slope(RowTimes(drift->rec, fs), drift->rec.psd_V);
  // Step 4: the record's length.
  const double allowed_s =
      std::fabs(out.drift_V_per_s) > 0 ? o.drift_budget * out.expected_creep_V / std::fabs(out.drift_V_per_s) : o.max_record_s;
  if (allowed_s < o.min_record_s)
    return Status::FailedPrecondition("drift too large: " + FormatNumber(out.drift_V_per_s * 1e3, 3) +
                                      " mV/s of the PSD drifts by the expected creep x drift_budget (" +
                                      FormatNumber(o.drift_budget * out.expected_creep_V * 1e3, 3) + " mV) in " +
                                      FormatNumber(allowed_s, 3) + " s, less than min_record_s " + FormatNumber(o.min_record_s, 3) +
                                      " s (let the instrument settle, or raise snr or drift_budget); the probe is retracted");
  out.record_s = std::min(o.max_record_s, allowed_s);
  if (out.step_V > 10.0)
    return Status::FailedPrecondition("creep step out of the Z range: the step of " + FormatFixed(out.step_V, 3) +
                                      " V exceeds the 20 V range's half (lower snr or raise creep_fraction); the probe is retracted");
  // Step 5: the step record.
  out.step_injection = CreepStepInjection(o, out.step_V, out.record_s, fs);
  auto stepped = run(xjob, out.step_injection, "step");
  if (!stepped.ok()) return stepped.status().WithPrefix("creep (step record)");
  out.instrument_s += stepped->seconds;
  const ExperimentRecord& step = stepped->rec;
  AFM_RETURN_IF_ERROR(ContactKept(approach, step, "step"));
  out.held_vz_V = step.vz_V.front();
  out.k_zp_m_per_V = step.sequence.k_zp_m_per_V;
  out.drift_m_per_s = step.sequence.psd_V_per_m > 0 ? out.drift_V_per_s / step.sequence.psd_V_per_m : 0.0;
  if (out.held_vz_V + out.step_V > 10.0)  // the DAC clamped the step: the record is not of the step asked for
    return Status::FailedPrecondition("creep step out of the Z range: Vz held at " + FormatFixed(out.held_vz_V, 3) +
                                      " V plus the step of " + FormatFixed(out.step_V, 3) +
                                      " V exceeds +10 V (lower snr or raise creep_fraction); the probe is retracted");
  // t from the record's start; the ramp starts baseline_s after it.
  const double t0 = 0.0;
  out.t_step_s = t0 + o.baseline_s + 0.5 * o.ramp_s;
  out.t_s = RowTimes(step, fs);
  out.psd_V = step.psd_V;
  for (size_t i = 0; i < out.t_s.size(); ++i) out.psd_V[i] -= out.drift_V_per_s * (out.t_s[i] - out.t_step_s);
  // Step 6: fits of each order; before the ramp (2 ms margin) and from the ramp's end + fit_start_s.
  // Fitted: the baseline (to 2 ms before the ramp) and from the ramp's end + fit_start_s, binned
  // to widths of 2 % of the time since the nearer of the record's start and the step (at least one
  // row; creep and the approach's tail change on a log time scale), each bin weighted by the
  // square root of its rows.
  std::vector<double> tf, zf, wf;
  const double t_fit = t0 + o.baseline_s + o.ramp_s + o.fit_start_s, t_pre = t0 + o.baseline_s - 2e-3;
  const double row_s = 1.0 / step.sample_rate_hz;
  for (size_t i = 0; i < out.t_s.size();) {
    if (!(out.t_s[i] < t_pre || out.t_s[i] >= t_fit)) {
      ++i;
      continue;
    }
    const double d = std::min(out.t_s[i] - t0, std::fabs(out.t_s[i] - out.t_step_s));
    const size_t w = std::max<size_t>(1, static_cast<size_t>(0.02 * d / row_s));
    double st = 0, sz = 0;
    size_t n = 0;
    const bool pre = out.t_s[i] < t_pre;  // a bin stays on its side of the ramp
    for (; n < w && i < out.t_s.size() && (out.t_s[i] < t_pre) == pre; ++n, ++i) {
      st += out.t_s[i];
      sz += out.psd_V[i];
    }
    tf.push_back(st / n);
    zf.push_back(sz / n);
    wf.push_back(std::sqrt(static_cast<double>(n)));
  }
  physics::CreepFitOptions fo;
  fo.t_step_s = out.t_step_s;
  fo.max_pole_hz = o.max_pole_hz;
  fo.prior_tail = true;
  fo.weights = wf;
  std::vector<physics::CreepLtiFit> fits;
  double best = INFINITY;
  for (int n = o.min_order; n <= o.max_order; ++n) {
    CreepOrderFit f;
    f.order = n;
    auto fit = physics::FitCreepLti(tf, zf, n, fo);
    if (fit.ok()) {
      f.ok = true;
      f.rms_residual_V = fit->rms_residual;
      f.model = fit->model;
      best = std::min(best, f.rms_residual_V);
      fits.push_back(*fit);
    } else {
      f.why = fit.status().message();
      fits.emplace_back();
    }
    out.orders.push_back(f);
  }
  if (!std::isfinite(best)) {
    std::string why;
    for (const auto& f : out.orders) why += (why.empty() ? "" : "; ") + ("order " + std::to_string(f.order) + ": " + f.why);
    return Status::FailedPrecondition("creep model fit failed: " + why + "; the probe is retracted");
  }
  // The order of least BIC (Schwarz): N ln(RSS / N) + k ln N, N the recorded rows fitted, k =
  // 3 order + 2 (per pole: its frequency, the step's and the tail's amplitudes; the level and K).
  double n_rows = 0;
  for (double w : wf) n_rows += w * w;
  size_t pick = 0;
  double best_bic = INFINITY;
  for (size_t i = 0; i < out.orders.size(); ++i) {
    if (!out.orders[i].ok) continue;
    const double rss = n_rows * out.orders[i].rms_residual_V * out.orders[i].rms_residual_V;
    out.orders[i].bic = n_rows * std::log(std::max(rss, 1e-300) / n_rows) + (3.0 * out.orders[i].order + 2.0) * std::log(n_rows);
    if (out.orders[i].bic < best_bic) {
      best_bic = out.orders[i].bic;
      pick = i;
    }
  }
  const physics::CreepLtiFit& fit = fits[pick];
  out.chosen_order = out.orders[pick].order;
  out.model = fit.model;
  out.dc_gain_V_per_V = fit.final_value / out.step_V;
  out.creep_V = std::fabs(fit.final_value) * (1.0 - out.model.FastGain());
  out.measured_snr = out.creep_V / y_n;
  out.tail_V = fit.tail;
  for (size_t i = 0; i < out.t_s.size(); ++i) {
    const double t = out.t_s[i];
    out.fit_V.push_back(fit.Evaluate(t, out.t_step_s));
    if (t >= out.t_step_s + 0.1 && t <= out.t_step_s + 1.0)
      out.misfit_first_second_rel =
          std::max(out.misfit_first_second_rel, std::fabs(out.fit_V[i] - out.psd_V[i]) / std::fabs(fit.final_value));
  }
  if (out.measured_snr < o.min_snr)
    return Status::FailedPrecondition("SNR too low: the fitted creep is " + FormatNumber(out.creep_V * 1e3, 3) + " mV, " +
                                      FormatFixed(out.measured_snr, 2) + " x the noise p-p " + FormatNumber(y_n * 1e3, 3) + " mV (needs " +
                                      FormatNumber(o.min_snr, 3) + "; expected " + FormatNumber(out.expected_creep_V * 1e3, 3) +
                                      " mV): the scanner shows no creep this record resolves (lower creep_fraction for a larger step); "
                                      "the probe is retracted");
  return out;
}

Result<CreepProcedureResult> RunCreepProcedure(const Job& job, const CreepProcedureOptions& o, const std::string& dir) {
  auto m = MeasureApproach(job, dir);
  if (!m.ok()) return m.status();
  auto run = [&](const Json& xjob, const Json& inj, const std::string& name) -> Result<CreepRecord> {
    auto j = Job::FromJson(xjob, "job");
    if (!j.ok()) return j.status();
    auto spec = InjectionSpec::FromJson(inj, "injection");
    if (!spec.ok()) return spec.status();
    auto s = Configure(*j);
    if (!s.ok()) return s.status();
    CreepRecord out;
    ExperimentRecord rec;
    if (name == "drift") {  // out of contact (PLANT_RUN_AIR)
      auto air = RunAirExperiment(*s, *spec, nullptr, nullptr);
      if (!air.ok()) return air.status();
      out.seconds = air->seconds;
      rec = std::move(air->rec);
    } else {
      auto x = RunInjectionExperiment(*s, *spec, ExperimentOptions{});
      if (!x.ok()) return x.status();
      rec = std::move(*x);
    }
    auto sidecar = WriteExperimentRecording(rec, *spec, *j, "creep-" + name, dir + "/creep-" + name);
    if (!sidecar.ok()) return sidecar.status();
    auto er = ReadExperimentRecord(*sidecar);
    if (!er.ok()) return er.status();
    er->sequence = rec.sequence;
    // As afm-tuner reckons it from the record read back.
    if (name != "drift") out.seconds = static_cast<double>(er->sequence.samples) / (er->sample_rate_hz * spec->record_block);
    out.rec = std::move(*er);
    return out;
  };
  return CreepFromApproach(m->analysis, m->seconds, job, o, run);
}

Json JobWithCreepCompensation(const Json& job_doc, const CreepProcedureResult& r, double rolloff_hz) {
  Json doc = job_doc;
  if (!doc.contains("options") || !doc["options"].is_object()) doc["options"] = Json::object();
  doc["options"]["creep_compensation"] = r.CreepCompensation(rolloff_hz);
  return doc;
}

}  // namespace afm::scan
