// Thesis 6.5 steps 4 and 5 and the set-point rule of 6.2 (THESIS_NOTES 10): from what the
// experiments measured, the I gain, the scan-speed range and the smallest safe set-point.
//
//  - set-point: y_s = y_po + factor * noise_pp above the pull-off deflection (thesis: "at least
//    2-3 x the p-p noise above pull-off"; factor 3 by default), unless the caller gives one;
//    margin = y_s - y_po, PSD volts.
//  - I gain: control::TuneIGainBisection on the measured FRF (the loop), bounded with the DC gain
//    near zero force from the approach (|Su| < delta / DCgain above w0 = min(w_z1, w_r1)).
//    ki in control volts per second per PSD volt of error: C(s) = ki / s, loop gain ki Gp(s) / s.
//  - speeds: control::ScanSpeedRangeI: v_max = margin tan(a_p) ki k_zp (6.25 as derived in
//    loop_analysis.hpp), v_min = 4 R_p f_-3dB (6.26 with the Su bandwidth).
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "afm/control/loop_analysis.hpp"
#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::tune {

struct GainInputs {
  control::Frf frf;  // Vz -> PSD in contact at the set-point (6.5 step 3), V/V
  control::FrfKind frf_kind = control::FrfKind::kContinuous;
  double dc_gain_V_per_V = 0;          // near zero force, from the approach (6.5 step 2), > 0
  double f_r1_hz = 0;                  // first bending resonance (step 1), > 0
  double f_z1_hz = 0;                  // first zero of the in-contact FRF (step 3), > 0
  double pull_off_V = 0;               // y_po relative to the free baseline, <= 0
  double noise_pp_V = 0;               // in-contact noise, peak to peak, >= 0
  double setpoint_V = std::nan("");    // relative to the free baseline; NaN: the smallest safe
  double setpoint_noise_factor = 3.0;  // [2, 20]
  double delta = 0.4;                  // (0, 1]
  // Ours (the thesis states none): the bisection's gains keep this gain margin, [0, 20] dB. The
  // thesis's conditions bound the gain only through |Su| above w0 and the Su bandwidth; when the
  // loop's phase crossing lies below w0 (a physical scanner, whose first in-contact mode is its
  // 4.6 kHz extension) neither binds before the loop's stability limit, and a gain at that limit
  // oscillates in the scan (appendix-a: 22 900 1/s, within the bisection tolerance of the limit,
  // lost contact 41 times on 100 nm steps). 2 dB leaves thesis-rig's
  // selection, which |Su| bounds, as it was.
  double min_gain_margin_db = 2.0;
  double tip_half_angle_rad = 20.0 * 3.14159265358979323846 / 180.0;  // (0, pi/2)
  double tip_radius_m = 20e-9;                                        // >= 0
  double k_zp_m_per_V = 0;                                            // Z calibration, > 0
  Status Validate() const;
};

struct GainSelection {
  double ki_per_s = 0, w3db_hz = 0;     // selected I gain and its Su bandwidth
  double setpoint_V = 0, margin_V = 0;  // set-point and its distance to pull-off
  double v_min_m_s = 0, v_max_m_s = 0;  // 6.26, 6.25
  control::BisectionResult bisection;   // every gain tried, passing or failing, and why
  Json ToJson() const;
};

Result<GainSelection> SelectIGain(const GainInputs& in, const control::LoopOptions& o = {});

// The first bending pair as a measured in-contact FRF shows it (6.5 step 3): the resonance is
// the lowest-frequency bin in [f_lo, f_hi] that stands 1.5 x above the low-frequency level (the
// median |G| over [f_lo, 2 f_lo]: the in-contact DC plateau) and is the largest within +-20 % of
// its frequency; the zero the lowest |G| within a factor 2 of it (above for pole-then-zero, below
// for pole-zero flipping). Refused ("resonance not found") without such a peak or unless the
// notch lies below the low-frequency level / 1.5: no clear mode, or an SNR too low to see one.
struct FrfModes {
  double f_r1_hz = 0, f_z1_hz = 0;
  double peak_V_per_V = 0, notch_V_per_V = 0, median_V_per_V = 0;  // median: the low-frequency level
  // FitFirstModes only: the picks above before the fit replaced f_r1_hz / f_z1_hz (Hz), and the fit.
  double peak_hz = 0, notch_hz = 0;
  bool fitted = false;
  double zeta_r1 = 0, zeta_z1 = 0, fit_rms_rel = 0;
  double fit_dc_gain_V_per_V = 0;  // the fit's K
};
Result<FrfModes> FindFirstModes(const control::Frf& frf, double f_lo_hz = 50, double f_hi_hz = 10000);

// FindFirstModes refined by the pole-zero fit (pair_fit.hpp: FitFirstPair started at the DC
// gain, the peak and the notch; coherence as long as frf): f_r1_hz and f_z1_hz become the fitted
// natural frequencies and peak_hz / notch_hz keep the picks. The peak and the notch of a pair lie
// outside its natural frequencies by about zeta (thesis-rig, zeta 0.1 at 380 / 430 Hz: peak 356 Hz,
// notch 457 Hz), which the 6.5 bisection's w0 = min(w_z1, w_r1) and the RAOC's a0 must not
// inherit. A fit that fails or misfits by more than max_fit_rms_rel (relative complex RMS), and a
// pair beyond the fit's band (1.3 x the peak or notch above 2.5 kHz), keep the picks (fitted =
// false). Refusals: FindFirstModes'.
Result<FrfModes> FitFirstModes(const control::Frf& frf, const std::vector<double>& coherence, double dc_gain_V_per_V,
                               double max_fit_rms_rel = 0.25);

// ---- The thesis's own tuning example (6.5, Figs. 6-21 to 6-23) -----------------------------------
// Inputs printed in the thesis: DC gain 0.3 V/V, y_po -0.42 V, noise 5 mV p-p, w_z1 ~ 420 Hz,
// delta 0.4, tip half-angle 20 deg (the thesis's default when unknown), zero set-point force
// (y_s = 0). Not printed, ours: the first resonance and the dampings (the FRF of Fig. 6-22 is not
// legible in the OCR), the tip radius and k_zp. Results printed: ki = 4600, w_-3dB ~ 115 Hz,
// speeds 9.2 - 307 um/s.
//
// What the printed pair can be: for an I loop the Su bandwidth is ki DCgain / 2 pi up to the
// first mode's correction (family below: 1.0-1.25), so ki = 4600 1/s on 0.3 V/V is ~220 Hz,
// not 115 Hz, on any plant of the family. With the damping fixed by the printed 115 Hz the
// bisection gives ki = 2303 1/s in our units (C(s) = ki/s from PSD volts of error to control
// volts) and 4600 is 2.0 x that: the printed numbers are consistent if the thesis's ki is twice
// the loop's integral gain, C(s) = ki_thesis / (2 s). The thesis does not say why; we report
// both numbers and call 2 ki the "thesis convention".
struct TuningExampleOptions {
  double f_r1_hz = 380;  // the rig's first bending resonance (Ch. 4, Fig. 4-8; 6.9.2)
  double zeta = 0.1;     // damping of the resonance and of the zero, fixed by w_-3dB = 115 Hz
  double tip_radius_m = 20e-9;
  double k_zp_m_per_V = 131e-9;  // thesis-rig profile
};
struct TuningExampleFamilyPoint {
  double f_r1_hz = 0, zeta = 0, ki_per_s = 0, w3db_hz = 0;
};
struct TuningExample {
  GainInputs inputs;
  GainSelection selection;
  // ki DC / (2 pi): the Su bandwidth of a pure I on a flat plant of the DC gain, Hz.
  double flat_w3db_hz = 0;
  // The same bisection over a family of plants (resonance 300-700 Hz around the 420 Hz zero,
  // dampings 0.02-0.2): what the thesis's (ki, w_-3dB) pair can and cannot be.
  std::vector<TuningExampleFamilyPoint> family;
  // The thesis's ki = 4600 on the example plant: its Su bandwidth and |Su| DCgain above w0.
  double thesis_ki_w3db_hz = 0, thesis_ki_su_above_w0 = 0;
  // The selected gain in the thesis's convention (see above): 2 selection.ki_per_s.
  double ki_thesis_convention = 0;
  // The upper speed by (6.25) as printed, margin tan(a_p) ki_thesis k_zp / DCgain, m/s: the
  // thesis's 307 um/s with k_zp 131 nm/V. The loop's own ramp-error bound (selection.v_max_m_s,
  // control::ScanSpeedRangeI, checked by simulation) is DCgain x ki / ki_thesis = 0.15 x that:
  // with the thesis's convention for ki the printed form is optimistic by 2 / DCgain.
  double v_max_printed_6_25_m_s = 0;
};
Result<TuningExample> ThesisTuningExample(const TuningExampleOptions& o = {}, const control::LoopOptions& lo = {});

}  // namespace afm::tune
