// Reproduction item 4b (thesis 6.7): variable scan speed vs constant speed at the same mean.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::VariableSpeed() {
  JobSpec js;
  js.sample = SampleSteps(530, -2.5);
  js.size_um = 10;
  js.lines = o.quick ? 4 : 16;
  js.pixels = 256;
  js.speed_um_s = 30;
  js.seed = o.seed;
  js.controller = i6;
  js.options = {{"variable_speed", true}};
  auto rv = RunJob(js, v, "variable speed");
  if (!rv.ok()) return rv.status();
  // Mean speed = distance / moving time (harmonic mean of the pass speeds): the constant-speed
  // scan of that speed covers the raster in the variable scan's moving time, so the scan-time
  // difference is the holds' (thesis 6.7: 1 + line_rate (dt1 + dt2)).
  double inv = 0;
  for (double s : rv->r.pass_speeds_m_s) inv += 1.0 / s;
  const double mean = rv->r.pass_speeds_m_s.empty() ? js.speed_um_s * 1e-6 : rv->r.pass_speeds_m_s.size() / inv;
  JobSpec jc = js;
  jc.options = Json::object();
  jc.speed_um_s = mean * 1e6;
  auto rc = RunJob(jc, v, "constant speed (same mean)");
  if (!rc.ok()) return rc.status();
  const double overhead = rc->r.scan_time_s > 0 ? rv->r.scan_time_s / rc->r.scan_time_s - 1.0 : 0.0;
  const double ev = rv->MaxErrAllA(), ec = rc->MaxErrAllA();
  rep.rows.push_back(Row("variable_speed", "variable-speed scan-time overhead (holds dt1 + dt2 per line)", "%", 2.0, 100 * overhead, "< 2",
                         "thesis: under 2 % of a 3-minute image; ours " + FormatFixed(100 * overhead, 2) + " % at mean speed " +
                             FormatFixed(mean * 1e6, 1) + " um/s (" + std::to_string(js.lines) + " lines of 10 um)"));
  rep.rows.push_back(Row("variable_speed_error", "maximum set-point error, constant speed / variable speed (same mean speed)", "ratio", NAN,
                         ec / ev, "",
                         "variable " + FormatFixed(ev, 1) + " A vs constant " + FormatFixed(ec, 1) + " A at " + FormatFixed(mean * 1e6, 1) +
                             " um/s; the thesis states no number"));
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
