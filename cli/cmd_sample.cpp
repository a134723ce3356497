// `afm sample`: profile of a sample along x with the surfaces that tips of given radius and
// half-angle actually follow (geometric dilation, thesis Fig. 6-34: rounded top corners, widened
// features, sidewalls limited by the half-angle); CSV + SVG and a summary of the convolution errors.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/sample.hpp"
#include "command.hpp"

namespace {

using namespace afm;
using namespace afm::physics;

// "R_nm:half_angle_deg,..." -> tips
bool ParseTips(const std::string& s, std::vector<TipParams>& tips, std::string& err) {
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const size_t c = item.find(':');
    char* e1 = nullptr;
    char* e2 = nullptr;
    TipParams t;
    if (c == std::string::npos) {
      err = "\"" + item + "\" is not R_nm:half_angle_deg";
      return false;
    }
    const std::string r = item.substr(0, c), h = item.substr(c + 1);
    t.radius_m = std::strtod(r.c_str(), &e1) * 1e-9;
    t.half_angle_deg = std::strtod(h.c_str(), &e2);
    if (*e1 != '\0' || *e2 != '\0' || r.empty() || h.empty()) {
      err = "\"" + item + "\" is not R_nm:half_angle_deg";
      return false;
    }
    Status v = t.Validate();
    if (!v.ok()) {
      err = v.message();
      return false;
    }
    tips.push_back(t);
  }
  if (tips.empty()) {
    err = "no tips";
    return false;
  }
  return true;
}

int Run(const std::vector<std::string>& argv) {
  cli::Args a("sample", "[options]");
  a.opt("sample", "si_steps_530", "built-in sample (si_steps_530|si_steps_1046|si_steps_1590|grating_sin|grating_square|tilted_step|flat)")
      .opt("json", "", "sample JSON file (SampleParams), instead of --sample")
      .opt("tips", "10:10,20:20,100:35", "tips as R_nm:half_angle_deg, comma separated")
      .opt("x0-um", "-1", "profile start, um")
      .opt("x1-um", "11", "profile end, um")
      .opt("y-um", "0", "scan line position, um")
      .opt("dx-nm", "5", "sampling along the line, nm")
      .opt("mode", "2d", "footprint: 2d (whole tip disc) or profile (along the line only)")
      .opt("out", "out/sample", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  double x0, x1, y, dx;
  if (!a.number_ok("x0-um", x0, -1e4, 1e4) || !a.number_ok("x1-um", x1, x0 + 1e-6, 1e4) || !a.number_ok("y-um", y, -1e4, 1e4) ||
      !a.number_ok("dx-nm", dx, 0.01, 1e4))
    return 2;
  x0 *= 1e-6;
  x1 *= 1e-6;
  y *= 1e-6;
  dx *= 1e-9;
  if ((x1 - x0) / dx > 2e6) {
    std::cerr << "afm sample: more than 2e6 points; raise --dx-nm\n";
    return 2;
  }
  if (a.get("mode") != "2d" && a.get("mode") != "profile") {
    std::cerr << "afm sample: --mode must be 2d or profile\n";
    return 2;
  }
  const FootprintMode mode = a.get("mode") == "2d" ? FootprintMode::kFull2d : FootprintMode::kProfile;
  SampleParams sp;
  if (!a.get("json").empty()) {
    auto j = ReadJsonFile(a.get("json"));
    if (!j.ok()) {
      std::cerr << "afm sample: " << j.message() << "\n";
      return 1;
    }
    auto p = SampleParams::FromJson(*j, "sample");
    if (!p.ok()) {
      std::cerr << "afm sample: " << p.message() << "\n";
      return 1;
    }
    sp = *p;
  } else {
    auto p = BuiltInSample(a.get("sample"));
    if (!p.ok()) {
      std::cerr << "afm sample: " << p.message() << "\n";
      return 2;
    }
    sp = *p;
  }
  std::vector<TipParams> tips;
  std::string err;
  if (!ParseTips(a.get("tips"), tips, err)) {
    std::cerr << "afm sample: --tips: " << err << "\n";
    return 2;
  }
  auto s = Sample::Create(sp);
  if (!s.ok()) {
    std::cerr << "afm sample: " << s.message() << "\n";
    return 1;
  }
  const std::string out = a.get("out");
  if (!cli::EnsureDir(out)) return 1;

  std::vector<double> xs, truth;
  const int n = static_cast<int>(std::llround((x1 - x0) / dx)) + 1;
  for (int i = 0; i < n; ++i) {
    xs.push_back((x0 + i * dx) * 1e6);
    truth.push_back(s->Height(x0 + i * dx, y) * 1e9);
  }
  std::vector<std::string> hdr = {"x_um", "true_nm"};
  std::vector<std::vector<double>> cols = {xs, truth};
  Figure fig;
  fig.title = "sample " + sp.name + " and tip dilation (Fig. 6-34)";
  Panel full, zoom;
  full.title = "profile at y = " + a.get("y-um") + " um";
  full.xlabel = zoom.xlabel = "x, um";
  full.ylabel = zoom.ylabel = "height, nm";
  full.series.push_back(Series{"true surface", xs, truth, "#000000"});
  // Zoom around the first rising feature (largest upward jump) in the window.
  int edge = 0;
  double jump = -1;
  for (int i = 1; i < n; ++i)
    if (truth[i] - truth[i - 1] > jump) {
      jump = truth[i] - truth[i - 1];
      edge = i;
    }
  const double zc = xs[edge];
  const double range = *std::max_element(truth.begin(), truth.end()) - *std::min_element(truth.begin(), truth.end());
  const double half_um = std::max(0.1, 1.2 * range * 1e-3 + 0.1);
  zoom.title = "zoom on the edge at x = " + std::to_string(zc).substr(0, 6) + " um";
  zoom.xmin = zc - half_um;
  zoom.xmax = zc + half_um;
  zoom.series.push_back(Series{"true surface", xs, truth, "#000000"});

  std::printf("sample %s along y = %g um, x in [%g, %g] um, dx %g nm, %s footprint; height range %.1f nm\n", sp.name.c_str(), y * 1e6,
              x0 * 1e6, x1 * 1e6, dx * 1e9, a.get("mode").c_str(), range);
  std::printf("  %-16s %12s %12s %14s %16s %16s\n", "tip R / a", "max err nm", "RMS err nm", "edge slope deg", "top width @50%",
              "true top @50%");
  for (const TipParams& t : tips) {
    auto z = DilateLine(*s, t, y, x0, x1, dx, mode);
    if (!z.ok()) {
      std::cerr << "afm sample: " << z.message() << "\n";
      return 1;
    }
    std::vector<double> zn(n);
    double emax = 0, e2 = 0;
    for (int i = 0; i < n; ++i) {
      zn[i] = (*z)[i] * 1e9;
      emax = std::max(emax, zn[i] - truth[i]);
      e2 += (zn[i] - truth[i]) * (zn[i] - truth[i]) / n;
    }
    // Slope of the image's rising edge between 20 % and 80 % of the local jump, and the width of
    // the plateau that follows at half height (dilated vs true).
    const double lo = *std::min_element(truth.begin(), truth.end());
    auto cross_up = [&](const std::vector<double>& v, double level, int from) {
      for (int i = std::max(1, from); i < n; ++i)
        if (v[i - 1] < level && v[i] >= level) return xs[i - 1] + (xs[i] - xs[i - 1]) * (level - v[i - 1]) / (v[i] - v[i - 1]);
      return double(NAN);
    };
    auto cross_down = [&](const std::vector<double>& v, double level, double after) {
      for (int i = 1; i < n; ++i)
        if (xs[i] > after && v[i - 1] >= level && v[i] < level)
          return xs[i - 1] + (xs[i] - xs[i - 1]) * (v[i - 1] - level) / (v[i - 1] - v[i]);
      return double(NAN);
    };
    const int from = std::max(1, edge - static_cast<int>(5 * range * 1e-9 / dx) - 10);
    const double a20 = cross_up(zn, lo + 0.2 * range, from), a80 = cross_up(zn, lo + 0.8 * range, from);
    const double slope_deg = std::atan(0.6 * range * 1e-3 / (a80 - a20)) * 180 / kPi;
    const double up_z = cross_up(zn, lo + 0.5 * range, from), up_t = cross_up(truth, lo + 0.5 * range, from);
    const double wz = cross_down(zn, lo + 0.5 * range, up_z) - up_z;
    const double wt = cross_down(truth, lo + 0.5 * range, up_t) - up_t;
    char lab[64];
    std::snprintf(lab, sizeof lab, "R %g nm, a %g deg", t.radius_m * 1e9, t.half_angle_deg);
    std::printf("  %-16s %12.2f %12.2f %14.2f %13.1f nm %13.1f nm\n", lab, emax, std::sqrt(e2), slope_deg, wz * 1e3, wt * 1e3);
    char h[64];
    std::snprintf(h, sizeof h, "dilated_R%gnm_a%gdeg_nm", t.radius_m * 1e9, t.half_angle_deg);
    hdr.push_back(h);
    cols.push_back(zn);
    full.series.push_back(Series{lab, xs, zn, "", true});
    zoom.series.push_back(Series{lab, xs, zn, "", true});
  }
  std::printf(
      "  (edge slope: of the image's first rising edge, 20-80 %% of the height; a tip limits it to\n"
      "   90 - half-angle deg. Widths at half height of the plateau after that edge, both read from the\n"
      "   sampled profiles: +-dx.)\n");
  fig.panels.push_back(full);
  fig.panels.push_back(zoom);
  auto st = WriteCsv(out + "/profile_" + sp.name + ".csv", hdr, cols);
  if (!st.ok()) {
    std::cerr << "afm sample: " << st.message() << "\n";
    return 1;
  }
  st = WriteSvg(out + "/profile_" + sp.name + ".svg", fig);
  if (!st.ok()) {
    std::cerr << "afm sample: " << st.message() << "\n";
    return 1;
  }
  std::printf("wrote %s/profile_%s.csv and .svg\n", out.c_str(), sp.name.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("sample", "sample profile and the tip-dilated surface for given tips (Fig. 6-34)", Run);
