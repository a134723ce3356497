// Reproduction item 4b (thesis 6.7): variable scan speed vs constant speed at the same mean.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::VariableSpeed() {
  // The thesis's sequence as written (6.7): every trace at the nominal speed v probes the line,
  // and its retrace - the image - runs at the speed the rules set from that trace's error.
  JobSpec js;
  js.sample = SampleSteps(530, -2.5);
  js.size_um = 10;
  js.lines = o.quick ? 4 : 16;
  js.pixels = 256;
  js.speed_um_s = 30;
  js.seed = o.seed;
  js.controller = i6;
  js.options = {{"variable_speed", {{"adapt", "retrace"}}}};
  auto rv = RunJob(js, v, "variable speed");
  if (!rv.ok()) return rv.status();
  // Mean speed = distance / moving time (harmonic mean of the pass speeds): the constant-speed
  // scan of that speed covers the raster in the variable scan's moving time, so the scan-time
  // difference is the holds' (thesis 6.7: 1 + line_rate (dt1 + dt2)).
  auto harmonic = [&](const std::vector<double>& speeds) {
    double inv = 0;
    for (double s : speeds) inv += 1.0 / s;
    return speeds.empty() ? js.speed_um_s * 1e-6 : speeds.size() / inv;
  };
  // The same job at constant speed, the variable run's mean.
  auto constant = [&](double mean_m_s, const std::string& label) {
    JobSpec jc = js;
    jc.options = Json::object();
    jc.speed_um_s = mean_m_s * 1e6;
    return RunJob(jc, v, label);
  };
  const double mean = harmonic(rv->r.pass_speeds_m_s);
  auto rc = constant(mean, "constant speed (same mean)");
  if (!rc.ok()) return rc.status();
  const double overhead = rc->r.scan_time_s > 0 ? rv->r.scan_time_s / rc->r.scan_time_s - 1.0 : 0.0;
  const double ev = rv->MaxErrA(kRetrace), ec = rc->MaxErrA(kRetrace);
  rep.rows.push_back(
      Row("variable_speed", "variable-speed scan-time overhead (holds dt1 + dt2 per line)", "%", 2.0, 100 * overhead, "< 2",
          "thesis: under 2 % of a 3-minute image; ours " + FormatFixed(100 * overhead, 2) + " % at mean speed " +
              FormatFixed(mean * 1e6, 1) + " um/s (" + std::to_string(js.lines) +
              " lines of 10 um) with the thesis's sequence, traces at the nominal speed and retraces adapted (since issue 13; "
              "0.04 % when every pass was adapted from the one before)"));
  rep.rows.push_back(Row("variable_speed_error",
                         "maximum set-point error of the image (retrace), constant speed / variable speed (same mean speed)", "ratio", NAN,
                         ec / ev, ">= 1.5",
                         "thesis 6.7 sequence (traces at the nominal " + FormatFixed(js.speed_um_s, 0) +
                             " um/s, each retrace at the speed its trace's error sets): retrace " + FormatFixed(ev, 1) + " A vs constant " +
                             FormatFixed(ec, 1) + " A at the same mean " + FormatFixed(mean * 1e6, 2) +
                             " um/s; the traces, the probe passes, keep the nominal speed's error (" + FormatFixed(rv->MaxErrA(kTrace), 0) +
                             " A); the thesis states no number"));
  // Every pass from the pass before it (adapt "pass"), the start fixed at the slowest speed: on a
  // sample whose lines are alike the speed settles at one value, which constant speed at the same
  // mean matches - so this form cannot beat constant speed here (information row).
  JobSpec jp = js;
  jp.options = {{"variable_speed", {{"adapt", "pass"}, {"start_factor", 0.1}}}};
  auto rp = RunJob(jp, v, "variable speed, every pass");
  if (!rp.ok()) return rp.status();
  const double mean_p = harmonic(rp->r.pass_speeds_m_s);
  auto rcp = constant(mean_p, "constant speed (same mean as every-pass)");
  if (!rcp.ok()) return rcp.status();
  rep.rows.push_back(
      Row("variable_speed_error_per_pass",
          "maximum set-point error (both directions), constant / variable speed adapted every pass from a slow start", "ratio", NAN,
          rcp->MaxErrAllA() / rp->MaxErrAllA(), "",
          "variable " + FormatFixed(rp->MaxErrAllA(), 1) + " A vs constant " + FormatFixed(rcp->MaxErrAllA(), 1) + " A at " +
              FormatFixed(mean_p * 1e6, 2) +
              " um/s: with lines alike the speed settles at one value (here the 0.1 x nominal bound), so constant speed at "
              "that mean does as well; a gain needs lines that differ, and this form then meets each new feature at the speed "
              "of the line before"));
  rep.details["variable_speed"] = {{"variable", rv->r.summary}, {"constant", rc->r.summary}, {"mean_speed_um_s", mean * 1e6}};
  Figure f;
  f.title = "Variable speed (6.7): speed per pass and the set-point error";
  Panel p;
  p.xlabel = "pass";
  p.ylabel = "speed (um/s)";
  std::vector<double> xi, sv;
  for (size_t i = 0; i < rv->r.pass_speeds_m_s.size(); ++i) {
    xi.push_back(static_cast<double>(i));
    sv.push_back(rv->r.pass_speeds_m_s[i] * 1e6);
  }
  p.series = {MkSeries("variable speed", xi, sv, "#1f77b4")};
  p.hlines = {mean * 1e6};
  Panel pe;
  pe.xlabel = "x (um)";
  pe.ylabel = "trace set-point error (A), middle line";
  const int row = rv->r.images[kTrace][kError].ny / 2;
  const double toA = 1e10 / rv->spm;
  pe.series = {
      MkSeries("variable speed", RowX(rv->r.images[kTrace][kError]), RowOf(rv->r.images[kTrace][kError], row, toA), "#1f77b4"),
      MkSeries("constant speed", RowX(rc->r.images[kTrace][kError]), RowOf(rc->r.images[kTrace][kError], row, toA), "#d62728", true)};
  f.panels = {p, pe};
  rep.figures.push_back({"variable_speed.svg", f});
  return Status::Ok();
}

}  // namespace afm::scan::repro
