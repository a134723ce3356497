// The physical plant (split scheme) against its CVODE reference over a whole force curve and a
// scan line (instrument-model issue, item 7): RMS difference of the PSD signal at most 1 % of its
// RMS variation, contact onset/loss within one sample of the reference's root-found times. Also
// the static calibration facts of the appendix-a profile.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "afm/core/units.hpp"
#include "afm/physics/physical_plant.hpp"
#include "afm/physics/profile.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

PhysicalPlantParams Params() {
  auto p = LoadProfile("appendix-a");
  EXPECT_TRUE(p.ok()) << p.message();
  PhysicalPlantParams q = p->physical;
  q.quantize = false;  // compare the integrators, not the converters
  q.gap0_m = 20e-9;
  return q;
}

struct Trace {
  std::vector<double> psd, defl;
  std::vector<double> events_t;
  std::vector<bool> events_on;
};

double RmsDiffRatio(const std::vector<double>& a, const std::vector<double>& b) {
  double mean = 0;
  for (double v : b) mean += v;
  mean /= b.size();
  double d2 = 0, v2 = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    d2 += (a[i] - b[i]) * (a[i] - b[i]);
    v2 += (b[i] - mean) * (b[i] - mean);
  }
  return std::sqrt(d2 / v2);
}

// Runs the same input sequence through the split plant and the reference.
void RunBoth(const PhysicalPlantParams& p, const Topography* topo, const std::vector<PlantInput>& inputs, Trace* split, Trace* ref) {
  auto plant = PhysicalPlant::Create(p, topo);
  ASSERT_TRUE(plant.ok()) << plant.message();
  auto refp = PhysicalReference::Create(p, topo, 1e-9);
  ASSERT_TRUE(refp.ok()) << refp.message();
  PlantOutput o1, o2;
  int ev1 = 0, ev2 = 0;
  for (const auto& in : inputs) {
    (*plant)->Step(in, &o1);
    ASSERT_TRUE((*refp)->Step(in, &o2)) << (*refp)->error();
    split->psd.push_back(o1.psd_V);
    ref->psd.push_back(o2.psd_V);
    split->defl.push_back(o1.deflection_m);
    ref->defl.push_back(o2.deflection_m);
    if ((*plant)->diagnostics().events != ev1) {
      ev1 = (*plant)->diagnostics().events;
      split->events_t.push_back((*plant)->diagnostics().last_event_time_s);
      split->events_on.push_back((*plant)->diagnostics().last_event_onset);
    }
    if ((*refp)->diagnostics().events != ev2) {
      ev2 = (*refp)->diagnostics().events;
      ref->events_t.push_back((*refp)->diagnostics().last_event_time_s);
      ref->events_on.push_back((*refp)->diagnostics().last_event_onset);
    }
  }
}

class StepTopography final : public Topography {
 public:
  double Height(double x, double) const noexcept override {
    // 10 nm high, 1 um wide ridge with 200 nm ramps, starting at x = 1 um.
    auto ramp = [](double v) { return std::clamp(v, 0.0, 1.0); };
    return 10e-9 * (ramp((x - 1e-6) / 200e-9) - ramp((x - 2.2e-6) / 200e-9));
  }
};

}  // namespace

TEST(PhysicalPlant, CalibrationFactsOfTheAppendixAProfile) {
  auto p = LoadProfile("appendix-a");
  ASSERT_TRUE(p.ok()) << p.message();
  auto plant = PhysicalPlant::Create(p->physical);
  ASSERT_TRUE(plant.ok()) << plant.message();
  EXPECT_NEAR((*plant)->k_zp_m_per_V() * 1e9, 131.0, 0.5);        // nm per control volt
  EXPECT_NEAR((*plant)->psd_V_per_m() * 1e-9 * 1e3, 2.29, 0.02);  // mV/nm
  EXPECT_NEAR((*plant)->cantilever().static_stiffness_n_per_m(), 0.038, 0.038 * 0.02);
}

TEST(PhysicalPlant, SplitSchemeMatchesCvodeOverAForceCurve) {
  const PhysicalPlantParams p = Params();
  // Approach from 20 nm above, press to ~+25 nm of z beyond contact, retract past pull-off.
  std::vector<PlantInput> in;
  const int n = 3000;  // 50 ms
  for (int k = 0; k < n; ++k) {
    const double s = static_cast<double>(k) / n;
    const double z_nm = s < 0.5 ? -20 + 90 * s * 2 : 70 - 420 * (s - 0.5) * 2;  // -20 -> 70 -> -350
    PlantInput u;
    u.vz_V = (z_nm + 20.0) * 1e-9 / 131e-9;
    in.push_back(u);
  }
  Trace a, b;
  RunBoth(p, nullptr, in, &a, &b);
  const double ratio = RmsDiffRatio(a.psd, b.psd);
  EXPECT_LT(ratio, 0.01) << "RMS difference / RMS variation of the PSD";
  std::printf("force curve: RMS(split - CVODE) / RMS variation of the PSD = %.3g %%\n", 100 * ratio);
  for (size_t i = 0; i < std::min(a.events_t.size(), b.events_t.size()); ++i)
    std::printf("  event %zu (%s): split %.7f s, CVODE %.7f s, difference %.3g samples\n", i, b.events_on[i] ? "onset" : "loss",
                a.events_t[i], b.events_t[i], (a.events_t[i] - b.events_t[i]) * p.sample_rate_hz);
  ASSERT_GE(b.events_t.size(), 2u) << "the force curve must make and break contact; split events " << a.events_t.size()
                                   << ", final deflection " << b.defl.back();
  ASSERT_EQ(a.events_t.size(), b.events_t.size());
  for (size_t i = 0; i < a.events_t.size(); ++i) {
    EXPECT_EQ(a.events_on[i], b.events_on[i]);
    EXPECT_NEAR(a.events_t[i], b.events_t[i], 1.0 / p.sample_rate_hz) << "event " << i;
  }
  // Physics: contact is made on approach and lost on retract at a lower z (adhesion hysteresis).
  EXPECT_TRUE(b.events_on[0]);
  EXPECT_FALSE(b.events_on.back());
}

TEST(PhysicalPlant, SplitSchemeMatchesCvodeOverAScanLine) {
  PhysicalPlantParams p = Params();
  p.gap0_m = 0.0;
  StepTopography topo;
  // Press ~20 nm (raised smoothly over 1000 samples so the 4.6 kHz mode is not kicked), then scan
  // x from 0 to 3.2 um in 0.1 s over a 10 nm ridge at constant Vz.
  std::vector<PlantInput> in;
  const int n0 = 1000, n = 6000;
  for (int k = 0; k < n0 + n; ++k) {
    PlantInput u;
    const double r = k < n0 ? 0.5 - 0.5 * std::cos(kPi * k / n0) : 1.0;
    u.vz_V = r * 20e-9 / 131e-9;
    u.vx_V = k < n0 ? 0.0 : 3.2e-6 * (k - n0) / n / 2e-6;  // 2 um per control volt
    in.push_back(u);
  }
  Trace a, b;
  RunBoth(p, &topo, in, &a, &b);
  const double ratio = RmsDiffRatio(a.psd, b.psd);
  EXPECT_LT(ratio, 0.01);
  std::printf("scan line: RMS(split - CVODE) / RMS variation of the PSD = %.3g %%\n", 100 * ratio);
  EXPECT_EQ(a.events_t.size(), b.events_t.size());
}
