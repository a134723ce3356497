// Raster trajectories (thesis 6.5 scan geometry, 6.7 variable speed).
//
// Geometry: a rectangle size_x (fast axis) x size_y (slow axis) centred at (center_x, center_y),
// rotated by angle_deg about its centre (scanner coordinates x, y, metres). Scan-frame
// coordinates: u along the fast axis, w along the slow axis,
//   x = cx + u cos(a) - w sin(a),   y = cy + u sin(a) + w cos(a),
//   u = (x_frac - 1/2) size_x,      w = ((line + 1/2) / lines - 1/2) size_y,
// line 0 at w = -size_y/2. Lateral commands are V = position / k_xy (k_xy in m per control volt).
//
// One line = trace (x_frac 0 -> 1), [turn hold], retrace (1 -> 0), [line hold, during which the
// slow axis steps to the next line]. A pass at speed v takes n = max(1, round(size_x / (v T)))
// samples (T the loop period); sample j of a trace has x_frac = (j + 1/2) / n, of a retrace
// 1 - (j + 1/2) / n.
//  triangle: trace and retrace at the same speed; line rate f_line = v / (2 size_x) when the
//            holds are zero (thesis: "line rate" counts trace + retrace).
//  ramp:     the retrace is a fast flyback at flyback_factor x v (sawtooth raster).
// Variable speed (thesis 6.7, THESIS_NOTES 11): holds dt1 at the line end after the trace and dt2
// after the retrace (> one period of the first bending mode); at the end of every pass the speed
// of the next pass is set from that pass's error, with e_RMS(0) and the error noise n_epp
// (peak-to-peak) measured in contact before the scan and from the pass e_max = max |psd - sp|,
// Vz(e_max), Vz_min (control volts), DCgain (PSD V per control V, identified at engage):
//   |e_max - e_RMS0| < n_epp / 2                    -> keep the speed
//   |Vz(e_max) - Vz_min| DCgain > n_epp (tall)       -> v *= beta1 DCgain |Vz(e_max) - Vz_min| / |e_max - e_RMS0|
//   otherwise                                        -> v *= beta2 n_epp / |e_max - e_RMS0|
// clamped to [min_factor, max_factor] x the nominal speed. Scan time grows by about
// 1 + f_line (dt1 + dt2). adapt "pass" (default): every pass's speed from the pass before it;
// "retrace": the thesis's sequence as written (6.7) - every trace at the nominal speed, its retrace
// at the speed set from that trace (the retrace is the image the trace has probed). start_factor:
// the first pass's speed relative to the nominal (1: the nominal).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/loop/loop.hpp"
#include "afm/loop/ports.hpp"
#include "afm/plan_frames.hpp"

namespace afm::scan {

struct VariableSpeedParams {
  bool enabled = false;
  double hold1_s = 2.0 / 60000.0;  // dt1, hold after the trace, [0, 1] s (thesis: 1-2 samples)
  double hold2_s = 3e-3;           // dt2, hold after the retrace, [0, 1] s (> 1 / f_r1: 2.6 ms at 380 Hz)
  double beta1 = 0.05;             // acceptable dynamic error fraction of the feature, (0, 1)
  double beta2 = 2.0;              // small-feature factor, [1, 100]
  double min_factor = 0.1;         // speed bounds relative to the nominal speed, (0, 1]
  double max_factor = 3.0;         // [1, 100]
  bool retrace_only = false;       // JSON "adapt": "pass" (false) | "retrace" (true)
  double start_factor = 1.0;       // the first pass at start_factor x the nominal speed, [min_factor, 1]
  Status Validate(const std::string& path) const;
  // JSON: false | true | {"enabled", "hold1_s", "hold2_s", "beta1", "beta2", "min_factor", "max_factor", "adapt", "start_factor"}
  static Result<VariableSpeedParams> FromJson(const Json& j, const std::string& path);
};

struct RasterParams {
  double size_x_m = 10e-6;                    // fast-axis scan size, (0, 1e-3] m
  double size_y_m = 10e-6;                    // slow-axis scan size, [0, 1e-3] m
  int lines = 64;                             // [1, 8192]
  int pixels = 128;                           // pixels per line, [2, 8192]
  double speed_m_s = 0.0;                     // tip speed on the trace, (0, 1e-2] m/s; 0: from line_rate_hz
  double line_rate_hz = 1.0;                  // trace+retrace pairs per second, (0, 1000] (used if speed_m_s == 0)
  double angle_deg = 0.0;                     // scan angle, [-360, 360]
  double center_x_m = 0.0, center_y_m = 0.0;  // |.| <= 1e-3 m
  std::string kind = "triangle";              // "triangle" | "ramp"
  double flyback_factor = 10.0;               // ramp only: retrace speed / trace speed, [1, 1000]
  double turn_hold_s = 0.0;                   // hold after the trace, [0, 10] s (conventional raster)
  double line_hold_s = 0.0;                   // hold after the retrace (slow-axis step), [0, 10] s
  VariableSpeedParams variable;

  // Trace speed (m/s) implied by speed_m_s or line_rate_hz.
  double trace_speed() const { return speed_m_s > 0 ? speed_m_s : 2.0 * size_x_m * line_rate_hz; }
  Status Validate(const std::string& path) const;
  // JSON: {"size_um", "size_y_um" (default size_um), "lines", "pixels", "speed_um_s" | "line_rate_hz",
  //        "angle_deg", "center_um": [x, y], "kind", "flyback_factor", "turn_hold_s", "line_hold_s"}
  static Result<RasterParams> FromJson(const Json& j, const std::string& path);
};

// The loop's ports the raster uses (loop/ports.hpp), named here as the scan code spells them.
using loop::PlanSource;
using loop::RasterCalibration;

// The raster planned segment by segment (trace, turn hold, retrace, line hold; frames::LinePlan):
// the scan side of the line plans (afm-scan sends them to afm-plant; in one process
// RasterTrajectory plays them directly). With variable speed the next pass's speed depends on the
// error of the pass just planned, so Next waits until all its samples were observed.
class RasterPlanner {
 public:
  enum class Poll { kPlan, kWait, kDone };
  // Validates; precomputes nothing large (plans any number of lines without allocating).
  static Result<RasterPlanner> Create(const RasterParams& p, const RasterCalibration& c);
  // The raster begins at line `line` (a resumed job: the lines before it were scanned by an
  // earlier attempt), at the nominal speed; [0, lines), else InvalidArgument. Restarts.
  Status StartAt(int line);
  // Back to the first line planned (StartAt's, 0 by default), the speed to nominal.
  void Restart();
  // The next segment (plan->sequence numbered from 0; run_id left to the caller). kWait: variable
  // speed and the last planned pass has samples not yet given to Observe (only when
  // wait_for_samples; otherwise the pass counts as over with what was observed). kDone: the
  // raster is over. Real-time safe.
  Poll Next(frames::LinePlan* plan, bool wait_for_samples = true) noexcept;
  // Every raster sample in order (trace and retrace samples feed the speed rules). Real-time safe.
  void Observe(const frames::SensorFrame& f) noexcept;

  // Planned lateral commands at (x_frac, line) (also the engage position: x_frac 0, line 0).
  void Position(double x_frac, int line, double* vx_V, double* vy_V) const;
  // Samples of a pass at speed v.
  int PassSamples(double v_m_s) const;
  const RasterParams& params() const { return p_; }
  const RasterCalibration& calibration() const { return c_; }
  // Per-pass speeds planned so far (trace, retrace alternating), m/s (allocated in Create).
  const std::vector<double>& pass_speeds() const { return speeds_; }
  int passes_done() const { return passes_done_; }
  uint64_t plans_issued() const { return issued_; }
  uint64_t planned_samples() const;  // for constant speed: exact total count (from the start line on)

 private:
  enum class Seg { kTrace, kTurnHold, kRetrace, kLineHold, kDone };
  void EndPass();
  void Fill(frames::LinePlan* plan, uint32_t segment, int samples, double speed) const;
  RasterParams p_;
  RasterCalibration c_;
  double v0_ = 0, v_ = 0, cos_ = 1, sin_ = 0;
  Seg next_ = Seg::kTrace;
  int line_ = 0, turn_n_ = 0, hold_n_ = 0;
  int start_line_ = 0;
  int passes_done_ = 0;
  uint64_t issued_ = 0;
  std::vector<double> speeds_;
  // The pass planned last whose end (speed update) is pending, and its statistics.
  bool pass_open_ = false;
  int pass_n_ = 0, observed_ = 0;
  double emax_ = 0, vz_at_emax_ = 0, vz_min_ = 0;
  bool stat_any_ = false;
};

// Plays one LinePlan sample by sample (afm-plant's side; the geometry of plan_frames.hpp).
class PlanPlayer {
 public:
  void Load(const frames::LinePlan& p) noexcept;
  // The segment's next sample; false when the segment is over (or nothing was loaded).
  bool Next(loop::PlanSample* s) noexcept;
  bool loaded() const { return loaded_; }
  const frames::LinePlan& plan() const { return plan_; }

 private:
  frames::LinePlan plan_{};
  int j_ = 0;
  bool loaded_ = false;
};

// The raster in one process: RasterPlanner + PlanPlayer with the plans handed over directly.
class RasterTrajectory final : public loop::Trajectory {
 public:
  static Result<RasterTrajectory> Create(const RasterParams& p, const RasterCalibration& c);
  Status StartAt(int line) { return planner_.StartAt(line); }  // RasterPlanner::StartAt
  bool Next(loop::PlanSample* s) noexcept override;
  void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame& a) noexcept override;
  void Restart();

  void Position(double x_frac, int line, double* vx_V, double* vy_V) const { planner_.Position(x_frac, line, vx_V, vy_V); }
  int PassSamples(double v_m_s) const { return planner_.PassSamples(v_m_s); }
  const RasterParams& params() const { return planner_.params(); }
  const std::vector<double>& pass_speeds() const { return planner_.pass_speeds(); }
  int passes_done() const { return planner_.passes_done(); }
  uint64_t planned_samples() const { return planner_.planned_samples(); }

 private:
  RasterPlanner planner_;
  PlanPlayer player_;
  bool done_ = false;
};

// The raster played from a PlanSource (ends at kPlanEnd or when the source is lost). While no plan
// is available it holds the scanner at the last commanded position (frames flagged kDirHold,
// counted in wait_samples).
class PlanTrajectory final : public loop::Trajectory {
 public:
  // (vx0_V, vy0_V): where the scanner is before the first plan (the engage position); max_passes
  // reserves pass_speeds.
  PlanTrajectory(PlanSource* src, double vx0_V, double vy0_V, double setpoint_V, size_t max_passes);
  bool Next(loop::PlanSample* s) noexcept override;
  const std::vector<double>& pass_speeds() const { return speeds_; }
  uint64_t wait_samples() const { return wait_samples_; }
  bool ended() const { return ended_; }
  bool lost() const { return lost_; }

 private:
  PlanSource* src_;
  PlanPlayer player_;
  loop::PlanSample last_{};
  std::vector<double> speeds_;
  uint64_t wait_samples_ = 0;
  bool ended_ = false, lost_ = false;
};

}  // namespace afm::scan
