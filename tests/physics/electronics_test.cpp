// HV amplifier and converters (thesis 4.2, 6.9.2): -3 dB points of the X/Y channel (300 Hz), of
// the simulation Z model (two 2nd-order sections at 8 kHz) and of the measured Z variant (-3 dB and
// -45 deg at 2.4 kHz); the state spaces equal the transfer functions; the real-time channel
// saturates at +-200 V and has 50 mV p-p (8.3 mV RMS) noise; DAC/ADC steps and saturation.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/electronics.hpp"

using namespace afm;
using namespace afm::physics;

namespace {
double PhaseDeg(std::complex<double> h) { return std::arg(h) * 180.0 / kPi; }
double Db(std::complex<double> h, double ref) { return 20 * std::log10(std::abs(h) / ref); }
}  // namespace

TEST(HvAmp, XyChannelMinus3dbAt300Hz) {
  const auto p = HvAmpChannelParams::Xy();
  EXPECT_NEAR(HvAmpMinus3dbHz(p), 300.0, 1e-6);
  EXPECT_NEAR(std::abs(HvAmpResponse(p, 0.0)), 20.0, 1e-12);
  EXPECT_NEAR(PhaseDeg(HvAmpResponse(p, 300.0)), -45.0, 1e-9);
}

TEST(HvAmp, ZSimulationModel) {
  const auto p = HvAmpChannelParams::ZSim();
  // Two Butterworth-like sections: -6 dB and -180 deg at 8 kHz, -3 dB at 8 kHz (sqrt(2)-1)^(1/4).
  EXPECT_NEAR(Db(HvAmpResponse(p, 8e3), 20.0), 20 * std::log10(1 / (4 * 0.707 * 0.707)), 1e-9);
  EXPECT_NEAR(std::fabs(PhaseDeg(HvAmpResponse(p, 8e3))), 180.0, 1e-6);
  const double f3 = HvAmpMinus3dbHz(p);
  EXPECT_NEAR(f3, 8e3 * std::pow(std::sqrt(2.0) - 1, 0.25), 5.0);
  // At the measured corner (2.4 kHz) it is nearly flat but lags 50 deg.
  EXPECT_NEAR(Db(HvAmpResponse(p, 2.4e3), 20.0), -0.07, 0.01);
  EXPECT_NEAR(PhaseDeg(HvAmpResponse(p, 2.4e3)), -50.0, 0.2);
  std::printf("z_sim: -3 dB at %.1f Hz; at 2.4 kHz %.3f dB, %.2f deg\n", f3, Db(HvAmpResponse(p, 2.4e3), 20.0),
              PhaseDeg(HvAmpResponse(p, 2.4e3)));
}

TEST(HvAmp, ZMeasuredVariantHasMinus3dbAndMinus45DegAt2400Hz) {
  const auto p = HvAmpChannelParams::ZMeasured();
  EXPECT_NEAR(HvAmpMinus3dbHz(p), 2400.0, 1e-6);
  EXPECT_NEAR(Db(HvAmpResponse(p, 2400.0), 20.0), -10 * std::log10(2.0), 1e-9);
  EXPECT_NEAR(PhaseDeg(HvAmpResponse(p, 2400.0)), -45.0, 1e-9);
}

TEST(HvAmp, StateSpacesEqualTheTransferFunctions) {
  for (const auto& p : {HvAmpChannelParams::Xy(), HvAmpChannelParams::ZSim(), HvAmpChannelParams::ZMeasured()}) {
    const signal::StateSpace ss = HvAmpStateSpace(p);
    for (double f : {0.0, 10.0, 300.0, 2400.0, 8000.0, 30000.0}) {
      const auto h = ss.Response(std::complex<double>(0, TwoPi(f)))(0, 0);
      EXPECT_NEAR(std::abs(h - HvAmpResponse(p, f)), 0.0, 1e-9 * 20) << p.name << " " << f;
    }
  }
}

TEST(HvAmp, RealTimeChannelSaturatesAndHasItsNoise) {
  HvAmpChannel ch;
  auto p = HvAmpChannelParams::ZSim();
  p.noise_pp_V = 0.0;
  ASSERT_TRUE(ch.Configure(p, 60e3).ok());
  Rng rng(1, "amp");
  double v = 0;
  for (int k = 0; k < 6000; ++k) v = ch.Step(9.0, rng);
  EXPECT_NEAR(v, 180.0, 1e-6);  // gain x20 after settling
  EXPECT_FALSE(ch.saturated());
  for (int k = 0; k < 6000; ++k) v = ch.Step(10.5, rng);
  EXPECT_DOUBLE_EQ(v, 200.0);  // +-200 V output limit
  EXPECT_TRUE(ch.saturated());
  for (int k = 0; k < 6000; ++k) v = ch.Step(-12.0, rng);
  EXPECT_DOUBLE_EQ(v, -200.0);

  // Output noise 50 mV p-p -> 8.33 mV RMS (p-p = 6 RMS), band-limited at 10 kHz.
  HvAmpChannel nz;
  ASSERT_TRUE(nz.Configure(HvAmpChannelParams::Xy(), 60e3).ok());
  nz.Reset(1.0);
  double acc = 0, mean = 0;
  const int N = 600000;
  std::vector<double> y(N);
  for (int k = 0; k < N; ++k) {
    y[k] = nz.Step(1.0, rng);
    mean += y[k] / N;
  }
  for (double s : y) acc += (s - mean) * (s - mean);
  EXPECT_NEAR(mean, 20.0, 1e-3);
  // 2nd-order 10 kHz noise: sum rho^2 ~ fs / (4 ENBW) ~ 1.5, so sd(var)/var = sqrt(3 / N) = 0.22 %
  // and sd(RMS)/RMS = 0.11 %: 1 % is about 9 sd.
  EXPECT_NEAR(std::sqrt(acc / N), 0.05 / 6, 0.05 / 6 * 0.01);
  auto bad = HvAmpChannelParams::FromJson(Json::parse(R"({"builtin": "xy", "gain": -3})"), "amp");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("amp.gain"), std::string::npos) << bad.message();
  auto ok = HvAmpChannelParams::FromJson(Json::parse(R"({"builtin": "z_measured", "noise_pp_mv": 20})"), "amp");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_NEAR(ok->corner_hz, 2400, 1e-9);
  EXPECT_NEAR(ok->noise_pp_V, 0.02, 1e-15);
}

TEST(Converters, DacQuantisationAndSaturation) {
  const Dac dac;
  EXPECT_EQ(dac.bits(), 14);
  EXPECT_DOUBLE_EQ(dac.lsb_V(), 20.0 / 16384.0);  // 1.2207 mV
  EXPECT_EQ(dac.min_code(), -8192);
  EXPECT_EQ(dac.max_code(), 8191);
  EXPECT_DOUBLE_EQ(dac.Convert(0.4 * dac.lsb_V()), 0.0);
  EXPECT_DOUBLE_EQ(dac.Convert(0.6 * dac.lsb_V()), dac.lsb_V());
  EXPECT_DOUBLE_EQ(dac.Convert(-1.6 * dac.lsb_V()), -2 * dac.lsb_V());
  EXPECT_DOUBLE_EQ(dac.Convert(12.0), 10.0 - dac.lsb_V());
  EXPECT_DOUBLE_EQ(dac.Convert(10.0), 10.0 - dac.lsb_V());
  EXPECT_DOUBLE_EQ(dac.Convert(-12.0), -10.0);
  EXPECT_TRUE(dac.Saturates(10.0));
  EXPECT_FALSE(dac.Saturates(9.99));
  EXPECT_EQ(dac.Code(std::nan("")), 0);
  // Error within +-LSB/2 over the whole range.
  double worst = 0;
  for (double v = -9.999; v < 9.998; v += 0.0001234) worst = std::max(worst, std::fabs(dac.Convert(v) - v));
  EXPECT_LE(worst, 0.5 * dac.lsb_V() + 1e-15);
  const Adc adc;
  EXPECT_EQ(adc.bits(), 16);
  EXPECT_DOUBLE_EQ(adc.lsb_V(), 20.0 / 65536.0);  // 0.305 mV
  EXPECT_DOUBLE_EQ(adc.Convert(-20.0), -10.0);
  auto bad = ConverterParams::FromJson(Json::parse(R"({"bits": 40})"), "dac", 14);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("dac.bits"), std::string::npos) << bad.message();
}
