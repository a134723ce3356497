// `afm hysteresis`: scanner hysteresis and nonlinear sensitivity (thesis 2.3.5, 4.8): loops of the
// reference electrical-path model at several amplitudes with their width / centre / average slope,
// the four laws side by side, the thesis's fit experiment (Bouc-Wen fitted at 100 V predicting the
// 50 V loop, Figs. 4-23, 4-24), and the nonlinear sensitivity curve with its linear and quadratic
// calibration errors (Fig. 4-21). Writes CSV tables and hysteresis.svg into --out.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/sensitivity.hpp"
#include "command.hpp"

namespace {

using namespace afm::physics;

bool ParseList(const std::string& s, std::vector<double>& out) {
  std::stringstream ss(s);
  std::string item;
  out.clear();
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !(v > 0)) return false;
    out.push_back(v);
  }
  return !out.empty();
}

afm::Series SeriesOf(const std::string& label, const std::vector<double>& x, const std::vector<double>& y, bool dashed = false,
                     bool close = true) {
  afm::Series s;
  s.label = label;
  s.x = x;
  s.y = y;
  if (close && !x.empty()) {  // close the loop
    s.x.push_back(x.front());
    s.y.push_back(y.front());
  }
  s.dashed = dashed;
  return s;
}

int Fail(const std::string& m) {
  std::cerr << "afm hysteresis: " << m << "\n";
  return 1;
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("hysteresis", "[options]");
  a.opt("params", "", "hysteresis model JSON (HysteresisParams); default: the reference Preisach electrical-path model")
      .opt("sensitivity", "", "nonlinear sensitivity JSON (SensitivityParams); default: calibrated to thesis 4.8")
      .opt("amplitudes", "20,50,100,200,300,400", "sine amplitudes for the loops, V (comma separated)")
      .opt("freq", "10", "sine frequency, Hz (the loops do not depend on it)")
      .opt("samples", "2000", "samples per period")
      .opt("fit-amplitude", "100", "amplitude of the loop the models are fitted to, V")
      .opt("predict-amplitude", "50", "amplitude of the loop they predict, V")
      .flag("no-fit", "skip the fit experiment")
      .opt("out", "out/hysteresis", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  HysteresisParams hp;
  if (!a.get("params").empty()) {
    auto j = afm::ReadJsonFile(a.get("params"));
    if (!j.ok()) return Fail(j.message());
    auto p = HysteresisParams::FromJson(*j, "hysteresis");
    if (!p.ok()) return Fail(p.message());
    hp = *p;
  }
  SensitivityParams sp;
  if (!a.get("sensitivity").empty()) {
    auto j = afm::ReadJsonFile(a.get("sensitivity"));
    if (!j.ok()) return Fail(j.message());
    auto p = SensitivityParams::FromJson(*j, "sensitivity");
    if (!p.ok()) return Fail(p.message());
    sp = *p;
  }
  std::vector<double> amps;
  if (!ParseList(a.get("amplitudes"), amps)) {
    std::cerr << "afm hysteresis: --amplitudes must be a comma-separated list of positive numbers\n";
    return 2;
  }
  double freq, samples, fit_amp, pred_amp;
  if (!a.number_ok("freq", freq, 1e-3, 1e5) || !a.number_ok("samples", samples, 40, 1e6) ||
      !a.number_ok("fit-amplitude", fit_amp, 1e-3, 1e5) || !a.number_ok("predict-amplitude", pred_amp, 1e-3, 1e5))
    return 2;
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;
  const double fs = freq * samples;

  // ---- loops of the model at several amplitudes ------------------------------------------------
  auto model = HysteresisModel::Create(hp);
  if (!model.ok()) return Fail(model.message());
  std::printf("model: %s, %s, k_h %g; small-signal gain dV_drive/dV %.4f\n", HysteresisLawName(hp.law), HysteresisDriveName(hp.drive),
              hp.k_h, model->SmallSignalGain());
  std::printf("  %10s %12s %12s %12s %12s %12s\n", "amplitude", "avg slope", "centre V", "centre out", "width V", "width/p-p");
  std::vector<std::string> lh;
  std::vector<std::vector<double>> lc;
  std::vector<double> m_amp, m_slope, m_cv, m_co, m_w, m_rw;
  afm::Panel loops;
  loops.title = "Loops of the model, normalised to their tips (V_drive / V_drive(A) vs V / A)";
  loops.xlabel = "V / A";
  loops.ylabel = "V_drive / V_drive(A)";
  for (double amp : amps) {
    const Loop l = RunSineLoop(*model, amp, freq, fs, 3);
    auto m = ComputeLoopMetrics(l.v, l.out);
    if (!m.ok()) return Fail(m.message());
    std::printf("  %8g V %12.4f %12.4g %12.4g %12.4g %11.2f %%\n", amp, m->average_slope, m->centre_V, m->centre_out, m->width,
                100 * m->relative_width);
    m_amp.push_back(amp);
    m_slope.push_back(m->average_slope);
    m_cv.push_back(m->centre_V);
    m_co.push_back(m->centre_out);
    m_w.push_back(m->width);
    m_rw.push_back(m->relative_width);
    char lab[64];
    std::snprintf(lab, sizeof lab, "%g V", amp);
    lh.push_back(std::string("v_") + lab);
    lc.push_back(l.v);
    lh.push_back(std::string("out_") + lab);
    lc.push_back(l.out);
    const double tip = m->centre_out + m->average_slope * m->amplitude_V;
    std::vector<double> xn, yn;
    for (size_t k = 0; k < l.v.size(); ++k) {
      xn.push_back(l.v[k] / amp);
      yn.push_back(l.out[k] / tip);
    }
    loops.series.push_back(SeriesOf(lab, xn, yn));
  }
  auto st = afm::WriteCsv(out + "/loops.csv", lh, lc);
  if (st.ok())
    st = afm::WriteCsv(out + "/loop_metrics.csv", {"amplitude_V", "average_slope", "centre_V", "centre_out_V", "width_V", "relative_width"},
                       {m_amp, m_slope, m_cv, m_co, m_w, m_rw});
  if (!st.ok()) return Fail(st.message());
  afm::Panel metrics;
  metrics.title = "Loop width / peak-to-peak and average slope vs amplitude";
  metrics.xlabel = "amplitude, V";
  metrics.ylabel = "relative width, average slope";
  metrics.series = {SeriesOf("width / peak-to-peak", m_amp, m_rw, false, false),
                    SeriesOf("average slope dV_drive/dV", m_amp, m_slope, true, false)};

  // ---- the four laws at one amplitude (default parameters, the model's drive) -------------------
  afm::Panel laws;
  laws.title =
      "The laws at " + std::to_string(static_cast<int>(fit_amp)) + " V (default parameters, " + HysteresisDriveName(hp.drive) + ")";
  laws.xlabel = "V, V";
  laws.ylabel = "V_drive, V";
  std::printf("laws at %g V (default parameters, %s):\n", fit_amp, HysteresisDriveName(hp.drive));
  for (HysteresisLaw law : {HysteresisLaw::kBoucWen, HysteresisLaw::kDahl, HysteresisLaw::kColemanHodgdon, HysteresisLaw::kPreisach}) {
    HysteresisParams q = hp;
    q.law = law;
    auto m = HysteresisModel::Create(q);
    if (!m.ok()) return Fail(m.message());
    const Loop l = RunSineLoop(*m, fit_amp, freq, fs, 3);
    auto met = ComputeLoopMetrics(l.v, l.out);
    if (!met.ok()) return Fail(met.message());
    std::printf("  %-16s slope %.4f, width/p-p %.2f %%\n", HysteresisLawName(law), met->average_slope, 100 * met->relative_width);
    laws.series.push_back(SeriesOf(HysteresisLawName(law), l.v, l.out, law == HysteresisLaw::kColemanHodgdon));
  }

  afm::Figure fig;
  fig.title = "Scanner hysteresis and nonlinear sensitivity (thesis 2.3.5, 4.8)";
  fig.panels = {loops, metrics, laws};

  // ---- fit experiment ----------------------------------------------------------------------------
  if (!a.has("no-fit")) {
    HysteresisFitOptions fo;
    fo.fit_amplitude_V = fit_amp;
    fo.predict_amplitude_V = pred_amp;
    auto ex = RunHysteresisFitExperiment(hp, fo);
    if (!ex.ok()) return Fail(ex.message());
    std::printf("fit experiment (Figs. 4-23, 4-24): fitted to the %g V loop, predicting %g V\n", fit_amp, pred_amp);
    std::printf("  true loops: %g V slope %.4f width/p-p %.2f %%; %g V slope %.4f width/p-p %.2f %%\n", fit_amp,
                ex->true_fit_metrics.average_slope, 100 * ex->true_fit_metrics.relative_width, pred_amp,
                ex->true_predict_metrics.average_slope, 100 * ex->true_predict_metrics.relative_width);
    std::printf("  %-34s %14s %14s %8s %12s %12s\n", "model", "err fit", "err predict", "ratio", "pred slope", "pred width");
    // Plotted as the deviation from the true loop's chord (V_drive - slope V) so that the loops
    // and the misfits are visible.
    const double s_fit = ex->true_fit_metrics.average_slope, s_pred = ex->true_predict_metrics.average_slope;
    auto dev = [](const Loop& l, double slope) {
      std::vector<double> d;
      for (size_t k = 0; k < l.v.size(); ++k) d.push_back(l.out[k] - slope * l.v[k]);
      return d;
    };
    afm::Panel pf, pp;
    pf.title = "Fitted to the " + std::to_string(static_cast<int>(fit_amp)) + " V loop (deviation from the true chord)";
    pp.title = "Predicted " + std::to_string(static_cast<int>(pred_amp)) + " V loop (Fig. 4-23; deviation from the true chord)";
    pf.xlabel = pp.xlabel = "V, V";
    char yl[96];
    std::snprintf(yl, sizeof yl, "V_drive - %.4f V, V", s_fit);
    pf.ylabel = yl;
    std::snprintf(yl, sizeof yl, "V_drive - %.4f V, V", s_pred);
    pp.ylabel = yl;
    pf.series.push_back(SeriesOf("true (reference model)", ex->true_fit_loop.v, dev(ex->true_fit_loop, s_fit)));
    pp.series.push_back(SeriesOf("true (reference model)", ex->true_predict_loop.v, dev(ex->true_predict_loop, s_pred)));
    std::vector<std::string> fh{"v_fit_V", "true_fit_V"}, ph{"v_predict_V", "true_predict_V"};
    std::vector<std::vector<double>> fc{ex->true_fit_loop.v, ex->true_fit_loop.out}, pc{ex->true_predict_loop.v, ex->true_predict_loop.out};
    for (const auto& c : ex->candidates) {
      std::printf("  %-34s %13.3f%% %13.3f%% %8.2f %12.4f %11.2f%%\n", c.name.c_str(), 100 * c.error_fit, 100 * c.error_predict,
                  c.error_predict / c.error_fit, c.predict_metrics.average_slope, 100 * c.predict_metrics.relative_width);
      pf.series.push_back(SeriesOf(c.name, c.fit_loop.v, dev(c.fit_loop, s_fit), true));
      pp.series.push_back(SeriesOf(c.name, c.predict_loop.v, dev(c.predict_loop, s_pred), true));
      fh.push_back(c.name + "_V");
      fc.push_back(c.fit_loop.out);
      ph.push_back(c.name + "_V");
      pc.push_back(c.predict_loop.out);
    }
    std::printf("  (errors: RMS over one period / peak-to-peak of the true loop)\n");
    st = afm::WriteCsv(out + "/fit_loop.csv", fh, fc);
    if (st.ok()) st = afm::WriteCsv(out + "/predict_loop.csv", ph, pc);
    if (!st.ok()) return Fail(st.message());
    fig.panels.push_back(pf);
    fig.panels.push_back(pp);
  }

  // ---- nonlinear sensitivity -------------------------------------------------------------------------
  auto se = RunSensitivityExperiment(sp);
  if (!se.ok()) return Fail(se.message());
  std::printf("nonlinear sensitivity (Fig. 4-21): s1 %.4g nm/V, k2 %g, k3 %.4g, k5 %.4g; Z(%g V) = %.3f um\n", sp.low_field_m_per_V * 1e9,
              sp.k2, sp.k3, sp.k5, se->amplitude_V.back(), se->displacement_m.back() * 1e6);
  std::printf("  linear fit to A <= 60 V: error at full range %.1f %% (thesis 24 %%)\n", 100 * se->linear_error_full_range);
  std::printf("  2nd-order polynomial: max relative error over 40-%g V %.1f %% (thesis 7 %%)\n", se->amplitude_V.back(),
              100 * se->quadratic_max_rel_error);
  {
    std::vector<double> z_um, lin_um, quad_um;
    for (size_t i = 0; i < se->amplitude_V.size(); ++i) {
      z_um.push_back(se->displacement_m[i] * 1e6);
      lin_um.push_back(se->linear_fit_m[i] * 1e6);
      quad_um.push_back(se->quadratic_fit_m[i] * 1e6);
    }
    st = afm::WriteCsv(out + "/sensitivity.csv", {"amplitude_V", "displacement_um", "linear_fit_um", "quadratic_fit_um"},
                       {se->amplitude_V, z_um, lin_um, quad_um});
    if (!st.ok()) return Fail(st.message());
    afm::Panel ps;
    ps.title = "Nonlinear sensitivity: displacement amplitude vs voltage amplitude (Fig. 4-21)";
    ps.xlabel = "amplitude, V";
    ps.ylabel = "displacement amplitude, um";
    afm::Series d = SeriesOf("model (anhysteretic curve)", se->amplitude_V, z_um, false, false);
    d.markers = true;
    ps.series = {d, SeriesOf("linear fit (A <= 60 V)", se->amplitude_V, lin_um, true, false),
                 SeriesOf("2nd-order polynomial", se->amplitude_V, quad_um, true, false)};
    fig.panels.push_back(ps);
  }
  st = afm::WriteSvg(out + "/hysteresis.svg", fig);
  if (!st.ok()) return Fail(st.message());
  std::printf("wrote %s/{loops,loop_metrics,fit_loop,predict_loop,sensitivity}.csv and hysteresis.svg\n", out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("hysteresis", "hysteresis loops vs amplitude, Bouc-Wen fit experiment, nonlinear sensitivity (thesis 4.8)", Run);
