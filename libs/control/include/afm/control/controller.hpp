// The controller interface (in the spirit of ros2_control): configure (validates, allocates, may
// fail with a message naming the field), reset, and a real-time update that never throws, never
// allocates and never logs. A controller sees only what a real one sees: the measured PSD signal,
// the set-point and the scan's line/direction information. It never sees the plant.
//
// Signals and sign convention (project-wide):
//   * psd_V: vertical PSD (deflection) signal, volts. setpoint_V: its desired value, volts.
//   * error e = setpoint_V - psd_V (volts).
//   * output: Vz command in control volts at the DAC (+-10 V by default), saturated to the
//     context's range. +Vz extends the scanner towards the sample, which increases the deflection
//     in contact (plant DC gain > 0, +0.3 V/V on thesis-rig). A positive integral gain therefore
//     raises Vz while the deflection is below the set-point.
//
// Invalid input (NaN or infinite psd_V or setpoint_V) puts the controller in a safe state and
// raises kInvalidInput; nothing non-finite ever reaches the DAC:
//   * on_invalid = "hold" (default): the last valid output is held, the internal state is frozen
//     and the controller resumes from it with the next valid sample.
//   * on_invalid = "retract": the output ramps down to output_min_V at retract_rate_V_per_s and
//     stays there (kRetracted latched) until Reset() or Preset(); contact is presumed lost.
// A non-finite value produced internally (not expected with validated parameters; guarded)
// holds the last valid output and latches kFault until Reset().
#pragma once
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::control {

// Which part of the raster the sample belongs to (set by the scanning code).
enum class ScanPhase : uint8_t {
  kNone = 0,     // not scanning (engage, spectroscopy, idle) or unknown
  kTrace = 1,    // first pass along a line
  kRetrace = 2,  // return pass along the same line
  kHold = 3,     // turnaround / line-end hold / slow-axis step
};

// One sample as the controller sees it.
struct Measurement {
  double psd_V = 0.0;       // measured vertical PSD signal, V
  double setpoint_V = 0.0;  // deflection set-point, V
  ScanPhase phase = ScanPhase::kNone;
  int32_t line = -1;            // raster line number (>= 0 while scanning), -1 unknown
  int32_t sample_in_pass = -1;  // samples since the current trace/retrace pass began, -1 unknown
  // Planned fast-axis position as a fraction of the scan width, 0 = left edge, 1 = right edge
  // (the same position has the same value on trace and retrace). NaN: unknown.
  double x_frac = std::numeric_limits<double>::quiet_NaN();
};

// Facts a controller is configured with (besides its own parameters).
struct ControllerContext {
  double sample_period_s = 1.0 / 60000.0;  // fixed loop period (thesis: 60 kHz)
  double output_min_V = -10.0;             // DAC range, control volts
  double output_max_V = 10.0;
  int max_samples_per_pass = 1 << 20;  // capacity hint for line buffers (feedforward)
  std::string path = "controller";     // prefix of error messages ("<path>.<field>: ...")
  Status Validate() const;
};

// Status flags (bit set). status() describes the last Update; sticky_status() accumulates since
// Reset() / ClearStickyStatus().
enum StatusFlag : uint32_t {
  kOk = 0,
  kSaturatedHigh = 1u << 0,     // output at output_max_V
  kSaturatedLow = 1u << 1,      // output at output_min_V
  kInvalidInput = 1u << 2,      // NaN/inf measurement: safe state applied
  kRetracted = 1u << 3,         // retract mode engaged (latched until Reset/Preset)
  kFault = 1u << 4,             // internal non-finite value: holding (latched until Reset)
  kProjectionActive = 1u << 5,  // adaptive: an estimate sits on a projection bound
};

// Linear time-invariant model of a controller for loop analysis: a discrete state space from the
// error e[k] = setpoint - psd (V) to the output (V), sampled at the controller's period, exactly
// what Update computes when nothing saturates (delay_samples = 0, B1 = 0).
using ControllerLti = signal::DiscreteStateSpace;

class Controller {
 public:
  virtual ~Controller() = default;

  // Registry name ("i", "pi", ...).
  virtual std::string name() const = 0;

  // Validates params (every field named in errors with its allowed range; unknown fields
  // rejected), allocates and resets. Common fields accepted by every controller:
  //   "on_invalid": "hold" | "retract"   (default "hold")
  //   "retract_rate_V_per_s": number in [1, 1e9] (default 1e4: full 20 V range in 2 ms)
  // On failure the controller is left unconfigured: configured() is false and Update returns
  // 0 V with kFault raised.
  Status Configure(const Json& params, const ControllerContext& ctx);
  bool configured() const { return configured_; }

  // Back to the state right after Configure: output 0 V, integrators and estimates at their
  // initial values, flags cleared.
  void Reset();

  // Bumpless start: set the internal state so that, with psd_V at setpoint_V, the output is
  // output_V (clamped to the range) and stays there. Clears hold/retract/fault. Real-time safe.
  void Preset(double output_V, double psd_V, double setpoint_V);

  // Bumpless offset: from now on the command is larger by delta_V (volts) as if the controller's
  // integral state had accumulated it; the error dynamics are unchanged. Used to hand a
  // feed-forward term over to the controller. Real-time safe.
  void ShiftOutput(double delta_V) noexcept;

  // One real-time sample: never throws, never allocates; returns the Vz command (control volts),
  // finite and within the current output limits.
  double Update(const Measurement& m) noexcept;

  // Output limits used from now on (real-time safe). Composite controllers narrow the limits of
  // their inner controller every sample so that the total command stays within the DAC range
  // (anti-windup through the whole chain). lo <= hi required (swapped otherwise).
  void SetOutputLimits(double lo_V, double hi_V) noexcept;
  double output_min() const { return lo_; }
  double output_max() const { return hi_; }

  uint32_t status() const { return status_; }
  uint32_t sticky_status() const { return sticky_; }
  void ClearStickyStatus() { sticky_ = 0; }
  uint64_t invalid_samples() const { return invalid_count_; }
  uint64_t saturated_samples() const { return saturated_count_; }
  double last_output() const { return last_; }
  // The command the height image is taken from, control volts: the output before any actuator
  // pre-filter (creep_comp: its inner controller's command), else last_output(). Real-time safe.
  double height_output() const noexcept { return PreFilterOutput(); }
  const ControllerContext& context() const { return ctx_; }
  double dt() const { return ctx_.sample_period_s; }

  // Linearisation for loop analysis (see ControllerLti). Linear controllers always succeed after
  // Configure; an adaptive controller linearises at its present (frozen) estimates.
  virtual Result<ControllerLti> Linearize() const = 0;

  // Named internal quantities for plots and tests (non-real-time; allocates).
  virtual std::vector<std::pair<std::string, double>> Internals() const { return {}; }

  // The parameters as configured, including defaults (non-real-time).
  Json params() const { return params_; }

 protected:
  // Reads the controller's own fields from r (r.reject_unknown() is called afterwards).
  virtual Status DoConfigure(JsonReader& r, const ControllerContext& ctx) = 0;
  virtual void DoReset() = 0;
  // Must leave the controller so that Step with e = 0 returns output_V (already clamped).
  virtual void DoPreset(double output_V, double psd_V, double setpoint_V) = 0;
  // Add delta to the command (integral state and any output filter; see ShiftOutput).
  virtual void DoShift(double delta_V) noexcept = 0;
  // One sample with valid (finite) inputs. Must respect [lo_, hi_] with its own anti-windup
  // (the base clamps again as a last guard). May set flags via raise().
  virtual double Step(const Measurement& m) noexcept = 0;

  void raise(uint32_t flags) noexcept { status_ |= flags; }
  // See height_output(); controllers that pre-filter their command override it.
  virtual double PreFilterOutput() const noexcept { return last_; }
  double lo_ = -10.0, hi_ = 10.0;

 private:
  ControllerContext ctx_;
  Json params_;
  bool configured_ = false;
  bool retract_mode_ = false;
  double retract_rate_ = 1e4;
  bool faulted_ = false, retracting_ = false;
  double last_ = 0.0;
  uint32_t status_ = 0, sticky_ = 0;
  uint64_t invalid_count_ = 0, saturated_count_ = 0;
};

// ---- helpers shared by the controller implementations (not real-time unless stated) --------

// Clamp (real-time safe).
inline double Clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

// Discrete SISO state space x[k+1] = Ad x + B u, y = C x + D u (no delay) from matrices.
ControllerLti MakeLti(const signal::Mat& Ad, const signal::Mat& B, const signal::Mat& C, const signal::Mat& D, double dt);
// Series connection of discrete SISO systems u -> a -> b -> y (same dt, no delays).
ControllerLti SeriesLti(const ControllerLti& a, const ControllerLti& b);
// Frequency response of a delay-free discrete SISO system at f (Hz).
signal::cd LtiResponse(const ControllerLti& s, double f_hz);

}  // namespace afm::control
