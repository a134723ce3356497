#include "afm/core/plot.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "afm/core/validate.hpp"

namespace afm {
namespace {

const char* kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};

std::string Esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

// A tick label: 2 significant digits for very small or large values, else 4.
std::string Fmt(double v) {
  const double a = std::fabs(v);
  return FormatNumber(v, a != 0 && (a < 1e-3 || a >= 1e5) ? 2 : 4);
}

// "Nice" linear ticks.
std::vector<double> Ticks(double lo, double hi, int n) {
  std::vector<double> t;
  if (!(hi > lo)) return t;
  double raw = (hi - lo) / n;
  double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double r = raw / mag;
  double step = (r < 1.5 ? 1 : r < 3 ? 2 : r < 7 ? 5 : 10) * mag;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::fabs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

struct Axis {
  bool log;
  double lo, hi;
  double Map(double v) const { return log ? std::log10(v) : v; }
};

void Range(const Panel& p, bool xaxis, double& lo, double& hi) {
  lo = std::numeric_limits<double>::infinity();
  hi = -lo;
  bool log = xaxis ? p.logx : p.logy;
  for (const auto& s : p.series) {
    const auto& v = xaxis ? s.x : s.y;
    for (double d : v) {
      if (!std::isfinite(d) || (log && d <= 0)) continue;
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  double flo = xaxis ? p.xmin : p.ymin, fhi = xaxis ? p.xmax : p.ymax;
  if (std::isfinite(flo)) lo = flo;
  if (std::isfinite(fhi)) hi = fhi;
  if (!std::isfinite(lo)) {
    lo = log ? 1 : 0;
    hi = log ? 10 : 1;
  }
  if (hi <= lo) {
    double d = log ? lo : std::max(std::fabs(lo) * 0.1, 1e-12);
    if (log) {
      lo /= 2;
      hi = lo * 4;
    } else {
      lo -= d;
      hi += d;
    }
  }
}

}  // namespace

Status WriteSvg(const std::string& path, const Figure& fig) {
  const int W = fig.width_px, PH = fig.panel_height_px;
  const int top = fig.title.empty() ? 10 : 34;
  const int H = top + PH * static_cast<int>(fig.panels.size()) + 10;
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' viewBox='0 0 " << W << " " << H
    << "' font-family='sans-serif' font-size='12'>\n";
  o << "<rect width='100%' height='100%' fill='white'/>\n";
  if (!fig.title.empty()) o << "<text x='" << W / 2 << "' y='22' text-anchor='middle' font-size='15'>" << Esc(fig.title) << "</text>\n";
  for (size_t pi = 0; pi < fig.panels.size(); ++pi) {
    const Panel& p = fig.panels[pi];
    const double x0 = 80, x1 = W - 20, y0 = top + pi * PH + 24, y1 = top + (pi + 1) * PH - 46;
    double xl, xh, yl, yh;
    Range(p, true, xl, xh);
    Range(p, false, yl, yh);
    if (!p.logy && !std::isfinite(p.ymin) && !std::isfinite(p.ymax)) {
      double pad = 0.05 * (yh - yl);
      yl -= pad;
      yh += pad;
    }
    Axis ax{p.logx, p.logx ? std::log10(xl) : xl, p.logx ? std::log10(xh) : xh};
    Axis ay{p.logy, p.logy ? std::log10(yl) : yl, p.logy ? std::log10(yh) : yh};
    auto X = [&](double v) { return x0 + (ax.Map(v) - ax.lo) / (ax.hi - ax.lo) * (x1 - x0); };
    auto Y = [&](double v) { return y1 - (ay.Map(v) - ay.lo) / (ay.hi - ay.lo) * (y1 - y0); };
    o << "<rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << y1 - y0 << "' fill='none' stroke='black'/>\n";
    if (!p.title.empty())
      o << "<text x='" << (x0 + x1) / 2 << "' y='" << y0 - 8 << "' text-anchor='middle'>" << Esc(p.title) << "</text>\n";
    auto ticks = [&](const Axis& a, bool isx) {
      std::vector<double> t;
      if (a.log) {
        for (double e = std::floor(a.lo); e <= std::ceil(a.hi); e += 1)
          if (e >= a.lo - 1e-9 && e <= a.hi + 1e-9) t.push_back(std::pow(10.0, e));
        if (t.size() < 2) t = Ticks(std::pow(10, a.lo), std::pow(10, a.hi), 5);
      } else {
        t = Ticks(a.lo, a.hi, isx ? 8 : 6);
      }
      return t;
    };
    for (double t : ticks(ax, true)) {
      double px = X(t);
      if (px < x0 - 0.5 || px > x1 + 0.5) continue;
      o << "<line x1='" << px << "' y1='" << y0 << "' x2='" << px << "' y2='" << y1 << "' stroke='#e0e0e0'/>\n<text x='" << px << "' y='"
        << y1 + 16 << "' text-anchor='middle'>" << Fmt(t) << "</text>\n";
    }
    for (double t : ticks(ay, false)) {
      double py = Y(t);
      if (py < y0 - 0.5 || py > y1 + 0.5) continue;
      o << "<line x1='" << x0 << "' y1='" << py << "' x2='" << x1 << "' y2='" << py << "' stroke='#e0e0e0'/>\n<text x='" << x0 - 6
        << "' y='" << py + 4 << "' text-anchor='end'>" << Fmt(t) << "</text>\n";
    }
    for (double v : p.vlines)
      o << "<line x1='" << X(v) << "' y1='" << y0 << "' x2='" << X(v) << "' y2='" << y1 << "' stroke='#888' stroke-dasharray='3,3'/>\n";
    for (double v : p.hlines)
      o << "<line x1='" << x0 << "' y1='" << Y(v) << "' x2='" << x1 << "' y2='" << Y(v) << "' stroke='#888' stroke-dasharray='3,3'/>\n";
    o << "<text x='" << (x0 + x1) / 2 << "' y='" << y1 + 34 << "' text-anchor='middle'>" << Esc(p.xlabel) << "</text>\n";
    o << "<text transform='translate(" << 18 << "," << (y0 + y1) / 2 << ") rotate(-90)' text-anchor='middle'>" << Esc(p.ylabel)
      << "</text>\n";
    o << "<clipPath id='c" << pi << "'><rect x='" << x0 << "' y='" << y0 << "' width='" << x1 - x0 << "' height='" << y1 - y0
      << "'/></clipPath>\n";
    for (size_t si = 0; si < p.series.size(); ++si) {
      const Series& s = p.series[si];
      std::string col = s.color.empty() ? kPalette[si % 10] : s.color;
      const size_t n = std::min(s.x.size(), s.y.size());
      // Decimate very long series to ~4000 points per panel width.
      size_t stride = std::max<size_t>(1, n / 4000);
      if (s.markers) {
        o << "<g clip-path='url(#c" << pi << ")' fill='" << col << "'>";
        for (size_t i = 0; i < n; i += stride) {
          if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
          if ((p.logx && s.x[i] <= 0) || (p.logy && s.y[i] <= 0)) continue;
          o << "<circle cx='" << X(s.x[i]) << "' cy='" << Y(s.y[i]) << "' r='2.2'/>";
        }
        o << "</g>\n";
      } else {
        o << "<polyline clip-path='url(#c" << pi << ")' fill='none' stroke='" << col << "' stroke-width='1.4'"
          << (s.dashed ? " stroke-dasharray='6,4'" : "") << " points='";
        bool any = false;
        for (size_t i = 0; i < n; i += stride) {
          if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
          if ((p.logx && s.x[i] <= 0) || (p.logy && s.y[i] <= 0)) continue;
          char b[64];
          std::snprintf(b, sizeof b, "%.2f,%.2f ", X(s.x[i]), Y(s.y[i]));
          o << b;
          any = true;
        }
        (void)any;
        o << "'/>\n";
      }
      if (!s.label.empty()) {
        size_t longest = 0;
        for (const auto& q : p.series) longest = std::max(longest, q.label.size());
        const double lx = x1 - 36 - 6.8 * static_cast<double>(longest);
        double ly = y0 + 16 + 16 * si;
        o << "<rect x='" << lx - 4 << "' y='" << ly - 12 << "' width='" << x1 - lx + 2 << "' height='16' fill='white' fill-opacity='0.8'/>";
        o << "<line x1='" << lx << "' y1='" << ly - 4 << "' x2='" << lx + 20 << "' y2='" << ly - 4 << "' stroke='" << col
          << "' stroke-width='2'" << (s.dashed ? " stroke-dasharray='6,4'" : "") << "/><text x='" << lx + 25 << "' y='" << ly << "'>"
          << Esc(s.label) << "</text>\n";
      }
    }
  }
  o << "</svg>\n";
  std::ofstream f(path);
  if (!f) return Status::Io(path + ": cannot write: " + std::strerror(errno));
  f << o.str();
  f.close();  // the last buffer's write is checked too (disk full)
  return f ? Status::Ok() : Status::Io(path + ": write failed: " + std::strerror(errno));
}

Status WriteCsv(const std::string& path, const std::vector<std::string>& header, const std::vector<std::vector<double>>& columns) {
  std::ofstream f(path);
  if (!f) return Status::Io(path + ": cannot write: " + std::strerror(errno));
  for (size_t i = 0; i < header.size(); ++i) f << (i ? "," : "") << header[i];
  f << "\n";
  size_t n = 0;
  for (const auto& c : columns) n = std::max(n, c.size());
  char b[40];
  for (size_t r = 0; r < n; ++r) {
    for (size_t c = 0; c < columns.size(); ++c) {
      if (c) f << ',';
      if (r < columns[c].size()) {
        std::snprintf(b, sizeof b, "%.10g", columns[c][r]);
        f << b;
      }
    }
    f << '\n';
  }
  f.close();  // the last buffer's write is checked too (disk full)
  return f ? Status::Ok() : Status::Io(path + ": write failed: " + std::strerror(errno));
}

}  // namespace afm
