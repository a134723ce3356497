// The shared-memory contract between the sample loop (plant side) and a controller: what a lab
// builds its own controller against. Plain, trivially copyable, fixed-layout structs; no library
// or transport include. One SensorFrame per sample (60 kHz) from the plant side; the controller
// answers each with one ActuatorFrame carrying the same sequence number.
//
// Timing: SensorFrame seq k is the sensor sample at t_{k+1} = (k + 1) T taken after the plant held
// the actuator command of frame k - 1 (vz_applied_V) over [kT, (k+1)T). The ActuatorFrame answering
// seq k is applied over the next sample period.
#pragma once
#include <cstdint>
#include <type_traits>

namespace afm::frames {

// Scan direction of the sample (SensorFrame::direction).
enum Direction : uint8_t {
  kDirNone = 0,     // engage, retract, spectroscopy, idle
  kDirTrace = 1,    // first pass along a line
  kDirRetrace = 2,  // return pass along the same line
  kDirHold = 3,     // turnaround / line-end hold / slow-axis step
};

// SensorFrame::flags (bit set).
enum SensorFlags : uint32_t {
  kSensorInContact = 1u << 0,  // simulation truth, for recording only (a controller must not use it)
  kSensorEndOfRun = 1u << 1,   // last frame of the current run (engage, scan, retract ...)
  kSensorLineStart = 1u << 2,  // first sample of a trace or retrace pass
  // First frame of a closed-loop run (settle + raster of a job). Before answering it, the
  // controller starts bumplessly: its state is set so that the command stays at vz_applied_V
  // while psd_V equals setpoint_V (Controller::Preset). Frames before the first kSensorRunStart
  // of a run are not sent to the controller.
  kSensorRunStart = 1u << 3,
};

// ActuatorFrame::flags (bit set); the low 16 bits mirror afm::control::StatusFlag.
enum ActuatorFlags : uint32_t {
  kActSaturatedHigh = 1u << 0,
  kActSaturatedLow = 1u << 1,
  kActInvalidInput = 1u << 2,
  kActRetracted = 1u << 3,
  kActFault = 1u << 4,
  kActNoAnswer = 1u << 16,  // set by the plant side when no answer arrived (last vz held)
  // Set by the plant side (with kActNoAnswer) when an answer arrived but its vz_V was not finite
  // or outside [kDacMin_V, kDacMax_V]: it is not applied, the last vz is held.
  kActRefusedAnswer = 1u << 17,
};

// The DAC range of the Vz command, control volts: an ActuatorFrame::vz_V outside it is refused.
constexpr double kDacMin_V = -10.0;
constexpr double kDacMax_V = 10.0;

struct SensorFrame {
  uint64_t seq;            // sample number since the start of the run, 0, 1, 2, ...
  double time_s;           // t_{seq+1}, seconds since the start of the run
  double psd_V;            // vertical PSD (deflection) signal, volts
  double lateral_psd_V;    // lateral PSD (twist, friction) signal, volts
  double x_m, y_m, z_m;    // scanner position sensors, metres (z: extension towards the sample)
  double vz_applied_V;     // Vz command held over the sample that ended at time_s, control volts
  double vz_height_V;      // the height command of the same answer (ActuatorFrame::vz_height_V),
                           // control volts: what the height image is taken from
  double setpoint_V;       // deflection set-point for this sample, volts
  double x_frac;           // planned fast-axis position / scan width, 0 = left edge .. 1; NaN off-scan
  int32_t line;            // raster line, -1 when not scanning
  int32_t sample_in_pass;  // samples since the current pass began, -1 when not scanning
  uint8_t direction;       // Direction
  uint8_t reserved[3];
  uint32_t flags;  // SensorFlags
};

struct ActuatorFrame {
  uint64_t seq;  // seq of the SensorFrame this answers
  double vz_V;   // Vz command, control volts (finite, within [kDacMin_V, kDacMax_V])
  // The command before any actuator pre-filter (a creep-compensation filter: z ~ k_zp x this),
  // control volts; the height image is taken from it. A controller without a pre-filter sends
  // vz_V; a non-finite value is replaced by vz_V.
  double vz_height_V;
  uint32_t flags;  // ActuatorFlags
  uint32_t reserved;
};

static_assert(std::is_trivially_copyable_v<SensorFrame> && std::is_standard_layout_v<SensorFrame>);
static_assert(std::is_trivially_copyable_v<ActuatorFrame> && std::is_standard_layout_v<ActuatorFrame>);
static_assert(sizeof(SensorFrame) == 104, "SensorFrame layout is part of the shared-memory contract");
static_assert(sizeof(ActuatorFrame) == 32, "ActuatorFrame layout is part of the shared-memory contract");

}  // namespace afm::frames
