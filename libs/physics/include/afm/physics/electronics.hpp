// Drive and acquisition electronics of the thesis rig (thesis 4.1-4.2, 6.9.2).
//
// High-voltage amplifier, one channel: gain x20 (+-10 V in, +-200 V out), output saturation at
// +-200 V, output noise 50 mV p-p (= 8.3 mV RMS with the crest-factor-3 convention of noise.hpp).
//  X/Y channels: first-order low-pass, -3 dB at 300 Hz.
//  Z channel, two models:
//   "z_sim"       two cascaded 2nd-order low-pass sections at 8 kHz, zeta 0.707, as in the
//                 thesis's controller simulations (6.9.2). Each section is -3 dB at 8 kHz, so the
//                 cascade is -6 dB / -180 deg there and -3 dB at 6.42 kHz; at 2.4 kHz it is
//                 -0.07 dB / -50 deg.
//   "z_measured"  a single real pole at 2.4 kHz: the only first-order model that meets BOTH
//                 measured figures of 4.2 (-3 dB at 2.4 kHz AND -45 deg at that frequency), since
//                 a real pole gives |H| = 1/sqrt(2) and arg H = -45 deg exactly at its corner.
// The saturation is a static limit at the output (after the linear dynamics and noise); the
// plant integrator discretises the linear part (HvAmpStateSpace) and applies the limit itself,
// or uses HvAmpChannel, which does both in real time.
//
// Converters (4.2, dSPACE board): DAC 14 bit, ADC 16 bit, both +-10 V, two's complement codes
// [-2^(b-1), 2^(b-1) - 1], LSB = 20 V / 2^b (DAC 1.2207 mV, ADC 0.3052 mV), rounding to the
// nearest code, clamping outside the range (+10 V maps to the top code 10 V - 1 LSB).
#pragma once
#include <complex>
#include <cstdint>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/noise.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

enum class AmpModel { kFirstOrder, kTwoSecondOrder };

struct HvAmpChannelParams {
  std::string name = "z_sim";
  double gain = 20.0;             // V/V, (0, 1000]
  double output_limit_V = 200.0;  // |V_out| <= limit, (0, 1e4] V
  AmpModel model = AmpModel::kTwoSecondOrder;
  double corner_hz = 8000.0;         // first order: -3 dB frequency; two sections: f_n of each
  double zeta = 0.707;               // two sections only, (0, 2]
  double noise_pp_V = 0.05;          // output noise, peak-to-peak volts (p-p = 6 RMS), >= 0
  double noise_bandwidth_hz = 10e3;  // its band limit (2nd-order Butterworth; OUR ASSUMPTION)
  Status Validate() const;
  // JSON: {"builtin": "xy"|"z_sim"|"z_measured" (optional start), "name", "gain",
  //  "output_limit_v", "model": "first_order"|"two_second_order", "corner_hz", "zeta",
  //  "noise_pp_mv", "noise_bandwidth_hz"}
  static Result<HvAmpChannelParams> FromJson(const Json& j, const std::string& path);

  static HvAmpChannelParams Xy();         // 300 Hz first order
  static HvAmpChannelParams ZSim();       // 2 x 2nd order at 8 kHz, zeta 0.707
  static HvAmpChannelParams ZMeasured();  // first order at 2.4 kHz
};

// Linear part, control volts in -> high volts out (no saturation, no noise). DC gain = gain.
signal::StateSpace HvAmpStateSpace(const HvAmpChannelParams& p);
// H(j 2 pi f) (V/V), evaluated from the rational transfer function.
std::complex<double> HvAmpResponse(const HvAmpChannelParams& p, double f_hz);
// Frequency where |H| = |H(0)| / sqrt(2) (Hz), by bisection.
double HvAmpMinus3dbHz(const HvAmpChannelParams& p);

// Real-time channel: exact ZOH of the linear part at the sample period, + band-limited output
// noise, then the output limit. Step never allocates or throws.
class HvAmpChannel {
 public:
  Status Configure(const HvAmpChannelParams& p, double sample_rate_hz);
  void Reset(double vin_V = 0.0);                // steady state at a constant input, noise state zero
  double Step(double vin_V, Rng& rng) noexcept;  // output volts at this sample (before update)
  bool saturated() const { return saturated_; }
  const HvAmpChannelParams& params() const { return p_; }

 private:
  HvAmpChannelParams p_;
  signal::LtiStepper lin_;
  BandLimitedNoise noise_;
  bool saturated_ = false;
};

// Uniform mid-tread quantiser of a bipolar converter.
class Quantizer {
 public:
  Quantizer(int bits, double full_scale_V);
  int bits() const { return bits_; }
  double full_scale_V() const { return fs_; }
  double lsb_V() const { return lsb_; }
  int32_t min_code() const { return -(int32_t(1) << (bits_ - 1)); }
  int32_t max_code() const { return (int32_t(1) << (bits_ - 1)) - 1; }
  double min_V() const { return min_code() * lsb_; }
  double max_V() const { return max_code() * lsb_; }
  // Nearest code, clamped to the range; NaN maps to code 0.
  int32_t Code(double v) const noexcept;
  double Voltage(int32_t code) const noexcept { return code * lsb_; }
  double Convert(double v) const noexcept { return Voltage(Code(v)); }
  bool Saturates(double v) const noexcept { return v > max_V() + 0.5 * lsb_ || v < min_V() - 0.5 * lsb_; }

 private:
  int bits_;
  double fs_, lsb_;
};

struct Dac : Quantizer {
  explicit Dac(int bits = 14, double full_scale_V = 10.0) : Quantizer(bits, full_scale_V) {}
};
struct Adc : Quantizer {
  explicit Adc(int bits = 16, double full_scale_V = 10.0) : Quantizer(bits, full_scale_V) {}
};

struct ConverterParams {
  int bits = 16;               // [1, 31]
  double full_scale_V = 10.0;  // (0, 1000]
  Status Validate() const;
  // JSON: {"bits", "full_scale_v"}
  static Result<ConverterParams> FromJson(const Json& j, const std::string& path, int default_bits);
};

}  // namespace afm::physics
