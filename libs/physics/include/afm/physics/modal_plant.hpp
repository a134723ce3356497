// Linear modal plant (instrument-model issue, item 8; thesis 4.6.1, 6.9.2).
//
// The in-contact Vz -> PSD dynamics are given directly as a modal transfer function G(s)
// (afm::signal::ModalTf, control volts -> PSD volts on a hard sample). Effects attach to it:
//
//   u_eff = creep( E_v( Vz ) )                              (input side, control volts)
//   s     = G(s) u_eff + (DC gain / k_zp) (h(x, y) - gap0)  (deflection signal, volts)
//   psd   = offset + (in contact ? s : air(u_eff)) + drift(t) + noise + sum E_s(Vz, contact)  (volts)
// E_v: the profile's voltage-site effects in registry order (effect.hpp: hysteresis,
// sensitivity; here on control volts), E_s: its sensor-site effects (e.g. bending_psd).
//
// Topography enters as the output disturbance d_o = (DC gain / k_zp) h (thesis 6.2). Contact is
// lost when s falls below -pulloff_V (the pull-off deflection, thesis 6.5: y_po about -0.42 V) and
// regained when s returns to zero (touching at zero force). Out of contact the cantilever is free:
// its signal is zero deflection plus, when the profile has an "air" section, what the PSD sees
// of the scanner through the free lever (air_path.hpp: the holder's tilt in the first bending
// mode and the lever's response to its base motion; thesis 2.3, 6.5 step 1); the air path's
// state advances in and out of contact (the scanner moves either way). Sensor-site effects
// (effect.hpp) add what the PSD sees besides (e.g. bending_psd.hpp, a separately sized path).
// Lateral axes: x = k_xy * LP(Vx), LP the first-order 300 Hz HV-amplifier channel. Timing (both
// plants): Step(u[k]) holds u[k] over [kT, (k+1)T) and returns the sensor sample at t_{k+1}, so a
// controller fed that sample acts with no extra delay; creep and G(s) are cascaded through their
// sampled outputs (creep's 1.7 Hz dynamics make that exact to < 1e-4).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/rng.hpp"
#include "afm/physics/air_path.hpp"
#include "afm/physics/creep.hpp"
#include "afm/physics/effect.hpp"
#include "afm/physics/plant.hpp"
#include "afm/physics/zcal_cantilever.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

// Slow output drift: psd += rate * t + random walk, t from Reset (thesis 4.9, Fig. 4-25: the
// PSD drifts before any excitation, "instrument drift of 1.4 A/s was typical"). Profile section
// "drift": {"rate_V_per_s" | "rate_A_per_s", "walk_V_per_sqrt_s"}; rate_A_per_s states the rate
// as apparent deflection (A/s), converted with psd_V_per_m() (thesis-rig: 1.4 A/s = 0.321 mV/s).
// In contact the loop cannot tell it from a tip-sample Z drift: a closed-loop height image drifts
// by the same rate. Absent = no drift.
struct DriftParams {
  double rate_V_per_s = 0.0;       // deterministic drift rate of the PSD output, V/s
  double walk_V_per_sqrt_s = 0.0;  // random-walk intensity
  bool enabled() const { return rate_V_per_s != 0.0 || walk_V_per_sqrt_s != 0.0; }
};

struct ModalPlantParams {
  signal::ModalTf tf;  // Vz (control V) -> PSD (V), in contact, hard sample
  double sample_rate_hz = 60000.0;
  double k_zp_m_per_V = 131e-9;         // scanner z per control volt (thesis-rig: 131 nm/V)
  double k_xy_m_per_V = 2e-6;           // lateral scanner per control volt (40 um / 20 V)
  double xy_bandwidth_hz = 300.0;       // HV amplifier X/Y -3 dB (thesis 4.2)
  double pulloff_V = 0.42;              // contact lost when deflection signal < -pulloff_V
  double gap0_m = 0.0;                  // probe-surface gap at Vz = 0, h = 0
  double cantilever_k_N_per_m = 0.038;  // converts deflection into force (Appendix A cantilever)
  double noise_rms_m = 0.0;             // deflection noise (RMS, metres), band-limited
  double noise_bandwidth_hz = 10e3;     // noise band limit (2nd-order Butterworth)
  DriftParams drift;
  LtiCreepParams creep = LtiCreepParams::None();  // input-side creep (creep.hpp); none by default
  // Registered effects named by optional profile sections (effect.hpp); none by default.
  std::vector<EffectConfig> voltage_effects, sensor_effects;
  // The PSD's view of the scanner out of contact (air_path.hpp); profile section "air", absent = none.
  bool has_air = false;
  AirPathParams air;
  // The calibration cantilever on the scanner (zcal_cantilever.hpp; its base moves with z_m);
  // profile section "zcal", absent = none (PlantOutput::zcal_V stays 0).
  bool has_zcal = false;
  ZCalCantileverParams zcal;

  double psd_V_per_m() const { return tf.gain / k_zp_m_per_V; }
  Status Validate() const;
  static Result<ModalPlantParams> FromJson(const Json& j, const std::string& path);
};

// Height of the sample as the tip apex sees it (m) at scanner position (x, y) in metres.
// Must be real-time safe (no allocation); a null function means a flat sample at h = 0.
class Topography {
 public:
  virtual ~Topography() = default;
  virtual double Height(double x_m, double y_m) const noexcept = 0;
};

class ModalPlant final : public Plant {
 public:
  // Configure: validates and precomputes the ZOH discretisations (allocates). The topography
  // object must outlive the plant; nullptr = flat sample.
  static Result<std::unique_ptr<ModalPlant>> Create(const ModalPlantParams& p, const Topography* topo = nullptr);
  double sample_period_s() const override { return dt_; }
  void Reset(uint64_t seed) override;
  void Step(const PlantInput& in, PlantOutput* out) noexcept override;
  double k_zp_m_per_V() const override { return p_.k_zp_m_per_V; }
  double psd_V_per_m() const override { return p_.psd_V_per_m(); }
  // k_xy and the cantilever stiffness of the profile.
  PlantCalibration calibration() const override;
  // SetSteadyState; never refuses.
  Status Preset(double vz0_V, bool in_contact) override;
  const ModalPlantParams& params() const { return p_; }
  // Start in contact at rest with Vz = vz0 (no transient): used by frequency-response tests.
  void SetSteadyState(double vz0_V, bool in_contact);

 private:
  explicit ModalPlant(const ModalPlantParams& p, const Topography* topo);
  ModalPlantParams p_;
  const Topography* topo_;
  double dt_;
  signal::LtiStepper g_, lpx_, lpy_, noise_lp_, air_;
  LtiCreep creep_;
  ZCalCantilever zcal_;
  std::vector<std::unique_ptr<Effect>> voltage_, sensor_;
  double noise_gain_ = 0.0;
  Rng noise_rng_, drift_rng_;
  double t_ = 0.0, walk_ = 0.0;
  bool in_contact_ = true;
};

}  // namespace afm::physics
