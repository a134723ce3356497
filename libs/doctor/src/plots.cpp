// Plots of a doctor report (issue step 4): recorded vs nominal vs fixed model, residual before
// and after, residual spectrum and coherence, residual against input.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <utility>

#include "afm/core/plot.hpp"
#include "afm/doctor/doctor.hpp"

namespace afm::doctor {

namespace {

// Min/max decimation: keeps the envelope of long records in <= ~2 * buckets points.
void Envelope(const std::vector<double>& t, const std::vector<double>& v, size_t i0, size_t i1, size_t buckets, std::vector<double>& xo,
              std::vector<double>& yo) {
  xo.clear();
  yo.clear();
  const size_t n = i1 - i0;
  if (n <= 2 * buckets) {
    for (size_t i = i0; i < i1; ++i) {
      xo.push_back(t[i]);
      yo.push_back(v[i]);
    }
    return;
  }
  const double w = static_cast<double>(n) / buckets;
  for (size_t b = 0; b < buckets; ++b) {
    const size_t a = i0 + static_cast<size_t>(b * w), e = std::min(i1, i0 + static_cast<size_t>((b + 1) * w));
    if (a >= e) continue;
    size_t imin = a, imax = a;
    for (size_t i = a; i < e; ++i) {
      if (v[i] < v[imin]) imin = i;
      if (v[i] > v[imax]) imax = i;
    }
    const size_t f = std::min(imin, imax), s = std::max(imin, imax);
    xo.push_back(t[f]);
    yo.push_back(v[f]);
    if (s != f) {
      xo.push_back(t[s]);
      yo.push_back(v[s]);
    }
  }
}

Series Line(const std::string& label, const std::vector<double>& t, const std::vector<double>& v, size_t i0, size_t i1,
            const std::string& color, bool dashed = false) {
  Series s;
  s.label = label;
  s.color = color;
  s.dashed = dashed;
  Envelope(t, v, i0, i1, 1500, s.x, s.y);
  return s;
}

// The nominal residual (red) and the residual after the fix (blue), empty, as points or lines.
std::pair<Series, Series> BeforeAfter(bool markers) {
  Series a, b;
  a.label = "nominal residual";
  a.color = "#d62728";
  a.markers = markers;
  b.label = "residual after the fix";
  b.color = "#1f77b4";
  b.markers = markers;
  return {a, b};
}

}  // namespace

Status WritePlots(const Report& r, const std::string& dir) {
  if (r.u.empty()) return Status::FailedPrecondition("doctor plots: the report holds no signals (keep_signals = false)");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::Io(dir + ": cannot create directory: " + ec.message());
  const size_t n = r.u.size();
  const double dt = 1.0 / r.sample_rate_hz;
  std::vector<double> t(n), e0(n), e1(n);
  for (size_t i = 0; i < n; ++i) {
    t[i] = i * dt;
    e0[i] = r.y[i] - r.y_nominal[i];
    e1[i] = r.y[i] - r.y_best[i];
  }
  const std::string fixed = r.mismatch ? "fixed model" : "nominal (no fix needed)";
  const double tv = r.val_begin * dt;
  // 1. Overview and a zoom into the held-out part where the nominal residual is largest.
  {
    Figure f;
    f.title = "Recorded vs nominal vs fixed model (held-out part right of the line at " + std::to_string(tv) + " s)";
    Panel p;
    p.title = "whole record";
    p.xlabel = "time (s)";
    p.ylabel = "output";
    p.series.push_back(Line("recorded", t, r.y, 0, n, "#7f7f7f"));
    p.series.push_back(Line("nominal (gain, offset re-estimated)", t, r.y_nominal, 0, n, "#d62728", true));
    p.series.push_back(Line(fixed, t, r.y_best, 0, n, "#1f77b4"));
    p.vlines = {tv, r.val_end * dt};
    f.panels.push_back(p);
    // Zoom: 2 % of the record around the held-out sample with the largest nominal error.
    size_t imax = r.val_begin;
    for (size_t i = r.val_begin; i < r.val_end; ++i)
      if (std::fabs(e0[i]) > std::fabs(e0[imax])) imax = i;
    const size_t half = std::max<size_t>(50, n / 100);
    const size_t a = imax > half ? imax - half : 0, b = std::min(n, imax + half);
    Panel z;
    z.title = "zoom on the largest held-out nominal error";
    z.xlabel = "time (s)";
    z.ylabel = "output";
    z.series.push_back(Line("recorded", t, r.y, a, b, "#7f7f7f"));
    z.series.push_back(Line("nominal", t, r.y_nominal, a, b, "#d62728", true));
    z.series.push_back(Line(fixed, t, r.y_best, a, b, "#1f77b4"));
    f.panels.push_back(z);
    AFM_RETURN_IF_ERROR(WriteSvg(dir + "/overview.svg", f));
  }
  // 2. Residual before and after.
  {
    Figure f;
    f.title = "Residual (recorded - model) before and after the fix";
    Panel p;
    p.xlabel = "time (s)";
    p.ylabel = "residual (output units)";
    p.series.push_back(Line("nominal residual", t, e0, 0, n, "#d62728"));
    p.series.push_back(Line("residual after the fix", t, e1, 0, n, "#1f77b4"));
    p.vlines = {tv};
    p.hlines = {0.0};
    f.panels.push_back(p);
    AFM_RETURN_IF_ERROR(WriteSvg(dir + "/residual.svg", f));
  }
  // 3. Residual spectrum and coherence with the input.
  if (r.psd_f_hz.size() > 2) {
    Figure f;
    f.title = "Residual spectrum and coherence with the input";
    Panel p;
    p.logx = p.logy = true;
    p.xlabel = "frequency (Hz)";
    p.ylabel = "residual PSD (units^2/Hz)";
    auto [a, b] = BeforeAfter(false);
    for (size_t i = 1; i < r.psd_f_hz.size(); ++i) {
      if (r.psd_nominal[i] > 0) {
        a.x.push_back(r.psd_f_hz[i]);
        a.y.push_back(r.psd_nominal[i]);
      }
      if (r.psd_best[i] > 0) {
        b.x.push_back(r.psd_f_hz[i]);
        b.y.push_back(r.psd_best[i]);
      }
    }
    p.series = {a, b};
    if (r.located.band_hi_hz > 0) p.vlines = {std::max(r.located.band_lo_hz, r.psd_f_hz[1]), r.located.band_hi_hz};
    f.panels.push_back(p);
    Panel q;
    q.logx = true;
    q.xlabel = "frequency (Hz)";
    q.ylabel = "coherence with the input";
    q.ymin = 0;
    q.ymax = 1;
    auto [ca, cb] = BeforeAfter(false);
    for (size_t i = 1; i < r.psd_f_hz.size(); ++i) {
      ca.x.push_back(r.psd_f_hz[i]);
      ca.y.push_back(r.coherence_nominal[i]);
      cb.x.push_back(r.psd_f_hz[i]);
      cb.y.push_back(r.coherence_best[i]);
    }
    q.series = {ca, cb};
    f.panels.push_back(q);
    AFM_RETURN_IF_ERROR(WriteSvg(dir + "/spectrum.svg", f));
  }
  // 4. Residual against the input (loops: hysteresis; curves: sensitivity; clouds: dynamics).
  {
    Figure f;
    f.title = "Residual against the input";
    Panel p;
    p.xlabel = "input";
    p.ylabel = "residual (output units)";
    auto [a, b] = BeforeAfter(true);
    const size_t stride = std::max<size_t>(1, n / 2500);
    for (size_t i = 0; i < n; i += stride) {
      a.x.push_back(r.u[i]);
      a.y.push_back(e0[i]);
      b.x.push_back(r.u[i]);
      b.y.push_back(e1[i]);
    }
    p.series = {a, b};
    f.panels.push_back(p);
    AFM_RETURN_IF_ERROR(WriteSvg(dir + "/residual_vs_input.svg", f));
  }
  // Signals as CSV (at most ~200000 rows: evenly decimated).
  {
    const size_t stride = std::max<size_t>(1, n / 200000);
    std::vector<std::vector<double>> cols(6);
    for (size_t i = 0; i < n; i += stride) {
      cols[0].push_back(t[i]);
      cols[1].push_back(r.u[i]);
      cols[2].push_back(r.y[i]);
      cols[3].push_back(r.y_nominal[i]);
      cols[4].push_back(r.y_best[i]);
      cols[5].push_back(i >= r.val_begin && i < r.val_end ? 1.0 : 0.0);
    }
    AFM_RETURN_IF_ERROR(WriteCsv(dir + "/signals.csv", {"t_s", "input", "recorded", "nominal", "fixed", "held_out"}, cols));
  }
  return Status::Ok();
}

}  // namespace afm::doctor
