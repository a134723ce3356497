// Linear controllers: integral (I), PI and the proper PID of thesis eq. 6.20.
// Gains act on the error e = setpoint - psd (PSD volts) and give control volts; time in seconds.
// All three integrate with anti-windup: the integrator never leaves the output range and stops
// integrating while the output is saturated in the direction the error pushes (conditional
// integration), so the controller leaves saturation as soon as the error changes sign.
#pragma once
#include "afm/control/controller.hpp"

namespace afm::control {

// The integral part I and PI share: x (control volts) is the integrator, kept within the output
// range; ki in 1/s (control volts per PSD volt per second), kiT = ki T per sample. Reset puts x
// at 0 V (clamped); a bumpless start sets x = u (the proportional part is zero at e = 0); a shift
// of the output moves x.
class IntegratingController : public Controller {
 public:
  double ki() const { return ki_; }
  double integrator() const { return x_; }

 protected:
  // Reads the required "ki" (1/s in [0, 1e8]) and sets kiT for the context's sample period.
  void ReadKi(JsonReader& r, const ControllerContext& ctx);
  void DoReset() override { x_ = Clamp(0.0, lo_, hi_); }
  void DoPreset(double u, double, double) override { x_ = u; }
  void DoShift(double d) noexcept override { x_ += d; }

  double ki_ = 0, kiT_ = 0, x_ = 0;
};

// I:  C(s) = ki / s, discretised by backward Euler (the error of the present sample acts at once):
//       u[k] = u[k-1] + ki T e[k],   C(z) = ki T z / (z - 1).
// JSON: {"ki": 1/s in [0, 1e8]} (control volts per PSD volt per second; required).
class IntegralController final : public IntegratingController {
 public:
  std::string name() const override { return "i"; }
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  double Step(const Measurement& m) noexcept override;
};

// PI:  C(s) = kp + ki / s, integral part by backward Euler:
//       x[k] = x[k-1] + ki T e[k],  u[k] = kp e[k] + x[k],  C(z) = kp + ki T z / (z - 1).
// JSON: {"kp": V/V in [0, 1e4] (required), "ki": 1/s in [0, 1e8] (required)}.
class PiController final : public IntegratingController {
 public:
  std::string name() const override { return "pi"; }
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;
  double kp() const { return kp_; }

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  double Step(const Measurement& m) noexcept override;

 private:
  double kp_ = 0;
};

// Coefficients of the proper PID of thesis eq. 6.20,
//     Gc(s) = (b2 s^2 + b1 s + b0) / (s (s + a0)),
// units b2: V/V, b1: V/V/s, b0: V/V/s^2, a0: 1/s (control volts per PSD volt). Written as a PID with a first-order
// roll-off on the whole controller, Gc = (kd s^2 + kp s + ki) / s * a0 / (s + a0):
//     b2 = a0 kd,  b1 = a0 kp,  b0 = a0 ki   (ki = b0 / a0 is the low-frequency integral gain).
struct Pid620 {
  double b2 = 0, b1 = 0, b0 = 0, a0 = 0;
  double ki() const { return b0 / a0; }
  double kp() const { return b1 / a0; }
  double kd() const { return b2 / a0; }
  signal::cd Response(double f_hz) const;  // continuous Gc(j 2 pi f)
  static Pid620 FromPid(double kp, double ki, double kd, double rolloff_hz);
};

// The vendor's unitless gains (thesis 6.5: P = I = 150, D = 50). The thesis gives no conversion and
// vendor manuals state the numbers are "self-referencing", so this mapping is OUR ASSUMPTION: the
// vendor DSP is taken to run the textbook incremental PID at the loop rate fs with gains as
// fixed-point fractions 2^-N of the error per sample,
//     acc[k] = acc[k-1] + I 2^-N e[k],  u[k] = acc[k] + P 2^-N e[k] + D 2^-N (e[k] - e[k-1]),
// whose continuous equivalents are
//     ki = I fs 2^-N (1/s),  kp = P 2^-N (V/V),  kd = D 2^-N / fs (s),
// then put into eq. 6.20 with a roll-off pole a0 = 2 pi rolloff_hz. Defaults N = 14, fs = 60 kHz,
// rolloff 500 Hz: P = I = 150, D = 50 give ki = 549.3 1/s, kp = 9.155e-3, kd = 5.09e-8 s.
struct VendorPidMapping {
  double shift_bits = 14;     // N
  double fs_hz = 60000.0;     // the vendor loop's sample rate
  double rolloff_hz = 500.0;  // the 6.20 roll-off pole
};
Pid620 VendorPidTo620(double P, double I, double D, const VendorPidMapping& map = {});

// PID of eq. 6.20, implemented as the partial-fraction sum
//     Gc(s) = ki / s + b2 + c / (s + a0),   ki = b0 / a0,  c = b1 - ki - b2 a0,
// each part discretised by Tustin (bilinear); anti-windup on the integral part.
// JSON, exactly one of three forms (plus the common fields):
//   {"kp": V/V, "ki": 1/s, "kd": s, "rolloff_hz": Hz (default 500)}
//   {"b2": V/V, "b1": V/V/s, "b0": V/V/s^2, "a0": 1/s}                       (eq. 6.20 directly)
//   {"vendor": {"P": .., "I": .., "D": .., "shift_bits": 14, "fs_hz": 60000,
//               "rolloff_hz": 500}}                                          (VendorPidTo620)
// Ranges: kp [0, 1e4], ki [0, 1e8], kd [0, 1], rolloff_hz [1, 0.45 fs], b2 [0, 1e8],
// b1 [0, 1e12], b0 [0, 1e16], a0 [2 pi, 2 pi 0.45 fs]; vendor P, I, D [0, 1e6].
class PidController final : public Controller {
 public:
  std::string name() const override { return "pid"; }
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;
  const Pid620& coefficients() const { return c_; }

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  void DoReset() override;
  void DoPreset(double u, double, double) override;
  void DoShift(double d) noexcept override { xi_ += d; }
  double Step(const Measurement& m) noexcept override;

 private:
  Pid620 c_;
  double half_kiT_ = 0, alpha_ = 0, beta_ = 0;  // Tustin coefficients
  double xi_ = 0, yl_ = 0, e_prev_ = 0;         // integral, lag state, previous error
};

}  // namespace afm::control
