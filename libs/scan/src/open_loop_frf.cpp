// Thesis 6.5 step 3, the open-loop FRF experiment; contract in open_loop_frf.hpp.
#include "afm/scan/open_loop_frf.hpp"

#include <algorithm>
#include <cmath>
#include <complex>

#include "afm/core/validate.hpp"
#include "afm/scan/approach_run.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/tune/curve_file.hpp"

namespace afm::scan {

namespace {
double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
}  // namespace

bool OpenLoopFrfOptions::IsValid(std::string* why) const {
  auto bad = [&](const char* f, const char* range) {
    if (why) *why = std::string(f) + ": out of range (allowed " + range + ")";
    return false;
  };
  if (!(deflection_fraction > 0 && deflection_fraction <= 1)) return bad("deflection_fraction", "(0, 1]");
  if (!(min_coherence >= 0 && min_coherence <= 1)) return bad("min_coherence", "[0, 1]");
  if (!(max_random_error > 0 && max_random_error <= 1)) return bad("max_random_error", "(0, 1]");
  if (max_rounds < 1 || max_rounds > 8) return bad("max_rounds", "[1, 8]");
  if (!(first_duration_s >= 0.05 && first_duration_s <= 600)) return bad("first_duration_s", "[0.05, 600] s");
  if (!(resolution_hz >= 0.01 && resolution_hz <= 1000)) return bad("resolution_hz", "[0.01, 1000] Hz");
  return true;
}

Result<OpenLoopFrfOptions> OpenLoopFrfOptions::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  OpenLoopFrfOptions o;
  JsonReader r(j, path);
  o.deflection_fraction = r.number_or("deflection_fraction", o.deflection_fraction, 1e-6, 1);
  o.min_coherence = r.number_or("min_coherence", o.min_coherence, 0, 1);
  o.max_random_error = r.number_or("max_random_error", o.max_random_error, 1e-6, 1);
  o.max_rounds = r.integer_or("max_rounds", o.max_rounds, 1, 8);
  o.first_duration_s = r.number_or("first_duration_s", o.first_duration_s, 0.05, 600);
  o.resolution_hz = r.number_or("resolution_hz", o.resolution_hz, 0.01, 1000);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return o;
}

Json OpenLoopExperimentJob(const Json& job_doc) {
  Json doc = job_doc;
  doc["controller"] = Json{{"name", "i"}, {"params", {{"ki", 0.0}}}};
  if (doc.contains("options") && doc["options"].is_object()) {
    doc["options"].erase("creep_compensation");
    doc["options"].erase("feedforward");
  }
  doc.erase("auto_tune");
  return doc;
}

Result<Json> OpenLoopInjection(const tune::ForceCurveAnalysis& approach, double setpoint_defl_V, const Json& injection, int round,
                               const OpenLoopFrfOptions& o) {
  Json x = injection.is_object() ? injection : Json::object();
  const double pull_off = approach.adhesion ? std::min(0.0, approach.pull_off_y) : 0.0;
  const double margin = setpoint_defl_V - pull_off;
  if (!(margin > 0) || !(std::fabs(approach.slope) > 0))
    return Status::FailedPrecondition("open-loop FRF: no margin between the set-point (" + FormatFixed(setpoint_defl_V, 3) +
                                      " V) and the pull-off (" + FormatFixed(pull_off, 3) +
                                      " V) to size the perturbation in; the probe is retracted (raise the set-point)");
  if (!x.contains("kind")) x["kind"] = "band_noise";
  if (!x.contains("f_max_hz")) x["f_max_hz"] = 10000.0;
  if (!x.contains("amplitude_V")) x["amplitude_V"] = std::min(2.0, o.deflection_fraction * margin / (4.0 * std::fabs(approach.slope)));
  const double d0 = x.contains("duration_s") && x["duration_s"].is_number() ? x["duration_s"].get<double>() : o.first_duration_s;
  x["duration_s"] = std::min(600.0, d0 * std::ldexp(1.0, round));
  return x;
}

Result<OpenLoopRound> JudgeOpenLoopRound(const tune::ForceCurveAnalysis& approach, const ExperimentRecord& rec, const InjectionSpec& spec,
                                         const OpenLoopFrfOptions& o, MeasuredFrf* frf) {
  OpenLoopRound r;
  r.duration_s = spec.duration_s;
  if (rec.psd_V.empty()) return Status::FailedPrecondition("open-loop FRF: the experiment recorded no samples");
  r.lowest_deflection_V = *std::min_element(rec.psd_V.begin(), rec.psd_V.end()) - rec.sequence.engage.baseline_V;
  if (approach.adhesion && r.lowest_deflection_V <= 0.9 * approach.pull_off_y)
    return Status::FailedPrecondition("contact lost during the experiment: the deflection reached " +
                                      FormatFixed(r.lowest_deflection_V, 3) + " V against the pull-off at " +
                                      FormatFixed(approach.pull_off_y, 3) +
                                      " V (lower injection.amplitude_V or deflection_fraction); the probe is retracted");
  size_t L = 16;
  while (static_cast<double>(L) < rec.sample_rate_hz / o.resolution_hz && L < (size_t{1} << 24)) L *= 2;
  if (L > rec.psd_V.size()) {  // shorter than one segment: one segment of the largest power of two it holds
    L = 16;
    while (L * 2 <= rec.psd_V.size()) L *= 2;
  }
  *frf = FrfFromInjection(rec, spec.f_min_hz, spec.f_max_hz, static_cast<int>(L));
  r.segments = frf->segments;
  std::vector<double> coh, eps;
  for (size_t i = 0; i < frf->f_hz.size(); ++i) {
    if (frf->f_hz[i] > 2000) continue;
    coh.push_back(std::clamp(frf->coherence[i], 1e-12, 1.0));
    eps.push_back(FrfRandomError(frf->coherence[i], r.segments));
  }
  if (coh.size() < 8) return Status::FailedPrecondition("open-loop FRF: fewer than 8 FRF bins below 2 kHz (widen the injection band)");
  r.coherence_median = Median(coh);
  r.random_error_median = Median(eps);
  r.passed = r.coherence_median >= o.min_coherence && r.random_error_median <= o.max_random_error;
  return r;
}

Json OpenLoopFrfResult::ToJson() const {
  Json rs = Json::array();
  for (const auto& r : rounds)
    rs.push_back({{"duration_s", r.duration_s},
                  {"segments", r.segments},
                  {"coherence_median_below_2khz", r.coherence_median},
                  {"random_error_median_below_2khz", r.random_error_median},
                  {"lowest_deflection_V", r.lowest_deflection_V},
                  {"passed", r.passed}});
  Json j;
  j["schema"] = "afm-open-loop-frf/1";
  j["approach"] = approach.ToJson();
  j["approach"]["dc_gain_V_per_V"] = approach.slope;
  j["approach"]["pull_off_V"] = approach.pull_off_y;
  j["setpoint_defl_V"] = setpoint_defl_V;
  j["margin_V"] = margin_V;
  j["injection"] = injection;
  j["rounds"] = rs;
  j["modes"] = {{"f_r1_hz", modes.f_r1_hz},
                {"f_z1_hz", modes.f_z1_hz},
                {"peak_V_per_V", modes.peak_V_per_V},
                {"notch_V_per_V", modes.notch_V_per_V},
                {"median_V_per_V", modes.median_V_per_V},
                {"peak_hz", modes.peak_hz},
                {"notch_hz", modes.notch_hz},
                {"pair_fitted", modes.fitted},
                {"zeta_r1", modes.zeta_r1},
                {"zeta_z1", modes.zeta_z1}};
  j["f_r1_hz"] = modes.f_r1_hz;
  j["f_z1_hz"] = modes.f_z1_hz;
  j["frf"] = scan::ToJson(frf);
  return j;
}

Result<OpenLoopFrfResult> OpenLoopFrfFromApproach(const tune::ForceCurveAnalysis& approach, double approach_s, const Job& job,
                                                  const Json& injection, const OpenLoopFrfOptions& o,
                                                  const OpenLoopRoundRunner& run_round) {
  if (std::string why; !o.IsValid(&why)) return Status::InvalidArgument("open_loop_options." + why);
  auto setup = Configure(job);
  if (!setup.ok()) return setup.status();
  OpenLoopFrfResult out;
  out.approach = approach;
  out.setpoint_defl_V = setup->setpoint_defl_V;
  out.margin_V = setup->setpoint_defl_V - (approach.adhesion ? std::min(0.0, approach.pull_off_y) : 0.0);
  out.instrument_s = approach_s;
  const Json xjob = OpenLoopExperimentJob(job.doc);
  for (int k = 0; k < o.max_rounds; ++k) {
    auto inj = OpenLoopInjection(approach, out.setpoint_defl_V, injection, k, o);
    if (!inj.ok()) return inj.status();
    auto spec = InjectionSpec::FromJson(*inj, "injection");
    if (!spec.ok()) return spec.status();
    auto rec = run_round(xjob, *inj, k);
    if (!rec.ok()) return rec.status();
    out.instrument_s += static_cast<double>(rec->sequence.samples) / rec->sample_rate_hz;
    MeasuredFrf frf;
    auto r = JudgeOpenLoopRound(approach, *rec, *spec, o, &frf);
    if (!r.ok()) return r.status();
    out.rounds.push_back(*r);
    out.injection = *inj;
    out.frf = std::move(frf);
    out.k_zp_m_per_V = rec->sequence.k_zp_m_per_V;
    if (r->passed) break;
  }
  const OpenLoopRound& last = out.rounds.back();
  if (!last.passed)
    return Status::FailedPrecondition(
        "SNR too low: after " + std::to_string(out.rounds.size()) + " rounds (" + FormatNumber(last.duration_s) + " s, " +
        std::to_string(last.segments) + " averages) the median coherence below 2 kHz is " + FormatFixed(last.coherence_median, 3) +
        " (needs " + FormatFixed(o.min_coherence, 2) + ") and the median random error of |G| " + FormatFixed(last.random_error_median, 3) +
        " (needs " + FormatFixed(o.max_random_error, 3) + "); raise injection.amplitude_V or deflection_fraction; the probe is retracted");
  auto modes = FirstModesOf(out.frf, approach.slope);
  if (!modes.ok()) return modes.status().WithPrefix("open-loop FRF");
  out.modes = *modes;
  return out;
}

Result<OpenLoopFrfResult> RunOpenLoopFrf(const Job& job, const Json& injection, const OpenLoopFrfOptions& o, const std::string& dir) {
  auto m = MeasureApproach(job, dir);
  if (!m.ok()) return m.status();
  auto run_round = [&](const Json& xjob, const Json& inj, int round) -> Result<ExperimentRecord> {
    auto j = Job::FromJson(xjob, "job");
    if (!j.ok()) return j.status();
    auto spec = InjectionSpec::FromJson(inj, "injection");
    if (!spec.ok()) return spec.status();
    auto s = Configure(*j);
    if (!s.ok()) return s.status();
    AFM_RETURN_IF_ERROR(spec->Validate(1.0 / s->plant->sample_period_s()));
    auto rec = RunInjectionExperiment(*s, *spec, ExperimentOptions{});
    if (!rec.ok()) return rec.status();
    auto sidecar = WriteExperimentRecording(*rec, *spec, *j, "open-loop", dir + "/open-loop-" + std::to_string(round));
    if (!sidecar.ok()) return sidecar.status();
    auto er = ReadExperimentRecord(*sidecar);
    if (!er.ok()) return er.status();
    er->sequence = rec->sequence;
    return er;
  };
  return OpenLoopFrfFromApproach(m->analysis, m->seconds, job, injection, o, run_round);
}

}  // namespace afm::scan
