// The approach/retract analyser (thesis 6.5 step 2, Fig. 6-21) on real AFM force curves and on the
// simulated instrument.
//
// Real curves: tests/data/force-curves (AFM Workshop exports, see SOURCE.md). The expected values
// were read off the files by hand, before the analyser existed, by listing the columns around the
// features (awk over the CSV rows); each reading is written beside its expectation. The
// tolerances cover what a reading by eye leaves open (the baselines carry an optical-interference
// ripple of a few hundred nm period).
#include <gtest/gtest.h>

#include <cmath>

#include "afm/physics/profile.hpp"
#include "afm/scan/sequence.hpp"
#include "afm/tune/curve_file.hpp"
#include "afm/tune/force_curve.hpp"

using namespace afm;

namespace {
tune::ForceCurveAnalysis Analyze(const std::string& file) {
  auto d = tune::ReadForceCurveFile(std::string(AFM_TEST_DATA_DIR) + "/force-curves/" + file);
  EXPECT_TRUE(d.ok()) << d.message();
  if (!d.ok()) return {};
  auto a = tune::AnalyzeForceCurve(*d);
  EXPECT_TRUE(a.ok()) << a.message();
  return a.ok() ? *a : tune::ForceCurveAnalysis{};
}
}  // namespace

// 2018-08-01: deflection in volts ("T-B"), a stiff contact, almost no adhesion.
TEST(ForceCurveRealData, Workshop2018DeflectionCurve) {
  const auto a = Analyze("fmt-afm-workshop-fd_single_2018-08-01_13.06.09.csv");
  EXPECT_EQ(a.y_kind, tune::YKind::kDeflection);
  EXPECT_EQ(a.z_kind, tune::ZKind::kLength);
  // Read: the signal wanders 0.664-0.708 V before contact and starts its steady rise at
  // 14193-14196 nm (0.6655 -> 0.6723 -> 0.6791 V).
  EXPECT_NEAR(a.contact_z * 1e9, 14195, 20);
  // Read: 0.7097 V at 14204.48 nm, 1.1684 V at 14339.48 nm: 3.40 mV/nm.
  EXPECT_NEAR(a.slope, 3.40e6, 0.15 * 3.40e6);
  // Read: retract minimum 0.6624 V at 14190 nm, against a free level of about 0.69 V: -0.03 V,
  // the same dip the approach shows there (0.6637 V): a long-range attraction seen on both
  // branches, no adhesion beyond the ripple of the free signal.
  EXPECT_FALSE(a.adhesion);
  EXPECT_LT(a.pull_off_y, -0.005);
  EXPECT_GT(a.pull_off_y, -0.045);
  // The ripple before contact: 0.044 V p-p read; the analyser's baseline noise is of that order.
  EXPECT_GT(a.noise_pp, 0.005);
  EXPECT_LT(a.noise_pp, 0.06);
}

// 2020-02-14: force in nN on a soft sample (the force grows faster than linearly with
// indentation) with a large adhesion that releases gradually.
TEST(ForceCurveRealData, Workshop2020SoftSampleWithAdhesion) {
  const auto a = Analyze("fmt-afm-workshop-fd_single_2020-02-14_13.41.25.csv");
  EXPECT_EQ(a.y_kind, tune::YKind::kForce);
  // Read: free force 1245-1290 nN (ripple); rise begins at 16445-16460 nm (1271.9 -> 1282.5 ->
  // 1301.2 nN at 16445/16459/16485 nm).
  EXPECT_NEAR(a.contact_z * 1e9, 16450, 40);
  // Read: rise ~2610 nN (1265 -> 3872 nN); 20 % and 90 % of it at 1796 nN (17409 nm) and
  // 3624 nN (18326 nm): 1.99 nN/nm = 1.99 N/m over that part.
  EXPECT_NEAR(a.slope, 1.99, 0.15 * 1.99);
  // Read: retract minimum about 387 nN at 17299 nm: 880 nN below the free level.
  EXPECT_TRUE(a.adhesion);
  EXPECT_NEAR(a.pull_off_y * 1e9, -880, 60);
  EXPECT_NEAR(a.pull_off_z * 1e9, 17300, 150);
  // Read: back to the free level (within the ripple) near 15800 nm: 1235 nN at 15849 nm,
  // 1261 nN at 15749 nm.
  EXPECT_TRUE(a.released);
  EXPECT_NEAR(a.release_z * 1e9, 15800, 150);
}

// 2021-10-22: force in nN, a very soft contact and a small adhesion with a sharp release.
TEST(ForceCurveRealData, Workshop2021SmallAdhesion) {
  const auto a = Analyze("fmt-afm-workshop-fd_single_2021-10-22_14.16.csv");
  EXPECT_EQ(a.y_kind, tune::YKind::kForce);
  // Read: ripple 0.0503-0.0534 nN (period ~300 nm); steady rise from 4955 nm (0.0509 -> 0.0520 ->
  // 0.0535 nN at 4955/4980/5005 nm).
  EXPECT_NEAR(a.contact_z * 1e9, 4965, 40);
  // Read: rise ~0.0186 nN; 20 % and 90 % at 0.0560 nN (~5050 nm) and 0.0690 nN (~5318 nm):
  // 4.85e-5 nN/nm.
  EXPECT_NEAR(a.slope, 4.85e-5, 0.15 * 4.85e-5);
  // Read: retract minimum 0.0399 nN at 4644 nm, free level ~0.0520 nN: -0.012 nN; release between
  // 4619 nm (0.0420) and 4594 nm (0.0513).
  EXPECT_TRUE(a.adhesion);
  EXPECT_NEAR(a.pull_off_y * 1e9, -0.0121, 0.0025);
  EXPECT_NEAR(a.pull_off_z * 1e9, 4644, 30);
  EXPECT_TRUE(a.released);
  EXPECT_NEAR(a.release_z * 1e9, 4605, 30);
}

// The simulated instrument: an approach/retract on thesis-rig (DC gain 0.3 V/V, pull-off
// -0.42 V, both the profile's truth, known here to the test only) read by the same analyser from
// the measured control volts and PSD volts.
TEST(ForceCurveInstrument, ThesisRigDcGainAndPullOff) {
  auto prof = physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(prof.ok());
  prof->modal.gap0_m = 100e-9;
  auto plant = physics::CreatePlant(*prof);
  ASSERT_TRUE(plant.ok()) << plant.message();
  (*plant)->Reset(1);
  scan::SpectroscopyParams p;
  p.speed_m_s = 2e-6;
  p.trigger_defl_V = 0.3;
  p.retract_m = 400e-9;
  loop::LoopState st;
  auto r = scan::Spectroscopy(**plant, &st, p, 2e-6, 0.038);
  ASSERT_TRUE(r.ok()) << r.message();
  const auto& c = r->front();
  tune::ForceCurveData d;
  d.approach_z = c.approach.vz_V;
  d.approach_y = c.approach.psd_V;
  d.retract_z = c.retract.vz_V;
  d.retract_y = c.retract.psd_V;
  d.z_kind = tune::ZKind::kControl;
  auto a = tune::AnalyzeForceCurve(d);
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_NEAR(a->slope, 0.3, 0.006);  // DC gain, V/V
  EXPECT_NEAR(a->pull_off_y, -0.42, 0.02);
  EXPECT_TRUE(a->adhesion);
  EXPECT_TRUE(a->released);
  // Contact where the gap closes: 100 nm at 131 nm/V from the start of the approach.
  EXPECT_NEAR(a->contact_z - c.approach.vz_V.front(), 100.0 / 131.0, 0.03);
  // The free noise: thesis-rig's 0.33 A RMS through 2.29e6 V/m is 0.076 mV RMS.
  EXPECT_NEAR(a->noise_rms, 0.33e-10 * 2.29e6, 0.3 * 0.33e-10 * 2.29e6);
}

TEST(ForceCurveContract, RefusesWhatIsNotACurve) {
  tune::ForceCurveData d;
  EXPECT_EQ(tune::AnalyzeForceCurve(d).status().code(), StatusCode::kInvalidArgument);
  for (int i = 0; i < 50; ++i) {
    d.approach_z.push_back(i * 1e-9);
    d.approach_y.push_back(0.001 * std::sin(i));
    d.retract_z.push_back((49 - i) * 1e-9);
    d.retract_y.push_back(0.0);
  }
  // Flat: no contact, refused with the reason.
  auto a = tune::AnalyzeForceCurve(d);
  EXPECT_EQ(a.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(a.message().find("no contact"), std::string::npos);
  d.approach_y[3] = std::nan("");
  EXPECT_EQ(tune::AnalyzeForceCurve(d).status().code(), StatusCode::kInvalidArgument);
  tune::ForceCurveOptions o;
  o.k_sigma = 0;
  EXPECT_NE(o.Validate().message().find("k_sigma"), std::string::npos);
  // Files: not a curve, a bad cell with its line number.
  EXPECT_FALSE(tune::ParseForceCurveText("hello", "x.csv").ok());
  auto bad = tune::ParseForceCurveText(
      "Force-Distance Curve\nExtend Z-Sense(nm),Extend T-B(V),Retract Z-Sense(nm),Retract T-B(V)\n1,2,3,x\n", "y.csv");
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("y.csv:3"), std::string::npos) << bad.message();
}

// Equipartition: kB T / kc = <z^2>.
TEST(ForceCurveContract, ThermalStiffnessIsEquipartition) {
  const double kc = 0.038, T = 295, spm = 2.29e6;
  const double z_rms = std::sqrt(1.380649e-23 * T / kc);
  auto k = tune::ThermalStiffness(z_rms * spm, spm, T);
  ASSERT_TRUE(k.ok());
  EXPECT_NEAR(*k, kc, 1e-12);
  EXPECT_FALSE(tune::ThermalStiffness(-1, spm, T).ok());
}
