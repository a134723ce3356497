// The out-of-contact excitation (thesis 6.5 step 1); contract in air_run.hpp.
#include "afm/scan/air_run.hpp"

#include <algorithm>
#include <cmath>

#include "afm/scan/auto_tune.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::scan {

Result<AirRunResult> RunAirExperiment(SimSetup& s, const InjectionSpec& spec, InjectionSource* src, const std::atomic<bool>* stop) {
  physics::Plant& plant = *s.plant;
  const double T = plant.sample_period_s();
  AFM_RETURN_IF_ERROR(spec.Validate(1.0 / T));
  plant.Reset(s.job.seed);
  (void)plant.Preset(s.vz_start_V, false);
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = T;
  auto traj = RasterTrajectory::Create(s.job.scan, cal);
  if (!traj.ok()) return traj.status();
  physics::PlantInput in;
  traj->Position(0.0, 0, &in.vx_V, &in.vy_V);
  in.vz_V = s.vz_start_V;
  AirRunResult out;
  out.vz_hold_V = s.vz_start_V;
  out.rec.sample_rate_hz = 1.0 / T;
  physics::PlantOutput o;
  uint64_t steps = 0;
  auto step = [&](double vz) {
    in.vz_V = std::clamp(vz, -10.0, 10.0);
    plant.Step(in, &o);
    ++steps;
  };
  auto stopped = [&] { return stop != nullptr && stop->load(); };
  // Settle, then the free baseline at the hold.
  const uint64_t n_settle = static_cast<uint64_t>(std::llround(kAirSettleS / T));
  const uint64_t n_base = static_cast<uint64_t>(std::llround(kAirBaselineS / T));
  for (uint64_t k = 0; k < n_settle && !stopped(); ++k) step(out.vz_hold_V);
  std::vector<double> base;
  base.reserve(n_base);
  for (uint64_t k = 0; k < n_base && !stopped(); ++k) {
    step(out.vz_hold_V);
    base.push_back(o.psd_V);
  }
  double m = 0, m2 = 0;
  for (double v : base) m += v;
  m /= std::max<size_t>(1, base.size());
  for (double v : base) m2 += (v - m) * (v - m);
  out.baseline_V = m;
  out.baseline_rms_V = std::sqrt(m2 / std::max<size_t>(1, base.size()));
  // The excitation.
  const std::vector<double> wave = src == nullptr ? InjectionWaveform(spec, 1.0 / T) : std::vector<double>();
  const size_t n = static_cast<size_t>(std::llround((spec.settle_s + spec.duration_s) / T));
  const size_t skip = static_cast<size_t>(std::llround(spec.settle_s / T));
  ExperimentRecord& rec = out.rec;
  for (auto* v : {&rec.t_s, &rec.r_V, &rec.vz_V, &rec.psd_V, &rec.controller_V, &rec.x_m, &rec.y_m, &rec.z_m, &rec.force_N, &rec.lateral_V})
    v->reserve(n - skip);
  rec.contact.reserve(n - skip);
  // The sample loop (every sample on the plant's clock): no allocation - the record's vectors are
  // reserved above and a lost source is only flagged here, described after the loop.
  bool lost = false;
  for (size_t k = 0; k < n && !stopped(); ++k) {
    double r = 0.0;
    if (src == nullptr) {
      r = wave[k];
    } else if (!src->Next(&r)) {
      lost = true;
      break;
    }
    step(out.vz_hold_V + r);
    if (k < skip) continue;
    rec.t_s.push_back(static_cast<double>(steps) * T);
    rec.r_V.push_back(r);
    rec.vz_V.push_back(in.vz_V);
    rec.controller_V.push_back(out.vz_hold_V);
    rec.psd_V.push_back(o.psd_V);
    rec.x_m.push_back(o.x_m);
    rec.y_m.push_back(o.y_m);
    rec.z_m.push_back(o.z_m);
    rec.force_N.push_back(o.force_N);
    rec.lateral_V.push_back(o.lateral_psd_V);
    rec.contact.push_back(o.in_contact ? 1 : 0);
  }
  if (lost)
    out.stop_reason = "injection lost: " + src->lost_reason();
  else if (stopped())
    out.stop_reason = "stop requested";
  // Retract: back to the hold, then job.retract_nm further at the retract speed.
  const double kzp = plant.k_zp_m_per_V();
  const double target = std::max(-10.0, out.vz_hold_V - s.job.retract_m / kzp);
  const double dv = s.job.retract_speed_m_s / kzp * T;
  for (int k = 0; k < 64; ++k) step(out.vz_hold_V);
  double vz = out.vz_hold_V;
  while (vz > target) {
    vz = std::max(target, vz - dv);
    step(vz);
  }
  out.rec.sequence.samples = steps;
  out.rec.sequence.k_zp_m_per_V = kzp;
  out.rec.sequence.engage.baseline_V = out.baseline_V;
  out.rec.sequence.engage.baseline_rms_V = out.baseline_rms_V;
  out.seconds = static_cast<double>(steps) * T;
  return out;
}

Json AirRunJson(const AirRunResult& r, const std::string& sidecar) {
  return Json{{"recording", sidecar},     {"baseline_V", r.baseline_V},  {"baseline_rms_V", r.baseline_rms_V},
              {"vz_hold_V", r.vz_hold_V}, {"samples", r.rec.r_V.size()}, {"instrument_s", r.seconds}};
}

Result<AirProcedureResult> AnalyzeAirRun(const std::string& sidecar, const Json& res, const InjectionSpec& spec) {
  auto num = [&](const char* k) -> Result<double> {
    if (!res.is_object() || !res.contains(k) || !res[k].is_number())
      return Status::InvalidArgument(std::string("air run result.") + k + ": a number is required");
    return res[k].get<double>();
  };
  auto b = num("baseline_V");
  auto br = num("baseline_rms_V");
  auto vh = num("vz_hold_V");
  auto is = num("instrument_s");
  for (const auto* v : {&b, &br, &vh, &is})
    if (!v->ok()) return v->status();
  auto er = ReadExperimentRecord(sidecar);
  if (!er.ok()) return er.status();
  tune::AirSignals sig;
  sig.sample_rate_hz = er->sample_rate_hz;
  sig.r_V = std::move(er->r_V);
  sig.psd_V = std::move(er->psd_V);
  sig.baseline_V = *b;
  sig.baseline_rms_V = *br;
  tune::AirOptions o;
  o.f_min_hz = spec.f_min_hz;
  o.f_max_hz = spec.f_max_hz;
  auto a = tune::AnalyzeAir(sig, o);
  if (!a.ok()) return a.status();
  AirProcedureResult p;
  p.air = std::move(*a);
  p.recording = sidecar;
  p.baseline_V = *b;
  p.baseline_rms_V = *br;
  p.vz_hold_V = *vh;
  p.instrument_s = *is;
  return p;
}

Json AirProcedureResult::ToJson() const {
  Json j = air.ToJson();
  j["recording"] = recording;
  j["baseline_V"] = baseline_V;
  j["baseline_rms_V"] = baseline_rms_V;
  j["vz_hold_V"] = vz_hold_V;
  j["instrument_s"] = instrument_s;
  if (!injection.is_null()) j["injection"] = injection;
  return j;
}

Result<AirProcedureResult> RunAirProcedure(const Job& job, const Json& injection, const std::string& dir) {
  const Json inj = AirProcedureInjection(injection);
  auto spec = InjectionSpec::FromJson(inj, "injection");
  if (!spec.ok()) return spec.status();
  auto s = Configure(job);
  if (!s.ok()) return s.status();
  auto run = RunAirExperiment(*s, *spec, nullptr, nullptr);
  if (!run.ok()) return run.status();
  auto sidecar = WriteExperimentRecording(run->rec, *spec, job, "air", dir + "/air");
  if (!sidecar.ok()) return sidecar.status();
  auto p = AnalyzeAirRun(*sidecar, AirRunJson(*run, *sidecar), *spec);
  if (!p.ok()) return p.status();
  p->injection = inj;
  return p;
}

}  // namespace afm::scan
