// `afm contact-frf`: in-contact Vz -> PSD frequency response for several contact-to-cantilever
// stiffness ratios, showing pole-zero flipping (thesis 4.6.1, Fig. 4-5 and 4-6); CSV + SVG.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/incontact.hpp"
#include "afm/physics/scanner.hpp"
#include "command.hpp"

namespace {

using namespace afm::physics;
using afm::kPi;
using cd = std::complex<double>;

bool ParseList(const std::string& s, std::vector<double>& out) {
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !(v > 0) || !std::isfinite(v)) return false;
    out.push_back(v);
  }
  return !out.empty();
}

std::vector<double> PhaseDeg(const std::vector<cd>& h) {
  std::vector<double> p;
  double prev = 0;
  for (size_t i = 0; i < h.size(); ++i) {
    double a = std::arg(h[i]) * 180 / kPi;
    if (i)
      a += 360.0 * std::round((prev - a) / 360.0);
    else if (a > 90.0)
      a -= 360.0;  // start in (-270, 90] so that curves of one sign overlay
    p.push_back(a);
    prev = a;
  }
  return p;
}

std::string Structure(const InContactReduced& m) {
  if (!m.zeros_complex) return "real zeros (one right-half-plane), DC gain sign flipped";
  const double q = m.zero_to_pole_ratio;
  if (std::fabs(q - 1) < 0.01) return "near pole-zero cancellation";
  return q > 1 ? "pole then zero (zeros above the poles)" : "zero then pole (pole-zero flipping)";
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("contact-frf", "[options]");
  a.opt("ratios", "1.5,4,7", "contact-to-cantilever stiffness ratios k = ks/kc, comma separated")
      .opt("params", "", "in-contact model JSON (InContactParams); default: the thesis constants")
      .opt("modal", "", "modal scanner JSON for the full-order curves; default: the thesis AFM")
      .opt("fmin", "10", "lowest frequency, Hz")
      .opt("fmax", "20000", "highest frequency, Hz")
      .opt("points", "600", "frequencies (log spaced)")
      .opt("out", "out/contact-frf", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  std::vector<double> ratios;
  if (!ParseList(a.get("ratios"), ratios)) {
    std::cerr << "afm contact-frf: --ratios must be a comma separated list of positive numbers, got \"" << a.get("ratios") << "\"\n";
    return 2;
  }
  double fmin, fmax, pts;
  if (!a.number_ok("fmin", fmin, 1e-3, 1e7) || !a.number_ok("fmax", fmax, fmin, 1e7) || !a.number_ok("points", pts, 2, 1e5)) return 2;
  InContactParams p = InContactParams::ThesisDefault();
  if (!a.get("params").empty()) {
    auto j = afm::ReadJsonFile(a.get("params"));
    if (!j.ok()) {
      std::cerr << "afm contact-frf: " << j.message() << "\n";
      return 1;
    }
    auto q = InContactParams::FromJson(*j, "in_contact");
    if (!q.ok()) {
      std::cerr << "afm contact-frf: " << q.message() << "\n";
      return 1;
    }
    p = *q;
  }
  ScannerModal scanner = ScannerModal::ThesisDefault();
  if (!a.get("modal").empty()) {
    auto j = afm::ReadJsonFile(a.get("modal"));
    if (!j.ok()) {
      std::cerr << "afm contact-frf: " << j.message() << "\n";
      return 1;
    }
    auto m = ScannerModal::FromJson(*j, "scanner");
    if (!m.ok()) {
      std::cerr << "afm contact-frf: " << m.message() << "\n";
      return 1;
    }
    scanner = *m;
  }
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;

  std::printf("in-contact Vz -> PSD (thesis 4.6.1), input in control volts\n");
  std::printf(
      "  first bending mode %.1f Hz, zeta %.3f; kz %.1f nm/V; x_tip %.1f um; Lc %.0f um; kc %.3g N/m;\n"
      "  effective tilt %.3g rad/V; optical lever %.0f V/rad\n",
      p.bend_f_hz, p.bend_zeta, p.kz_m_per_V * 1e9, p.tip_offset_m * 1e6, p.cantilever_length_m * 1e6, p.kc_n_per_m, p.k_theta_rad_per_V,
      p.psd_V_per_rad);
  // Crossover ratio (rho = 0), by bisection in log k.
  {
    auto rho = [&](double k) { return ReduceInContact(p, k)->rho; };
    double lo = 1e-6, hi = 1e9;
    if ((rho(lo) < 0) != (rho(hi) < 0)) {
      for (int i = 0; i < 200; ++i) {
        const double m = std::sqrt(lo * hi);
        ((rho(m) < 0) == (rho(lo) < 0) ? lo : hi) = m;
      }
      std::printf("  pole-zero cancellation (crossover) at k = %.4g\n", lo);
    } else {
      std::printf("  no crossover: the zeros stay on one side of the poles for all k\n");
    }
  }

  std::vector<double> f;
  for (int i = 0; i < static_cast<int>(pts); ++i) f.push_back(fmin * std::pow(fmax / fmin, i / (pts - 1)));
  std::vector<std::string> header = {"f_hz"};
  std::vector<std::vector<double>> cols = {f};
  afm::Figure fig;
  fig.title = "In-contact Vz -> PSD for several stiffness ratios k = ks/kc (thesis Fig. 4-5, 4-6)";
  afm::Panel mag, ph, zk, pz;
  mag.title = "magnitude (solid: reduced model, dashed: full order; dotted line: bending mode)";
  mag.xlabel = ph.xlabel = "frequency (Hz)";
  mag.ylabel = "|PSD / Vz| (dB re 1 V/V)";
  ph.title = "phase";
  ph.ylabel = "phase (deg)";
  mag.logx = ph.logx = true;
  mag.vlines = ph.vlines = {p.bend_f_hz};
  pz.title = "pole-zero map of the first bending mode (black: poles, coloured: zeros per ratio)";
  pz.xlabel = "real part (Hz)";
  pz.ylabel = "imaginary part (Hz)";
  const char* palette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"};

  std::printf("\n  %8s %7s %10s %20s %10s %12s %12s  %s\n", "k", "r", "pole", "zeros", "wz/wp", "DC V/V", "DC nN/V", "structure");
  afm::Series poles;
  poles.label = "poles (all k)";
  poles.markers = true;
  poles.color = "#000000";
  for (size_t i = 0; i < ratios.size(); ++i) {
    const double k = ratios[i];
    auto m = ReduceInContact(p, k);
    if (!m.ok()) {
      std::cerr << "afm contact-frf: " << m.message() << "\n";
      return 1;
    }
    auto full = FullOrderInContactResponse(scanner, p, k, f);
    if (!full.ok()) {
      std::cerr << "afm contact-frf: " << full.message() << "\n";
      return 1;
    }
    char zs[64];
    if (m->zeros_complex)
      std::snprintf(zs, sizeof zs, "%.1f Hz z%.4f", m->zero.f_hz, m->zero.zeta);
    else
      std::snprintf(zs, sizeof zs, "real %.0f, %.0f Hz", m->zero_roots[0].real() / (2 * kPi), m->zero_roots[1].real() / (2 * kPi));
    std::printf("  %8.3g %7.4f %7.1f Hz %20s %10.4f %12.4g %12.4g  %s\n", k, m->r, m->pole.f_hz, zs, m->zero_to_pole_ratio,
                m->dc_gain_V_per_V, m->dc_force_n_per_V * 1e9, Structure(*m).c_str());
    std::vector<cd> red;
    for (double fi : f) red.push_back(m->Response(fi));
    std::vector<double> rm, fm;
    for (const cd& h : red) rm.push_back(20 * std::log10(std::abs(h)));
    for (const cd& h : *full) fm.push_back(20 * std::log10(std::abs(h)));
    const auto rp = PhaseDeg(red), fp = PhaseDeg(*full);
    char buf[48];
    std::snprintf(buf, sizeof buf, "k%g", k);
    for (const char* suffix : {"_reduced_db", "_reduced_deg", "_full_db", "_full_deg"}) header.push_back(buf + std::string(suffix));
    cols.push_back(rm);
    cols.push_back(rp);
    cols.push_back(fm);
    cols.push_back(fp);
    const std::string color = palette[i % 8];
    std::snprintf(buf, sizeof buf, "k = %g", k);
    mag.series.push_back({std::string(buf), f, rm, color, false, false});
    mag.series.push_back({std::string(buf) + " full", f, fm, color, true, false});
    ph.series.push_back({std::string(buf), f, rp, color, false, false});
    ph.series.push_back({std::string(buf) + " full", f, fp, color, true, false});
    afm::Series zser;
    zser.label = std::string(buf) + " zeros";
    zser.markers = true;
    zser.color = color;
    for (const cd& z : m->zero_roots) {
      zser.x.push_back(z.real() / (2 * kPi));
      zser.y.push_back(z.imag() / (2 * kPi));
    }
    pz.series.push_back(zser);
    const double wp = 2 * kPi * m->pole.f_hz, zt = m->pole.zeta;
    if (i == 0)
      for (double sg : {1.0, -1.0}) {
        poles.x.push_back(-zt * wp / (2 * kPi));
        poles.y.push_back(sg * wp * std::sqrt(std::max(0.0, 1 - zt * zt)) / (2 * kPi));
      }
  }
  pz.series.push_back(poles);
  {  // real parts of all zeros are -zeta w_p (b1 / b2 = a1): widen the axis to show the plane
    double lo = -60.0, hi = 20.0;
    for (const auto& s : pz.series)
      for (double x : s.x) {
        lo = std::min(lo, 1.3 * x);
        hi = std::max(hi, 1.3 * x);
      }
    pz.xmin = lo;
    pz.xmax = hi;
  }
  // Zero frequency across ratios.
  zk.title = "zero frequency of the bending pair vs stiffness ratio (line: pole frequency)";
  zk.xlabel = "k = ks / kc";
  zk.ylabel = "frequency (Hz)";
  zk.logx = true;
  zk.hlines = {p.bend_f_hz};
  afm::Series zline;
  zline.label = "zero frequency (complex zeros)";
  std::vector<double> sk, sf, sz, sdc;
  for (int i = 0; i <= 300; ++i) {
    const double k = 0.5 * std::pow(200.0, i / 300.0);
    auto m = ReduceInContact(p, k);
    if (!m.ok()) continue;
    sk.push_back(k);
    sf.push_back(m->zeros_complex ? m->zero.f_hz : NAN);
    sz.push_back(m->zeros_complex ? m->zero.zeta : NAN);
    sdc.push_back(m->dc_gain_V_per_V);
    if (m->zeros_complex) {
      zline.x.push_back(k);
      zline.y.push_back(m->zero.f_hz);
    }
  }
  zk.series.push_back(zline);
  for (double k : ratios) zk.vlines.push_back(k);
  fig.panels = {mag, ph, zk, pz};
  auto st = afm::WriteCsv(out + "/contact_frf.csv", header, cols);
  if (st.ok()) st = afm::WriteCsv(out + "/zeros_vs_ratio.csv", {"k", "zero_hz", "zero_zeta", "dc_gain_v_per_v"}, {sk, sf, sz, sdc});
  if (st.ok()) st = afm::WriteSvg(out + "/contact_frf.svg", fig);
  if (!st.ok()) {
    std::cerr << "afm contact-frf: " << st.message() << "\n";
    return 1;
  }
  std::printf(
      "\n  poles do not move with k (the scanner's ~1 N force capacity dwarfs the contact forces);\n"
      "  the DC force gain tends to kc * z for k >> 1 and to ks * z for k << 1.\n"
      "  The tilt coupling is an effective constant chosen for the thesis's crossover (k = 4) and its\n"
      "  430 Hz rigid-contact zero; see libs/physics/include/afm/physics/incontact.hpp (CAVEAT).\n");
  std::printf("\nwrote %s/{contact_frf.svg, contact_frf.csv, zeros_vs_ratio.csv}\n", out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("contact-frf", "in-contact Vz -> PSD vs stiffness ratio: pole-zero flipping (thesis 4.6, Fig. 4-5/4-6)", Run);
