// Raster timing and geometry; the variable-speed rules of thesis 6.7.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "afm/scan/trajectory.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
RasterCalibration Cal() {
  RasterCalibration c;
  c.k_xy_m_per_V = 2e-6;
  c.sample_period_s = 1.0 / 60000.0;
  c.setpoint_V = 0.1;
  return c;
}
// Two lines at 30 um/s with the variable-speed rules of thesis 6.7 on (their default gains).
RasterParams VariableTwoLines() {
  RasterParams p;
  p.lines = 2;
  p.speed_m_s = 30e-6;
  p.variable.enabled = true;
  return p;
}
struct Counts {
  int trace = 0, retrace = 0, hold = 0, lines = 0;
  double vx_min = 1e9, vx_max = -1e9;
};
Counts Walk(RasterTrajectory& t) {
  Counts c;
  loop::PlanSample s;
  int last_line = -1;
  while (t.Next(&s)) {
    if (s.direction == frames::kDirTrace)
      ++c.trace;
    else if (s.direction == frames::kDirRetrace)
      ++c.retrace;
    else
      ++c.hold;
    if (s.line != last_line) {
      ++c.lines;
      last_line = s.line;
    }
    c.vx_min = std::min(c.vx_min, s.vx_V);
    c.vx_max = std::max(c.vx_max, s.vx_V);
  }
  return c;
}
}  // namespace

TEST(Raster, LineRateSetsTraceAndRetraceTiming) {
  RasterParams p;
  p.size_x_m = 10e-6;
  p.lines = 4;
  p.pixels = 64;
  p.line_rate_hz = 2.0;  // 2 Hz: trace + retrace in 0.5 s, speed 2 x 10 um x 2 Hz = 40 um/s
  auto t = RasterTrajectory::Create(p, Cal());
  ASSERT_TRUE(t.ok()) << t.message();
  EXPECT_DOUBLE_EQ(p.trace_speed(), 40e-6);
  const Counts c = Walk(*t);
  EXPECT_EQ(c.trace, 4 * 15000);  // 0.25 s per pass at 60 kHz
  EXPECT_EQ(c.retrace, 4 * 15000);
  EXPECT_EQ(c.hold, 0);
  EXPECT_EQ(c.lines, 4);
  EXPECT_EQ(t->planned_samples(), 120000u);
  // Lateral range: x from -5 um to +5 um -> +-2.5 V at 2 um/V (minus half a sample step).
  EXPECT_NEAR(c.vx_min, -2.5, 1e-3);
  EXPECT_NEAR(c.vx_max, 2.5, 1e-3);
}

TEST(Raster, TraceAndRetraceVisitTheSamePositions) {
  RasterParams p;
  p.lines = 2;
  p.speed_m_s = 100e-6;
  auto t = RasterTrajectory::Create(p, Cal());
  ASSERT_TRUE(t.ok());
  std::vector<double> tr, re;
  loop::PlanSample s;
  while (t->Next(&s)) {
    if (s.line != 0) break;
    (s.direction == frames::kDirTrace ? tr : re).push_back(s.x_frac);
  }
  ASSERT_EQ(tr.size(), re.size());
  ASSERT_EQ(tr.size(), 6000u);  // 10 um at 100 um/s = 0.1 s
  for (size_t j = 0; j < tr.size(); ++j) ASSERT_NEAR(tr[j], re[re.size() - 1 - j], 1e-12);
  EXPECT_GT(tr.front(), 0.0);
  EXPECT_LT(tr.back(), 1.0);
}

TEST(Raster, RampFlybackAndHoldsAndAngle) {
  RasterParams p;
  p.lines = 3;
  p.speed_m_s = 20e-6;
  p.kind = "ramp";
  p.flyback_factor = 10;
  p.turn_hold_s = 1e-3;
  p.line_hold_s = 2e-3;
  p.angle_deg = 90;  // fast axis along +y
  auto t = RasterTrajectory::Create(p, Cal());
  ASSERT_TRUE(t.ok());
  const Counts c = Walk(*t);
  EXPECT_EQ(c.trace, 3 * 30000);
  EXPECT_EQ(c.retrace, 3 * 3000);
  EXPECT_EQ(c.hold, 3 * 60 + 2 * 120);  // turn holds on every line, line holds between lines
  // Rotated 90 deg: x spans only the slow axis (+-(5 - 10/6) um).
  EXPECT_NEAR(c.vx_max, (5e-6 - 10e-6 / 6) / 2e-6, 1e-6);
}

TEST(Raster, RefusesBadGeometry) {
  RasterParams p;
  p.lines = 0;
  auto t = RasterTrajectory::Create(p, Cal());
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.message().find("lines"), std::string::npos);
  auto j = RasterParams::FromJson(Json{{"size_um", 10}, {"lines", 8}, {"pixels", 64}}, "job.scan");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("job.scan.speed_um_s"), std::string::npos) << j.message();
}

// Variable speed (thesis 6.7): feed synthetic frames to drive each rule.
namespace {
double RetraceSpeedAfterTrace(double emax_V, double vz_span_V) {
  RasterParams p = VariableTwoLines();
  RasterCalibration c = Cal();
  c.e_rms0_V = 0.001;
  c.n_epp_V = 0.004;
  c.dc_gain_V_per_V = 0.3;
  auto t = RasterTrajectory::Create(p, c);
  EXPECT_TRUE(t.ok());
  loop::PlanSample s;
  frames::SensorFrame f{};
  frames::ActuatorFrame a{};
  int j = 0;
  while (t->Next(&s) && s.direction == frames::kDirTrace) {
    f.direction = s.direction;
    f.setpoint_V = 0.1;
    f.psd_V = 0.1 + (j == 100 ? emax_V : 0.0);
    f.vz_applied_V = (j == 100 ? vz_span_V : 0.0);
    t->Observe(f, a);
    ++j;
  }
  while (s.direction != frames::kDirRetrace) t->Next(&s);
  return t->pass_speeds().at(1);
}
}  // namespace

TEST(VariableSpeed, RulesOfThesis67) {
  // Small error (< n_epp / 2 from e_RMS0): keep.
  EXPECT_DOUBLE_EQ(RetraceSpeedAfterTrace(0.002, 2.0), 30e-6);
  // Tall feature: v *= beta1 DCgain |dVz| / |e_max - e_RMS0| = 0.05 x 0.3 x 2 / 0.099.
  EXPECT_NEAR(RetraceSpeedAfterTrace(0.1, 2.0), 30e-6 * 0.05 * 0.3 * 2.0 / 0.099, 1e-12);
  // Small feature (|dVz| DCgain = 0.003 < n_epp): v *= beta2 n_epp / |e_max - e_RMS0| = 2 x 0.004 / 0.009.
  EXPECT_NEAR(RetraceSpeedAfterTrace(0.01, 0.01), 30e-6 * 2.0 * 0.004 / 0.009, 1e-12);
  // Clamped to max_factor (3 x nominal).
  EXPECT_NEAR(RetraceSpeedAfterTrace(0.0035, 0.001), 30e-6 * std::min(3.0, 2.0 * 0.004 / 0.0025), 1e-12);
}

// adapt "retrace" (the thesis's sequence as written): every trace at the nominal speed, each
// retrace at the speed its own trace's error sets; start_factor: the first pass's speed.
namespace {
std::vector<double> PassSpeedsWithATallFeatureOnEveryPass(const RasterParams& p) {
  RasterCalibration c = Cal();
  c.e_rms0_V = 0.001;
  c.n_epp_V = 0.004;
  c.dc_gain_V_per_V = 0.3;
  auto t = RasterTrajectory::Create(p, c);
  EXPECT_TRUE(t.ok()) << t.message();
  loop::PlanSample s;
  frames::SensorFrame f{};
  frames::ActuatorFrame a{};
  while (t->Next(&s)) {
    f.direction = s.direction;
    f.setpoint_V = 0.1;
    const bool peak = s.sample_in_pass == 50;
    f.psd_V = 0.1 + (peak ? 0.01 : 0.0);  // e_max 0.01 V
    f.vz_applied_V = peak ? 0.1 : 0.0;    // |Vz(e_max) - Vz_min| DCgain = 0.03 V > n_epp: tall
    t->Observe(f, a);
  }
  return t->pass_speeds();
}
}  // namespace

TEST(VariableSpeed, RetraceModeKeepsEveryTraceAtTheNominalSpeed) {
  RasterParams p = VariableTwoLines();
  p.variable.retrace_only = true;
  const auto v = PassSpeedsWithATallFeatureOnEveryPass(p);
  ASSERT_EQ(v.size(), 4u);
  // Tall rule: v_retrace = v * beta1 DCgain |dVz| / |e_max - e_RMS0| = 30 um/s x 0.05 x 0.03 / 0.009.
  const double vr = 30e-6 * 0.05 * 0.3 * 0.1 / 0.009;
  EXPECT_DOUBLE_EQ(v[0], 30e-6);
  EXPECT_NEAR(v[1], vr, 1e-12);
  EXPECT_DOUBLE_EQ(v[2], 30e-6);
  EXPECT_NEAR(v[3], vr, 1e-12);
  // adapt "pass": the second trace starts from the first retrace's speed instead.
  p.variable.retrace_only = false;
  const auto w = PassSpeedsWithATallFeatureOnEveryPass(p);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_LT(w[2], 30e-6);
  // start_factor: the first pass at half the nominal speed.
  p.variable.start_factor = 0.5;
  EXPECT_DOUBLE_EQ(PassSpeedsWithATallFeatureOnEveryPass(p).at(0), 15e-6);
}

TEST(VariableSpeed, RefusesAnUnknownAdaptationAndAStartBelowTheBound) {
  auto a = VariableSpeedParams::FromJson(Json{{"adapt", "line"}}, "job.options.variable_speed");
  ASSERT_FALSE(a.ok());
  EXPECT_NE(a.message().find("job.options.variable_speed.adapt"), std::string::npos) << a.message();
  EXPECT_NE(a.message().find("pass, retrace"), std::string::npos) << a.message();
  auto s = VariableSpeedParams::FromJson(Json{{"start_factor", 0.05}}, "job.options.variable_speed");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("start_factor"), std::string::npos) << s.message();
  auto ok = VariableSpeedParams::FromJson(Json{{"adapt", "retrace"}, {"start_factor", 0.5}}, "v");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_TRUE(ok->retrace_only);
  EXPECT_DOUBLE_EQ(ok->start_factor, 0.5);
}

TEST(VariableSpeed, HoldsAddTheStatedOverhead) {
  RasterParams p;
  p.lines = 4;
  p.speed_m_s = 20e-6;  // 1 line/s
  p.variable.enabled = true;
  p.variable.hold1_s = 2.0 / 60000;
  p.variable.hold2_s = 3e-3;
  RasterCalibration c = Cal();
  c.n_epp_V = 1.0;  // every error "small": speed kept, only the holds cost time
  auto t = RasterTrajectory::Create(p, c);
  ASSERT_TRUE(t.ok());
  const Counts n = Walk(*t);
  EXPECT_EQ(n.hold, 4 * 2 + 3 * 180);
  // Overhead 1 + f_line (dt1 + dt2) per line (the last line has no dt2).
  EXPECT_NEAR(double(n.hold) / (n.trace + n.retrace), (2.0 / 60000 + 3e-3 * 3.0 / 4.0), 1e-9);
}

// Line plans (plan_frames.hpp): a planner in "another process" whose plans are played by a
// PlanTrajectory gives the same samples, bit for bit, as the one-process RasterTrajectory, also
// with variable speed (the planner waits for the pass's samples before planning the next).
namespace {
// A plan queue between the two sides; the planner runs only when the player has no plan left,
// as afm-scan does when afm-plant waits (and records what it observed through the recorder).
class QueueSource final : public PlanSource {
 public:
  explicit QueueSource(RasterPlanner* p) : p_(p) {}
  Poll Take(frames::LinePlan* plan) noexcept override {
    switch (p_->Next(plan)) {
      case RasterPlanner::Poll::kPlan:
        ++taken;
        return Poll::kPlan;
      case RasterPlanner::Poll::kDone:
        *plan = frames::LinePlan{};
        plan->segment = frames::kPlanEnd;
        return Poll::kPlan;
      case RasterPlanner::Poll::kWait:
        ++waits;
        return Poll::kNone;
    }
    return Poll::kLost;
  }
  int taken = 0, waits = 0;

 private:
  RasterPlanner* p_;
};
// Synthetic closed loop: the error depends on the position (a "step" at x_frac 0.5).
frames::SensorFrame Frame(const loop::PlanSample& s, double step_V) {
  frames::SensorFrame f{};
  f.direction = s.direction;
  f.setpoint_V = s.setpoint_V;
  f.line = s.line;
  f.x_frac = s.x_frac;
  const bool near = std::fabs(s.x_frac - 0.5) < 0.02;
  f.psd_V = s.setpoint_V + (near ? step_V : 0.0);
  f.vz_applied_V = near ? 0.5 : 0.0;
  return f;
}
void ExpectSameSamples(const RasterParams& p, const RasterCalibration& c) {
  auto local = RasterTrajectory::Create(p, c);
  auto planner = RasterPlanner::Create(p, c);
  ASSERT_TRUE(local.ok() && planner.ok());
  QueueSource src(&*planner);
  double vx0 = 0, vy0 = 0;
  planner->Position(0.0, 0, &vx0, &vy0);
  PlanTrajectory remote(&src, vx0, vy0, c.setpoint_V, 2 * p.lines + 2);
  loop::PlanSample a, b;
  frames::ActuatorFrame act{};
  uint64_t n = 0;
  for (;;) {
    const bool ha = local->Next(&a);
    bool hb = remote.Next(&b);
    // A wait in the remote trajectory is a hold sample; in-process there is none. Waits happen
    // only when the planner needs samples, which the queue source never lacks here: observed below.
    ASSERT_EQ(remote.wait_samples(), 0u);
    ASSERT_EQ(ha, hb) << "sample " << n;
    if (!ha) break;
    ASSERT_EQ(a.vx_V, b.vx_V) << n;
    ASSERT_EQ(a.vy_V, b.vy_V) << n;
    ASSERT_EQ(a.direction, b.direction) << n;
    ASSERT_EQ(a.line, b.line) << n;
    ASSERT_EQ(a.sample_in_pass, b.sample_in_pass) << n;
    ASSERT_EQ(a.flags, b.flags) << n;
    ASSERT_TRUE(a.x_frac == b.x_frac || (std::isnan(a.x_frac) && std::isnan(b.x_frac))) << n;
    const frames::SensorFrame f = Frame(a, 0.05);
    local->Observe(f, act);
    planner->Observe(f);  // what the recorder delivers to the planner
    ++n;
  }
  EXPECT_EQ(local->pass_speeds(), remote.pass_speeds());
  EXPECT_EQ(local->pass_speeds(), planner->pass_speeds());
  EXPECT_GT(n, 0u);
  if (p.variable.enabled) {  // the feedback did change the speeds
    const auto& v = remote.pass_speeds();
    EXPECT_NE(*std::min_element(v.begin(), v.end()), *std::max_element(v.begin(), v.end()));
  }
}
}  // namespace

TEST(LinePlans, RemotePlayerMatchesTheOneProcessTrajectoryBitForBit) {
  RasterCalibration c = Cal();
  RasterParams p;
  p.size_x_m = 5e-6;
  p.size_y_m = 3e-6;
  p.lines = 5;
  p.pixels = 32;
  p.speed_m_s = 50e-6;
  p.angle_deg = 17;
  p.center_x_m = 1e-6;
  p.turn_hold_s = 1e-4;
  p.line_hold_s = 2e-4;
  ExpectSameSamples(p, c);
  p.kind = "ramp";
  ExpectSameSamples(p, c);
  // Variable speed: the speeds change with the observed error.
  p.kind = "triangle";
  p.variable.enabled = true;
  c.e_rms0_V = 0.001;
  c.n_epp_V = 0.004;
  c.dc_gain_V_per_V = 0.3;
  ExpectSameSamples(p, c);
}

TEST(LinePlans, VariableSpeedPlannerWaitsForThePassSamples) {
  RasterParams p = VariableTwoLines();
  RasterCalibration c = Cal();
  c.n_epp_V = 0.004;
  auto pl = RasterPlanner::Create(p, c);
  ASSERT_TRUE(pl.ok());
  frames::LinePlan lp{};
  ASSERT_EQ(pl->Next(&lp), RasterPlanner::Poll::kPlan);
  EXPECT_EQ(lp.segment, frames::kPlanTrace);
  EXPECT_EQ(lp.sequence, 0u);
  const int n = lp.samples;
  // The turn hold cannot be planned before the trace's samples were seen (its error sets the
  // retrace speed).
  EXPECT_EQ(pl->Next(&lp), RasterPlanner::Poll::kWait);
  frames::SensorFrame f{};
  f.direction = frames::kDirTrace;
  for (int j = 0; j + 1 < n; ++j) pl->Observe(f);
  EXPECT_EQ(pl->Next(&lp), RasterPlanner::Poll::kWait);
  pl->Observe(f);
  ASSERT_EQ(pl->Next(&lp), RasterPlanner::Poll::kPlan);
  EXPECT_EQ(lp.segment, frames::kPlanTurnHold);
  EXPECT_EQ(lp.sequence, 1u);
  ASSERT_EQ(pl->Next(&lp), RasterPlanner::Poll::kPlan);
  EXPECT_EQ(lp.segment, frames::kPlanRetrace);
  // Constant speed never waits.
  p.variable.enabled = false;
  auto cs = RasterPlanner::Create(p, c);
  ASSERT_TRUE(cs.ok());
  int plans = 0;
  RasterPlanner::Poll r;
  while ((r = cs->Next(&lp)) == RasterPlanner::Poll::kPlan) ++plans;
  EXPECT_EQ(r, RasterPlanner::Poll::kDone);
  EXPECT_EQ(plans, 2 * 4 - 1);  // trace, turn hold, retrace per line; a line hold between lines
}

TEST(LinePlans, PlayerHoldsWhilePlansAreLateAndStopsWhenLost) {
  struct Late final : PlanSource {
    int calls = 0;
    frames::LinePlan plan{};
    Poll Take(frames::LinePlan* p) noexcept override {
      ++calls;
      if (calls <= 3) return Poll::kNone;  // three samples late
      if (calls == 4) {
        *p = plan;
        return Poll::kPlan;
      }
      return Poll::kLost;
    }
  } src;
  RasterParams p;
  p.lines = 1;
  p.speed_m_s = 600e-6;
  auto pl = RasterPlanner::Create(p, Cal());
  ASSERT_TRUE(pl.ok());
  ASSERT_EQ(pl->Next(&src.plan), RasterPlanner::Poll::kPlan);
  PlanTrajectory t(&src, -2.5, -2.5, 0.1, 4);
  loop::PlanSample s;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(t.Next(&s));
    EXPECT_EQ(s.direction, frames::kDirHold);
    EXPECT_EQ(s.vx_V, -2.5);
  }
  int trace = 0;
  while (t.Next(&s)) {
    EXPECT_EQ(s.direction, frames::kDirTrace);
    ++trace;
  }
  EXPECT_EQ(trace, src.plan.samples);
  EXPECT_EQ(t.wait_samples(), 3u);
  EXPECT_TRUE(t.lost());
  EXPECT_EQ(t.pass_speeds().size(), 1u);
}
