// Item "tune": the thesis's 6.5 tuning example computed from its printed inputs
// (tune::ThesisTuningExample; contract, assumptions and the reading of the thesis's ki in
// afm/tune/gain.hpp; docs/tuning.md).
#include <cmath>
#include <sstream>

#include "afm/tune/gain.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::TuningExample() {
  auto ex = tune::ThesisTuningExample();
  if (!ex.ok()) return ex.status().WithPrefix("tuning example");
  const tune::GainSelection& s = ex->selection;
  // The acceptance: ki within 15 % of 4600 1/s, both speeds within 20 % of 9.2 and
  // 307 um/s; ours = the worst of the three deviations in units of its tolerance.
  const double e_ki = std::fabs(ex->ki_thesis_convention / 4600.0 - 1) / 0.15;
  const double e_vmin = std::fabs(s.v_min_m_s * 1e6 / 9.2 - 1) / 0.20;
  // v_max: (6.25) as the thesis evaluates it (its printed form, its ki); the loop's own bound is
  // reported beside it (row tuning_example_v_max_loop).
  const double e_vmax = std::fabs(ex->v_max_printed_6_25_m_s * 1e6 / 307.0 - 1) / 0.20;
  const double worst = std::max({e_ki, e_vmin, e_vmax});
  double rmin = 1e300, rmax = 0;
  for (const auto& p : ex->family) {
    const double r = p.w3db_hz / (p.ki_per_s * 0.3 / (2 * kPiR));
    rmin = std::min(rmin, r);
    rmax = std::max(rmax, r);
  }
  std::ostringstream n;
  n << "Bisection (delta 0.4) on the thesis's inputs (DC gain 0.3 V/V, y_po -0.42 V, w_z1 420 Hz, zero-force set-point, 20 deg) with "
       "the first resonance at 380 Hz and the damping 0.1 of resonance and zero (chosen so that the Su bandwidth is the thesis's "
       "115 Hz): ki "
    << FormatFixed(s.ki_per_s, 0) << " 1/s in our units (C = ki/s), w_-3dB " << FormatFixed(s.w3db_hz, 1)
    << " Hz. Over resonances 300-700 Hz and dampings 0.02-0.2 w_-3dB / (ki DCgain / 2 pi) stays in " << FormatFixed(rmin, 2) << "-"
    << FormatFixed(rmax, 2) << ", so the printed ki 4600 with 115 Hz is consistent only if the thesis's ki is twice the loop's "
    << "integral gain (C = ki_thesis / 2s): 2 x " << FormatFixed(s.ki_per_s, 0) << " = " << FormatFixed(ex->ki_thesis_convention, 0) << " ("
    << FormatFixed(100 * (ex->ki_thesis_convention / 4600 - 1), 1) << " %). In our units ki 4600 gives w_-3dB "
    << FormatFixed(ex->thesis_ki_w3db_hz, 0) << " Hz and max |Su| DCgain above w0 " << FormatFixed(ex->thesis_ki_su_above_w0, 2)
    << " (bound 0.4). Speeds: v_min " << FormatFixed(s.v_min_m_s * 1e6, 2) << " um/s (4 R_p f_-3dB, R_p 20 nm); v_max "
    << FormatFixed(ex->v_max_printed_6_25_m_s * 1e6, 1)
    << " um/s by (6.25) as printed, margin tan(a_p) ki_thesis k_zp / DCgain = 0.42 V x tan 20 deg x "
    << FormatFixed(ex->ki_thesis_convention, 0) << " 1/s x 131 nm/V / 0.3 = " << FormatFixed(ex->v_max_printed_6_25_m_s * 1e6, 1)
    << " um/s (k_zp is the thesis-rig profile's, not printed in the thesis). The loop's own bound, from its steady ramp error "
       "v cot(a_p) / (ki k_zp) with our ki (checked by simulating the loop), is "
    << FormatFixed(s.v_max_m_s * 1e6, 1)
    << " um/s: with the thesis's convention for ki the printed form of (6.25) is optimistic by 2 / DCgain = 6.7; the instrument's "
       "procedure uses the loop's bound. ours = the worst deviation in units of its tolerance (ki 15 %, speeds 20 %). docs/tuning.md.";
  rep.rows.push_back(Row(
      "tuning_example", "6.5 tuning example from the thesis's inputs: the worst deviation in units of its tolerance (ki 15 %, speeds 20 %)",
      "tolerances", NAN, worst, "<= 1", n.str()));
  rep.rows.push_back(Row("tuning_example_ki", "6.5 tuning example: I gain by bisection, thesis convention (2 x ours)", "1/s", 4600,
                         ex->ki_thesis_convention, "", "ours, C(s) = ki/s: " + FormatFixed(s.ki_per_s, 0) + " 1/s"));
  rep.rows.push_back(Row("tuning_example_w3db", "6.5 tuning example: Su -3 dB bandwidth", "Hz", 115, s.w3db_hz, "",
                         "the damping 0.1 was chosen to give it"));
  rep.rows.push_back(
      Row("tuning_example_v_min", "6.5 tuning example: lower scan speed 4 R_p f_-3dB (R_p 20 nm)", "um/s", 9.2, s.v_min_m_s * 1e6, "", ""));
  rep.rows.push_back(Row("tuning_example_v_max",
                         "6.5 tuning example: upper scan speed by (6.25) as printed, zero-force set-point, 20 deg, 131 nm/V", "um/s", 307,
                         ex->v_max_printed_6_25_m_s * 1e6, "",
                         "margin tan(a_p) ki_thesis k_zp / DCgain with the thesis's convention for ki; k_zp is not printed in the thesis "
                         "(131 nm/V: the thesis-rig profile's)"));
  rep.rows.push_back(Row("tuning_example_v_max_loop", "6.5 tuning example: upper scan speed from the loop's steady ramp error (our ki)",
                         "um/s", NAN, s.v_max_m_s * 1e6, "",
                         "margin tan(a_p) ki k_zp: the steady error of the I loop on a wall of slope cot(a_p) carries no 1/DCgain "
                         "(control::ScanSpeedRangeI, checked by simulation); the instrument's procedure uses this bound"));
  rep.rows.push_back(Row("tuning_example_thesis_ki_w3db", "6.5 tuning example: Su -3 dB bandwidth of C = 4600/s on the example plant", "Hz",
                         115, ex->thesis_ki_w3db_hz, "", ""));
  Json fam = Json::array();
  for (const auto& p : ex->family)
    fam.push_back({{"f_r1_hz", p.f_r1_hz}, {"zeta", p.zeta}, {"ki_per_s", p.ki_per_s}, {"w3db_hz", p.w3db_hz}});
  rep.details["tuning_example"] = {{"selection", s.ToJson()},
                                   {"ki_thesis_convention_per_s", ex->ki_thesis_convention},
                                   {"family", fam},
                                   {"thesis_ki_w3db_hz", ex->thesis_ki_w3db_hz},
                                   {"thesis_ki_su_above_w0_times_dc", ex->thesis_ki_su_above_w0}};
  rep.identification.push_back({"6.5 tuning example (thesis inputs)", n.str()});
  return Status::Ok();
}

}  // namespace afm::scan::repro
