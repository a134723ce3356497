// I-gain, set-point and scan-speed selection (thesis 6.5); contracts in gain.hpp.
#include "afm/tune/gain.hpp"

#include "afm/tune/pair_fit.hpp"

#include <algorithm>

namespace afm::tune {
namespace {
constexpr double kPi = 3.14159265358979323846;
}

Status GainInputs::Validate() const {
  if (frf.f_hz.size() < 8 || frf.h.size() != frf.f_hz.size()) return Status::InvalidArgument("gain.frf: needs at least 8 points");
  if (!(dc_gain_V_per_V > 0 && dc_gain_V_per_V < 1e3)) return Status::InvalidArgument("gain.dc_gain_V_per_V: out of range (0, 1000)");
  if (!(f_r1_hz > 0 && f_r1_hz < 1e6)) return Status::InvalidArgument("gain.f_r1_hz: out of range (0, 1e6)");
  if (!(f_z1_hz > 0 && f_z1_hz < 1e6)) return Status::InvalidArgument("gain.f_z1_hz: out of range (0, 1e6)");
  if (!(pull_off_V <= 0 && pull_off_V > -20)) return Status::InvalidArgument("gain.pull_off_V: out of range (-20, 0] V");
  if (!(noise_pp_V >= 0 && noise_pp_V < 20)) return Status::InvalidArgument("gain.noise_pp_V: out of range [0, 20) V");
  if (!std::isnan(setpoint_V) && !(setpoint_V > pull_off_V && setpoint_V < 20))
    return Status::InvalidArgument("gain.setpoint_V: must lie above the pull-off deflection and below 20 V");
  if (!(setpoint_noise_factor >= 2 && setpoint_noise_factor <= 20))
    return Status::InvalidArgument("gain.setpoint_noise_factor: out of range [2, 20]");
  if (!(delta > 0 && delta <= 1)) return Status::InvalidArgument("gain.delta: out of range (0, 1]");
  if (!(min_gain_margin_db >= 0 && min_gain_margin_db <= 20))
    return Status::InvalidArgument("gain.min_gain_margin_db: out of range [0, 20] dB");
  if (!(tip_half_angle_rad > 0 && tip_half_angle_rad < kPi / 2))
    return Status::InvalidArgument("gain.tip_half_angle: out of range (0, 90) deg");
  if (!(tip_radius_m >= 0 && tip_radius_m < 1e-5)) return Status::InvalidArgument("gain.tip_radius: out of range [0, 10000) nm");
  if (!(k_zp_m_per_V > 0 && k_zp_m_per_V < 1e-3)) return Status::InvalidArgument("gain.k_zp: out of range (0, 1e6) nm/V");
  return Status::Ok();
}

Result<GainSelection> SelectIGain(const GainInputs& in, const control::LoopOptions& o) {
  AFM_RETURN_IF_ERROR(in.Validate());
  GainSelection s;
  s.setpoint_V = std::isnan(in.setpoint_V) ? in.pull_off_V + in.setpoint_noise_factor * in.noise_pp_V : in.setpoint_V;
  s.margin_V = s.setpoint_V - in.pull_off_V;
  if (!(s.margin_V > 0))
    return Status::FailedPrecondition(
        "gain: the set-point is not above the pull-off deflection (no noise measured and no set-point given)");
  control::BisectionOptions b;
  b.delta = in.delta;
  b.min_gain_margin_db = in.min_gain_margin_db;
  b.kind = in.frf_kind;
  auto bis = control::TuneIGainBisection(in.frf, in.f_r1_hz, in.f_z1_hz, in.dc_gain_V_per_V, b, o);
  if (!bis.ok()) return bis.status().WithPrefix("gain");
  s.bisection = *bis;
  s.ki_per_s = bis->ki;
  s.w3db_hz = bis->w3db_hz;
  auto range = control::ScanSpeedRangeI(s.margin_V, in.tip_half_angle_rad, s.ki_per_s, in.k_zp_m_per_V, in.tip_radius_m, s.w3db_hz);
  if (!range.ok()) return range.status().WithPrefix("gain");
  s.v_min_m_s = range->v_min_m_s;
  s.v_max_m_s = range->v_max_m_s;
  return s;
}

Result<FrfModes> FindFirstModes(const control::Frf& frf, double f_lo_hz, double f_hi_hz) {
  if (frf.f_hz.size() != frf.h.size() || frf.f_hz.size() < 8) return Status::InvalidArgument("modes: the FRF needs at least 8 points");
  if (!(f_lo_hz > 0 && f_hi_hz > f_lo_hz)) return Status::InvalidArgument("modes: band must satisfy 0 < f_lo < f_hi");
  std::vector<size_t> band;
  for (size_t i = 0; i < frf.f_hz.size(); ++i)
    if (frf.f_hz[i] >= f_lo_hz && frf.f_hz[i] <= f_hi_hz && std::isfinite(std::abs(frf.h[i]))) band.push_back(i);
  if (band.size() < 8) return Status::FailedPrecondition("resonance not found: fewer than 8 FRF points in the band");
  std::vector<double> mags;
  for (size_t i : band) mags.push_back(std::abs(frf.h[i]));
  // The reference level: the median |G| of the band's first octave (the in-contact DC plateau).
  std::vector<double> low;
  for (size_t k = 0; k < band.size(); ++k)
    if (frf.f_hz[band[k]] <= 2 * f_lo_hz) low.push_back(mags[k]);
  if (low.size() < 3) return Status::FailedPrecondition("resonance not found: fewer than 3 FRF points in the band's first octave");
  std::nth_element(low.begin(), low.begin() + low.size() / 2, low.end());
  FrfModes m;
  m.median_V_per_V = low[low.size() / 2];
  // The first resonance: the lowest-frequency bin at least 1.5 x the median that is the largest
  // within +-20 % of its frequency (a higher mode may stand taller).
  size_t ip = 0;
  bool found = false;
  for (size_t k = 0; k < band.size() && !found; ++k) {
    if (!(mags[k] >= 1.5 * m.median_V_per_V)) continue;
    const double f = frf.f_hz[band[k]];
    bool top = true;
    for (size_t q = 0; q < band.size() && top; ++q) {
      const double fq = frf.f_hz[band[q]];
      if (fq >= f / 1.2 && fq <= f * 1.2 && mags[q] > mags[k]) top = false;
    }
    if (top) {
      ip = k;
      found = true;
    }
  }
  if (!found)
    for (size_t k = 1; k < band.size(); ++k)
      if (mags[k] > mags[ip]) ip = k;
  m.f_r1_hz = frf.f_hz[band[ip]];
  m.peak_V_per_V = mags[ip];
  bool have = false;
  for (size_t k = 0; k < band.size(); ++k) {
    const double f = frf.f_hz[band[k]];
    if (f < m.f_r1_hz / 2 || f > 2 * m.f_r1_hz || k == ip) continue;
    if (!have || mags[k] < m.notch_V_per_V) {
      m.notch_V_per_V = mags[k];
      m.f_z1_hz = f;
      have = true;
    }
  }
  if (!(m.peak_V_per_V > 1.5 * m.median_V_per_V) || !have || !(m.notch_V_per_V < m.median_V_per_V / 1.5))
    return Status::FailedPrecondition("resonance not found: no peak 1.5 x above the FRF's low-frequency level with a notch below it in " +
                                      std::to_string(static_cast<int>(f_lo_hz)) + "-" + std::to_string(static_cast<int>(f_hi_hz)) +
                                      " Hz (raise the perturbation or average longer)");
  return m;
}

Result<FrfModes> FitFirstModes(const control::Frf& frf, const std::vector<double>& coherence, double dc_gain_V_per_V,
                               double max_fit_rms_rel) {
  auto picked = FindFirstModes(frf);
  if (!picked.ok()) return picked.status();
  FrfModes m = *picked;
  m.peak_hz = m.f_r1_hz;
  m.notch_hz = m.f_z1_hz;
  // FitFirstPair's band ends at min(1.6 f_z, 2.5 kHz): a pair whose notch lies above 2.5 kHz / 1.3
  // (a physical scanner's extension mode, 4.6 kHz) is outside it and keeps the picks.
  if (coherence.size() != frf.f_hz.size() || 1.3 * std::max(m.peak_hz, m.notch_hz) > 2500.0) return m;
  auto fit = FitFirstPair(frf, coherence, dc_gain_V_per_V, m.peak_hz, m.notch_hz);
  if (!fit.ok() || !(fit->fit_rms_rel <= max_fit_rms_rel)) return m;
  m.f_r1_hz = fit->ch.f_r1_hz;
  m.f_z1_hz = fit->ch.f_z1_hz;
  m.zeta_r1 = fit->ch.zeta_r1;
  m.zeta_z1 = fit->ch.zeta_z1;
  m.fit_rms_rel = fit->fit_rms_rel;
  m.fit_dc_gain_V_per_V = fit->ch.dc_gain_V_per_V;
  m.fitted = true;
  return m;
}

Json GainSelection::ToJson() const {
  Json steps = Json::array();
  for (const auto& st : bisection.steps)
    steps.push_back({{"ki_per_s", st.ki},
                     {"w3db_hz", st.w3db_hz},
                     {"su_max_above_w0_V_per_V", st.su_max_above_w0},
                     {"pass", st.pass},
                     {"reason", st.reason}});
  return Json{{"ki_per_s", ki_per_s},          {"w3db_hz", w3db_hz},
              {"setpoint_V", setpoint_V},      {"margin_V", margin_V},
              {"v_min_um_s", v_min_m_s * 1e6}, {"v_max_um_s", v_max_m_s * 1e6},
              {"bisection_steps", steps}};
}

namespace {
// The example's plant: DC gain, the resonance and the 420 Hz zero (one damping), and the
// thesis-rig's higher dynamics (second mode 3.4 kHz / zero 3.8 kHz, amplifier 8 kHz x 2).
signal::ModalTf ExamplePlant(double f_r1, double zeta) {
  signal::ModalTf g;
  g.gain = 0.3;
  g.poles = {{f_r1, zeta}, {3400.0, 0.02}, {8000.0, 0.707}, {8000.0, 0.707}};
  g.zeros = {{420.0, zeta}, {3800.0, 0.02}};
  return g;
}
}  // namespace

Result<TuningExample> ThesisTuningExample(const TuningExampleOptions& o, const control::LoopOptions& lo) {
  if (!(o.f_r1_hz > 50 && o.f_r1_hz < 3000)) return Status::InvalidArgument("tuning example: f_r1_hz out of range (50, 3000)");
  if (!(o.zeta > 0 && o.zeta < 1)) return Status::InvalidArgument("tuning example: zeta out of range (0, 1)");
  TuningExample ex;
  const std::vector<double> grid = control::LogSpace(1.0, 20000.0, 4000);
  GainInputs& in = ex.inputs;
  in.frf = control::FrfFromModel(ExamplePlant(o.f_r1_hz, o.zeta), grid);
  in.dc_gain_V_per_V = 0.3;
  in.f_r1_hz = o.f_r1_hz;
  in.f_z1_hz = 420.0;
  in.pull_off_V = -0.42;
  in.noise_pp_V = 0.005;
  in.setpoint_V = 0.0;  // zero set-point force
  in.delta = 0.4;
  in.tip_radius_m = o.tip_radius_m;
  in.k_zp_m_per_V = o.k_zp_m_per_V;
  auto sel = SelectIGain(in, lo);
  if (!sel.ok()) return sel.status();
  ex.selection = *sel;
  ex.flat_w3db_hz = sel->ki_per_s * 0.3 / (2 * kPi);
  ex.ki_thesis_convention = 2 * sel->ki_per_s;
  // (6.25) as the thesis prints it, with its own gain: margin tan(a_p) ki_thesis k_zp / DCgain.
  ex.v_max_printed_6_25_m_s =
      sel->margin_V * std::tan(in.tip_half_angle_rad) * ex.ki_thesis_convention * in.k_zp_m_per_V / in.dc_gain_V_per_V;
  for (double fr : {300.0, 380.0, 450.0, 550.0, 700.0})
    for (double z : {0.02, 0.05, 0.1, 0.2}) {
      GainInputs f = in;
      f.frf = control::FrfFromModel(ExamplePlant(fr, z), grid);
      f.f_r1_hz = fr;
      auto s = SelectIGain(f, lo);
      if (!s.ok()) return s.status().WithPrefix("tuning example family");
      ex.family.push_back({fr, z, s->ki_per_s, s->w3db_hz});
    }
  // ki = 4600 as the thesis printed it, on the example plant.
  control::ControllerLti c = control::UnitIntegral(lo.dt_s);
  c.C *= 4600.0;
  c.D *= 4600.0;
  auto rep = control::AnalyzeLoopFrf(c, in.frf, lo, control::FrfKind::kContinuous);
  if (!rep.ok()) return rep.status();
  ex.thesis_ki_w3db_hz = rep->margins.su_bandwidth_hz;
  const double w0 = std::min(in.f_r1_hz, in.f_z1_hz);
  for (size_t i = 0; i < rep->f_hz.size(); ++i)
    if (rep->f_hz[i] > w0) ex.thesis_ki_su_above_w0 = std::max(ex.thesis_ki_su_above_w0, std::abs(rep->Su[i]) * 0.3);
  return ex;
}

}  // namespace afm::tune
