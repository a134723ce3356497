// Rectangular cantilever: Euler-Bernoulli flexural modes and torsion (thesis 2.4, 4.3, App. A).
//
// Flexure (thesis 2.4.1, Eq. 2.77-2.81). Clamped at x = 0, free at x = L, uniform rectangular
// section A = w t, I = w t^3 / 12, density rho, Young's modulus E, Poisson's ratio v.
//   cos(b_i L) cosh(b_i L) + 1 = 0                      (b_i L = 1.8751, 4.6941, 7.8548, ...)
//   w_i = (b_i L)^2 sqrt(E' I / (rho A L^4))            (Eq. 2.80)
//   kc  = 3 E' I / L^3                                  (static stiffness at the free end)
// with the modulus convention E' = E / (1 - v^2) (plate modulus, the thesis's Eq. 2.80: the
// DEFAULT) or E' = E (plain, selectable). The Appendix A cantilever (350 x 35 x 1 um, E 169 GPa,
// rho 2430 kg/m^3, v 0.3) gives 11.5 kHz / 0.0379 N/m with the plate modulus, 11.0 kHz /
// 0.0345 N/m with plain E.
//
// Modal coordinates. Deflection relative to the (moving, tilting) base frame:
//   w(x, t) = sum_i phi_i(x / L) q_i(t),   phi_i(1) = 1   (TIP-NORMALISED mode shapes),
// so q_i is mode i's contribution to the free-end deflection (m). Modal mass
// m_i = rho A L int_0^1 phi_i^2 dxi (= rho A L / 4 for every mode), modal stiffness k_i = m_i w_i^2
// (k_1 = 1.030 kc); sum_i 1/k_i = 1/kc (static compliance at the tip, converging as n^-3).
// Equation of motion (Eq. 2.81, probe at x_p, laser spot at x_s):
//   m_i q_i'' + sum_j C_ij q_j' + k_i q_i = phi_i(x_p) F + phi_i'(x_p) M_b + f_i
//       - rho A int phi_i dx u_b'' - c_u,i u_b' - rho A int phi_i x dx th_b'' - c_th,i th_b'
// Damping (Eq. 2.76): air b_a (per length, on absolute velocity), contact b_c (point damper at the
// probe, absolute velocity) and material (strain-rate, Kelvin-Voigt), so
//   C = b_a int phi phi^T dx + b_c phi(x_p) phi(x_p)^T + c_m K,
//   c_u = b_a int phi dx + b_c phi(x_p),  c_th = b_a int phi x dx + b_c phi(x_p) x_p.
// The thesis gives no damping values. OUR ASSUMPTION (defaults): air damping ratio 0.01 on mode 1
// (Q = 50 in air), scaling as w_1/w_i (uniform viscous damping); material damping ratio 1e-4 on
// mode 1, scaling as w_i/w_1; no contact damping. Explicit per-mode ratios may replace air and
// material damping (then C_ii = 2 zeta_i m_i w_i, still plus the contact damper).
//
// Torsion (thesis 2.4.2). G = E / (2 (1 + v)), torsion constant of the rectangle (w >= t)
// J_t = w t^3 [1/3 - 0.21 (t/w) (1 - (t/w)^4 / 12)], polar mass moment per length rho I_p,
// I_p = w t (w^2 + t^2) / 12. Static twist stiffness at the free end k_th = G J_t / L (N m/rad);
// torsional modes w_t,n = ((2n - 1) pi / (2 L)) sqrt(G J_t / (rho I_p)), shapes
// psi_n = sin((2n-1) pi xi / 2), tip-normalised. The thesis treats twist quasi-statically
// (torsion_modes = 0, the default): theta(x_s) = M_t min(x_s, x_p) / (G J_t). Twist couples into
// the vertical PSD signal as y_twist = k_xc theta_xc (Eq. 2.82; k_xc = twist_coupling).
//
// Sign conventions (shared with plant.hpp): z points from the sample towards the probe; F > 0 is
// a repulsive tip force (pushes the probe away from the sample); deflection > 0 bends the free end
// away from the sample; u_b > 0 moves the cantilever base away from the sample (a plant whose
// scanner extension z_ext moves the base towards the sample passes u_b = -z_ext).
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

// n-th positive root (n >= 1) of cos(x) cosh(x) + 1 = 0, to within 1e-13 absolute. Solved as
// cos(x) + 1/cosh(x) = 0 by bisection in [(n - 1) pi, n pi], which holds exactly one root;
// for large n the root tends to (2n - 1) pi / 2.
double EulerBernoulliRoot(int n);

// Clamped-free Euler-Bernoulli mode shape in xi = x / L, tip-normalised (Phi(1) = 1). Evaluated in
// a form free of cosh/sinh cancellation, accurate for any mode number.
class ClampedFreeMode {
 public:
  explicit ClampedFreeMode(double beta_l);
  double beta_l() const { return bl_; }
  double Phi(double xi) const;    // phi(xi)
  double dPhi(double xi) const;   // d phi / d xi   (divide by L for the slope per metre)
  double d2Phi(double xi) const;  // d^2 phi / d xi^2 (bending moment ~ E'I d2Phi / L^2)
  double d3Phi(double xi) const;  // d^3 phi / d xi^3 (shear force)

 private:
  double Raw(double xi, int derivative) const;
  double bl_, sigma_, num_, den_, norm_;
};

enum class ModulusConvention { kPlate, kPlain };

struct CantileverDamping {
  double air_zeta1 = 0.01;         // air damping ratio of mode 1 (OUR ASSUMPTION; thesis: none)
  double material_zeta1 = 1e-4;    // material damping ratio of mode 1 (OUR ASSUMPTION)
  double contact_n_s_per_m = 0.0;  // point damper at the probe, N s/m (0: free / not modelled)
  // Optional explicit damping ratio per flexural mode (empty, or one per mode, each in [0, 2]);
  // when given it replaces the air and material terms.
  std::vector<double> zeta;
};

struct CantileverParams {
  std::string name = "appendix_a";
  double length_m = 350e-6;          // L, (1 um, 10 mm)
  double width_m = 35e-6;            // w, (0.1 um, 1 mm)
  double thickness_m = 1e-6;         // t, (10 nm, 100 um), t <= w
  double youngs_modulus_pa = 169e9;  // E, (1e8, 1e12) Pa
  double density_kg_m3 = 2430;       // rho, (100, 30000)
  double poisson = 0.3;              // v, [0, 0.5)
  ModulusConvention convention = ModulusConvention::kPlate;
  // Given first-mode frequency and static stiffness (at the probe): when both > 0 they set the
  // flexural rigidity and mass per length (E' I = kc x_p^3 / 3, rho A from w_1); geometry and
  // material then only serve the slope and torsion. Both 0: computed from geometry (default).
  double given_f1_hz = 0.0;
  double given_stiffness_n_per_m = 0.0;
  double probe_length_m = 15e-6;  // l_t, tip height below the beam (thesis 4.3: 15-20 um)
  double probe_position = 1.0;    // x_p / L, where F and the friction moments act, (0, 1]
  double spot_position = 1.0;     // x_s / L, laser spot (slope read by the optical lever), (0, 1]
  int modes = 3;                  // flexural modes kept, [1, 50]
  int torsion_modes = 0;          // torsional modes kept, [0, 20]; 0 = quasi-static twist
  double torsion_zeta = 0.01;     // damping ratio of each torsional mode (OUR ASSUMPTION)
  double twist_coupling = 0.01;   // k_xc, PSD slope-equivalent per rad of twist (OUR ASSUMPTION)
  CantileverDamping damping;

  Status Validate() const;
  // JSON: {"name", "length_um", "width_um", "thickness_um", "youngs_modulus_gpa",
  //  "density_kg_m3", "poisson", "modulus": "plate"|"plain", "given_f1_hz",
  //  "given_stiffness_n_per_m", "probe_length_um", "probe_position", "spot_position", "modes",
  //  "torsion_modes", "torsion_zeta", "twist_coupling",
  //  "damping": {"air_zeta1", "material_zeta1", "contact_n_s_per_m", "zeta": [..]},
  //  "builtin": NAME (start from a built-in, the other fields override)}
  static Result<CantileverParams> FromJson(const Json& j, const std::string& path);
};

// Built-in cantilevers:
//  "appendix_a"          350 x 35 x 1 um Si, E 169 GPa, rho 2430, v 0.3 (App. A; the 6.9.2
//                         simulation's single cantilever mode), plate modulus
//  "appendix_a_plain"    the same with plain E
//  "b"                   cantilever B, 450 x 50 x 2 um Si (thesis 4.3), same material
//  "intro_si3n4"         the introduction's silicon nitride cantilever, given 13 kHz / 0.2 N/m;
//                         its geometry (200 x 20 x 0.6 um, E 250 GPa, rho 3100, v 0.25) is OUR
//                         ASSUMPTION and only sets the slope and torsion
//  "piezoresistive_ch3"  Ch. 3 calibration cantilever, 600 x 50 x 0.2 um Si (f_c = 785 Hz)
std::vector<std::string> BuiltInCantileverNames();
Result<CantileverParams> BuiltInCantilever(const std::string& name);

struct FlexuralMode {
  double beta_l = 0;  // root of the frequency equation
  double omega_rad_s = 0, f_hz = 0;
  double modal_mass_kg = 0;  // tip-normalised
  double modal_stiffness_n_per_m = 0;
  double zeta = 0;              // diagonal damping ratio C_ii / (2 m_i w_i)
  double phi_probe = 0;         // phi_i(x_p)
  double slope_spot_per_m = 0;  // phi_i'(x_s) / L, rad per metre of q_i
  double int_phi = 0;           // int_0^1 phi_i dxi
  double int_phi_xi = 0;        // int_0^1 phi_i xi dxi
  double int_phi2 = 0;          // int_0^1 phi_i^2 dxi
};

struct TorsionalMode {
  double omega_rad_s = 0, f_hz = 0;
  double modal_inertia_kg_m2 = 0;  // rho I_p L / 2 (tip-normalised)
  double modal_stiffness_n_m_per_rad = 0;
};

// Inputs and outputs of Cantilever::StateSpace(); n = flexural modes.
// Inputs:  0 tip force F (N, at x_p, +z), 1 base displacement u_b (m, +z),
//          2 bending moment M_b (N m, at x_p, work-conjugate to the slope dw/dx),
//          3 twisting moment M_t (N m, at x_p, about the long axis), 4 base rotation th_b (rad,
//          in the bending plane, positive raising the free end), 5..5+n-1 modal forces f_i (N,
//          generalised force on q_i: thermal noise per mode).
// Outputs: 0 probe deflection w(x_p) relative to the base frame (m),
//          1 slope w'(x_s) relative to the base frame (rad),
//          2 twist theta(x_s) (rad),
//          3 the cantilever's part of the vertical PSD signal, -w'(x_s) + k_xc theta(x_s) (rad of
//            slope; thesis 4.6.1 y_PSD = ... + k_xc theta_xc - z'_c(x_s)).
// States: [xi (n), eta (n), torsion angles (nt), torsion rates (nt)] with q = xi + G [u_b; th_b].
// The base inputs enter as DISPLACEMENTS (not accelerations): the transfer from u_b to the
// relative deflection is proper with feedthrough (-sum phi_i(x_p) rho A int phi_i / m_i -> -1: at
// high frequency the probe stays put while the base moves). To discretise exactly, connect the
// scanner's continuous output in series and hold only the DAC voltage; holding u_b itself as a
// staircase injects acceleration impulses at every sample.
namespace cantilever_io {
inline constexpr int kForce = 0, kBaseDisplacement = 1, kBendingMoment = 2, kTwistingMoment = 3, kBaseRotation = 4, kModalForce0 = 5;
inline constexpr int kDeflection = 0, kSlope = 1, kTwist = 2, kPsdSlope = 3;
}  // namespace cantilever_io

// Moments of the friction force on the probe apex (thesis 2.2, 2.4): force f_along (N) along +x
// (base to free end) gives M_b = (l_t + t/2) f_along; force f_across (N) along +y gives
// M_t = (l_t + t/2) f_across (lever arm: apex to the beam's neutral axis).
struct FrictionMoments {
  double bending_n_m = 0, twisting_n_m = 0;
};

class Cantilever {
 public:
  static Result<Cantilever> Create(const CantileverParams& p);
  const CantileverParams& params() const { return p_; }

  double flexural_rigidity_n_m2() const { return ei_; }  // E' I
  double mass_per_length_kg_per_m() const { return rho_a_; }
  double effective_modulus_pa() const { return ei_ / i_; }  // E' (or the given-equivalent)
  double mass_kg() const { return rho_a_ * p_.length_m; }
  // kc = 3 E'I / x_p^3: static stiffness at the probe (3 E'I / L^3 at the free end).
  double static_stiffness_n_per_m() const;
  int modes() const { return static_cast<int>(modes_.size()); }
  const std::vector<FlexuralMode>& flexural_modes() const { return modes_; }
  const ClampedFreeMode& shape(int i) const { return shapes_[i]; }
  // Static slope at the spot per static deflection at the probe for a point load at the probe
  // (1/m): 3 / (2 L) for x_s = x_p = L. Mode-1 value: flexural_modes()[0] slope/phi (1.3765 / L).
  double StaticSlopePerDeflection() const;
  double ModalSlopePerDeflection(int i) const;
  // Sum of the kept modes' static compliances phi_i(x_p)^2 / k_i (m/N); -> 1/kc.
  double ModalStaticCompliance() const;

  // Torsion.
  double shear_modulus_pa() const;
  double torsion_constant_m4() const { return jt_; }
  double twist_stiffness_n_m_per_rad() const;  // G J_t / L (moment at the free end)
  TorsionalMode Torsion(int n) const;          // n >= 1
  FrictionMoments MomentsFromFriction(double f_along_n, double f_across_n) const;

  // Damping matrix C (N s/m) over the kept flexural modes and the base damping vectors.
  signal::Mat DampingMatrix() const;
  // Continuous state space (see cantilever_io above).
  signal::StateSpace StateSpace() const;
  int states() const { return 2 * modes() + 2 * p_.torsion_modes; }

  // Thermal RMS deflection sqrt(kB T / (kc + k_extra)) at the probe (thesis 2.5), m; k_extra the
  // contact stiffness in contact.
  double ThermalDeflectionRms(double temperature_k, double k_extra_n_per_m = 0.0) const;
  // Thermal RMS of mode i alone at the probe: |phi_i(x_p)| sqrt(kB T / k_i), m.
  double ModeThermalRms(int i, double temperature_k) const;

 private:
  CantileverParams p_;
  double ei_ = 0, rho_a_ = 0, i_ = 0, jt_ = 0, ip_ = 0;
  double b_air_ = 0, c_mat_ = 0;  // N s/m^2, s
  std::vector<ClampedFreeMode> shapes_;
  std::vector<FlexuralMode> modes_;
};

}  // namespace afm::physics
