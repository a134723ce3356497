// Probe-sample forces (thesis 2.2, Fig. 4-1, 4-2, 6-2, 6-3; THESIS_NOTES.md section 2).
//
// Sign conventions used everywhere in this header:
//   delta  indentation, m: positive = tip pressed into the sample, negative = gap. It is the
//          relative approach of two points far from the contact (thesis eq. 2.4), so the
//          point of contact of an adhesive contact lies at a small negative delta.
//   force  on the tip, N: positive = repulsive (pushes the tip away from the sample).
//   a      contact radius, m (zero out of contact).
//
// Maugis-Dugdale (MD) model, thesis 2.2.1, eq. 2.6-2.7. Elastic spheres R1, R2 (reduced radius
// R = (1/R1 + 1/R2)^-1), moduli E1, E2, Poisson ratios v1, v2 (E* = ((1-v1^2)/E1 +
// (1-v2^2)/E2)^-1, K = 4 E*/3), Dupre work of adhesion w, Dugdale stress sigma0 acting where
// the gap is below h0. Transition parameter lambda = 2 sigma0 (R / (pi w K^2))^(1/3).
// Non-dimensional variables (scales below):
//   A = a / a_s,  a_s = (pi w R^2 / K)^(1/3)           (radius scale, m)
//   P = F / F_s,  F_s = pi w R                          (force scale, N)
//   D = delta / d_s, d_s = (pi^2 w^2 R / K^2)^(1/3)     (indentation scale, m) = a_s^2 / R
//   m = c / a > 1  (c: outer radius of the Dugdale zone).
// For each A, m is the unique root (the left side increases strictly with m) of
//   (lambda A^2/2) [sqrt(m^2-1) + (m^2-2) arcsec m]
//     + (4 lambda^2 A/3) [sqrt(m^2-1) arcsec m - m + 1] = 1
//   P = A^3 - lambda A^2 [sqrt(m^2-1) + m^2 arcsec m]
//   D = A^2 - (4/3) A lambda sqrt(m^2-1).
// Solved internally in t = sqrt(m^2-1) (arcsec m = atan t) with series for small t, so every
// lambda in [kMinLambda, kMaxLambda] and every A > 0 is handled (JKR for lambda -> inf:
// pull-off P = -1.5; DMT for lambda -> 0: P = -2). The A -> 0 limit (thesis eq. 2.10-2.11,
// "point of contact") is closed form: with C = lim m A,
//   (lambda pi/4) C^2 + (2 lambda^2/3)(pi-2) C = 1,  P0 = -lambda pi C^2/2,  D0 = -(4/3) lambda C.
//
// Out of contact (thesis 2.2.3, eq. 2.9): van der Waals sphere-flat
//   F = -H R / (6 (gap + s0)^2),  gap = -delta,
// with s0 chosen so F equals the A -> 0 force F0 at the point of contact delta_on:
//   s0 = delta_on + sqrt(H R / (6 |F0|))   (s0 may be negative; gap + s0 >= sqrt(HR/(6|F0|)) > 0
//   on the branch). Consequence of this continuity rule: towards JKR (large lambda) F0 -> 0, so
//   the vdW branch becomes weak (s0 = 310 nm for the PDMS preset, lambda = 170) and contact
//   starts by the snap-in at the point of contact rather than by a vdW pull-in instability.
//
// Friction (thesis 2.2.2, eq. 2.8): Ff = G a^2 while in contact, zero out of contact (magnitude;
// the plant gives it the direction opposing sliding).
#pragma once
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::physics {

// ---------------------------------------------------------------------------------------------
// Material and geometry of the tip-sample pair. Defaults: the Fig. 4-1 values (thesis 4.4).
// JSON fields carry the same names as the members. `sample_radius_m` may be omitted for a flat
// sample (infinite radius; JSON cannot spell infinity).
struct MaugisDugdaleParams {
  double tip_radius_m = 20e-9;                                       // R1, (0, 1e-3]
  double sample_radius_m = std::numeric_limits<double>::infinity();  // R2, > 0, inf = flat
  double tip_modulus_pa = 169e9;                                     // E1, (0, inf]
  double sample_modulus_pa = 6e9;                                    // E2, (0, inf] (not both inf)
  double tip_poisson = 0.3;                                          // v1, (-1, 0.5]
  double sample_poisson = 0.27;                                      // v2, (-1, 0.5]
  double work_of_adhesion_j_per_m2 = 0.1;                            // w, (0, 10]
  double dugdale_stress_pa = 5e8;                                    // sigma0, (0, 1e12]
  double hamaker_j = 1e-19;                                          // H, (0, 1e-16]

  // Presets of thesis 4.6.2: the Fig. 4-1 pair with the sample modulus replaced by the value
  // printed for glass (60 MPa) or PDMS (2.5 MPa). The thesis gives no Poisson ratio for them;
  // v2 stays 0.27.
  static MaugisDugdaleParams Fig41() { return {}; }
  static MaugisDugdaleParams SoftGlass();
  static MaugisDugdaleParams Pdms();

  double ReducedRadius() const;                              // R, m
  double ReducedModulus() const;                             // E*, Pa
  double K() const { return 4.0 * ReducedModulus() / 3.0; }  // Pa
  double Lambda() const;                                     // Maugis transition parameter (dimensionless)

  // Geometry and elasticity only (what a Hertz law needs).
  Status ValidateElastic() const;
  // Everything, including lambda in [kMinLambda, kMaxLambda].
  Status Validate() const;
  static Result<MaugisDugdaleParams> FromJson(const Json& j, const std::string& path);
  // Reads the fields above from an existing reader (for structs that embed these fields flat).
  static MaugisDugdaleParams Read(JsonReader& r);
};

// Non-dimensional solution at one contact radius A (variables as in the file comment).
struct MdPoint {
  double A = 0;      // contact radius
  double m = 0;      // c/a (inf at A = 0)
  double P = 0;      // force
  double D = 0;      // indentation
  double dP_dA = 0;  // along the solution curve
  double dD_dA = 0;
};

// Characteristic points of the MD curve for one lambda (non-dimensional).
struct MdKeyPoints {
  double lambda = 0;
  // Load-controlled pull-off: global minimum of P over A >= 0 (may be the A -> 0 end).
  double pull_off_P = 0, pull_off_A = 0, pull_off_D = 0;
  // Displacement-controlled end of the stable branch: the branch A > loss_A has dD/dA > 0; at
  // loss_A either dD/dA = 0 (loss_A > 0) or the branch reaches the point of contact (loss_A = 0).
  double loss_D = 0, loss_P = 0, loss_A = 0;
  // A -> 0 limit (point of contact).
  double contact_D = 0, contact_P = 0;
  // Zero deformation: D = 0 on the stable branch; ratio = zero_def_P / pull_off_P (Fig. 6-2).
  double zero_def_P = 0, zero_def_A = 0, zero_def_ratio = 0;
};

// Dimensional key points (SI).
struct MdKeyPointsSi {
  double lambda = 0;
  double pull_off_force_n = 0, pull_off_radius_m = 0, pull_off_delta_m = 0;
  double loss_delta_m = 0, loss_force_n = 0, loss_radius_m = 0;
  double contact_delta_m = 0, contact_force_n = 0;
  double zero_def_force_n = 0, zero_def_radius_m = 0, zero_def_ratio = 0;
};

class MaugisDugdale {
 public:
  static constexpr double kMinLambda = 1e-3;
  static constexpr double kMaxLambda = 1e4;

  // --- Non-dimensional, any lambda in [kMinLambda, kMaxLambda] -------------------------------
  // Solution at contact radius A >= 0 (A = 0 gives the closed-form point-of-contact limit).
  // Newton in t = sqrt(m^2-1) safeguarded by a bracket (geometric bisection); t to about 1e-15
  // relative (contact_test checks the residual of the m-equation < 1e-6 from lambda 1e-3 to 1e4).
  static MdPoint SolveNd(double lambda, double A);
  static MdPoint PointOfContactNd(double lambda);
  static MdKeyPoints KeyPointsNd(double lambda);
  // Stable-branch radius at indentation D >= loss_D (needs the key points of the same lambda).
  static double StableRadiusAtNd(double lambda, const MdKeyPoints& kp, double D);

  // --- Dimensional ----------------------------------------------------------------------------
  static Result<MaugisDugdale> Create(const MaugisDugdaleParams& p);
  const MaugisDugdaleParams& params() const { return p_; }
  double lambda() const { return lambda_; }
  double force_scale_n() const { return fs_; }   // pi w R
  double radius_scale_m() const { return as_; }  // (pi w R^2/K)^(1/3)
  double delta_scale_m() const { return ds_; }   // (pi^2 w^2 R/K^2)^(1/3)
  const MdKeyPoints& key_points_nd() const { return kp_; }
  MdKeyPointsSi KeyPoints() const;

  struct Point {
    double radius_m = 0, force_n = 0, delta_m = 0;
    double dforce_dradius = 0;  // N/m
    double ddelta_dradius = 0;  // m/m
  };
  Point AtRadius(double a_m) const;
  // Direct (slow, iterative) stable-branch solution at indentation delta >= loss delta; the
  // reference the tabulated ContactLaw is tested against. ok = false below the loss point.
  struct StablePoint {
    bool ok = false;
    double force_n = 0, radius_m = 0;
    double dforce_ddelta = 0;  // N/m; -inf at the loss point when loss_A > 0
  };
  StablePoint StableAtDelta(double delta_m) const;

 private:
  MaugisDugdaleParams p_;
  double lambda_ = 0, fs_ = 0, as_ = 0, ds_ = 0;
  MdKeyPoints kp_;
};

// ---------------------------------------------------------------------------------------------
// Force law for the real-time plant.
enum class ContactModel {
  kMaugisDugdale,  // MD in contact (tabulated), vdW out of contact, hysteretic contact state
  kDmt,            // F = K sqrt(R) delta^1.5 - 2 pi w R for delta >= 0, vdW (s0 = sqrt(H/(12 pi w)))
                   // for delta < 0; onset = loss = 0, force continuous. For hard contacts.
  kHertz,          // F = K sqrt(R) delta^1.5 for delta >= 0, 0 otherwise; no adhesion, no vdW
};

// JSON: {"model": "maugis_dugdale"|"dmt"|"hertz", <MaugisDugdaleParams fields>,
//        "friction_g_pa", "table_max_force_n", "table_intervals"}.
struct ContactLawParams {
  ContactModel model = ContactModel::kMaugisDugdale;
  MaugisDugdaleParams material;  // only the fields the model uses are validated
  // G of Ff = G a^2, N/m^2, [0, 1e12]. The thesis gives no value; 0 = no friction.
  double friction_g_pa = 0.0;
  // MD table range: the branch is tabulated from the loss point up to this force (N,
  // [1e-10, 1e-3]); beyond it a Hertz-form continuation F = c0 + K sqrt(R) (delta - d1)^1.5
  // matched in F and dF/ddelta, and a^2 linear in delta matched in value and slope (Hertz:
  // a^2 = R delta). Its error is the MD adhesion correction to Hertz beyond the end, which
  // shrinks with load (contact_test: < 1 % in F and a at twice a 50 nN table end).
  double table_max_force_n = 10e-6;
  // Uniform intervals of the table, [64, 1 << 20].
  int table_intervals = 2048;

  Status Validate() const;
  static Result<ContactLawParams> FromJson(const Json& j, const std::string& path);
};

// Explicit contact state owned by the caller (the plant integrator).
struct ContactState {
  bool in_contact = false;
};

struct ContactForce {
  double force_n = 0;                // on the tip, + = repulsive
  double dforce_ddelta_n_per_m = 0;  // dF/ddelta on the evaluated branch; in contact this is the
                                     // contact stiffness k_s (negative near the loss point)
  double contact_radius_m = 0;       // 0 out of contact
  double friction_n = 0;             // G a^2 (magnitude), 0 out of contact
  bool in_contact = false;           // branch that was evaluated
};

// Tabulated force law. Evaluation is O(1) (uniform-grid index, no search), never allocates,
// throws or logs, and is safe to call concurrently on a const object. Cost (thread CPU time,
// AMD EPYC, -O2, busy shared machine): ~18 ns in contact, ~5 ns out of contact for independent
// calls; ~32 ns latency when each call waits for the previous result. contact_test bounds it
// at 50 ns.
//
// MD branch tabulation (at Create, ~0.1 s): variable u = sqrt((delta - delta_loss)/d_s) on a
// uniform grid of table_intervals intervals, plus a fine uniform grid (spacing / 32) over the
// first 32 intervals. In u the branch is smooth: the square-root singularity at a fold-type
// loss point (loss_A > 0) becomes linear, Hertz P ~ u^3 is exact for a cubic. The only
// non-smooth case is lambda close to 0.937, where the branch end changes from the point of
// contact (loss_A = 0, below) to a fold (above) and A ~ u^(2/3) near the end; the fine grid is
// for that. Cubic Hermite in u with exact node derivatives for F and for a^2 (a = sqrt(a^2),
// friction G a^2 direct). Accuracy against the direct solution (max |F_table - F_direct| at
// every interval midpoint, measured at Create and reported by table_max_force_error_n()), at
// the default 2048 intervals, relative to |pull-off force|: Fig. 4-1 pair 1e-10; lambda in
// [1e-3, 0.93] or [0.95, 1e3] below 1e-9; worst near lambda = 0.937: 4e-7. contact_test
// asserts < 1e-4 over the branch (random points) for lambda from 1e-3 to 1e3.
// dF/ddelta is the exact derivative of the interpolant, (dF/du)/(2 u d_s), u floored at 1e-6
// in the division: finite (large, negative) at a fold-type loss point.
//
// Use from a plant integrator: own a ContactState. Explicit step: Evaluate(delta, &state).
// Implicit step: keep state.in_contact frozen over the step and use EvaluateBranch(delta,
// state.in_contact) (force and dF/ddelta for Newton); at the end of the step ask
// NextInContact(state.in_contact, delta_end). If it changes, the event lies where delta crosses
// onset_delta_m() (while out of contact) or loss_delta_m() (while in contact): locate it inside
// the step, switch the state there and restart, since the force may jump at the event
// (onset_force_out_n() vs onset_force_in_n(), loss_force_in_n() vs loss_force_out_n()).
// Fig. 4-1 pair (defaults): lambda 0.971, onset -0.30313 nm, loss -0.30316 nm, s0 -0.0601 nm,
// pull-off -10.083 nN, force at onset -5.645 nN (out) / -5.757 nN (in).
class ContactLaw {
 public:
  static Result<ContactLaw> Create(const ContactLawParams& p);

  // Hysteretic evaluation: first updates *state (out -> in when delta >= onset_delta_m();
  // in -> out when delta < loss_delta_m()), then evaluates that branch.
  ContactForce Evaluate(double delta_m, ContactState* state) const noexcept {
    state->in_contact = NextInContact(state->in_contact, delta_m);
    return EvaluateBranch(delta_m, state->in_contact);
  }
  // The contact state after seeing delta, given the state before (pure).
  bool NextInContact(bool in_contact, double delta_m) const noexcept {
    return in_contact ? !(delta_m < loss_delta_) : (delta_m >= onset_delta_);
  }
  // Evaluate one branch without touching any state (for Newton iterations with the state frozen
  // over a step). Off-branch continuations, so an overshooting iterate sees finite, continuous
  // values whose derivative is the returned dF/ddelta: the contact branch below loss_delta_m()
  // holds its loss-point force and radius (derivative 0); the out-of-contact branch above
  // onset_delta_m() continues linearly with its slope at the onset.
  ContactForce EvaluateBranch(double delta_m, bool in_contact) const noexcept;

  // Event thresholds (m). loss <= onset; they differ when the MD branch has a fixed-grip
  // instability (loss_A > 0): the force then jumps at both events (snap-in at onset to the
  // stable branch, snap-out at loss), which is the model's adhesion hysteresis.
  double onset_delta_m() const { return onset_delta_; }
  double loss_delta_m() const { return loss_delta_; }
  // Force on each side of the thresholds (N).
  double onset_force_out_n() const { return onset_force_out_; }  // out-of-contact, at onset
  double onset_force_in_n() const { return onset_force_in_; }    // contact branch, at onset
  double loss_force_in_n() const { return loss_force_in_; }      // contact branch, at loss
  double loss_force_out_n() const { return loss_force_out_; }    // out-of-contact, at loss

  // Load-controlled pull-off force (min F of the contact branch), N.
  double pull_off_force_n() const { return pull_off_force_; }
  // s0 of the van der Waals branch, m (NaN for kHertz).
  double vdw_offset_m() const { return s0_; }
  ContactModel model() const { return p_.model; }
  const ContactLawParams& params() const { return p_; }
  // Maugis lambda (kMaugisDugdale; 0 for kDmt, inf for kHertz by convention of the limits).
  double lambda() const { return lambda_; }
  // Indentation where the MD table ends (beyond it: the Hertz-form continuation), m.
  double table_max_delta_m() const { return table_end_delta_; }
  // Largest |F_table - F_direct| and |a_table - a_direct| over the interval midpoints, measured
  // at creation (0 for the closed-form models).
  double table_max_force_error_n() const { return table_force_err_; }
  double table_max_radius_error_m() const { return table_radius_err_; }

 private:
  struct Node {
    double f, hdf, a2, hda2;  // F (N), h dF/du (N), a^2 (m^2), h d(a^2)/du (m^2)
  };
  static constexpr int kFineIntervals = 32;  // coarse intervals covered by the fine table
  static constexpr int kFineRefine = 32;     // fine spacing = coarse spacing / kFineRefine
  ContactForce ContactBranch(double delta_m) const noexcept;
  ContactForce OutBranch(double delta_m) const noexcept;

  ContactLawParams p_;
  double lambda_ = 0;
  double onset_delta_ = 0, loss_delta_ = 0;
  double onset_force_out_ = 0, onset_force_in_ = 0, loss_force_in_ = 0, loss_force_out_ = 0;
  double pull_off_force_ = 0;
  // van der Waals: F = -hr6_ / (s0_ - delta)^2 below onset; hr6_ = H R / 6.
  double s0_ = std::numeric_limits<double>::quiet_NaN(), hr6_ = 0;
  double onset_slope_out_ = 0;  // dF/ddelta of the vdW branch at the onset, N/m
  // Hertz / DMT: F = kh_ delta^1.5 + f_adh_, a = sqrt(R delta).
  double kh_ = 0, f_adh_ = 0, radius_ = 0;
  // MD tables in u: coarse [0, n_ h] and fine [0, kFineIntervals h] with spacing h/kFineRefine.
  std::vector<Node> nodes_, fine_;
  int n_ = 0;
  double inv_ds_ = 0, inv_h_ = 0, inv_hf_ = 0, fine_end_u_ = 0;
  double table_end_delta_ = std::numeric_limits<double>::infinity();
  // Continuation beyond the table: F = ext_c0_ + kh_ (delta - ext_d1_)^1.5,
  // a^2 = ext_a2_end_ + ext_a2_slope_ (delta - table_end_delta_).
  double ext_c0_ = 0, ext_d1_ = 0, ext_a2_end_ = 0, ext_a2_slope_ = 0;
  double table_force_err_ = 0, table_radius_err_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Quasi-static approach-retract of a cantilever (stiffness kc) whose base moves by z against the
// sample (Fig. 4-2). Coordinates: z, m, base displacement towards the sample, z = 0 where the tip
// of the undeflected cantilever touches the undeformed surface (delta = 0); deflection, m,
// positive = tip pushed away from the sample. Then delta = z - deflection and equilibrium is
//   kc * deflection = F(delta),  i.e.  z = delta + F(delta)/kc,
// stable where kc + dF/ddelta > 0. Each branch is followed continuously; where the stable part
// of a branch ends (kc + dF/ddelta = 0, the fold, "force gradient exceeds kc") or the law's
// contact state changes, the tip jumps at constant z to the stable equilibrium on the other
// branch (pull-in on approach, pull-off on retract).
struct ForceCurveParams {
  double kc_n_per_m = 0.038;   // cantilever stiffness, (0, 1e3]; Appendix A cantilever
  double start_gap_m = 20e-9;  // approach starts at z = -start_gap_m, (0, 1e-5], or further
                               // out: both directions span [z_lo, turn_z_m] with z_lo below
                               // the pull-off jump by 5 % of (turn_z_m - pull_off.z_m)
  double max_force_n = 20e-9;  // approach turns into retract at this force, (0, 1e-3]
  int points = 2000;           // samples per direction (uniform in z), [10, 1e7]

  Status Validate() const;
  static Result<ForceCurveParams> FromJson(const Json& j, const std::string& path);
};

struct ForceCurveBranch {
  std::vector<double> z_m, deflection_m, force_n, delta_m;
  std::vector<int> in_contact;  // 0/1
};

struct ForceCurveJump {
  bool instability = false;  // true: fold (kc + dF/ddelta = 0); false: contact-state change of
                             // the law while stable (stiff cantilever)
  double z_m = 0;
  double delta_before_m = 0, delta_after_m = 0;
  double force_before_n = 0, force_after_n = 0;
  double deflection_before_m = 0, deflection_after_m = 0;
};

struct ForceCurveResult {
  ForceCurveBranch approach, retract;  // each contains the two points of its jump at equal z
  ForceCurveJump pull_in, pull_off;
  double hysteresis_z_m = 0;       // pull_in.z_m - pull_off.z_m
  double hysteresis_energy_j = 0;  // work per cycle, J: integral of F dz along approach plus
                                   // along retract (>= 0: energy lost to adhesion hysteresis)
  double pull_off_force_n = 0;     // force just before the pull-off jump (min on retract)
  double turn_z_m = 0;             // z where approach turns into retract
};

Result<ForceCurveResult> ComputeForceCurve(const ContactLaw& law, const ForceCurveParams& p);

}  // namespace afm::physics
