// Engage, retract and force spectroscopy: open-loop Vz ramps run through the same closed loop
// (loop::RunLoop over an InProcessLink) with a ramp "controller", so a service runs them with the
// same code. Units: Vz in control volts, rates in control volts per second (speed / k_zp), PSD in
// volts, deflection in metres (PSD / psd_V_per_m), force in newtons (k_cantilever x deflection).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/loop/loop.hpp"

namespace afm::scan {

// Samples recorded along a ramp.
struct Curve {
  std::vector<double> t_s, vz_V, psd_V, z_m, force_N, lateral_V;
  std::vector<uint8_t> contact;
  size_t size() const { return t_s.size(); }
  void Reserve(size_t n);
};

struct RampSpec {
  double vx_V = 0, vy_V = 0;         // lateral position held
  double rate_V_per_s = 0;           // signed Vz ramp rate (0: hold)
  double vz_target_V = 0;            // the ramp stops here (then holds)
  double trigger_psd_V = 0.0 / 0.0;  // stop (and hold) as soon as psd >= trigger (NaN: none)
  double hold_after_s = 0;           // samples taken after the stop
  double setpoint_V = 0;             // reported on the frames
  uint64_t max_samples = 6000000;    // safety limit
};
struct RampOutcome {
  bool triggered = false;  // trigger reached (else target or limit)
  bool limit = false;      // stopped by max_samples
  uint64_t samples = 0;
  uint64_t stop_index = 0;  // sample index at which the ramp stopped
};
// Runs a ramp from state->vz_V; rec (may be null) receives every sample (capacity reserved here).
RampOutcome RunRamp(physics::Plant& plant, loop::LoopState* state, const RampSpec& spec, Curve* rec);

struct EngageParams {
  double start_gap_m = 200e-9;  // tip-surface gap at the start, [0, 1e-4] m (sets the plant's gap0)
  double speed_m_s = 2e-6;      // approach speed, (0, 1e-3] m/s
  double max_travel_m = 5e-6;   // give up after this much z travel, (0, 1e-4] m
  double baseline_s = 0.01;     // free-cantilever baseline averaging time, [1e-4, 10] s
  double settle_s = 0.05;       // closed-loop settling at the set-point before the scan, [0, 100] s
  Status Validate(const std::string& path) const;
  // JSON: {"start_gap_nm", "speed_um_s", "max_travel_um", "baseline_s", "settle_s"}
  static Result<EngageParams> FromJson(const Json& j, const std::string& path);
};

struct EngageResult {
  bool reached = false;       // the set-point was reached
  double baseline_V = 0;      // free-cantilever PSD mean
  double baseline_rms_V = 0;  // free-cantilever PSD noise (RMS)
  double vz_contact_V = 0;    // Vz where the deflection first rose above the noise threshold
  double vz_end_V = 0;        // Vz at the set-point (engage stop)
  double psd_end_V = 0;
  bool pull_in = false;       // a snap-in dip below -threshold was seen before contact
  double pull_in_defl_V = 0;  // its depth (negative PSD volts relative to the baseline)
  double pull_in_vz_V = 0;
  double dc_gain_V_per_V = 0;  // identified in-contact PSD volts per control volt (fit on the ramp)
  double time_s = 0;           // engage duration (baseline + approach)
  Curve curve;                 // the approach
};
// Baseline, then approach at speed until psd >= baseline + setpoint_defl_V. k_zp in m/V.
Result<EngageResult> Engage(physics::Plant& plant, loop::LoopState* state, double vx_V, double vy_V, double setpoint_defl_V,
                            const EngageParams& p);

struct RetractResult {
  double pull_off_defl_V = 0;  // most negative deflection signal before release (rel. baseline)
  double pull_off_vz_V = 0;
  bool released = false;  // out of contact at the end (truth)
  double time_s = 0;
};
Result<RetractResult> Retract(physics::Plant& plant, loop::LoopState* state, double vx_V, double vy_V, double distance_m, double speed_m_s,
                              double baseline_V);

// Force spectroscopy: approach to a trigger, dwell, retract by a distance; at one point or on a
// grid over the scan area.
struct SpectroscopyParams {
  double start_gap_m = 200e-9;        // [0, 1e-4] m
  double speed_m_s = 1e-6;            // approach and retract speed, (0, 1e-3] m/s
  double trigger_defl_V = 0.2;        // PSD volts above the baseline that end the approach, (0, 20]
  double dwell_s = 0.0;               // [0, 10] s
  double retract_m = 400e-9;          // retract distance below the trigger point, (0, 1e-4] m
  int grid_x = 1, grid_y = 1;         // [1, 64] points (1 x 1: one point at the centre)
  double size_x_m = 0, size_y_m = 0;  // grid extent, [0, 1e-3] m
  // Retract at least back to the Vz the point's approach started from (an approach that ended
  // far into contact, e.g. without reaching the trigger, still ends out of contact). Not in the
  // JSON: set by the approach run (approach_run.hpp).
  bool retract_to_start = false;
  // The grid's centre, m (not in the JSON: the approach run puts it at the job's start position).
  double center_x_m = 0, center_y_m = 0;
  Status Validate(const std::string& path) const;
  static Result<SpectroscopyParams> FromJson(const Json& j, const std::string& path);
};
struct ForceCurveResult {
  double x_m = 0, y_m = 0;
  bool triggered = false;
  bool pull_in = false;
  double pull_in_force_N = 0, pull_in_z_m = 0;    // most attractive force before contact; piezo z
  double pull_off_force_N = 0, pull_off_z_m = 0;  // most negative force on the retract
  double slope_V_per_V = 0;                       // in-contact slope of the PSD against Vz (approach, 20-90 % of trigger)
  double slope_m_per_m = 0;                       // the same as deflection per piezo displacement (1 = hard sample)
  double baseline_V = 0;
  Curve approach, retract;
};
}  // namespace afm::scan

namespace afm::scan {
// Runs the spectroscopy on the plant (the plant's gap0 sets the first point's start gap); k_xy:
// lateral m per control volt; k_cantilever_N_per_m converts the measured deflection into force.
Result<std::vector<ForceCurveResult>> Spectroscopy(physics::Plant& plant, loop::LoopState* state, const SpectroscopyParams& p,
                                                   double k_xy_m_per_V, double k_cantilever_N_per_m);
}  // namespace afm::scan
