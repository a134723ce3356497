// Thesis 6.9.1 as a procedure; contract in raoc_procedure.hpp.
#include "afm/scan/raoc_procedure.hpp"

#include <cmath>
#include <complex>

#include "afm/control/registry.hpp"
#include "afm/core/validate.hpp"

namespace afm::scan {

namespace {
constexpr double kPi = 3.14159265358979323846;
Json Num(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }
}  // namespace

Status RaocProcedureOptions::Validate(const std::string& path) const {
  if (!(min_gain_margin_db >= 0 && min_gain_margin_db <= 40))
    return Status::InvalidArgument(path + ".min_gain_margin_db: " + FormatFixed(min_gain_margin_db, 3) +
                                   " out of range (allowed [0, 40] dB)");
  return Status::Ok();
}

Result<RaocProcedureResult> RaocFromMeasurements(const GainProcedureResult& g, const RaocProcedureOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate("raoc"));
  RaocProcedureResult r;
  r.measured = g;
  // 1. The pair with its dampings on the measured bins (not the 1 Hz point the gain procedure
  //    adds from the approach: it has no coherence).
  control::Frf frf;
  for (size_t i = 0; i < g.frf.f_hz.size(); ++i) {
    frf.f_hz.push_back(g.frf.f_hz[i]);
    frf.h.push_back(std::polar(g.frf.mag[i], g.frf.phase_deg[i] * kPi / 180.0));
  }
  auto fit = tune::FitFirstPair(frf, g.frf.coherence, g.approach.slope, g.modes.f_r1_hz, g.modes.f_z1_hz);
  if (!fit.ok()) return fit.status().WithPrefix("raoc");
  r.fit = *fit;
  // 2. Parameters and bounds.
  auto design = control::RaocDesignFromCharacteristics(fit->ch, o.widths, o.tuning);
  if (!design.ok()) return design.status().WithPrefix("raoc design");
  r.design = *design;
  // 3. The frozen-estimate loop on the measured FRF, in the gain procedure's loop convention.
  auto c = control::ControllerRegistry::Create("raoc", r.design, control::ControllerContext{});
  if (!c.ok()) return c.status().WithPrefix("raoc design");
  auto lin = (*c)->Linearize();
  if (!lin.ok()) return lin.status().WithPrefix("raoc linearisation");
  auto lr = control::AnalyzeLoopFrf(*lin, g.inputs.frf, control::LoopOptions{}, g.inputs.frf_kind);
  if (!lr.ok()) return lr.status().WithPrefix("raoc loop analysis");
  r.frozen = lr->margins;
  if (!(r.frozen.gain_margin_db >= o.min_gain_margin_db))
    return Status::FailedPrecondition("RAOC design not robust: the frozen-estimate loop on the measured FRF has a gain margin of " +
                                      FormatFixed(r.frozen.gain_margin_db, 2) + " dB, below " + FormatFixed(o.min_gain_margin_db, 1) +
                                      " dB (the first pair fitted: " + FormatFixed(fit->ch.f_r1_hz, 1) + " Hz, zeta " +
                                      FormatFixed(fit->ch.zeta_r1, 4) + "; zero " + FormatFixed(fit->ch.f_z1_hz, 1) + " Hz)");
  // 4. Speed first, then the smallest set-point (6.97).
  const double wr1 = 2 * kPi * fit->ch.f_r1_hz;
  const double tan_ap = std::tan(g.inputs.tip_half_angle_rad);
  if (!(g.inputs.tip_radius_m > 0 && tan_ap > 0 && g.inputs.k_zp_m_per_V > 0))
    return Status::FailedPrecondition("raoc: the tip radius, its half-angle and the Z calibration k_zp must be known and > 0");
  r.speed_m_s = 4.0 * g.inputs.tip_radius_m * fit->ch.f_r1_hz;
  r.dy_psd_V = r.speed_m_s * fit->ch.dc_gain_V_per_V / (wr1 * tan_ap * g.inputs.k_zp_m_per_V);
  r.setpoint_V = g.inputs.pull_off_V + r.dy_psd_V;
  return r;
}

Json RaocProcedureResult::ToJson() const {
  Json j;
  j["schema"] = "afm-raoc/1";
  j["measured"] = measured.ToJson();
  j["fit"] = {{"dc_gain_V_per_V", fit.ch.dc_gain_V_per_V},
              {"f_r1_hz", fit.ch.f_r1_hz},
              {"zeta_r1", fit.ch.zeta_r1},
              {"f_z1_hz", fit.ch.f_z1_hz},
              {"zeta_z1", fit.ch.zeta_z1},
              {"delay_us", fit.delay_s * 1e6},
              {"fit_rms_rel", fit.fit_rms_rel},
              {"bins", fit.bins}};
  j["controller"] = {{"name", "raoc"}, {"params", design}};
  j["frozen_loop"] = {{"gain_margin_db", Num(frozen.gain_margin_db)},
                      {"phase_margin_deg", Num(frozen.phase_margin_deg)},
                      {"crossover_hz", Num(frozen.crossover_hz)},
                      {"s_peak_db", Num(frozen.s_peak_db)},
                      {"su_bandwidth_hz", Num(frozen.su_bandwidth_hz)}};
  j["speed_um_s"] = speed_m_s * 1e6;
  j["dy_psd_V"] = dy_psd_V;
  j["setpoint_V"] = setpoint_V;
  return j;
}

Result<RaocProcedureResult> RunRaocProcedure(const Job& job, const Json& injection, const GainProcedureOptions& g,
                                             const RaocProcedureOptions& o, const std::string& dir) {
  AFM_RETURN_IF_ERROR(o.Validate("raoc"));
  auto m = RunGainProcedure(job, injection, g, dir);
  if (!m.ok()) return m.status();
  return RaocFromMeasurements(*m, o);
}

}  // namespace afm::scan
