// Reproduction of the thesis's control and scanning results (issue 4, "Reproduce the thesis";
// THESIS_NOTES sections 8-12) against the simulated instrument, in one process.
//
// Every number a controller needs is IDENTIFIED from a recording of the simulated instrument, the
// way an operator would measure it; the profile's true parameters are never read by the
// experiments (only the plant built from the profile is driven):
//  * IdentifyPlant (thesis 6.5 step 3): open loop in contact on a flat sample, Vz = offset +
//    white noise; Welch FRF u[k] -> y[k] (sampled, ZOH included); DC gain, first resonance f_r1
//    and the zero pair above it f_z1 (with dampings) by a least-squares fit of
//    K (s^2/wz^2 + 2 zz s/wz + 1) / (s^2/wp^2 + 2 zp s/wp + 1) e^{-s tau} to the FRF on
//    [20 Hz, 1.6 f_z1] (relative error, coherence-weighted); from the same FRF the highest
//    I gain with a 6 dB gain margin (L = ki L1 scales, ki = 10^((GM1 - 6)/20)) and the thesis 6.5
//    bisection gain (control::TuneIGainBisection).
//  * IdentifyCreep (thesis 5.2.3): open-loop Vz step in contact after a hold that measures the
//    drift (thesis 4.9, Fig. 4-25), the PSD recorded for a record length (thesis: 3 min),
//    block-averaged to 1 kHz, detrended by the hold's drift rate and fitted from 10 ms after the step with
//    physics::FitCreepLti (variable projection, real poles, relative degree zero). The PSD is
//    proportional to the scanner's z in contact on a hard sample, so its step response is the
//    creep step response times the DC gain.
//
// Experiments (each a set of afm-job/1 runs through Configure + RunSim, so `afm sim` reproduces
// any of them), scored as in the thesis:
//  "raoc"  item 1: RAOC vs the 6 dB-margin I on 530 nm steps (a 5 um wide step in a 10 um line)
//          at 30 and 70 um/s, one line; retrace maximum set-point error (A, via the PSD
//          sensitivity), slope errors, RAOC trace vs retrace; the library-default RAOC tuning and
//          (full run) a 16-line image for comparison.
//  "creep" item 2: I with and without creep_comp (identified model) on thesis-rig-creep:
//          530 nm steps at 2.8 um/s and 17.5 nm/s, 1590 nm steps at 10 um/s and 41.67 nm/s;
//          creep at top and bottom (MeasureSteps on the trace height image, the sidewall ramp and the
//          loop's ramp lag excluded by a margin), reduction factors;
//          the identified time constants off by +-10 % at the fast speeds.
//  "pid"   item 3: vendor PID (P = I = 150, D = 50 mapped by VendorPidTo620, 4 Hz line rate, a
//          large set-point) vs the I tuned by 6.5 (small set-point; bisection gain; pull-off
//          y_po from approach and retract; speed range 6.25/6.26, scanned at min(2 Hz, v_max / 2)):
//          RMS image height error (per-line offset removed) and maximum contact force; the same I
//          at the thesis's 2 Hz as an information row.
//  "ff"    item 4a: retrace maximum set-point error with and without feedforward on the 6 dB I.
//  "vs"    item 4b: variable speed vs constant speed at the same mean speed: maximum error and the
//          scan-time overhead.
//  "zcal"  Ch. 3: the full-range Z calibration with the piezoresistive cantilever on
//          thesis-rig-zcal (scan::RunZCalibration, zcal_procedure.hpp) against the plant's z, and
//          the conventional linear calibration's error at full range.
//  "tune"  the thesis's 6.5 tuning example from its printed inputs (tune::ThesisTuningExample):
//          ki, Su bandwidth and speed range, and the family of plants that shows what the printed
//          (ki, w_-3dB) pair can be.
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/raoc.hpp"
#include "afm/core/json.hpp"
#include "afm/core/plot.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/creep.hpp"
#include "afm/physics/profile.hpp"

namespace afm::scan {

// ---- Identification -------------------------------------------------------------------------
struct PlantIdOptions {
  uint64_t seed = 1;
  double vz_offset_V = 0.5;        // operating point (in contact on the flat sample), control V
  double excitation_rms_V = 0.05;  // white-noise perturbation of Vz (held per sample), V RMS
  int record_samples = 1 << 21;    // recorded samples (after 0.1 s of settling)
  int segment_length = 65536;      // Welch segment (resolution fs / L: 0.92 Hz, the 380 Hz peak is 15 Hz wide)
  double gm_db = 6.0;              // gain margin for the highest I gain
  double bisection_delta = 0.4;    // thesis 6.5
};
struct PlantId {
  control::RaocCharacteristics ch;  // identified DC gain (V/V), f_r1, zeta_r1, f_z1, zeta_z1
  double delay_s = 0;               // fitted pure delay (stands in for the neglected high modes)
  double fit_rms_rel = 0;           // RMS relative FRF misfit on the fit band
  double ki_6db = 0;                // highest I gain with gm_db gain margin on the measured FRF, 1/s
  double crossover_6db_hz = 0;
  double ki_bisection = 0, w3db_bisection_hz = 0;  // thesis 6.5 bisection
  control::Frf frf;                                // measured (sampled) FRF, u[k] -> y[k]
  std::vector<double> coherence;
  std::string method;  // one line: what was recorded and fitted
};
// profile: a modal profile (thesis-rig); the plant is built from it and driven open loop.
Result<PlantId> IdentifyPlant(const physics::Profile& profile, const PlantIdOptions& o = {});

struct CreepIdOptions {
  uint64_t seed = 1;
  double vz_before_V = 0.2, vz_step_V = 1.0;  // step from / by, control V (in contact)
  // Drift first (thesis 4.9, Fig. 4-25: the PSD recorded before the scanner is excited; 5.2.3:
  // "the instrument drift should be estimated" before the creep record): Vz held at vz_before_V
  // for this long, the drift rate is the least-squares slope of the hold's 1 kHz means, and the
  // whole record is detrended by it before the fit. 0 = no hold, no drift correction.
  double drift_hold_s = 60.0;
  double record_s = 180.0;    // after the step (thesis: 3 min)
  int order = 3;              // model order (thesis 4.9: 3rd order)
  double fit_start_s = 0.01;  // fast dynamics excluded: fit from the step + this
};
struct CreepId {
  physics::LtiCreepParams model;  // identified poles / zeros (Hz)
  double dc_gain_V_per_V = 0;     // final PSD step / Vz step
  double rms_residual_V = 0;
  double drift_V_per_s = 0;  // drift rate estimated from the hold (PSD V/s), removed before the fit
  double t_step_s = 0;       // time of the step in t_s (s)
  // Largest |fit - record| from 0.1 s (past the fast dynamics) to 1 s after the step, relative to the fitted step
  // amplitude (thesis 5.2.1 with Fig. 4-28: "as much as 5 nm error between the model and
  // experiment during the first second", about 1.5 % of a 340 nm step).
  double misfit_first_second_rel = 0;
  std::vector<double> t_s, psd_V, fit_V;  // decimated record (detrended) and fit (for plots)
  std::string method;
};
Result<CreepId> IdentifyCreep(const physics::Profile& profile, const CreepIdOptions& o = {});

// ---- Reproduction ---------------------------------------------------------------------------
struct ReproduceOptions {
  bool quick = false;  // fewer, shorter lines and records (tests)
  uint64_t seed = 1;
  std::vector<std::string> only;  // experiments to run ("raoc", "creep", "pid", "ff", "vs", "tune", "zcal"); empty: all
  // RAOC tuning used by item 1 (the design follows RaocDesignFromCharacteristics). Library
  // defaults except a faster loop: observer triple pole 2.2 f_r1 (836 Hz; Appendix A: 1 kHz =
  // 2.63 f_r1) and damping rate 5 w_r1 (library default 1.8 f_r1, 4 w_r1). Frozen loop on the
  // measured thesis-rig FRF: gain margin 4.5 dB, phase margin 25 deg (default tuning: 8.6 dB,
  // 34 deg). The default tuning is run as well and reported (row raoc_vs_i_30_default_tuning).
  control::RaocBoundWidths raoc_widths;
  control::RaocTuning raoc_tuning = [] {
    control::RaocTuning t;
    t.observer_over_fr1 = 2.2;
    t.rate_over_wr1 = 5.0;
    return t;
  }();
  // Item 1 is scored on one line's retrace, as the thesis (Figs. 6-27 to 6-29); the full run adds
  // a 16-line image at 30 um/s (rows raoc_vs_i_30_16_lines*), where the adaptation has drifted.
  int raoc_lines = 1;
  bool verbose = false;  // progress lines on stderr
};

struct ReproRow {
  std::string id, quantity, unit;
  double thesis = 0, ours = 0;
  std::string threshold;  // e.g. ">= 20" or ">= 2 and <= 8" (ours compared with it); "" for no threshold
  bool has_threshold = false;
  bool pass = true;
  std::string note;  // where ours and the thesis differ and why
};

struct Reproduction {
  std::vector<ReproRow> rows;                                       // the table (required ids first in each experiment)
  std::vector<std::pair<std::string, std::string>> identification;  // (what, how / numbers)
  std::vector<std::pair<std::string, Figure>> figures;              // (file name, figure)
  Json details;                                                     // every number measured (for the JSON and the report)
  double seconds = 0;
  bool quick = false;
  const ReproRow* Find(const std::string& id) const;
};

Result<Reproduction> Reproduce(const ReproduceOptions& o = {});

// docs: writes reproduction.md, reproduction.json and reproduction/<figure>.svg into dir.
Status WriteReproduction(const Reproduction& r, const std::string& dir);
// The JSON rows document: [{"id","quantity","unit","thesis","ours","threshold","pass"}, ...].
Json RowsToJson(const Reproduction& r);

}  // namespace afm::scan
