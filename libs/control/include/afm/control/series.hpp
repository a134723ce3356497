// Controllers in series with an inner controller: creep compensation (thesis Ch. 5) and the
// trace-line feedforward on the retrace (thesis 6.6). Both narrow the inner controller's output
// limits every sample so that the total command stays within the DAC range; the inner
// controller's own anti-windup then sees exactly the command that is applied.
//
// Inner controller JSON: "inner": {"name": "<registry name>", "params": {...}}.
#pragma once
#include <memory>
#include <vector>

#include "afm/control/controller.hpp"

namespace afm::control {

// Inverse of an identified LTI creep model (relative degree zero, unit DC gain)
//     G_creep(s) = prod_i (s / wz_i + 1) / (s / wp_i + 1)
// followed by a roll-off pole:
//     Gcomp(s) = prod_i (s / wp_i + 1) / (s / wz_i + 1) * 1 / (s / wr + 1),  wr = 2 pi rolloff_hz.
// Each first-order section is discretised by Tustin (the roll-off pole pre-warped to its own
// frequency); output y[k] = G u[k] + R[k] with G > 0 the direct feedthrough and R the part due to
// the state, so an inner command range maps exactly onto the output range. Real-time safe after
// Configure. Frequencies in Hz.
class CreepInverseFilter {
 public:
  // pole_hz, zero_hz: the identified creep model's poles and zeros (equal counts, > 0).
  Status Configure(const std::vector<double>& pole_hz, const std::vector<double>& zero_hz, double rolloff_hz, double dt_s,
                   const std::string& path = "creep");
  void Reset();
  void SetSteadyState(double u);
  // Superpose the steady state of a constant input delta: output and state shift by delta
  // (unit DC gain), to be used with an input that is shifted by delta as well.
  void Shift(double delta);
  double gain() const { return g_; }       // direct feedthrough G (V/V)
  double residual() const;                 // R: output if the present input were 0
  double Step(double u) noexcept;          // returns y[k], advances the state
  signal::cd Response(double f_hz) const;  // discrete response at f
  ControllerLti ToLti() const;
  int sections() const { return static_cast<int>(n0_.size()); }

 private:
  // Section i: y = n0 u + w,  w+ = -a1 w + (n1 - a1 n0) u  (transposed direct form).
  std::vector<double> n0_, n1_, a1_, w_;
  double g_ = 1.0, dt_ = 0.0;
};

// "creep_comp": Vz = Gcomp(s) u_inner (see CreepInverseFilter).
// JSON: {"pole_hz": [Hz..], "zero_hz": [Hz..]   (the IDENTIFIED creep model, as fitted; the
//        same field names as a fitted LtiCreepParams), "rolloff_hz": Hz (default 1e4, in
//        [10, 0.45 fs]), "inner": {"name", "params"}}
class CreepCompController final : public Controller {
 public:
  std::string name() const override { return "creep_comp"; }
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;
  const CreepInverseFilter& filter() const { return filt_; }
  Controller* inner() const { return inner_.get(); }

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  void DoReset() override;
  void DoPreset(double u, double psd, double sp) override;
  void DoShift(double d) noexcept override;
  double Step(const Measurement& m) noexcept override;
  // z = creep(filter(u_inner)) ~ k_zp u_inner: the image is the inner controller's command.
  double PreFilterOutput() const noexcept override { return inner_ ? inner_->height_output() : last_output(); }

 private:
  std::unique_ptr<Controller> inner_;
  CreepInverseFilter filt_;
};

// "feedforward" (thesis 6.6): on the trace the command of the inner controller is recorded per
// sample together with the planned position x_frac; on the retrace of the same line (same
// Measurement::line) the recorded command is replayed mirrored in x as an additive term
//     ff(x) = gain * (V_trace(x) - V_trace(x_start)),
// x_start the position where the retrace begins (the end of the trace), so ff starts at zero and
// the inner controller's integrator keeps the level it had at the turnaround. When the retrace
// ends the term is handed over to the inner controller (ShiftOutput: bumpless), so the next
// trace starts from the command actually applied. The term is open loop: it does not change loop
// stability (Linearize is the inner controller's).
// Lookup: "mirror": "position" (default) interpolates V_trace at the retrace sample's x_frac
// (works for retrace speeds different from the trace, thesis 6.7); "index" uses trace sample
// N-1-j for retrace sample j (equal speeds). Position mode falls back to index when x_frac is NaN.
// Samples beyond the buffer capacity (context max_samples_per_pass) are not recorded.
// JSON: {"gain": [0, 2] (default 1), "mirror": "position" | "index", "inner": {"name", "params"}}
class FeedforwardController final : public Controller {
 public:
  std::string name() const override { return "feedforward"; }
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;
  Controller* inner() const { return inner_.get(); }
  double last_feedforward() const { return ff_; }
  int recorded_samples() const { return n_; }

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  void DoReset() override;
  void DoPreset(double u, double psd, double sp) override;
  void DoShift(double d) noexcept override { inner_->ShiftOutput(d); }
  double Step(const Measurement& m) noexcept override;

 private:
  double Lookup(const Measurement& m) noexcept;
  std::unique_ptr<Controller> inner_;
  double gain_ = 1.0;
  bool by_position_ = true;
  std::vector<double> v_, x_;  // recorded command (V) and position per trace sample
  int n_ = 0;                  // recorded samples of trace_line_
  int32_t trace_line_ = -1, retrace_line_ = -1;
  bool x_valid_ = false;  // all recorded positions finite
  int cursor_ = 0, retrace_count_ = 0;
  double ref_ = 0.0, ff_ = 0.0;
  ScanPhase last_phase_ = ScanPhase::kNone;
};

}  // namespace afm::control
