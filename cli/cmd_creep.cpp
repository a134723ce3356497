// `afm creep`: the thesis's creep experiments (4.9, Figs. 4-26 to 4-30) replayed on the LTI creep
// model and the logarithmic model: step responses, linearity (260 nm vs 104 nm x 2.5), ramp-rate
// independence (200 us vs 10 ms), the 170 nm + 170 nm double step, and an LTI fit of the step
// response (FitCreepLti). Writes CSV tables and creep.svg into --out.
#include <cctype>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "afm/core/plot.hpp"
#include "afm/physics/creep.hpp"
#include "command.hpp"

namespace {

using namespace afm::physics;

// CSV column name from a plot label: letters and digits kept, runs of others become '_'.
std::string ColumnName(const std::string& label) {
  std::string c;
  for (char ch : label) {
    if (std::isalnum(static_cast<unsigned char>(ch)))
      c += ch;
    else if (!c.empty() && c.back() != '_')
      c += '_';
  }
  while (!c.empty() && c.back() == '_') c.pop_back();
  return c + "_nm";
}

// One CSV per curve group: t_s then one column per curve (the curves of a group share t).
afm::Status WriteGroup(const std::string& path, const std::vector<CreepCurve>& g) {
  if (g.empty()) return afm::Status::Ok();
  std::vector<std::string> header{"t_s"};
  std::vector<std::vector<double>> cols{g.front().t_s};
  for (const auto& c : g) {
    if (c.t_s.size() != g.front().t_s.size()) return afm::Status::InvalidArgument(path + ": curves of a group must share their time axis");
    header.push_back(ColumnName(c.label));
    cols.push_back(c.z_nm);
  }
  return afm::WriteCsv(path, header, cols);
}

afm::Panel PanelOf(const std::string& title, const std::string& xl, const std::string& yl, const std::vector<CreepCurve>& g, bool logx,
                   size_t skip_first = 0) {
  afm::Panel p;
  p.title = title;
  p.xlabel = xl;
  p.ylabel = yl;
  p.logx = logx;
  int k = 0;
  for (const auto& c : g) {
    afm::Series s;
    s.label = c.label;
    for (size_t i = skip_first; i < c.t_s.size(); ++i) {
      if (logx && c.t_s[i] <= 0) continue;
      s.x.push_back(c.t_s[i]);
      s.y.push_back(c.z_nm[i]);
    }
    s.dashed = (k++ % 2) == 1;
    p.series.push_back(s);
  }
  return p;
}

template <typename T>
bool LoadJson(const std::string& file, const std::string& what, T& out) {
  if (file.empty()) return true;
  auto j = afm::ReadJsonFile(file);
  if (!j.ok()) {
    std::cerr << "afm creep: " << j.message() << "\n";
    return false;
  }
  auto p = T::FromJson(*j, what);
  if (!p.ok()) {
    std::cerr << "afm creep: " << p.message() << "\n";
    return false;
  }
  out = *p;
  return true;
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("creep", "[options]");
  a.opt("lti", "", "LTI creep model JSON {pole_hz, zero_hz}; default: the thesis 3rd-order fit")
      .opt("log", "", "log creep model JSON {gamma, t0_s, fast_gain}; default gamma 0.12, t0 0.18 s")
      .opt("duration", "180", "record length, s (thesis: 3 min)")
      .opt("dt", "0.001", "sample period for steps and the double step, s")
      .opt("step-nm", "170", "each step of the double step, nm (the single step is twice this)")
      .opt("second-step", "19", "time of the second step, s")
      .opt("fit-order", "3", "order of the LTI model fitted to the LTI step response (0: no fit)")
      .opt("out", "out/creep", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  LtiCreepParams lti;
  LogCreepParams logp;
  if (!LoadJson(a.get("lti"), "lti", lti) || !LoadJson(a.get("log"), "log", logp)) return 1;
  CreepReplayOptions o;
  double order;
  if (!a.number_ok("duration", o.duration_s, 2, 1e4) || !a.number_ok("dt", o.dt_s, 1e-5, 0.1) ||
      !a.number_ok("step-nm", o.double_step_nm, 1e-3, 1e6) || !a.number_ok("second-step", o.second_step_s, 1e-3, 1e4) ||
      !a.number_ok("fit-order", order, 0, 8))
    return 2;
  auto r = ReplayThesisCreepExperiments(lti, logp, o);
  if (!r.ok()) {
    std::cerr << "afm creep: " << r.message() << "\n";
    return 1;
  }
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;
  const std::vector<std::pair<std::string, const std::vector<CreepCurve>*>> groups{{"step", &r->step},
                                                                                   {"linearity", &r->linearity},
                                                                                   {"ramps", &r->ramps},
                                                                                   {"double_step", &r->double_step},
                                                                                   {"double_step_after", &r->double_step_after}};
  for (const auto& [name, g] : groups) {
    auto st = WriteGroup(out + "/" + name + ".csv", *g);
    if (!st.ok()) {
      std::cerr << "afm creep: " << st.message() << "\n";
      return 1;
    }
  }

  std::printf("LTI creep model: poles");
  for (double f : lti.pole_hz) std::printf(" %g", f);
  std::printf(" Hz, zeros");
  for (double f : lti.zero_hz) std::printf(" %g", f);
  std::printf(" Hz\n");
  std::printf("  fast/final ratio %.4f (product of pole/zero ratios %.4f); creep %.1f %% of the total at %g s\n", r->fast_over_final,
              lti.FastGain(), 100 * r->lti_creep_fraction_180s, o.duration_s);
  std::printf("log model: gamma %g, t0 %g s, fast gain fitted to the LTI step %.4f (RMS difference %.2f %% of the step)\n", logp.gamma,
              logp.t0_s, r->log_fast_gain, 100 * r->log_vs_lti_step_rms);
  std::printf("linearity: %g nm vs %g nm x %g, max difference %.3f %% of %g nm (from 1 s after the ramps)\n", o.linearity_large_nm,
              o.linearity_small_nm, o.linearity_large_nm / o.linearity_small_nm, 100 * r->linearity_max_rel_diff, o.linearity_large_nm);
  std::printf("ramp rate: %g us vs %g ms ramps to %g nm, max difference %.3f %% (t > %g ms), %.2e at %g s\n", o.ramp_fast_s * 1e6,
              o.ramp_slow_s * 1e3, o.ramp_amplitude_nm, 100 * r->ramp_max_rel_diff_after, (o.ramp_slow_s + 0.1) * 1e3, r->ramp_rel_diff_end,
              o.ramp_duration_s);
  std::printf("double step %g nm + %g nm at %g s (Fig. 4-30):\n", o.double_step_nm, o.double_step_nm, o.second_step_s);
  std::printf("  creep of the first step by %g s: %.1f nm (thesis reads 24 nm)\n", o.second_step_s, r->double_creep_at_t1_nm);
  std::printf("  creep after the second step, to %g s: LTI %.1f nm, log (time-explicit) %.1f nm, log (superposition) %.1f nm\n",
              o.duration_s, r->double_creep_after_lti_nm, r->double_creep_after_log_nm, r->double_creep_after_superposition_nm);
  std::printf("  double-step discrepancy, log (time-explicit) vs LTI creep after the step: max %.1f nm\n",
              r->double_max_discrepancy_log_nm);
  std::printf("  thesis's graphical LTI prediction (340 nm curve from the matching creep state) vs LTI: max %.1f nm\n",
              r->state_matched_max_diff_nm);

  if (order >= 1) {
    std::vector<double> t, z;
    for (double tk = 0; tk <= o.duration_s + 1e-9; tk += 0.05) {
      t.push_back(tk);
      z.push_back(2 * o.double_step_nm * lti.StepResponse(tk));
    }
    auto fit = FitCreepLti(t, z, static_cast<int>(order));
    if (!fit.ok()) {
      std::printf("FitCreepLti (order %d): %s\n", static_cast<int>(order), fit.message().c_str());
    } else {
      std::printf("FitCreepLti (order %d) on the LTI %g nm step sampled at 20 Hz: poles", static_cast<int>(order), 2 * o.double_step_nm);
      for (double f : fit->model.pole_hz) std::printf(" %.5g", f);
      std::printf(" Hz, zeros");
      for (double f : fit->model.zero_hz) std::printf(" %.5g", f);
      std::printf(" Hz, final %.3f nm, RMS residual %.2e nm\n", fit->final_value, fit->rms_residual);
    }
  }

  afm::Figure fig;
  fig.title = "Scanner creep: LTI model vs logarithmic model (thesis 4.9)";
  fig.panels.push_back(PanelOf("Step response (Figs. 2-18, 4-28, 4-29)", "time, s (log)", "displacement, nm", r->step, true, 1));
  fig.panels.push_back(PanelOf("Linearity: equal-rate ramps (Fig. 4-26)", "time, s", "displacement, nm", r->linearity, false));
  fig.panels.push_back(PanelOf("Ramp-rate independence (Fig. 4-27)", "time, s (log)", "displacement, nm", r->ramps, true, 1));
  fig.panels.push_back(PanelOf("Double step 170 + 170 nm vs 340 nm", "time, s", "displacement, nm", r->double_step, false));
  fig.panels.push_back(PanelOf("Creep after the second step (Fig. 4-30)", "time after the second step, s (log)", "creep since the step, nm",
                               r->double_step_after, true, 1));
  auto st = afm::WriteSvg(out + "/creep.svg", fig);
  if (!st.ok()) {
    std::cerr << "afm creep: " << st.message() << "\n";
    return 1;
  }
  std::printf("wrote %s/{step,linearity,ramps,double_step,double_step_after}.csv and creep.svg\n", out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("creep", "creep experiments: LTI vs log model, double step, ramps, LTI fit (thesis 4.9)", Run);
