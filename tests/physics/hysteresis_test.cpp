// Hysteresis (thesis 2.3.5, 4.8): every law is rate independent; the reference electrical-path
// model has loops that are nearly absent at small amplitude and widen with amplitude, strain
// follows charge without hysteresis when k_h = 1; the Preisach model has wiping-out and
// return-point memory; a Bouc-Wen model driven by the input derivative and fitted at 100 V
// predicts the 50 V loop several times worse than it fits, while the electrical-path Preisach
// model does not; parameter errors name the field.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "afm/physics/hysteresis.hpp"

using namespace afm;
using namespace afm::physics;

namespace {
HysteresisParams Law(HysteresisLaw law, HysteresisDrive drive) {
  HysteresisParams p;
  p.law = law;
  p.drive = drive;
  return p;
}

double MaxAbsDiff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (size_t k = 0; k < a.size() && k < b.size(); ++k) m = std::max(m, std::fabs(a[k] - b[k]));
  return m;
}
}  // namespace

TEST(Hysteresis, EveryLawIsRateIndependent) {
  // The same 100 V loop at 1 Hz and 100 Hz, sampled at 60 kHz (0.0105 V vs 1.05 V per sample).
  for (HysteresisLaw law : {HysteresisLaw::kBoucWen, HysteresisLaw::kDahl, HysteresisLaw::kColemanHodgdon, HysteresisLaw::kPreisach})
    for (HysteresisDrive drive : {HysteresisDrive::kElectricalPath, HysteresisDrive::kInputDerivative}) {
      auto m = HysteresisModel::Create(Law(law, drive));
      ASSERT_TRUE(m.ok()) << m.message();
      const Loop slow = RunSineLoop(*m, 100.0, 1.0, 60000.0);
      const Loop fast = RunSineLoop(*m, 100.0, 100.0, 60000.0);
      ASSERT_EQ(slow.out.size(), 100 * fast.out.size());
      std::vector<double> slow_at_fast;
      for (size_t k = 0; k < fast.out.size(); ++k) slow_at_fast.push_back(slow.out[100 * k]);
      double pp = 0;
      for (double x : fast.out) pp = std::max(pp, std::fabs(x));
      const double tol = law == HysteresisLaw::kPreisach ? 1e-9 : 1e-5;  // exact vs RK4 substeps
      EXPECT_LT(MaxAbsDiff(slow_at_fast, fast.out), tol * 2 * pp) << HysteresisLawName(law) << "/" << HysteresisDriveName(drive);
      auto a = ComputeLoopMetrics(slow.v, slow.out), b = ComputeLoopMetrics(fast.v, fast.out);
      ASSERT_TRUE(a.ok() && b.ok());
      EXPECT_GT(b->width, 0.0) << HysteresisLawName(law);  // a real loop, not a line
      EXPECT_NEAR(a->width, b->width, 0.01 * b->width + 1e-9) << HysteresisLawName(law);
    }
}

TEST(Hysteresis, ReferenceLoopsOpenWithAmplitude) {
  auto m = HysteresisModel::Create(HysteresisParams());  // Preisach, electrical path
  ASSERT_TRUE(m.ok()) << m.message();
  double prev_rel = 0, prev_slope = 0;
  for (double a : {20.0, 50.0, 100.0, 200.0, 300.0, 400.0}) {
    const Loop l = RunSineLoop(*m, a, 10.0, 4000.0);
    auto met = ComputeLoopMetrics(l.v, l.out);
    ASSERT_TRUE(met.ok()) << met.message();
    std::cout << a << " V: relative width " << met->relative_width << ", slope " << met->average_slope << ", centre " << met->centre_out
              << "\n";
    EXPECT_GT(met->relative_width, prev_rel) << a;   // loop width grows with amplitude
    EXPECT_GT(met->average_slope, prev_slope) << a;  // and so does the average slope
    EXPECT_NEAR(met->centre_out, 0.0, 1e-9 * a);     // symmetric material: centred loops
    prev_rel = met->relative_width;
    prev_slope = met->average_slope;
    if (a == 20.0) {
      EXPECT_LT(met->relative_width, 0.015);  // nearly absent at small fields
    }
    if (a == 400.0) {
      EXPECT_GT(met->relative_width, 0.08);  // ~10 % at full range
    }
  }
  EXPECT_NEAR(m->SmallSignalGain(), 0.5, 1e-12);
}

TEST(Hysteresis, StrainFollowsChargeWhenAllMaterialIsHysteretic) {
  // Thesis Figs. 2-14, 2-15: charge and strain both show hysteresis against V, but strain
  // against charge does not (k_h = 1). With k_h = 0.5 strain is not a function of charge.
  for (double kh : {1.0, 0.5}) {
    HysteresisParams p;
    p.k_h = kh;
    auto m = HysteresisModel::Create(p);
    ASSERT_TRUE(m.ok());
    m->Reset();
    std::vector<double> v, q, out;
    for (int k = 0; k < 8000; ++k) {
      const double vk = 200.0 * std::sin(2 * M_PI * k / 4000.0);
      const double o = m->Step(vk);
      EXPECT_NEAR(m->vh_V() + m->charge_V(), vk, 1e-9);  // series condition V = V_h + V_p
      if (k >= 4000) {
        v.push_back(vk);
        q.push_back(m->charge_V());
        out.push_back(o);
      }
    }
    auto qv = ComputeLoopMetrics(v, q);
    ASSERT_TRUE(qv.ok());
    EXPECT_GT(qv->relative_width, 0.05) << kh;  // charge vs voltage: hysteretic
    double maxdev = 0;                          // strain vs charge: deviation from the best line through the loop
    double sxx = 0, sxy = 0;
    for (size_t k = 0; k < q.size(); ++k) {
      sxx += q[k] * q[k];
      sxy += q[k] * out[k];
    }
    for (size_t k = 0; k < q.size(); ++k) maxdev = std::max(maxdev, std::fabs(out[k] - sxy / sxx * q[k]));
    if (kh == 1.0) {
      EXPECT_LT(maxdev, 1e-9);
    } else {
      EXPECT_GT(maxdev, 1.0);
    }
  }
}

TEST(Hysteresis, PreisachWipingOutAndReturnPointMemory) {
  for (HysteresisDrive drive : {HysteresisDrive::kInputDerivative, HysteresisDrive::kElectricalPath}) {
    auto m = HysteresisModel::Create(Law(HysteresisLaw::kPreisach, drive));
    ASSERT_TRUE(m.ok());
    auto ramp = [&](double from, double to) {  // 1 V steps
      const int n = static_cast<int>(std::ceil(std::fabs(to - from)));
      double o = 0;
      for (int k = 1; k <= n; ++k) o = m->Step(from + (to - from) * k / n);
      return o;
    };
    // Return-point memory: a minor loop 100 -> -40 -> 100 returns to the same state.
    m->Reset();
    ramp(0, 150);
    ramp(150, -100);
    const double at100 = ramp(-100, 100);
    const double vh100 = m->vh_V();
    ramp(100, -40);
    const double back = ramp(-40, 100);
    EXPECT_NEAR(back, at100, 1e-9) << HysteresisDriveName(drive);
    EXPECT_NEAR(m->vh_V(), vh100, 1e-9);
    // ... and continuing to 130 is as if the minor loop never happened.
    const double cont = ramp(100, 130);
    m->Reset();
    ramp(0, 150);
    ramp(150, -100);
    const double direct = ramp(-100, 130);
    EXPECT_NEAR(cont, direct, 1e-9) << HysteresisDriveName(drive);
    // Wiping-out: exceeding an earlier maximum (120 after 120 -> -60) erases that extremum pair.
    m->Reset();
    ramp(0, 150);
    ramp(150, -100);
    ramp(-100, 120);
    ramp(120, -60);
    const double wiped = ramp(-60, 140);
    m->Reset();
    ramp(0, 150);
    ramp(150, -100);
    const double clean = ramp(-100, 140);
    EXPECT_NEAR(wiped, clean, 1e-9) << HysteresisDriveName(drive);
    // The intermediate extrema did change the state before they were wiped out.
    m->Reset();
    ramp(0, 150);
    ramp(150, -100);
    ramp(-100, 120);
    const double mid = ramp(120, -60);
    m->Reset();
    ramp(0, 150);
    const double mid_clean = ramp(150, -60);
    EXPECT_GT(std::fabs(mid - mid_clean), 0.1);
  }
}

TEST(Hysteresis, SmallSignalGainMatchesAStep) {
  for (HysteresisLaw law : {HysteresisLaw::kBoucWen, HysteresisLaw::kDahl, HysteresisLaw::kColemanHodgdon, HysteresisLaw::kPreisach})
    for (HysteresisDrive drive : {HysteresisDrive::kElectricalPath, HysteresisDrive::kInputDerivative}) {
      HysteresisParams p = Law(law, drive);
      p.k_h = 0.7;
      auto m = HysteresisModel::Create(p);
      ASSERT_TRUE(m.ok());
      const double eps = 1e-3;
      EXPECT_NEAR(m->Step(eps) / eps, m->SmallSignalGain(), 1e-3 * std::fabs(m->SmallSignalGain()) + 1e-6)
          << HysteresisLawName(law) << "/" << HysteresisDriveName(drive);
    }
}

TEST(Hysteresis, OdeLawsSaturateAndHugeJumpsStayBounded) {
  // Dahl in the electrical path: |V_h| never exceeds Fc; Bouc-Wen: never exceeds its saturation.
  HysteresisParams d = Law(HysteresisLaw::kDahl, HysteresisDrive::kElectricalPath);
  auto m = HysteresisModel::Create(d);
  ASSERT_TRUE(m.ok());
  const Loop l = RunSineLoop(*m, 400.0, 10.0, 2000.0);
  (void)l;
  for (double v : {400.0, -400.0, 1000.0}) {
    m->Step(v);
    EXPECT_LE(std::fabs(m->vh_V()), d.dahl.fc_V * (1 + 1e-6)) << v;
  }
  HysteresisParams b = Law(HysteresisLaw::kBoucWen, HysteresisDrive::kInputDerivative);
  b.max_substeps = 50;  // a 1e5 V jump is integrated in 50 substeps: bounded cost, finite result
  auto mb = HysteresisModel::Create(b);
  ASSERT_TRUE(mb.ok());
  const double o = mb->Step(1e5);
  EXPECT_TRUE(std::isfinite(o));
  EXPECT_LE(std::fabs(mb->vh_V()), b.bouc_wen.Saturation() * 1.01);
}

TEST(Hysteresis, BoucWenFittedAt100VFailsAt50V) {
  auto ex = RunHysteresisFitExperiment(HysteresisParams());
  ASSERT_TRUE(ex.ok()) << ex.message();
  const HysteresisFitCandidate* bw = nullptr;
  const HysteresisFitCandidate* pr = nullptr;
  for (const auto& c : ex->candidates) {
    std::cout << c.name << ": error at 100 V (fit) " << c.error_fit << ", at 50 V (prediction) " << c.error_predict << ", 50 V slope "
              << c.predict_metrics.average_slope << " (true " << ex->true_predict_metrics.average_slope << "), 50 V width "
              << c.predict_metrics.relative_width << " (true " << ex->true_predict_metrics.relative_width << ")\n";
    if (c.name == "bouc_wen/input_derivative") bw = &c;
    if (c.name == "preisach/electrical_path") pr = &c;
  }
  ASSERT_TRUE(bw && pr);
  EXPECT_LT(bw->error_fit, 0.005);                    // it fits the 100 V loop well ...
  EXPECT_GT(bw->error_predict, 3.0 * bw->error_fit);  // ... but predicts 50 V > 3x worse
  // Its 50 V average slope is off by more than 1 % (the voltage-charge nonlinearity it misses).
  EXPECT_GT(std::fabs(bw->predict_metrics.average_slope / ex->true_predict_metrics.average_slope - 1), 0.01);
  // The electrical-path model with threshold (domain-switching) physics predicts 50 V at least
  // 3x better than that Bouc-Wen model.
  EXPECT_LT(pr->error_predict, bw->error_predict / 3.0);
}

TEST(Hysteresis, ExplicitPreisachWeightsReproduceTheDensity) {
  HysteresisParams p;
  p.preisach.levels = 30;
  auto a = HysteresisModel::Create(p);
  ASSERT_TRUE(a.ok());
  // Rebuild the density weights by hand (midpoint rule, same normalisation) and load them.
  const int N = p.preisach.levels;
  const double d = 2 * p.preisach.range_V / N;
  std::vector<double> w;
  double sum = 0;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j <= i; ++j) {
      const double ti = -p.preisach.range_V + (i + 0.5) * d, tj = -p.preisach.range_V + (j + 0.5) * d;
      const double zh = (0.5 * (ti - tj) - p.preisach.coercive_mean_V) / p.preisach.coercive_std_V;
      const double zb = 0.5 * (ti + tj) / p.preisach.bias_std_V;
      w.push_back(std::exp(-0.5 * (zh * zh + zb * zb)) * (i == j ? 0.5 : 1.0));
      sum += w.back();
    }
  for (double& x : w) x *= p.preisach.saturation_V / sum;
  HysteresisParams q = p;
  q.preisach.weights_V = w;
  auto j = HysteresisParams::FromJson(q.ToJson(), "hyst");
  ASSERT_TRUE(j.ok()) << j.message();
  auto b = HysteresisModel::Create(*j);
  ASSERT_TRUE(b.ok());
  const Loop la = RunSineLoop(*a, 250.0, 10.0, 1000.0), lb = RunSineLoop(*b, 250.0, 10.0, 1000.0);
  EXPECT_LT(MaxAbsDiff(la.out, lb.out), 1e-9);
}

TEST(Hysteresis, ValidateAndJsonNameTheField) {
  HysteresisParams p;
  p.bouc_wen.gamma = 2 * p.bouc_wen.beta;
  EXPECT_NE(p.Validate().message().find("bouc_wen.gamma_per_v_n"), std::string::npos) << p.Validate().message();
  p = HysteresisParams();
  p.coleman_hodgdon.b = 0.2;  // < a/2
  EXPECT_NE(p.Validate().message().find("coleman_hodgdon.b"), std::string::npos);
  p = HysteresisParams();
  p.k_h = 1.5;
  EXPECT_NE(p.Validate().message().find("k_h"), std::string::npos);
  p = HysteresisParams();
  p.preisach.weights_V = {1.0, 2.0};
  EXPECT_NE(p.Validate().message().find("preisach.weights_v"), std::string::npos);
  p = HysteresisParams();
  p.dahl.fc_V = 0;
  EXPECT_NE(p.Validate().message().find("dahl.fc_v"), std::string::npos);

  auto j = HysteresisParams::FromJson(Json{{"law", "jiles_atherton"}}, "hyst");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("hyst.law"), std::string::npos) << j.message();
  j = HysteresisParams::FromJson(Json{{"preisach", {{"levels", 1}}}}, "hyst");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("hyst.preisach.levels"), std::string::npos) << j.message();
  j = HysteresisParams::FromJson(Json{{"bouc_wen", {{"alpha", 1.0}}}}, "hyst");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("hyst.bouc_wen.alpha"), std::string::npos) << j.message();
  j = HysteresisParams::FromJson(Json{{"law", "dahl"}, {"drive", "input_derivative"}, {"k_h", 0.3}}, "hyst");
  ASSERT_TRUE(j.ok()) << j.message();
  EXPECT_EQ(j->law, HysteresisLaw::kDahl);
  EXPECT_EQ(j->drive, HysteresisDrive::kInputDerivative);
  auto rt = HysteresisParams::FromJson(HysteresisParams().ToJson(), "hyst");
  ASSERT_TRUE(rt.ok()) << rt.message();
  EXPECT_EQ(rt->preisach.levels, HysteresisParams().preisach.levels);
}
