// The plant contract shared by the linear modal plant and the physical plant (thesis Ch. 2, 4).
// Inputs are the control voltages at the DAC (volts, +-10 V; the x20 high-voltage amplifier is
// part of the plant). Outputs are what the instrument's sensors give plus the simulation's truth
// (for scoring only; a controller never sees the truth fields).
//
// Sign conventions: +Vz extends the scanner towards the sample (more deflection in contact);
// deflection > 0 bends the cantilever away from the sample (repulsive force); the vertical PSD
// signal grows with deflection. Height of the sample surface h > 0 is towards the probe.
#pragma once
#include <cstdint>
#include <limits>

#include "afm/core/status.hpp"

namespace afm::physics {

struct PlantInput {
  double vx_V = 0.0;  // control volts, lateral x (DAC, before the x20 amplifier)
  double vy_V = 0.0;  // control volts, lateral y
  double vz_V = 0.0;  // control volts, vertical
};

struct PlantOutput {
  // Measured (what a controller may see).
  double psd_V = 0.0;          // vertical PSD (deflection) signal, volts
  double lateral_psd_V = 0.0;  // lateral PSD (twist / friction) signal, volts
  // The full-range calibration cantilever's bridge voltage (zcal_cantilever.hpp, thesis Ch. 3),
  // volts; 0 for a plant without one (a profile without a "zcal" section). Not yet a frame field.
  double zcal_V = 0.0;
  // Truth (for images and scoring).
  double x_m = 0.0, y_m = 0.0, z_m = 0.0;  // scanner position at the probe (z: extension)
  double deflection_m = 0.0;               // true cantilever tip deflection
  double force_N = 0.0;                    // tip-sample force (repulsive > 0)
  double height_m = 0.0;                   // sample height under the tip (as the tip sees it)
  bool in_contact = false;
};

// Calibration constants of an instrument besides k_zp and the PSD sensitivity (what a calibration
// would give; used to convert signals for people and to plan the raster, never by a controller's
// update).
struct PlantCalibration {
  // Lateral scanner gain, m per control volt. NaN: the plant has no static figure for it (its
  // lateral path is a dynamic model) and the user of the plant measures it (afm sim: x after
  // 50 ms at Vx = 1 V).
  double k_xy_m_per_V = std::numeric_limits<double>::quiet_NaN();
  // Cantilever static stiffness, N/m (force = k x deflection); 1 when the plant has no cantilever
  // model (forces then read as deflections in metres).
  double k_cantilever_N_per_m = 1.0;
};

// Base class of simulated instruments. Configure (allocating, may fail) happens outside the loop;
// Step advances exactly one sample period with the input held (zero-order hold), never throws
// and never allocates.
class Plant {
 public:
  virtual ~Plant() = default;
  virtual double sample_period_s() const = 0;
  // Restart from rest with the given noise seed (state at the initial input, out of contact).
  virtual void Reset(uint64_t seed) = 0;
  virtual void Step(const PlantInput& in, PlantOutput* out) noexcept = 0;
  // Static facts a calibration would give (used to convert signals for people, never by a
  // controller's update): z per control volt (m/V) and the PSD volts per metre of deflection
  // in contact on a hard sample.
  virtual double k_zp_m_per_V() const = 0;
  virtual double psd_V_per_m() const = 0;
  virtual PlantCalibration calibration() const { return {}; }
  // After Reset: puts the plant at rest at the constant command vz0_V as after a long wait there
  // (no transient), in or out of contact. A plant whose state cannot be set so (a nonlinear
  // contact model, a replay) refuses and stays as it is, at rest at Vz = 0. Not real-time (called
  // outside the loop). A decorator (e.g. a real-time pacer) forwards this and calibration() to
  // the plant it wraps.
  virtual Status Preset(double vz0_V, bool in_contact) {
    return Status::Unimplemented("plant: no steady-state preset (the plant starts at rest at Vz = 0)");
  }
};

}  // namespace afm::physics
