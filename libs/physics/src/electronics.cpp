#include "afm/physics/electronics.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"

namespace afm::physics {
namespace {

using signal::Mat;

// The default channel with a first-order response of corner corner_hz.
HvAmpChannelParams FirstOrderChannel(const std::string& name, double corner_hz) {
  HvAmpChannelParams p;
  p.name = name;
  p.model = AmpModel::kFirstOrder;
  p.corner_hz = corner_hz;
  return p;
}

}  // namespace

HvAmpChannelParams HvAmpChannelParams::Xy() { return FirstOrderChannel("xy", 300.0); }

HvAmpChannelParams HvAmpChannelParams::ZSim() { return HvAmpChannelParams(); }

HvAmpChannelParams HvAmpChannelParams::ZMeasured() { return FirstOrderChannel("z_measured", 2400.0); }

Status HvAmpChannelParams::Validate() const {
  const std::string w = "hv amplifier " + name;
  if (!(gain > 0 && gain <= 1000)) return RangeError(w, "gain", gain, "(0, 1000] V/V");
  if (!(output_limit_V > 0 && output_limit_V <= 1e4)) return RangeError(w, "output_limit_v", output_limit_V, "(0, 1e4] V");
  if (!(corner_hz > 0 && corner_hz <= 1e8)) return RangeError(w, "corner_hz", corner_hz, "(0, 1e8] Hz");
  if (model == AmpModel::kTwoSecondOrder && !(zeta > 0 && zeta <= 2)) return RangeError(w, "zeta", zeta, "(0, 2]");
  if (!(noise_pp_V >= 0 && noise_pp_V <= 100)) return RangeError(w, "noise_pp_v", noise_pp_V, "[0, 100] V");
  if (!(noise_bandwidth_hz > 0 && noise_bandwidth_hz <= 1e8)) return RangeError(w, "noise_bandwidth_hz", noise_bandwidth_hz, "(0, 1e8] Hz");
  return Status::Ok();
}

Result<HvAmpChannelParams> HvAmpChannelParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  HvAmpChannelParams p;
  if (r.has("builtin")) {
    const std::string b = r.choice("builtin", {"xy", "z_sim", "z_measured"});
    p = b == "xy" ? Xy() : b == "z_measured" ? ZMeasured() : ZSim();
  }
  p.name = r.string_or("name", p.name);
  p.gain = r.number_or("gain", p.gain, 1e-9, 1000);
  p.output_limit_V = r.number_or("output_limit_v", p.output_limit_V, 1e-9, 1e4);
  const std::string m =
      r.choice_or("model", p.model == AmpModel::kFirstOrder ? "first_order" : "two_second_order", {"first_order", "two_second_order"});
  p.model = m == "first_order" ? AmpModel::kFirstOrder : AmpModel::kTwoSecondOrder;
  p.corner_hz = r.number_or("corner_hz", p.corner_hz, 1e-9, 1e8);
  if (p.model == AmpModel::kTwoSecondOrder) p.zeta = r.number_or("zeta", p.zeta, 1e-9, 2);
  p.noise_pp_V = r.number_or("noise_pp_mv", p.noise_pp_V * 1e3, 0, 1e5) * 1e-3;
  p.noise_bandwidth_hz = r.number_or("noise_bandwidth_hz", p.noise_bandwidth_hz, 1e-9, 1e8);
  return FinishFromJson(r, std::move(p), path);
}

signal::StateSpace HvAmpStateSpace(const HvAmpChannelParams& p) {
  const double wc = TwoPi(p.corner_hz);
  signal::StateSpace s;
  if (p.model == AmpModel::kFirstOrder) {
    s.A = Mat::Constant(1, 1, -wc);
    s.B = Mat::Constant(1, 1, wc);
    s.C = Mat::Constant(1, 1, p.gain);
    s.D = Mat::Zero(1, 1);
    return s;
  }
  // x1' = x2, x2' = -wn^2 x1 - 2 z wn x2 + wn^2 u  (section 1, output x1)
  // x3' = x4, x4' = -wn^2 x3 - 2 z wn x4 + wn^2 x1 (section 2), y = gain x3.
  const double w2 = wc * wc, d = 2.0 * p.zeta * wc;
  s.A = Mat::Zero(4, 4);
  s.A(0, 1) = 1.0;
  s.A(1, 0) = -w2;
  s.A(1, 1) = -d;
  s.A(2, 3) = 1.0;
  s.A(3, 2) = -w2;
  s.A(3, 3) = -d;
  s.A(3, 0) = w2;
  s.B = Mat::Zero(4, 1);
  s.B(1, 0) = w2;
  s.C = Mat::Zero(1, 4);
  s.C(0, 2) = p.gain;
  s.D = Mat::Zero(1, 1);
  return s;
}

std::complex<double> HvAmpResponse(const HvAmpChannelParams& p, double f_hz) {
  using cd = std::complex<double>;
  const cd s(0.0, TwoPi(f_hz));
  const double wc = TwoPi(p.corner_hz);
  if (p.model == AmpModel::kFirstOrder) return p.gain / (s / wc + 1.0);
  const cd sec = 1.0 / (s * s / (wc * wc) + 2.0 * p.zeta * s / wc + 1.0);
  return p.gain * sec * sec;
}

double HvAmpMinus3dbHz(const HvAmpChannelParams& p) {
  const double target = std::abs(HvAmpResponse(p, 0.0)) / std::sqrt(2.0);
  double lo = 0.0, hi = p.corner_hz;
  while (std::abs(HvAmpResponse(p, hi)) > target) hi *= 2.0;
  for (int it = 0; it < 200 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (std::abs(HvAmpResponse(p, mid)) > target ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Status HvAmpChannel::Configure(const HvAmpChannelParams& p, double sample_rate_hz) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9))
    return RangeError("hv amplifier " + p.name, "sample_rate_hz", sample_rate_hz, "(0, 1e9] Hz");
  p_ = p;
  lin_.Configure(signal::ZohDiscretize(HvAmpStateSpace(p), 1.0 / sample_rate_hz));
  BandLimitedNoiseParams np;
  np.rms = RmsFromPeakToPeak(p.noise_pp_V);
  np.sample_rate_hz = sample_rate_hz;
  np.bandwidth_hz = std::min(p.noise_bandwidth_hz, 0.45 * sample_rate_hz);
  np.order = 2;
  AFM_RETURN_IF_ERROR(noise_.Configure(np));
  Reset(0.0);
  return Status::Ok();
}

void HvAmpChannel::Reset(double vin_V) {
  lin_.SetSteadyState(vin_V);
  noise_.Reset();
  saturated_ = false;
}

double HvAmpChannel::Step(double vin_V, Rng& rng) noexcept {
  const double v = lin_.Step(vin_V) + noise_.Step(rng);
  saturated_ = std::fabs(v) > p_.output_limit_V;
  return std::clamp(v, -p_.output_limit_V, p_.output_limit_V);
}

// ---------------------------------------------------------------------------------------------
Quantizer::Quantizer(int bits, double full_scale_V)
    : bits_(std::clamp(bits, 1, 31)), fs_(full_scale_V), lsb_(2.0 * full_scale_V / std::ldexp(1.0, std::clamp(bits, 1, 31))) {}

int32_t Quantizer::Code(double v) const noexcept {
  if (std::isnan(v)) return 0;
  const double c = std::nearbyint(v / lsb_);
  if (c <= min_code()) return min_code();
  if (c >= max_code()) return max_code();
  return static_cast<int32_t>(c);
}

Status ConverterParams::Validate() const {
  if (!(bits >= 1 && bits <= 31)) return RangeError("converter", "bits", bits, "[1, 31]");
  if (!(full_scale_V > 0 && full_scale_V <= 1000)) return RangeError("converter", "full_scale_v", full_scale_V, "(0, 1000] V");
  return Status::Ok();
}

Result<ConverterParams> ConverterParams::FromJson(const Json& j, const std::string& path, int default_bits) {
  JsonReader r(j, path);
  ConverterParams p;
  p.bits = r.integer_or("bits", default_bits, 1, 31);
  p.full_scale_V = r.number_or("full_scale_v", p.full_scale_V, 1e-9, 1000);
  return FinishFromJson(r, std::move(p), path);
}

}  // namespace afm::physics
