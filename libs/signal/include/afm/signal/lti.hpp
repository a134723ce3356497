// Linear time-invariant blocks: continuous state space, transfer functions in modal form, exact
// zero-order-hold (ZOH) discretisation, frequency responses and a real-time stepper.
//
// ZOH: for x' = A x + B u with u held over [kT, (k+1)T),
//   x[k+1] = Ad x[k] + Bd u[k],  Ad = e^{A T},  Bd = int_0^T e^{A s} ds B,
// computed from one matrix exponential of [[A, B], [0, 0]] T (Van Loan). An input delay
// tau = (d + f) T (d integer, 0 <= f < 1) is exact too (modified z-transform):
//   x[k+1] = Ad x[k] + B0 u[k-d] + B1 u[k-d-1],
//   B0 = int_0^{(1-f)T} e^{A s} ds B,  B1 = e^{A (1-f) T} int_0^{f T} e^{A s} ds B.
#pragma once
#include <Eigen/Dense>
#include <complex>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::signal {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using cd = std::complex<double>;

// x' = A x + B u, y = C x + D u (continuous time, SI units of the block's signals).
struct StateSpace {
  Mat A, B, C, D;
  int states() const { return static_cast<int>(A.rows()); }
  int inputs() const { return static_cast<int>(B.cols()); }
  int outputs() const { return static_cast<int>(C.rows()); }
  // H(s) = C (sI - A)^-1 B + D
  Eigen::MatrixXcd Response(cd s) const;
  cd Response11(cd s) const { return Response(s)(0, 0); }
};

// Series y = b(a(u)) of single-input single-output systems (outputs of a feed inputs of b).
StateSpace Series(const StateSpace& a, const StateSpace& b);
// Parallel sum of SISO systems with the same input.
StateSpace Parallel(const StateSpace& a, const StateSpace& b);
// Static gain k.
StateSpace Gain(double k);
// Static MIMO gain matrix K (y = K u).
StateSpace Gain(const Mat& K);
// Block-diagonal stack: inputs, states and outputs concatenated in order.
StateSpace BlockDiag(const std::vector<StateSpace>& blocks);

// A complex pair (or, for zeta >= 1, two real roots) as natural frequency and damping ratio.
struct ModalPair {
  double f_hz = 0;  // natural frequency, Hz, > 0
  double zeta = 0;  // damping ratio, >= 0 for poles (-1 < zeta for zeros: non-minimum phase)
};

// G(s) = gain * prod_z(s^2/wz^2 + 2 zeta s/wz + 1) / prod_p(s^2/wp^2 + 2 zeta s/wp + 1)
//             * prod(s/wrz + 1) / prod(s/wrp + 1) * exp(-s delay)
// DC gain is `gain`. The JSON form (thesis-rig profile, afm-recording nominal):
// {"gain", "offset", "delay_s", "poles": [{"f_hz", "zeta"}], "zeros": [..],
//  "real_poles_hz": [..], "real_zeros_hz": [..]}. `offset` is added to the output (units of y).
struct ModalTf {
  double gain = 1.0;
  double offset = 0.0;
  double delay_s = 0.0;
  std::vector<ModalPair> poles, zeros;
  std::vector<double> real_poles_hz, real_zeros_hz;

  int order() const { return 2 * static_cast<int>(poles.size()) + static_cast<int>(real_poles_hz.size()); }
  int relative_degree() const { return order() - 2 * static_cast<int>(zeros.size()) - static_cast<int>(real_zeros_hz.size()); }
  // Continuous frequency response at f (Hz), including the delay, excluding the offset.
  cd Response(double f_hz) const;
  // Proper realisation (excluding delay and offset). Fails if improper (more zeros than poles).
  Result<StateSpace> ToStateSpace() const;
  Json ToJson() const;
  static Result<ModalTf> FromJson(const Json& j, const std::string& path);
};

// Exact ZOH equivalent with optional input delay (see the header comment).
struct DiscreteStateSpace {
  Mat Ad, B0, B1, C, D;
  double dt = 0;
  int delay_samples = 0;    // d
  bool fractional = false;  // B1 nonzero
  int states() const { return static_cast<int>(Ad.rows()); }
  // Discrete response at f (Hz): C (z I - Ad)^-1 (B0 + B1 z^-1) z^-d + D z^-d, z = e^{j w T}.
  Eigen::MatrixXcd Response(double f_hz) const;
};

DiscreteStateSpace ZohDiscretize(const StateSpace& sys, double dt, double delay_s = 0.0);
// First-order-hold (triangle-hold) equivalent for inputs that vary linearly between samples,
// u(t) = u[k] + (t - kT)/T (u[k+1] - u[k]):  x[k+1] = Ad x[k] + B0 u[k] + B1 u[k+1], exact for such
// inputs. From expm([[A, B, 0], [0, 0, I/T], [0, 0, 0]] T) = [[Ad, E12, E13], ...]:
// B0 = E12 - E13, B1 = E13. (Returned in a DiscreteStateSpace; delay_samples = 0, fractional =
// false; B1 here multiplies u[k+1].)
DiscreteStateSpace FohDiscretize(const StateSpace& sys, double dt);
// e^{M t} for a square matrix (Pade with scaling and squaring).
Mat Expm(const Mat& M);

// Real-time stepper of a discrete SISO/MIMO block. Configure once (allocates); Step never
// allocates or throws. Output y[k] = C x[k] + D u_delayed[k] uses the state before the update.
class LtiStepper {
 public:
  LtiStepper() = default;
  explicit LtiStepper(const DiscreteStateSpace& d) { Configure(d); }
  void Configure(const DiscreteStateSpace& d);
  void Reset();
  // Steady state for a constant input u0 (x = (I - Ad)^-1 (B0 + B1) u0); needs a stable Ad.
  void SetSteadyState(const Vec& u0);
  void SetSteadyState(double u0);
  // One sample: returns output y[k] (first output) for input u[k], then advances x.
  double Step(double u);
  // MIMO: y = C x + D u; x <- Ad x + B0 u(k-d) + B1 u(k-d-1).
  void Step(const double* u, double* y);
  // One sample, output at the END of the hold interval: advances x with u[k] and returns
  // y((k+1)T^-) = C x[k+1] + D u_delayed[k] (the input still held). Plants use this convention:
  // Step(u[k]) returns the sensor sample taken at t_{k+1}.
  double Advance(double u);
  void Advance(const double* u, double* y);
  const Vec& state() const { return x_; }
  Vec& mutable_state() { return x_; }
  const DiscreteStateSpace& model() const { return d_; }
  int inputs() const { return static_cast<int>(d_.B0.cols()); }
  int outputs() const { return static_cast<int>(d_.C.rows()); }

 private:
  void PushInput(const double* u);
  void UpdateState();
  DiscreteStateSpace d_;
  Vec x_, xn_, u_, ud_, ud1_, y_;
  std::vector<double> hist_;  // ring buffer of past inputs (delay), inputs() * (d + 2)
  int head_ = 0;
};

// Batch form of the same exact ZOH discretisation (ZohDiscretize, input delay included) for a
// SISO modal model, offset ignored: a whole record at once with raw loops (fitting; the doctor).
// The state starts at the steady state of the first input sample; y[k] = C x[k] + D v[k-d]
// (LtiStepper::Step's convention). Create fails for an unstable or marginal model.
class LtiBatch {
 public:
  static Result<LtiBatch> Create(const ModalTf& tf, double dt);
  void Run(const double* v, size_t n, double* y) const;
  int states() const { return n_; }

 private:
  int n_ = 0, delay_ = 0;
  bool frac_ = false;
  std::vector<double> ad_, b0_, b1_, c_, x0_;
  double d_ = 0;
};

}  // namespace afm::signal
