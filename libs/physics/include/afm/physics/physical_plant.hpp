// The physical plant: the instrument assembled from its physical modules (thesis Ch. 2 and 4),
// advanced one sample at a time by the split scheme, with a SUNDIALS CVODE reference.
//
// Signal path (SI inside; inputs are control volts at the DAC):
//   DAC (14 bit, +-10 V) -> HV amplifier per channel (x20; X/Y 300 Hz, Z two 8 kHz sections)
//   -> [voltage-site effects on the Vz electrode, if the profile names them (effect.hpp:
//      hysteresis, sensitivity; VoltageNonlinearity)]
//   -> creep G_creep(s) per electrode (LTI, relative degree zero)
//   -> scanner (modal: x, y, z, theta_x, theta_y at the cantilever holder)
//   -> cantilever base motion: u_b = -z (z extends the scanner towards the sample), base
//      rotation th_b = theta_y (a cantilever along +x is raised by theta_y)
//   -> cantilever modes + tip-sample force F(delta) (Maugis-Dugdale / DMT / Hertz, vdW), friction
//   -> PSD = S_psd (w'(x_s) + th_b + k_xc twist) + detector noise + sensor-site effects (driven by
//      the control volts Vz after the DAC and the contact state) -> ADC (16 bit, +-10 V).
//      The scanner model's eccentric Vz -> theta_y coupling (scanner.hpp) already puts the tube's
//      bending into th_b; the bending_psd effect is an extra, separately sized path (default off).
// Out of contact (thesis 2.3, 6.5 step 1: what the `air` procedure measures, scan/air_run.hpp)
// this is the PSD's only view of the scanner: the free lever rides on the holder, so
//   psd = S_psd (th_b + w'(x_s)),  w the lever's modes driven by its base motion u_b = -z and th_b
// (the cantilever's state-space inputs kBaseDisplacement, kBaseRotation), in rad at the spot:
// below the lever's 11.5 kHz it follows its base and the PSD reads th_b, whose first bending mode
// (380 Hz, ScannerModal::ThesisDefault: -4 rad/m x z x share 0.9, thesis 3.3) is a peak of about
// 582 V/rad x 4.7e-7 rad/V x 25 = 6.9 mV per control volt; the base-acceleration term rises as
// f^2 towards the lever's resonance. The modal plant's reduced form of the same path is
// air_path.hpp.
// Indentation: delta = h(x, y) - gap0 - (u_b + x_p th_b + w(x_p)), w the deflection relative to
// the base (positive away from the sample): the undeflected tip at Vz = 0 is gap0 above h = 0.
//
// Split scheme (production path):
//  * Linear electro-mechanical block (DAC -> amplifier -> creep -> scanner), inputs held over the
//    sample: exact ZOH (precomputed matrix exponentials). With hysteresis or sensitivity
//    nonlinearity configured, the block splits at the amplifier output: the amplifier is exact
//    ZOH, the nonlinear map acts on its sampled output, and creep + scanner are discretised with
//    the first-order hold (exact for the linearly interpolated map output).
//  * Cantilever far from the surface (out of contact, indentation a margin below the onset over
//    the whole sample): exact FOH step of the cantilever's linear dynamics, the weak vdW force
//    held at its start value.
//  * Cantilever + contact (small, stiff in contact) otherwise: N fixed substeps per sample (substeps_contact) of the 2-stage L-stable SDIRK
//  (Alexander,
//    gamma = 1 - 1/sqrt2, stiffly accurate, order 2). The force depends on the state only through
//    the scalar indentation, so each stage reduces to one scalar equation
//    delta + c F(delta) = delta_free, solved by safeguarded Newton; base motion is linearly
//    interpolated between the exact sample values of the scanner. Contact onset/loss is located
//    inside the substep (linear interpolation of delta between the substep ends, then the
//    substep is split at the event and continued on the new branch).
//  * Friction moments and thermal modal forces are held over the sample (computed from the
//    state at its start).
// Reference (PhysicalReference): the same continuous model integrated by CVODE (BDF, Newton,
// dense direct solver) at tight tolerance, re-initialised at every sample (the held DAC input is
// discontinuous there) and at every contact event, which CVODE's root finding locates.
// The HV amplifier's output limit (+-200 V) is applied in the split form; in the unsplit form the
// DAC's +-10 V clamp bounds the amplifier input, so only the 2nd-order sections' 4 % overshoot
// can pass the limit. Amplifier output noise is not modelled in this plant (the detector noise
// is). The reference does not support hysteresis, sensitivity nonlinearity, creep, friction or noise (it
// checks the integrator, not the effect modules) and refuses such a configuration.
#pragma once
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/rng.hpp"
#include "afm/physics/cantilever.hpp"
#include "afm/physics/contact.hpp"
#include "afm/physics/creep.hpp"
#include "afm/physics/effect.hpp"
#include "afm/physics/electronics.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/plant.hpp"
#include "afm/physics/scanner.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

// Per-electrode voltage nonlinearity (hysteresis, anhysteretic sensitivity) applied to the
// amplifier's output. Implementations live with their effect modules; Step never allocates.
class VoltageNonlinearity {
 public:
  virtual ~VoltageNonlinearity() = default;
  virtual void Reset(double v0) = 0;
  // Electrode volts in -> strain-equivalent electrode volts out.
  virtual double Step(double v) noexcept = 0;
};

// The voltage-site effect modules (effect.hpp) in series as a VoltageNonlinearity: v -> E_n(..
// E_1(v)). Reset(v0): each at rest, settled at its input for v0.
class EffectChainNonlinearity final : public VoltageNonlinearity {
 public:
  explicit EffectChainNonlinearity(std::vector<std::unique_ptr<Effect>> chain) : chain_(std::move(chain)) {}
  void Reset(double v0) override;
  double Step(double v) noexcept override;

 private:
  std::vector<std::unique_ptr<Effect>> chain_;
};

struct PhysicalPlantParams {
  double sample_rate_hz = 60000.0;
  HvAmpChannelParams amp_xy = HvAmpChannelParams::Xy();
  HvAmpChannelParams amp_z = HvAmpChannelParams::ZSim();
  ConverterParams dac{14, 10.0}, adc{16, 10.0};
  bool quantize = true;  // DAC / ADC resolution and saturation
  ScannerModal scanner = ScannerModal::ThesisDefault();
  LtiCreepParams creep = LtiCreepParams::None();  // every electrode voltage (creep.hpp); none by default
  // Registered effects named by optional profile sections (effect.hpp); none by default.
  // Voltage-site ones act (in registry order) on the Vz electrode volts (after the HV amplifier).
  std::vector<EffectConfig> voltage_effects, sensor_effects;
  CantileverParams cantilever;  // default: Appendix A, one mode
  ContactLawParams contact;     // default: Fig. 4-1 pair, Maugis-Dugdale
  double gap0_m = 100e-9;       // undeflected tip above h = 0 at Vz = 0
  // Optical lever + PSD gain: volts per radian of beam slope at the laser spot. 582 V/rad gives
  // 2.29 mV/nm of static deflection for the one-mode Appendix A lever (slope 1.3765/L per unit
  // tip deflection), the thesis-rig PSD sensitivity.
  double psd_V_per_rad = 582.0;
  double lateral_psd_V_per_rad = 582.0;
  double detector_noise_rms_m = 0.0;  // deflection-equivalent detector noise, RMS
  double detector_noise_bandwidth_hz = 10e3;
  bool thermal_noise = false;  // kB T force noise on each cantilever mode
  double temperature_k = 295.0;
  double friction_velocity_m_s = 1e-6;  // friction direction regularisation: tanh(v / v0)
  // Substeps per sample in or near contact, [6, 256]. Convergence on the force-curve test
  // (RMS difference to CVODE / RMS variation of the PSD): 6 -> 1.47 %, 8 -> 0.95 %,
  // 12 -> 0.47 %, 16 -> 0.36 %. Below 6 the stage equation d + c F(d) = d_free loses its unique
  // root in the negative-stiffness region before pull-off (|dF/dd| > 1/c ~ m/(gamma h)^2) and
  // the step is not robust, so fewer are refused.
  int substeps_contact = 8;
  // Point damper at the probe, active only in contact (N s/m): the contact's dissipation
  // (viscoelastic loss, adhesion hysteresis). The thesis gives no value; OUR ASSUMPTION 2e-5 N s/m
  // makes the in-contact mode of the App. A lever on the Fig. 4-1 pair (k_s ~ 40 N/m) damped
  // (zeta ~ 0.6), so the tip does not bounce after the snap-in. 0 = elastic contact.
  double contact_damping_n_s_per_m = 2e-5;

  PhysicalPlantParams();
  Status Validate() const;
  // JSON (profile section "physical"): {"sample_rate_hz", "amplifier": {"xy": {..}, "z": {..},
  //  }, "dac": {..}, "adc": {..}, "quantize", "scanner": {"modal": {..}} |
  //  {"thesis_default": true} | {"geometry": {..}, "mass_scale"}, "creep": {"poles_hz", "zeros_hz"},
  //  "cantilever": {..}, "contact": {..}, "gap0_nm", "psd_V_per_rad", "lateral_psd_V_per_rad",
  //  "detector_noise_rms_A", "detector_noise_bandwidth_hz", "thermal_noise", "temperature_k",
  //  "friction_velocity_um_s", "substeps_contact", "contact_damping_n_s_per_m"}
  static Result<PhysicalPlantParams> FromJson(const Json& j, const std::string& path);
};

// Extra outputs of the physical plant beyond PlantOutput.
struct PhysicalDiagnostics {
  int events = 0;                 // contact onsets + losses so far
  double last_event_time_s = -1;  // located time of the latest event
  bool last_event_onset = false;
  double friction_n = 0;
  double contact_radius_m = 0;
  double indentation_m = 0;
};

class PhysicalPlant final : public Plant {
 public:
  static Result<std::unique_ptr<PhysicalPlant>> Create(const PhysicalPlantParams& p, const Topography* topo = nullptr);
  double sample_period_s() const override { return dt_; }
  void Reset(uint64_t seed) override;
  void Step(const PlantInput& in, PlantOutput* out) noexcept override;
  double k_zp_m_per_V() const override { return k_zp_; }
  double psd_V_per_m() const override { return psd_per_m_; }
  // The cantilever's static stiffness; k_xy is left to be measured (the lateral path is dynamic).
  PlantCalibration calibration() const override {
    PlantCalibration c;
    c.k_cantilever_N_per_m = cant_.static_stiffness_n_per_m();
    return c;
  }
  const PhysicalPlantParams& params() const { return p_; }
  const PhysicalDiagnostics& diagnostics() const { return diag_; }
  const ContactLaw& contact_law() const { return law_; }
  const Cantilever& cantilever() const { return cant_; }
  double time_s() const { return t_; }

 private:
  PhysicalPlant(const PhysicalPlantParams& p, const Topography* topo, ContactLaw law, Cantilever c);
  Status Build();
  struct Sub;
  Sub BuildSubstep(int model, int n) const;
  // Kinematics of one sample, linear in the sample fraction f: u_b = ub0 + f dub (m),
  // th_b = tb0 + f dtb (rad), g = h_topo - gap0 = g0 + f dg (m); qdot = rate of the kinematic
  // part of the indentation (m/s).
  struct Kin {
    double ub0, dub, tb0, dtb, g0, dg, qdot;
  };
  // In/near-contact part of a sample: substeps with event location. N = number of cantilever
  // states when known at compile time (0: nc_ at run time).
  template <int N>
  double ContactSubsteps(const Kin& k) noexcept;
  // One SDIRK2 substep of length s.h on the state x (nc_ values, in place).
  template <int N>
  void CantileverStep(const Sub& s, const Kin& k, double frac0, double frac1, double* x) noexcept;
  // Stage equation d + ce (F(d) + extra) = dfree on the frozen branch (safeguarded Newton,
  // polished root); returns d, leaves last_force_ / last_delta_ at the last evaluation.
  double SolveStage(double dfree, double ce, double extra, bool in) noexcept;
  // The precomputed substep of the current model if h is the regular substep length, else
  // CustomSub(h): I - h gamma Ac factorised into preallocated storage (event splits only).
  const Sub& SubFor(double h) noexcept;
  const Sub& CustomSub(double h) noexcept;

  PhysicalPlantParams p_;
  const Topography* topo_;
  ContactLaw law_;
  Cantilever cant_;
  double dt_;
  double k_zp_ = 0, psd_per_m_ = 0;
  Dac dac_;
  Adc adc_;
  // Linear electro-mechanical block: 3 control volts -> 5 holder outputs.
  bool split_ = false;
  signal::LtiStepper mech_;  // unsplit: DAC -> amp -> creep -> scanner (ZOH)
  // Sparse-structured matrix acting on a stacked vector, exact zeros skipped: the series
  // connection makes [Ad B0] block lower triangular with 2x2 modal blocks on the scanner states
  // and C sparse. Columns with a long nonzero row range ("wide": the amplifier states and the
  // inputs, feeding every scanner mode) form one dense block over the union of their ranges,
  // stored in chunks of 4 rows (register-blocked, vectorised); the other nonzeros are kept
  // row-compressed.
  struct SparseBlocks {
    static constexpr int kChunk = 4;
    int rows = 0;
    std::vector<int> wide_cols;
    int wide_row0 = 0, wide_rows = 0, chunks = 0;
    std::vector<double> wide;      // [chunk][wide column][kChunk rows], zero padded
    std::vector<double> wide_in;   // gathered inputs of the wide columns
    std::vector<double> wide_out;  // result rows (padded to whole chunks)
    std::vector<int> row_start;    // rows + 1 offsets into col / val
    std::vector<int> col;
    std::vector<double> val;
    void Set(const Eigen::MatrixXd& m);
    void Apply(const double* v, double* out) noexcept;  // out = M v (rows values)
  };
  // Unsplit block without input delay: x+ = [Ad B0] [x; u], y = [C D] [x+; u].
  bool mech_sparse_ = false;
  SparseBlocks mech_upd_, mech_out_;
  std::vector<double> mech_xu_, mech_xn_;  // [x; u] (states, then the 3 control volts)
  signal::LtiStepper amp_;                 // split: DAC -> amplifier -> 5 electrode volts (ZOH)
  signal::DiscreteStateSpace scan_foh_;    // split: 5 electrode volts -> creep -> scanner (FOH)
  Eigen::VectorXd scan_x_, scan_xn_;
  std::unique_ptr<VoltageNonlinearity> nl_[5];
  std::vector<std::unique_ptr<Effect>> sensor_;
  double vel_[5] = {0, 0, 0, 0, 0}, vel_prev_[5] = {0, 0, 0, 0, 0};
  double holder_[5] = {0, 0, 0, 0, 0};  // x, y, z, theta_x, theta_y at the current sample
  // Cantilever subsystem: X' = Ac X + Bc u, u = [F, u_b, M_b, M_t, th_b, f_i...].
  int nc_ = 0;
  Eigen::MatrixXd Acm_[2], Bcm_[2];  // [0] free, [1] in contact (contact damper)
  Eigen::RowVectorXd cw_;            // deflection at the probe: w = cw X + dw_ub u_b + dw_tb th_b
  double dw_ub_ = 0, dw_tb_ = 0;
  Eigen::RowVectorXd cs_, ct_;  // slope at the spot and twist
  double ds_ub_ = 0, ds_tb_ = 0, dt_ub_ = 0, dt_tb_ = 0;
  double xp_m_ = 0;  // probe position along the beam, m
  struct Sub {       // precomputed per substep length and cantilever model
    double h = 0;
    double hg = 0;  // h gamma
    int model = 0;
    Eigen::MatrixXd Minv;    // (I - h gamma Ac)^-1
    Eigen::VectorXd MinvBf;  // Minv * Bc(:, F)
    double c = 0;            // h gamma cw Minv Bf
    double ce = 0;           // c / (1 + c_d c / (h gamma)), c_d the contact damper of this model
  };
  Sub subs_[2][1];  // [model][0]: substep of dt / substeps_contact
  Sub custom_;
  Eigen::VectorXd X_, Y1_, K1_, rhs_, uo_, tmp_, Xsave_, bconst_;
  Eigen::MatrixXd ident_, work_;
  double compliance_ = 0;                // static deflection per probe force, m/N
  Eigen::VectorXd state_per_newton_;     // static cantilever state per newton of probe force
  signal::DiscreteStateSpace cant_foh_;  // exact FOH cantilever step (far from the surface)
  Eigen::VectorXd u0_, u1_;
  double prev_delta_ = 0;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_;
  ContactState cstate_;
  ContactForce last_force_;
  double last_delta_ = 0;  // indentation at which last_force_ was evaluated, m
  double t_ = 0;
  Rng rng_noise_, rng_thermal_, rng_amp_;
  BandLimitedNoise det_noise_;
  std::vector<double> thermal_sigma_;
  Eigen::VectorXd thermal_f_;
  PhysicalDiagnostics diag_;
  bool have_prev_xy_ = false;
  double prev_x_ = 0, prev_y_ = 0;
};

// Static equilibrium indentation of a probe on a spring of compliance C (m/N) whose undeflected
// indentation would be q0: delta + C F(delta) = q0; the free branch when an equilibrium exists
// below the point of contact, else the contact branch. Sets *in_contact.
double EquilibriumIndentation(const ContactLaw& law, double compliance_m_per_n, double q0, bool* in_contact);

// CVODE reference of the same model (see the header comment). Slow; for tests and benchmarks.
class PhysicalReference {
 public:
  static Result<std::unique_ptr<PhysicalReference>> Create(const PhysicalPlantParams& p, const Topography* topo = nullptr,
                                                           double rtol = 1e-10);
  ~PhysicalReference();
  void Reset();
  // Same contract as PhysicalPlant::Step; returns false if CVODE failed (message in error()).
  bool Step(const PlantInput& in, PlantOutput* out);
  const std::string& error() const { return error_; }
  const PhysicalDiagnostics& diagnostics() const { return diag_; }
  long internal_steps() const { return steps_; }

  struct Impl;

 private:
  PhysicalReference() = default;
  std::unique_ptr<Impl> impl_;
  std::string error_;
  PhysicalDiagnostics diag_;
  long steps_ = 0;
};

}  // namespace afm::physics
