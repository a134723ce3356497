// The air analyser (tune/air.hpp) on synthetic records: white r through a known resonance plus
// PSD noise, and the stop reasons (contact detected, SNR too low, resonance not found).
#include "afm/tune/air.hpp"

#include <gtest/gtest.h>

#include "afm/core/rng.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;

namespace {

constexpr double kFs = 60000;

// psd = baseline + H(s) r + noise, H = gain w^2 / (s^2 + 2 zeta w s + w^2) (+ flat, a coherent
// frequency-independent path); r white, amplitude rms.
tune::AirSignals Synth(double f_hz, double zeta, double gain, double flat, double rms, double noise_rms, double seconds) {
  signal::ModalTf tf;
  tf.gain = 1.0;
  tf.poles = {{f_hz, zeta}};
  signal::LtiStepper h(signal::ZohDiscretize(*tf.ToStateSpace(), 1.0 / kFs));
  Rng rr(11, "air_test.r"), rn(12, "air_test.noise");
  tune::AirSignals s;
  s.sample_rate_hz = kFs;
  s.baseline_V = 0.01;
  s.baseline_rms_V = noise_rms;
  const size_t n = static_cast<size_t>(seconds * kFs);
  for (size_t k = 0; k < n; ++k) {
    const double r = rms * rr.Normal();
    s.r_V.push_back(r);
    s.psd_V.push_back(s.baseline_V + gain * h.Advance(r) + flat * r + noise_rms * rn.Normal());
  }
  return s;
}

}  // namespace

TEST(Air, FindsTheFirstResonanceAndItsPeak) {
  const tune::AirSignals s = Synth(380, 0.02, 3e-4, 0, 0.2, 2e-5, 8);
  auto a = tune::AnalyzeAir(s);
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_NEAR(a->f_r1_hz, 380 * std::sqrt(1 - 2 * 0.02 * 0.02), 0.005 * 380);
  EXPECT_NEAR(a->peak_V_per_V, 3e-4 / (2 * 0.02), 0.1 * 3e-4 / (2 * 0.02));  // 1 / (2 zeta) x the static gain
  EXPECT_NEAR(a->zeta, 0.02, 0.005);
  EXPECT_GT(a->coherence_at_peak, 0.9);
  EXPECT_LT(a->dc_departure_V, a->contact_limit_V);
  const Json j = a->ToJson();
  EXPECT_EQ(j["schema"], "afm-air/1");
  EXPECT_EQ(j["frf"]["f_hz"].size(), a->f_hz.size());
}

// Two modes: the lower one is w_r1 even when the upper one is larger.
TEST(Air, TheLowestResonanceIsTheFirst) {
  tune::AirSignals lo = Synth(380, 0.02, 2e-4, 0, 0.2, 1e-5, 8);
  const tune::AirSignals hi = Synth(1500, 0.02, 1e-3, 0, 0.2, 0, 8);  // same r stream (same seed)
  for (size_t k = 0; k < lo.psd_V.size(); ++k) lo.psd_V[k] += hi.psd_V[k] - hi.baseline_V;
  auto a = tune::AnalyzeAir(lo);
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_NEAR(a->f_r1_hz, 380, 0.01 * 380);
}

TEST(Air, StopsWhenTheTipTouches) {
  tune::AirSignals s = Synth(380, 0.02, 3e-4, 0, 0.2, 2e-5, 2);
  // A touch that sticks: 20 ms of +5 mV deflection in the middle of the record.
  for (size_t k = s.psd_V.size() / 2; k < s.psd_V.size() / 2 + 1200; ++k) s.psd_V[k] += 5e-3;
  auto a = tune::AnalyzeAir(s);
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(a.message().rfind("contact detected", 0), 0u) << a.message();
}

TEST(Air, StopsWhenTheSnrIsTooLow) {
  // The PSD does not see the perturbation: noise only.
  auto a = tune::AnalyzeAir(Synth(380, 0.02, 0, 0, 0.2, 1e-4, 2));
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.message().rfind("SNR too low", 0), 0u) << a.message();
  // A resonance far below the noise.
  auto b = tune::AnalyzeAir(Synth(380, 0.02, 3e-7, 0, 0.2, 1e-4, 2));
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.message().rfind("SNR too low", 0), 0u) << b.message();
}

TEST(Air, StopsWhenNoResonanceStandsOut) {
  // Coherent but flat (a heavily damped mode plus a flat path).
  auto a = tune::AnalyzeAir(Synth(380, 0.7, 3e-4, 1e-3, 0.2, 1e-5, 2));
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.message().rfind("resonance not found", 0), 0u) << a.message();
}

TEST(Air, RefusesBadInputNamingTheField) {
  tune::AirSignals s = Synth(380, 0.02, 3e-4, 0, 0.2, 2e-5, 0.2);
  tune::AirOptions o;
  o.f_max_hz = 40000;
  auto a = tune::AnalyzeAir(s, o);
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.message().find("air.f_max_hz"), std::string::npos) << a.message();
  o = {};
  o.min_coherence = 2;
  a = tune::AnalyzeAir(s, o);
  EXPECT_NE(a.message().find("air.min_coherence"), std::string::npos) << a.message();
  s.psd_V.pop_back();
  a = tune::AnalyzeAir(s);
  EXPECT_NE(a.message().find("differ in length"), std::string::npos) << a.message();
}
