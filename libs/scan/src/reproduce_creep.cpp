// Reproduction item 2 (thesis Ch. 5): creep compensation with the identified creep model.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::Creep() {
  auto cprof = physics::LoadProfile("thesis-rig-creep");
  if (!cprof.ok()) return cprof.status();
  CreepIdOptions cio;
  cio.seed = o.seed;
  const double t0 = Now();
  auto cid = IdentifyCreep(*cprof, cio);
  if (!cid.ok() && cio.order > 1) {
    cio.order -= 1;
    cid = IdentifyCreep(*cprof, cio);
  }
  if (!cid.ok()) return cid.status();
  if (v) std::fprintf(stderr, "identify creep: %.1f s\n", Now() - t0);
  {
    std::ostringstream m;
    m << cid->method << ": poles";
    for (double f : cid->model.pole_hz) m << " " << FormatNumber(f, 4);
    m << " Hz, zeros";
    for (double f : cid->model.zero_hz) m << " " << FormatNumber(f, 4);
    m << " Hz (fast fraction " << FormatFixed(cid->model.FastGain(), 4) << ", DC gain " << FormatFixed(cid->dc_gain_V_per_V, 4) << " V/V)";
    rep.identification.push_back({"thesis-rig-creep creep model (thesis 5.2.3)", m.str()});
    rep.details["identification"]["creep"] = {
        {"model", cid->model.ToJson()},        {"method", cid->method},
        {"fast_gain", cid->model.FastGain()},  {"rms_residual_V", cid->rms_residual_V},
        {"drift_V_per_s", cid->drift_V_per_s}, {"misfit_first_second_rel", cid->misfit_first_second_rel}};
    Figure f;
    f.title = "thesis-rig-creep: open-loop Vz step in contact and the identified creep model";
    Panel p;
    p.xlabel = "time after the step (s)";
    p.ylabel = "PSD (V)";
    p.logx = true;
    std::vector<double> t, y, yf;
    for (size_t i = 0; i < cid->t_s.size(); ++i)
      if (cid->t_s[i] > cid->t_step_s + 1e-3) {
        t.push_back(cid->t_s[i] - cid->t_step_s);
        y.push_back(cid->psd_V[i]);
        yf.push_back(cid->fit_V[i]);
      }
    p.series = {MkSeries("recorded (1 kHz means)", t, y), MkSeries("fit", t, yf, "", true)};
    f.panels = {p};
    rep.figures.push_back({"creep_identification.svg", f});
  }
  auto cc = [](const physics::LtiCreepParams& m, double tc_factor) {
    Json pz = Json::array(), zz = Json::array();
    for (double f : m.pole_hz) pz.push_back(f / tc_factor);
    for (double f : m.zero_hz) zz.push_back(f / tc_factor);
    return Json{{"pole_hz", pz}, {"zero_hz", zz}, {"rolloff_hz", 1e4}};
  };
  struct Case {
    double height, speed_um_s;
    bool slow;
    double th_top, th_top_c, th_bot, th_bot_c;
  };
  // Thesis Ch. 5 numbers (nm): without / with the filter.
  const std::vector<Case> cases = {{530, 2.8, false, 9.5, 2.2, 30, 4.5},
                                   {530, 0.0175, true, 14.1, 2.9, 48.5, 13.7},
                                   {1590, 10, false, NAN, 6.0, NAN, 8.3},
                                   {1590, 0.04167, true, 135, 35, 143, 41.6}};
  Figure fig;
  fig.title = "Creep in the height image: I alone vs I + creep compensation (identified model), trace";
  for (double H : {530.0, 1590.0}) {
    double min_red = 1e300, th_min = 1e300;
    const size_t pos = rep.rows.size();
    std::ostringstream note;
    std::vector<double> robust;
    // Every row of this experiment changed with issue 13's calibrated creep; its notes say so.
    const std::string why =
        "; changed with the calibrated creep of issue 13 (was the identifier's own form), see creep_" + FormatFixed(H, 0);
    for (const Case& c : cases) {
      if (c.height != H) continue;
      // --quick runs the slow speeds too: the thesis's reductions (3.54 = 48.5 / 13.7 nm, 3.44 =
      // 143 / 41.6 nm) are those of its slow scans, where the drift over a plateau limits the filter.
      JobSpec js;
      js.profile = "thesis-rig-creep";
      js.sample = SampleSteps(H);
      js.seed = o.seed;
      js.controller = i6;
      js.pixels = 256;
      js.lines = 1;
      js.start_gap_nm = 10;
      js.settle_s = 1.0;
      js.speed_um_s = c.speed_um_s;
      if (c.slow) {
        // Narrower steps (pitch 2 um for 530 nm, 4 um for 1590 nm; the dilated sidewalls take
        // 2 x 0.58 um of a 1590 nm step) in a line of 1.25 pitches: bottom, rising edge, top
        // plateau, falling edge, bottom plateau; fast flyback retrace (not scored).
        const double pitch = H > 1000 ? 4.0 : 2.0;
        js.sample = SampleSteps(H, -0.25 * pitch, pitch);
        js.size_um = 1.25 * pitch;
        js.kind = "ramp";
        js.flyback = 100;
      } else {
        js.size_um = 10;
      }
      const std::string lab = FormatFixed(H, 0) + " nm, " + FormatNumber(c.speed_um_s, 4) + " um/s";
      auto r0 = RunJob(js, v, "creep " + lab + " I");
      if (!r0.ok()) return r0.status();
      js.options = {{"creep_compensation", cc(cid->model, 1.0)}};
      auto r1 = RunJob(js, v, "creep " + lab + " I+comp");
      if (!r1.ok()) return r1.status();
      // Plateaus exclude the dilated sidewall (half its run on each side of the mid-level edge)
      // and five time constants of the I loop's ramp lag, 1/(ki DC gain).
      const double px = js.size_um * 1e-6 / js.pixels;
      const double run = H * 1e-9 * std::tan(20.0 * kPiR / 180.0);
      const int margin =
          static_cast<int>(std::ceil((0.5 * run + c.speed_um_s * 1e-6 * 5.0 / (pid.ki_6db * pid.ch.dc_gain_V_per_V)) / px)) + 1;
      auto measure = [&](const Run& rr) {
        return MeasureSteps(rr.r.images[kTrace][kHeightVz], rr.r.images[kTrace][kTruth], false, margin);
      };
      const StepMetrics s0 = measure(*r0);
      const StepMetrics s1 = measure(*r1);
      const double rt = s0.creep_top_m / s1.creep_top_m, rb = s0.creep_bottom_m / s1.creep_bottom_m;
      min_red = std::min({min_red, rt, rb});
      if (std::isfinite(c.th_top) && std::isfinite(c.th_top_c)) th_min = std::min({th_min, c.th_top / c.th_top_c, c.th_bot / c.th_bot_c});
      note << lab << ": top " << FormatFixed(s0.creep_top_m * 1e9, 1) << " -> " << FormatFixed(s1.creep_top_m * 1e9, 1) << " nm, bottom "
           << FormatFixed(s0.creep_bottom_m * 1e9, 1) << " -> " << FormatFixed(s1.creep_bottom_m * 1e9, 1) << " nm";
      if (std::isfinite(c.th_top_c))
        note << " (thesis top " << c.th_top << " -> " << c.th_top_c << ", bottom " << c.th_bot << " -> " << c.th_bot_c << ")";
      note << "; ";
      const std::string key = FormatFixed(H, 0) + "_" + FormatNumber(c.speed_um_s, 4);
      rep.details["creep"][key] = {{"without", s0.ToJson()}, {"with", s1.ToJson()},        {"reduction_top", rt},
                                   {"reduction_bottom", rb}, {"scan_size_um", js.size_um}, {"plateau_margin_px", margin}};
      rep.rows.push_back(
          Row("creep_" + key + "_top_nm", "creep at the top, " + lab + ", without / with filter", "nm", c.th_top, s0.creep_top_m * 1e9, "",
              "with filter " + FormatFixed(s1.creep_top_m * 1e9, 2) + " nm (thesis " + FormatNumber(c.th_top_c, 4) + ")" + why));
      rep.rows.push_back(Row(
          "creep_" + key + "_bottom_nm", "creep at the bottom, " + lab + ", without / with filter", "nm", c.th_bot, s0.creep_bottom_m * 1e9,
          "", "with filter " + FormatFixed(s1.creep_bottom_m * 1e9, 2) + " nm (thesis " + FormatNumber(c.th_bot_c, 4) + ")" + why));
      if (!c.slow) {
        Panel p;
        p.title = lab + ": height image - truth (middle line, per-line mean removed)";
        p.xlabel = "x (um)";
        p.ylabel = "nm";
        p.series = {MkSeries("I alone", RowX(r0->r.images[kTrace][kHeightVz]), HeightErrRow(*r0, kTrace, 0), "#d62728"),
                    MkSeries("I + creep compensation", RowX(r1->r.images[kTrace][kHeightVz]), HeightErrRow(*r1, kTrace, 0), "#1f77b4")};
        // Robustness: identified time constants off by +-10 %.
        for (double fct : {1.1, 0.9}) {
          js.options = {{"creep_compensation", cc(cid->model, fct)}};
          auto r2 = RunJob(js, v, "creep " + lab + " tc x" + FormatFixed(fct, 1));
          if (!r2.ok()) return r2.status();
          const StepMetrics s2 = measure(*r2);
          const double red = std::min(s0.creep_top_m / s2.creep_top_m, s0.creep_bottom_m / s2.creep_bottom_m);
          robust.push_back(red);
          rep.rows.push_back(
              Row("creep_" + key + "_tc_" + (fct > 1 ? "plus" : "minus") + "10",
                  "creep reduction (min of top, bottom), " + lab + ", time constants x" + FormatFixed(fct, 1), "ratio", NAN, red, "",
                  "top " + FormatFixed(s2.creep_top_m * 1e9, 1) + " nm, bottom " + FormatFixed(s2.creep_bottom_m * 1e9, 1) + " nm" + why));
          p.series.push_back(MkSeries("comp., time constants x" + FormatFixed(fct, 1), RowX(r2->r.images[kTrace][kHeightVz]),
                                      HeightErrRow(*r2, kTrace, 0), fct > 1 ? "#2ca02c" : "#ff7f0e", true));
        }
        fig.panels.push_back(p);
      }
    }
    std::string nt = note.str();
    // Why the residual creep is what it is (issue 13: "a twin calibrated to the thesis"). Until
    // then the plant's creep was the thesis's 3rd-order model, the identifier's own form, so the
    // compensation was exact by construction (29x / 49x).
    nt +=
        "Why these numbers (issue 13): the plant's creep is not of the identifier's form. profiles/thesis-rig-creep.json has a "
        "6th-order LTI creep, relaxation times 0.05 s to 500 s, 0.8 decade apart, equal weights, 25 % creep in all: a discretised "
        "log-uniform spectrum, the LTI form of creep linear in log t (thesis Fig. 2-18). Its 25 % and the ends of its spectrum are "
        "fixed by the thesis's 3rd-order fit (4.9): the same fit of its 3-min step response on a log time axis gives poles "
        "4.13 mHz, 84.3 mHz, 1.54 Hz, fast fraction 0.785 (thesis 3.98 mHz, 79.57 mHz, 1.59 Hz, 0.775); the slowest relaxation "
        "is longer than the record (4.9: the fits 'degraded at larger times'); a 170 nm step creeps 28.5 nm by 19 s "
        "(Fig. 4-30: 24 nm). The PSD drifts 1.4 A/s (4.9, Fig. 4-25). The identification estimates the drift from a 60 s hold "
        "first, then fits a 3rd-order model (as the thesis's filter) to the 3-min record by least squares on its 1 kHz samples; "
        "the model misses the spread of the spectrum, most in the first second after a step (misfit up to " +
        FormatFixed(100 * cid->misfit_first_second_rel, 2) +
        " % of the step from 0.1 s to 1 s; the thesis: up to 5 nm in the first second, 5.2.1 with Fig. 4-28, about 1.5 % of "
        "a 340 nm step), and that is what the filter leaves on the "
        "fast-scan plateaus. On the slow scans the drift over a plateau (1.4 A/s over the 45 s of a measured 530 nm plateau, "
        "the 33 s of a 1590 nm one: 6.3 nm, 4.6 nm) adds to it: the filter cannot remove drift, and the slow scans set the minimum, as in "
        "the thesis "
        "(3.54 = 48.5 / 13.7 nm, 3.44 = 143 / 41.6 nm, both slow scans). Before issue 13 the plant's creep was the thesis's "
        "3rd-order model itself, the identifier's own form, and the reductions were 29x / 49x, exact by construction. Our "
        "creep is symmetric (top and bottom alike), the thesis's Si steps were not, and the thesis's slow-scan plateaus are "
        "not stated (530 nm at 17.5 nm/s: 35 s, i.e. 0.6 um; ours: steps of 2 um pitch for 530 nm and 4 um for 1590 nm at "
        "the slow speeds, 1 um / 2 um plateaus).";
    rep.rows.insert(rep.rows.begin() + static_cast<std::ptrdiff_t>(pos),
                    Row("creep_" + FormatFixed(H, 0),
                        "creep reduction by the filter, " + FormatFixed(H, 0) + " nm steps (min over speeds, top and bottom)", "ratio",
                        th_min < 1e299 ? th_min : NAN, min_red, ">= 2 and <= 8", nt));
  }
  rep.figures.push_back({"creep_compensation.svg", fig});
  return Status::Ok();
}

}  // namespace afm::scan::repro
