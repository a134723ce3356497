// Thesis 6.9.1 as a procedure (TUNE_RAOC, `afm tune raoc --job`): the RAOC's parameters and
// projection bounds from measurements only. The measurements are the gain procedure's
// (auto_tune.hpp: the approach's DC gain, pull-off and noise; the in-contact injection FRF with
// its SNR check; the first resonance and zero); then
//  1. the first pole-zero pair with its dampings, fitted to the measured FRF
//     (tune::FitFirstPair, started at the approach's DC gain and FindFirstModes' peak and notch);
//  2. a0 = w_r1^2, a1 = 2 zeta_r1 w_r1, b0 = G(0) a0, b2, b1 = 2 zeta_z1 w_z1 b2 and their bounds
//     (control::RaocDesignFromCharacteristics; the library's default tuning and bound widths unless
//     given): the "raoc" controller parameters;
//  3. the frozen-estimate loop of that design on the measured FRF (control::AnalyzeLoopFrf,
//     lockstep): stop "RAOC design not robust" when its gain margin is below min_gain_margin_db;
//  4. the scan speed v = 4 R_p f_r1 (6.9.1: "scan speed first") and the smallest set-point
//     y_s = y_po + |dy_PSD|, |dy_PSD| = v DCgain / (w_r1 tan(a_p) k_zp) (6.97), R_p and a_p the
//     job's tip, k_zp the instrument's Z calibration (m/V) as the plant reports it.
// Stop reasons are the gain procedure's (no contact, set-point not reached, contact lost during
// the experiment, SNR too low, resonance not found), "pole-zero fit failed" and the one of step 3.
#pragma once
#include <string>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/raoc.hpp"
#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/tune/pair_fit.hpp"

namespace afm::scan {

struct RaocProcedureOptions {
  control::RaocBoundWidths widths;  // defaults: raoc.hpp
  control::RaocTuning tuning;       // defaults: raoc.hpp (docs/controllers.md)
  double min_gain_margin_db = 6.0;  // frozen-loop gain margin required, [0, 40] dB
  Status Validate(const std::string& path) const;
};

struct RaocProcedureResult {
  GainProcedureResult measured;
  tune::PairFit fit;
  Json design;                  // "raoc" params (control::RaocParams JSON)
  control::LoopMargins frozen;  // frozen-estimate loop on the measured FRF
  double speed_m_s = 0;         // 4 R_p f_r1
  double dy_psd_V = 0;          // (6.97)
  double setpoint_V = 0;        // y_po + dy_psd_V
  Json ToJson() const;          // afm-raoc/1
};

// From the gain procedure's measurements (what afm-tuner calls after them).
Result<RaocProcedureResult> RaocFromMeasurements(const GainProcedureResult& measured, const RaocProcedureOptions& o);

// The whole procedure in this process (RunGainProcedure, then RaocFromMeasurements): the
// instrument's numbers equal these bit for bit (lockstep).
Result<RaocProcedureResult> RunRaocProcedure(const Job& job, const Json& injection, const GainProcedureOptions& g,
                                             const RaocProcedureOptions& o, const std::string& dir);

}  // namespace afm::scan
