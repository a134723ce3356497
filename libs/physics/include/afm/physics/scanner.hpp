// Piezoelectric tube scanner with a glass extension tube: geometry model and modal description
// (thesis 2.3.1-2.3.4, 2.6, 4.5, Appendix A).
//
// Two ways to describe a scanner, both ending in the same `ScannerModal`:
//   1. geometry path - BuildScannerGeometry(ScannerGeometryParams): the thesis's model of an
//      eccentric piezo tube (Rayleigh-Ritz lateral, rod longitudinal) carrying a concentric
//      extension tube (Euler-Bernoulli lateral, rod longitudinal) with the cantilever holder m_sh
//      at its end, solved for the coupled undamped modes;
//   2. modal path - ScannerModal::FromJson: frequencies, damping ratios and per-mode gains as
//      identified on a real instrument (ScannerModal::ThesisDefault() is the thesis AFM).
// ScannerModal::ToStateSpace gives a continuous afm::signal::StateSpace that the plant integrator
// discretises exactly with ZohDiscretize.
//
// Inputs (electrode volts, order kVxPlus..kVz): Vx+, Vx-, Vy+, Vy- on the four outer electrodes
// (quadrants centred on +x, -x, +y, -y; x+ spans -45..45 deg) and Vz on the inner electrode.
// The radial field in the wall is E_r(theta) = (V_outer(theta) - Vz) / t(theta) (thesis Eq. 2.20),
// t the local wall thickness. With d31 < 0 a positive Vz extends the tube; a positive Vx+
// contracts the +x wall and bends the tube towards +x. The "axes" input set is Vx, Vy, Vz with the
// usual antisymmetric split Vx+ = +Vx, Vx- = -Vx, Vy+ = +Vy, Vy- = -Vy.
// Outputs (at the cantilever holder, the end of the extension tube, order kOutX..kOutThetaY):
//   x, y     lateral displacement, m;
//   z        vertical displacement of the holder point on the tube axis, m (positive: the tube
//            extends, i.e. the holder moves away from the piezo tube's fixed end);
//   theta_x  slope dv/dz of the y deflection (the thesis's theta_x,sh), rad;
//   theta_y  slope du/dz of the x deflection (the thesis's theta_y,sh), rad. A cantilever lying
//            along +x on the holder is tilted by -theta_y (its free end moves in -z).
//
// ---------------------------------------------------------------------------------------------
// Geometry model (all SI). Cross-section (thesis 2.3.1, Fig. 2-7): outer circle radius Ro
// centred at O_o = (0, 0), inner bore radius Ri centred at (delta_x, delta_y). The section
// integrals are evaluated numerically in polar coordinates about O_o, the inner radius along
// the ray theta being rho_i(theta) = d.e_theta + sqrt(Ri^2 - (d x e_theta)^2) (thesis Eq. 2.17):
//   area A, centroid (xc, yc), second moments about the centroid Jxx = int (x-xc)^2 dA,
//   Jyy, Jxy (principal axes at 0.5 atan2(2 Jxy, Jxx - Jyy)); free strain of the piezo
//   eps_a = d31 E_r, uniform through the wall; per-electrode "gamma" integrals (m^2)
//   gamma_x,j = int_j [ (Ro^3 - rho_i^3)/3 cos(theta) - xc (Ro^2 - rho_i^2)/2 ] / t dtheta,
//   gamma_y,j likewise with sin / yc, gamma_3,j = int_j (Ro + rho_i)/2 dtheta (thesis 2.21, 2.43),
//   (the integral for Vz runs over the whole circle with a minus sign), so that the voltage
//   bending moments and axial force are  Mx = (d31/s11) sum_j gamma_x,j V_j,
//   My = (d31/s11) sum_j gamma_y,j V_j,  N = (d31/s11) sum_j gamma_3,j V_j.
// Piezo tube lateral (thesis 2.3.1, Eq. 2.25-2.29): u(z) = z^2 T1 + z^3 T2 in each of x and y;
//   M_rr = rho A [[L^5/5, L^6/6], [L^6/6, L^7/7]] + m0 [[L^4, L^5], [L^5, L^6]],
//   K_rr = [[4L, 6L^2], [6L^2, 12L^3]] times (1/s11) [[Jxx, Jxy], [Jxy, Jyy]] (x-y coupling when
//   the bore is eccentric), C_rr = b_p1 [[L^5/5, L^6/6], [L^6/6, L^7/7]],
//   generalised load -Mx (2L, 3L^2) (the voltage moment acts through the end slope).
// Extension tube lateral (thesis 2.3.2, Eq. 2.30-2.39): deflection relative to the piezo tube's
//   end frame, u_abs(zm) = u_b + zm theta_b + sum_i phi_i(zm) eta_i, phi_i the clamped-free
//   modes with tip mass m_sh, 1 + cos b cosh b + (m_sh/(rho_m A_m L_m)) b (cos b sinh b -
//   sin b cosh b) = 0 (Eq. 2.35); damping b_m1 on the relative velocity.
// Piezo tube longitudinal (thesis 2.3.3, Eq. 2.53): modes sin(p_n z) with
//   p L tan(p L) = rho_p A_p L_p / m0, w_n = p_n sqrt(1 / (rho_p s11)), any number of them;
//   the voltage enters as the end force N; damping b_p3.
// Extension tube longitudinal (thesis 2.3.4, Eq. 2.59-2.64): modes sin(b_i zm) relative to the
//   piezo tube end, b L tan(b L) = rho_m A_m L_m / m_sh; damping b_m3.
// Coupling: one Lagrangian per direction - the kinetic energy of the extension tube and m_sh
//   carried by the piezo tube's end translation and slope gives the symmetric mass coupling
//   (the thesis's base-motion loads, Eq. 2.38/2.64, and the reactions on m0, Eq. 2.24/2.46).
//   Rotatory inertia of m0, m_sh and of the tube walls is neglected (as in the thesis); lateral
//   and axial motions couple only through the electrode loads and through the holder z output
//   z = w_b + xc theta_y,b + yc theta_x,b + w_m(L_m) (the centroid is off the tube axis).
// Modes: undamped generalised eigenproblem K v = w^2 M v; damping ratio of each mode from the
//   diagonal of the modal damping matrix, zeta = v^T C v / (2 w) (the small off-diagonal
//   terms are dropped); per-mode DC gain matrix (C_out v)(v^T B) / w^2.
//
// Values taken from Appendix A and OUR CHOICES where the OCR is illegible:
//   piezo tube: Lp 44.45 mm, Ro 6.35 mm, Ri 5.84 mm, rho 7500 kg/m^3, s11 1.587e-11 m^2/N,
//     d31 -1.73e-10 m/V, m0 140 g, b_p1 = b_p2 = 5e3 kg/(m s), b_p3 1e3 kg/(m s) (printed as
//     "...10^3", first digit illegible: we use 1e3);
//     eccentricity: the OCR reads "delta_x = 4.? um" and "delta_y = -0.?1 um" - we use
//     delta_x = 4.5 um, delta_y = -0.1 um (OUR CHOICE). With these the model predicts a
//     Vz -> theta_y coupling of 7e-6 rad over 5 um of z, a third of the thesis's 2e-5 rad (3.3).
//   extension tube (glass): Lm 44.45 mm, Rom 7.435 mm, Rim 6.285 mm, rho 2520 kg/m^3,
//     Em 66.9 GPa, m_sh 120 g, b_m1 = b_m2 = 3e4 kg/(m s), b_m3 1e4 kg/(m s).
//   Electrodes: four equal quadrants with no gaps (the thesis's Eq. 2.20).
//
// ---------------------------------------------------------------------------------------------
// PREDICTED VS MEASURED SCANNER MODES (thesis Fig. 4-3: bending 380 Hz, 3.4 kHz, 11.8 kHz;
// longitudinal 4.6, 8, 21 kHz; `afm scanner-modes` prints the table).
// With the Appendix A values as printed (m0 = 140 g, m_sh = 120 g) the geometry model gives
// bending 140 Hz, 1.05 kHz, 20 kHz and longitudinal 1.55, 5.6, 33 kHz: the first modes lie 2.7x
// (bending) and 3.0x (longitudinal) below the measurements. The masses are the reason: 260 g on
// a 12.7 mm tube with 0.51 mm walls (axial stiffness E A / L = 2.8e7 N/m, bending stiffness seen
// at the holder 1.1e5 N/m) cannot resonate at 4.6 kHz or 380 Hz. Masses ten times smaller
// (m0 = 14 g, m_sh = 12 g; we suspect a decimal lost in the OCR - a lens or a holder of about
// 10 g is typical) give bending 405 Hz, 2.97 kHz, 21 kHz and longitudinal 4.39, 16.5, 34 kHz:
// first bending +7 %, second bending -13 %, first longitudinal -5 % from the measurements.
// What still differs, and why:
//  - the 11.8 kHz bending and the 8 and 21 kHz longitudinal modes have no close counterpart.
//    The model's higher modes are the piezo tube's second Ritz mode and the extension tube's own
//    modes; the two-term Ritz basis (z^2, z^3) overestimates the former, and the rotatory
//    inertia of the lens and the holder (neglected, as in the thesis) would lower both;
//  - joints (glue, base clamp) are taken as rigid, and the charge measurements of Fig. 4-3 also
//    see modes of the mount; the 540 Hz peak the thesis could not explain is not reproduced
//    (the eccentricity splits the x and y bending frequencies by far less than 1 Hz);
//  - damping: b_m1 = 3e4 kg/(m s) on the extension tube's bending gives the second bending mode
//    a damping ratio of 0.14 (0.39 with the masses / 10) and the modes above 20 kHz ratios of
//    about one or more, so they show no sharp peaks (the measured ones are sharp);
//  - static sensitivities: thin-wall free-strain theory gives Vz -> z = -d31 L / t = 15.1 nm/V
//    (302 nm per control volt; the thesis uses 131) and a 59 um lateral range at +-200 V (40 um
//    measured); real tubes are less sensitive (electrode gaps, end clamping, small-signal d31);
//  - eccentric coupling: delta = (4.5, -0.1) um gives theta_y/z = 1.45 rad/m (7e-6 rad over
//    5 um of z) against the thesis's 2e-5 rad over 5 um (3.3, itself a maximum of a measurement
//    and a model 30 % apart); delta_x of about 12 um would match it.
// The modal path (ScannerModal::ThesisDefault) carries the measured frequencies and
// sensitivities; the geometry path explains the couplings (eccentricity -> Vz bending, principal
// axes, holder slope per displacement) but is not a substitute for identification.
// ---------------------------------------------------------------------------------------------
#pragma once
#include <Eigen/Dense>
#include <array>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

// Electrode inputs (electrode volts) and holder outputs, fixed order.
enum ScannerElectrode : int { kVxPlus = 0, kVxMinus = 1, kVyPlus = 2, kVyMinus = 3, kVz = 4 };
enum ScannerOutput : int { kOutX = 0, kOutY = 1, kOutZ = 2, kOutThetaX = 3, kOutThetaY = 4 };
inline constexpr int kScannerElectrodes = 5;
inline constexpr int kScannerOutputs = 5;
// High-voltage amplifier gain, electrode volts per control volt (thesis 4.1: x20, +-10 V in).
inline constexpr double kHvAmplifierGain = 20.0;

const char* ScannerElectrodeName(int j);  // "vx+", "vx-", "vy+", "vy-", "vz"
const char* ScannerOutputName(int o);     // "x", "y", "z", "theta_x", "theta_y"

// Measured scanner modes of the thesis AFM (Fig. 4-3), Hz.
struct MeasuredScannerModes {
  static constexpr std::array<double, 3> kBendingHz{380.0, 3400.0, 11800.0};
  static constexpr std::array<double, 3> kLongitudinalHz{4600.0, 8000.0, 21000.0};
};

using ScannerGainMatrix = Eigen::Matrix<double, kScannerOutputs, kScannerElectrodes>;

enum class ScannerModeKind { kBending, kLongitudinal, kOther };
const char* ScannerModeKindName(ScannerModeKind k);  // "bending", "longitudinal", "other"

// One mode: the contribution of mode m from electrode j to output o is
//   y_o(s) = dc_gain(o, j) w^2 / (s^2 + 2 zeta w s + w^2) V_j(s),   w = 2 pi f_hz,
// i.e. dc_gain is the mode's static contribution (m/V for x, y, z; rad/V for the slopes).
struct ScannerMode {
  std::string label;
  ScannerModeKind kind = ScannerModeKind::kOther;
  double f_hz = 0.0;  // natural frequency, Hz, [1e-6, 1e7]
  double zeta = 0.0;  // damping ratio, [0, 100] (> 1: two real poles)
  ScannerGainMatrix dc_gain = ScannerGainMatrix::Zero();
};

enum class ScannerInputSet {
  kElectrodes,  // 5 inputs: Vx+, Vx-, Vy+, Vy-, Vz
  kAxes,        // 3 inputs: Vx, Vy, Vz (Vx+ = Vx, Vx- = -Vx, Vy+ = Vy, Vy- = -Vy)
};
// Electrode voltages per input of the set: 5 x n (n = 5 or 3).
Eigen::MatrixXd ScannerInputMap(ScannerInputSet set);

struct ScannerStateSpaceOptions {
  ScannerInputSet inputs = ScannerInputSet::kElectrodes;
  // Electrode volts per input unit: 1 (inputs in electrode volts) or kHvAmplifierGain (inputs in
  // control volts through an ideal x20 amplifier; its dynamics belong to the electronics model).
  double volts_per_input = 1.0;
  // A mode's gain matrix is realised with one 2-state block per singular value above
  // rank_tolerance times its largest singular value (geometric modes are rank one).
  double rank_tolerance = 1e-9;
};

// The modal scanner. JSON form:
//   {"modes": [{"label": "bending-1 x", "kind": "bending", "f_hz": 380, "zeta": 0.02,
//               "dc_gain": {"x": [5 numbers, one per electrode vx+, vx-, vy+, vy-, vz],
//                           "y": [..], "z": [..], "theta_x": [..], "theta_y": [..]}}, ...]}
// dc_gain rows are optional (absent: zero); units m/V (x, y, z) and rad/V (slopes), per
// electrode volt.
struct ScannerModal {
  std::vector<ScannerMode> modes;

  // The thesis AFM, consistent with its measurements (see scanner.cpp for each number):
  //   bending 380 Hz, 3.4 kHz, 11.8 kHz along x and along y (zeta 0.02 each, OUR CHOICE, as in
  //   profiles/thesis-rig.json), lateral range 40 um at +-200 V antisymmetric (x per Vx+ =
  //   50 nm/V; 97 / 2.5 / 0.5 % of it in the three modes, 90 / 8 / 2 % of the slope), holder
  //   slope per holder displacement 1/(Lp/2 + Lm) = 15 rad/m (static end moment, rigid
  //   extension tube);
  //   longitudinal 4.6, 8, 21 kHz (zeta 0.01), z per Vz 6.55 nm/V = 131 nm per control volt
  //   through the x20 amplifier (97 / 2 / 1 %), each outer electrode -1/4 of that;
  //   eccentric coupling Vz -> theta_y -2e-5 rad per 5 um of z (thesis 3.3), i.e. -4 rad/m times
  //   the z sensitivity, shared over the x bending modes like the Vx slope, with the matching
  //   holder x motion (the sign of a bore shifted towards +x, as in the geometry defaults).
  static ScannerModal ThesisDefault();

  Status Validate() const;
  static Result<ScannerModal> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;

  // Sum of the modal DC gains (static gain, per electrode volt).
  ScannerGainMatrix StaticGain() const;
  // Frequency response at f_hz, outputs x inputs (5 x 5 or 5 x 3), per input unit.
  Eigen::MatrixXcd Response(double f_hz, const ScannerStateSpaceOptions& opt = {}) const;
  // Continuous realisation: 5 outputs (x, y, z, theta_x, theta_y), inputs per opt; states in
  // balanced pairs (x1' = w x2, x2' = -w x1 - 2 zeta w x2 + w b.u, y += c x1) so that Expm of
  // A T is well conditioned. Strictly proper (D = 0). Fails if Validate() fails.
  Result<signal::StateSpace> ToStateSpace(const ScannerStateSpaceOptions& opt = {}) const;
  // Index of the lowest-frequency mode of the given kind with the largest |dc_gain(o, j)|
  // among the modes of that kind within 5 % of the lowest frequency; -1 if none has a nonzero
  // gain there.
  int DominantMode(ScannerModeKind kind, int output, int electrode) const;
};

// ------------------------------------------------------------------------- geometry path ----

struct PiezoTubeParams {
  double length_m = 44.45e-3;         // Lp, [1e-6, 1]
  double outer_radius_m = 6.35e-3;    // Ro, [1e-6, 0.1]
  double inner_radius_m = 5.84e-3;    // Ri, (0, Ro)
  double density_kg_m3 = 7500.0;      // rho_p, [1e-3, 3e4]
  double s11_m2_per_n = 1.587e-11;    // compliance s11^E, [1e-15, 1e-9]
  double d31_m_per_V = -1.73e-10;     // d31, [-1e-8, 1e-8], nonzero
  double end_mass_kg = 0.140;         // m0 (lens and joint), [0, 100]
  double b_lateral_kg_m_s = 5e3;      // b_p1 = b_p2, viscous damping per length, [0, 1e8]
  double b_axial_kg_m_s = 1e3;        // b_p3, [0, 1e8]
  double eccentricity_x_m = 4.5e-6;   // delta_x (OUR CHOICE, OCR illegible), |delta| < 0.9 (Ro - Ri)
  double eccentricity_y_m = -0.1e-6;  // delta_y (OUR CHOICE, OCR illegible)
  Status Validate(const std::string& path = "piezo") const;
  static Result<PiezoTubeParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

struct ExtensionTubeParams {
  double length_m = 44.45e-3;         // Lm, [1e-6, 1]
  double outer_radius_m = 7.435e-3;   // Rom, [1e-6, 0.1]
  double inner_radius_m = 6.285e-3;   // Rim, [0, Rom)
  double density_kg_m3 = 2520.0;      // rho_m, [1e-3, 3e4]
  double youngs_modulus_pa = 66.9e9;  // Em, [1e3, 1e12]
  double tip_mass_kg = 0.120;         // m_sh (cantilever holder, crystal, lens), [0, 100]
  double b_lateral_kg_m_s = 3e4;      // b_m1 = b_m2, [0, 1e8]
  double b_axial_kg_m_s = 1e4;        // b_m3, [0, 1e8]
  Status Validate(const std::string& path = "extension") const;
  static Result<ExtensionTubeParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

// JSON: {"piezo": {...}, "extension": {...}, "extension_lateral_modes", "piezo_axial_modes",
// "extension_axial_modes", "section_points"} (all optional, defaults below).
struct ScannerGeometryParams {
  PiezoTubeParams piezo;
  ExtensionTubeParams extension;
  int extension_lateral_modes = 3;  // per direction, [0, 12]
  int piezo_axial_modes = 4;        // [1, 40]
  int extension_axial_modes = 3;    // [0, 40]
  int section_points = 4096;        // angular integration points, [64, 1<<20], multiple of 8
  Status Validate() const;
  static Result<ScannerGeometryParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

// Cross-section properties of the eccentric piezo tube (see the header comment).
struct TubeCrossSection {
  double area_m2 = 0, centroid_x_m = 0, centroid_y_m = 0;
  double jxx_m4 = 0, jyy_m4 = 0, jxy_m4 = 0;                               // about the centroid
  double i1_m4 = 0, i2_m4 = 0;                                             // principal second moments (i1 >= i2)
  double principal_angle_rad = 0;                                          // axis 1 (i1) from +x
  std::array<double, kScannerElectrodes> gamma_x{}, gamma_y{}, gamma_3{};  // m^2, per electrode
  // Voltage loads per electrode volt: Mx = (d31/s11) gamma_x (N m/V) is the moment in the
  // x-z plane (drives u, positive Mx loads -Mx on u''), likewise My; N = (d31/s11) gamma_3 (N/V).
  std::array<double, kScannerElectrodes> moment_x_per_V{}, moment_y_per_V{}, axial_force_per_V{};
};
TubeCrossSection AnalyzeTubeCrossSection(const PiezoTubeParams& p, int points);

// Roots x_n (n = 1..count, ascending) of x tan x = mu (rod fixed at one end with a tip mass,
// mu = rho A L / m_tip >= 0; mu = +inf: no tip mass, quarter-wave roots (2n-1) pi/2). Each root
// lies in [(n-1) pi, (n-1) pi + pi/2]; bisection to 1e-14 relative.
std::vector<double> RodTipMassRoots(double mu, int count);
// Roots b_n of 1 + cos b cosh b + R b (cos b sinh b - sin b cosh b) = 0 (clamped-free beam with a
// tip mass, R = m_tip / (rho A L) >= 0; rotatory inertia neglected), n = 1..count.
std::vector<double> BeamTipMassRoots(double mass_ratio, int count);

// The thesis's two-term Rayleigh-Ritz matrices for one bending direction (Eq. 2.28, 2.29):
// M = rho A [[L^5/5, L^6/6],[L^6/6, L^7/7]] + m0 [[L^4, L^5],[L^5, L^6]], K = EI [[4L, 6L^2],
// [6L^2, 12L^3]], C = b [[L^5/5, ...]] (SI, generalised coordinates of z^2 and z^3).
struct RayleighRitz2 {
  Eigen::Matrix2d M, K, C;
};
RayleighRitz2 RayleighRitzLateral(double rho_a_kg_m, double length_m, double end_mass_kg, double ei_n_m2, double b_kg_m_s);

// Result of the geometry path.
struct ScannerGeometryModel {
  ScannerGeometryParams params;
  TubeCrossSection section;
  // Lateral DOFs: [Tx1, Tx2, eta_x1..eta_xN, Ty1, Ty2, eta_y1..eta_yN]; axial DOFs:
  // [P_1..P_Np, xi_1..xi_Nm] (see the header comment). B: DOFs x 5 electrodes (N/V or N m/V),
  // C_out: 5 outputs x DOFs.
  Eigen::MatrixXd lateral_M, lateral_K, lateral_C, lateral_B, lateral_Cout;
  Eigen::MatrixXd axial_M, axial_K, axial_C, axial_B, axial_Cout;
  // Uncoupled component frequencies, Hz: piezo tube longitudinal with m0 only (Eq. 2.53),
  // extension tube longitudinal and lateral with m_sh (Eq. 2.63, 2.35) on a fixed base,
  // piezo tube lateral (Rayleigh-Ritz, m0 only, principal axis 1).
  std::vector<double> piezo_axial_uncoupled_hz, extension_axial_uncoupled_hz, extension_lateral_uncoupled_hz, piezo_lateral_uncoupled_hz;
  // The coupled modes, ascending within bending then longitudinal.
  ScannerModal modal;
};
Result<ScannerGeometryModel> BuildScannerGeometry(const ScannerGeometryParams& p);

// Text of the predicted-vs-measured explanation above (for the CLI and README).
const char* ScannerModelDiscrepancyNote();

}  // namespace afm::physics
