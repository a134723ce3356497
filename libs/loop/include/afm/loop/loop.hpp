// The closed loop as a pure function of (plant, link to a controller, trajectory): one sample is
//   plant.Step(Vx, Vy, Vz held)  ->  SensorFrame  ->  link.Send  ->  link.Receive  ->  ActuatorFrame
// and the ActuatorFrame's vz is held over the next sample (plant.hpp timing: Step(u[k]) returns
// the sensor sample at t_{k+1}; the command computed from it is u[k+1]).
// Deterministic: nothing here draws random numbers or reads a clock; a plant reset with the same
// seed and the same trajectory give bit-identical frames.
// The loop talks to a SampleLink, so the multi-process services (shared memory) run this very
// code with another link; InProcessLink calls a controller directly.
#pragma once
#include <cstdint>

#include "afm/control/controller.hpp"
#include "afm/frames.hpp"
#include "afm/physics/plant.hpp"

namespace afm::loop {

// One sample of the plan: the lateral commands and the scan bookkeeping for the step about to be
// taken (held over that sample period).
struct PlanSample {
  double vx_V = 0.0, vy_V = 0.0;  // lateral control volts (DAC)
  double setpoint_V = 0.0;        // deflection set-point, volts (absolute PSD volts)
  double x_frac = 0.0 / 0.0;      // planned fast-axis fraction, NaN off-scan
  int32_t line = -1;
  int32_t sample_in_pass = -1;
  uint8_t direction = frames::kDirNone;
  uint32_t flags = 0;  // frames::SensorFlags to put on the frame (e.g. kSensorLineStart)
};

// Source of the plan, one sample at a time. Next returns false when the run is over (the loop
// stops without stepping). Observe sees every frame after the controller answered (variable-speed
// rules, engage termination). Both real-time safe.
class Trajectory {
 public:
  virtual ~Trajectory() = default;
  virtual bool Next(PlanSample* s) noexcept = 0;
  virtual void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame& a) noexcept {}
};

// Transport between the sample loop and the controller. Send publishes one sensor frame;
// Receive takes the answer to the most recent frame (false: none available; the loop then holds
// the last command and flags the sample kActNoAnswer). Real-time safe.
class SampleLink {
 public:
  virtual ~SampleLink() = default;
  virtual bool Send(const frames::SensorFrame& f) noexcept = 0;
  virtual bool Receive(frames::ActuatorFrame* a) noexcept = 0;
};

// One sample's exchange with the controller: sends f and takes its answer into *a. Returns true
// when the answer is usable (received, for f.seq, vz_V within [kDacMin_V, kDacMax_V], so finite).
// Otherwise *a is the held answer: seq f.seq, vz_V = f.vz_applied_V, vz_height_V = f.vz_height_V
// (the command of the previous sample stays), flags kActNoAnswer, plus kActRefusedAnswer when an
// answer arrived with a vz_V out of range or not finite: a broken controller never reaches the DAC.
// Every closed loop (RunLoop, replay) exchanges through this. Real-time safe.
bool ExchangeSample(SampleLink& link, const frames::SensorFrame& f, frames::ActuatorFrame* a) noexcept;

// The controller runs inside Send (same thread); Receive returns its answer once. A frame flagged
// kSensorRunStart presets the controller first (frames.hpp).
class InProcessLink final : public SampleLink {
 public:
  explicit InProcessLink(control::Controller* c) : c_(c) {}
  void set_controller(control::Controller* c) { c_ = c; }
  control::Controller* controller() const { return c_; }
  bool Send(const frames::SensorFrame& f) noexcept override;
  bool Receive(frames::ActuatorFrame* a) noexcept override;

 private:
  control::Controller* c_;
  frames::ActuatorFrame pending_{};
  bool have_ = false;
};

// Receives every sample with the truth the plant computed (images, scoring). Real-time safe.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  virtual void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& truth) noexcept = 0;
};

// State carried from one run to the next (engage -> scan -> retract share one plant).
struct LoopState {
  uint64_t seq = 0;           // next sample number
  double time_s = 0.0;        // time at the start of the next sample, s
  double vz_V = 0.0;          // command held over the next sample, control volts
  double vz_applied_V = 0.0;  // command that was held over the latest sample (gave `last`)
  // Height commands (frames::ActuatorFrame::vz_height_V) of the same two answers; NaN: as vz_V.
  double vz_height_V = 0.0 / 0.0;
  double vz_height_applied_V = 0.0 / 0.0;
  physics::PlantOutput last{};  // latest plant output
};

struct RunStats {
  uint64_t samples = 0;
  uint64_t no_answer = 0;  // samples whose command was held for want of an answer
};

// Runs until the trajectory ends or max_samples were taken (0: no limit). sink may be null.
RunStats RunLoop(physics::Plant& plant, SampleLink& link, Trajectory& traj, LoopState* state, SampleSink* sink = nullptr,
                 uint64_t max_samples = 0) noexcept;

// Measurement a controller sees for a frame (frames -> control types).
control::Measurement ToMeasurement(const frames::SensorFrame& f) noexcept;

}  // namespace afm::loop
