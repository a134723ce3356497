// Feedforward of the trace command on the retrace (thesis 6.6): the recorded trace command is
// replayed mirrored in x, starting from zero at the turnaround; it does not enter the loop
// (linearisation unchanged) and it reduces the retrace error of a well-behaved I loop. Linear
// reasoning: with the mirrored replay the retrace error is S (1 - conj T) d instead of S d, so
// features slow against the crossover wc gain a factor of about w/wc.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "afm/control/registry.hpp"
#include "afm/control/series.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;
using namespace afm::control;

namespace {

constexpr double kT = 1.0 / 60000.0;

Json Inner(double ki) { return {{"name", "i"}, {"params", {{"ki", ki}}}}; }

std::unique_ptr<Controller> MakeFf(const std::string& mirror, double ki = 600.0) {
  ControllerContext ctx;
  ctx.max_samples_per_pass = 20000;
  auto c = ControllerRegistry::Create("feedforward", {{"mirror", mirror}, {"inner", Inner(ki)}}, ctx);
  EXPECT_TRUE(c.ok()) << c.message();
  return std::move(c.value());
}

// Sample topography (as an output disturbance in PSD volts) at position x in [0, 1]: smooth
// features, slow compared to the loop (the condition of thesis 6.6 for feedforward to help).
// Zero slope at both ends, so the turnarounds themselves do not disturb the loop.
double Topo(double x) { return 0.05 * (1.0 - std::cos(TwoPi(2.0) * x)) + 0.05 * std::exp(-std::pow((x - 0.5) / 0.06, 2)); }

// Sample j of the pass `phase` of line `line` at fast-axis position x_frac (NaN: not given).
Measurement ScanSample(ScanPhase phase, int line, int j, double psd_V, double setpoint_V,
                       double x_frac = std::numeric_limits<double>::quiet_NaN()) {
  return Measurement{.psd_V = psd_V, .setpoint_V = setpoint_V, .phase = phase, .line = line, .sample_in_pass = j, .x_frac = x_frac};
}

struct Pass {
  double max_err = 0;
  std::vector<double> u, x;
};

// One trace + retrace of line `line` on the plant y = G u + d(x): returns the two passes.
void ScanLine(Controller& c, signal::LtiStepper& plant, double& y, int line, int n_trace, int n_retrace, Pass* tr, Pass* re) {
  const double sp = 0.2;
  for (int pass = 0; pass < 2; ++pass) {
    const int n = pass == 0 ? n_trace : n_retrace;
    Pass* out = pass == 0 ? tr : re;
    for (int j = 0; j < n; ++j) {
      const double x = pass == 0 ? j / double(n - 1) : 1.0 - j / double(n - 1);
      const double u = c.Update(ScanSample(pass == 0 ? ScanPhase::kTrace : ScanPhase::kRetrace, line, j, y, sp, x));
      out->u.push_back(u);
      out->x.push_back(x);
      y = plant.Advance(u) + Topo(x);
      if (j > 50) out->max_err = std::max(out->max_err, std::fabs(y - sp));
    }
  }
}

signal::LtiStepper Plant() {
  signal::ModalTf g;
  g.gain = 0.3;
  g.poles = {{380.0, 0.1}};
  g.zeros = {{430.0, 0.1}};
  return signal::LtiStepper(signal::ZohDiscretize(g.ToStateSpace().value(), kT));
}

TEST(Feedforward, ReplaysTraceMirroredFromZero) {
  ControllerContext ctx;
  ctx.max_samples_per_pass = 5000;
  auto c = ControllerRegistry::Create("feedforward", {{"mirror", "index"}, {"inner", Inner(600.0)}}, ctx);
  ASSERT_TRUE(c.ok());
  auto* ff = dynamic_cast<FeedforwardController*>(c->get());
  // Trace: error ramps so the I output varies along the line.
  std::vector<double> trace;
  for (int j = 0; j < 1000; ++j) trace.push_back((*c)->Update(ScanSample(ScanPhase::kTrace, 7, j, 0.0, std::sin(j * 0.01))));
  EXPECT_EQ(ff->recorded_samples(), 1000);
  // Retrace with zero error: inner output stays at its turnaround value, so
  // output(j) = trace(end) + (trace(999 - j) - trace(999)) = trace(999 - j).
  for (int j = 0; j < 1000; ++j) {
    const double u = (*c)->Update(ScanSample(ScanPhase::kRetrace, 7, j, 0.0, 0.0));
    ASSERT_NEAR(u, trace[999 - j], 1e-12) << j;
    if (j == 0) {
      EXPECT_NEAR(ff->last_feedforward(), 0.0, 1e-15);
    }
  }
  // End of the retrace: the term is handed over to the inner controller without a bump.
  Measurement h;
  h.phase = ScanPhase::kHold;
  h.line = 7;
  EXPECT_NEAR((*c)->Update(h), trace[0], 1e-12);
  EXPECT_EQ(ff->last_feedforward(), 0.0);
  // A retrace of another line has nothing to replay.
  Measurement m;
  m.phase = ScanPhase::kRetrace;
  m.line = 8;
  m.sample_in_pass = 0;
  (*c)->Update(m);
  EXPECT_EQ(ff->last_feedforward(), 0.0);
}

TEST(Feedforward, PositionModeHandlesADifferentRetraceSpeed) {
  ControllerContext ctx;
  ctx.max_samples_per_pass = 5000;
  auto c = ControllerRegistry::Create("feedforward", {{"inner", Inner(600.0)}}, ctx);
  ASSERT_TRUE(c.ok());
  std::vector<double> trace, xs;
  const int nt = 1200;
  for (int j = 0; j < nt; ++j) {
    const Measurement m = ScanSample(ScanPhase::kTrace, 0, j, 0.0, std::cos(j * 0.005), j / double(nt - 1));
    trace.push_back((*c)->Update(m));
    xs.push_back(m.x_frac);
  }
  // Retrace twice as fast (600 samples): the replay follows position, not sample count.
  for (int j = 0; j < 600; ++j) {
    const Measurement m = ScanSample(ScanPhase::kRetrace, 0, j, 0.0, 0.0, 1.0 - j / 599.0);
    const double u = (*c)->Update(m);
    // trace at the same position (linear interpolation between recorded samples)
    const double pos = m.x_frac * (nt - 1);
    const int i = std::min(static_cast<int>(pos), nt - 2);
    const double expect = trace[i] + (pos - i) * (trace[i + 1] - trace[i]);
    ASSERT_NEAR(u, expect, 1e-9) << j;
  }
}

TEST(Feedforward, DoesNotChangeTheLoop) {
  auto c = MakeFf("position", 600.0);
  auto i = ControllerRegistry::Create("i", {{"ki", 600.0}});
  auto a = c->Linearize().value(), b = (*i)->Linearize().value();
  for (double f : {1.0, 100.0, 1e4}) EXPECT_EQ(LtiResponse(a, f), LtiResponse(b, f));
}

TEST(Feedforward, HalvesTheRetraceErrorOfAWellTunedILoop) {
  double retrace_err[2] = {0, 0}, trace_err[2] = {0, 0};
  for (int with_ff = 0; with_ff < 2; ++with_ff) {
    std::unique_ptr<Controller> c =
        with_ff ? MakeFf("position", 600.0) : std::move(ControllerRegistry::Create("i", {{"ki", 600.0}}).value());
    auto plant = Plant();
    double y = 0.2;
    c->Preset(0.2 / 0.3, 0.2, 0.2);
    plant.SetSteadyState(0.2 / 0.3);
    Pass tr, re;
    for (int line = 0; line < 3; ++line) {  // 0.25 s per pass; the last line is scored
      tr = Pass();
      re = Pass();
      ScanLine(*c, plant, y, line, 15000, 15000, &tr, &re);
    }
    retrace_err[with_ff] = re.max_err;
    trace_err[with_ff] = tr.max_err;
  }
  // The trace is the same loop either way; the retrace error at least halves with feedforward.
  EXPECT_NEAR(trace_err[1], trace_err[0], 0.05 * trace_err[0]);
  EXPECT_GT(retrace_err[0], 0.01);
  EXPECT_LT(retrace_err[1], 0.5 * retrace_err[0])
      << "retrace max error with ff " << retrace_err[1] << " V, without " << retrace_err[0] << " V";
}

}  // namespace
