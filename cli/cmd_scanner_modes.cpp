// `afm scanner-modes`: the piezo tube scanner's modes from the geometry model (thesis 2.3,
// Appendix A) beside the measured ones (Fig. 4-3) and the modal (identified) scanner, with the
// frequency responses from each electrode to the holder outputs (CSV + SVG).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/scanner.hpp"
#include "command.hpp"

namespace {

using namespace afm::physics;
using afm::kPi;

// Distinct mode frequencies of one kind (x/y pairs within 1 % merged), ascending.
std::vector<double> Distinct(const ScannerModal& m, ScannerModeKind kind, int n) {
  std::vector<double> f;
  for (const auto& md : m.modes)
    if (md.kind == kind) f.push_back(md.f_hz);
  std::sort(f.begin(), f.end());
  std::vector<double> out;
  for (double v : f)
    if (out.empty() || v > 1.01 * out.back()) out.push_back(v);
  if (static_cast<int>(out.size()) > n) out.resize(n);
  return out;
}

std::string Hz(double f) {
  char b[32];
  if (f >= 1e4)
    std::snprintf(b, sizeof b, "%.1f kHz", f / 1e3);
  else if (f >= 1e3)
    std::snprintf(b, sizeof b, "%.2f kHz", f / 1e3);
  else
    std::snprintf(b, sizeof b, "%.1f Hz", f);
  return b;
}

void PrintModes(const char* title, const ScannerModal& m) {
  std::printf("\n%s\n", title);
  std::printf("  %-28s %10s %8s %12s %12s %11s %12s\n", "mode", "f", "zeta", "x/Vx+ nm/V", "thy/Vx+ urad", "z/Vz nm/V", "thy/Vz urad");
  for (const auto& md : m.modes)
    std::printf("  %-28s %10s %8.4f %12.4g %12.4g %11.4g %12.4g\n", md.label.c_str(), Hz(md.f_hz).c_str(), md.zeta,
                md.dc_gain(kOutX, kVxPlus) * 1e9, md.dc_gain(kOutThetaY, kVxPlus) * 1e6, md.dc_gain(kOutZ, kVz) * 1e9,
                md.dc_gain(kOutThetaY, kVz) * 1e6);
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("scanner-modes", "[options]");
  a.opt("geometry", "", "scanner geometry JSON (ScannerGeometryParams); default: Appendix A values")
      .opt("modal", "", "modal scanner JSON (ScannerModal); default: the thesis AFM (ScannerModal::ThesisDefault)")
      .opt("compare-mass-scale", "0.1", "factor on m0 and m_sh for the comparison geometry model")
      .opt("fmin", "10", "lowest frequency, Hz")
      .opt("fmax", "50000", "highest frequency, Hz")
      .opt("points", "400", "frequencies (log spaced)")
      .opt("out", "out/scanner-modes", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  double ms, fmin, fmax, pts;
  if (!a.number_ok("compare-mass-scale", ms, 1e-3, 1e3) || !a.number_ok("fmin", fmin, 1e-3, 1e7) || !a.number_ok("fmax", fmax, fmin, 1e7) ||
      !a.number_ok("points", pts, 2, 1e5))
    return 2;
  ScannerGeometryParams gp;
  if (!a.get("geometry").empty()) {
    auto j = afm::ReadJsonFile(a.get("geometry"));
    if (!j.ok()) {
      std::cerr << "afm scanner-modes: " << j.message() << "\n";
      return 1;
    }
    auto p = ScannerGeometryParams::FromJson(*j, "scanner_geometry");
    if (!p.ok()) {
      std::cerr << "afm scanner-modes: " << p.message() << "\n";
      return 1;
    }
    gp = *p;
  }
  ScannerModal modal = ScannerModal::ThesisDefault();
  if (!a.get("modal").empty()) {
    auto j = afm::ReadJsonFile(a.get("modal"));
    if (!j.ok()) {
      std::cerr << "afm scanner-modes: " << j.message() << "\n";
      return 1;
    }
    auto m = ScannerModal::FromJson(*j, "scanner");
    if (!m.ok()) {
      std::cerr << "afm scanner-modes: " << m.message() << "\n";
      return 1;
    }
    modal = *m;
  }
  ScannerGeometryParams gq = gp;
  gq.piezo.end_mass_kg *= ms;
  gq.extension.tip_mass_kg *= ms;
  auto g = BuildScannerGeometry(gp);
  auto gs = BuildScannerGeometry(gq);
  if (!g.ok() || !gs.ok()) {
    std::cerr << "afm scanner-modes: " << (g.ok() ? gs.message() : g.message()) << "\n";
    return 1;
  }
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;

  // ---- cross-section --------------------------------------------------------------------
  const TubeCrossSection& cs = g->section;
  std::printf("piezo tube cross-section (bore offset delta = %.2f, %.2f um)\n", gp.piezo.eccentricity_x_m * 1e6,
              gp.piezo.eccentricity_y_m * 1e6);
  std::printf("  area %.4g mm^2, centroid (%.3f, %.3f) um, I1 %.5g I2 %.5g mm^4, principal axis 1 at %.2f deg\n", cs.area_m2 * 1e6,
              cs.centroid_x_m * 1e6, cs.centroid_y_m * 1e6, cs.i1_m4 * 1e12, cs.i2_m4 * 1e12, cs.principal_angle_rad * 180 / kPi);
  std::printf("  %-5s %14s %14s %12s\n", "elec", "Mx mN m/V", "My mN m/V", "N mN/V");
  for (int j = 0; j < kScannerElectrodes; ++j)
    std::printf("  %-5s %14.6g %14.6g %12.6g\n", ScannerElectrodeName(j), cs.moment_x_per_V[j] * 1e3, cs.moment_y_per_V[j] * 1e3,
                cs.axial_force_per_V[j] * 1e3);
  auto list = [](const std::vector<double>& v) {
    std::string s;
    for (double f : v) s += (s.empty() ? "" : ", ") + Hz(f);
    return s;
  };
  std::printf(
      "uncoupled components (Appendix A masses): piezo axial with m0 [%s]; extension axial with m_sh [%s];\n"
      "  extension lateral with m_sh [%s]; piezo lateral (Ritz, m0) [%s]\n",
      list(g->piezo_axial_uncoupled_hz).c_str(), list(g->extension_axial_uncoupled_hz).c_str(),
      list(g->extension_lateral_uncoupled_hz).c_str(), list(g->piezo_lateral_uncoupled_hz).c_str());

  PrintModes("coupled modes, geometry model (values as loaded):", g->modal);
  char title[96];
  std::snprintf(title, sizeof title, "coupled modes, geometry model with m0 and m_sh x %g:", ms);
  PrintModes(title, gs->modal);

  // ---- predicted vs measured ------------------------------------------------------------
  std::printf("\npredicted vs measured (thesis Fig. 4-3)\n");
  std::printf("  %-14s %12s %22s %26s\n", "mode", "measured", "model (as loaded)", "model (masses x scale)");
  std::vector<std::vector<double>> table(6);  // measured, model, scaled
  for (int kind = 0; kind < 2; ++kind) {
    const auto k = kind == 0 ? ScannerModeKind::kBending : ScannerModeKind::kLongitudinal;
    const auto& meas = kind == 0 ? MeasuredScannerModes::kBendingHz : MeasuredScannerModes::kLongitudinalHz;
    const auto p1 = Distinct(g->modal, k, 3), p2 = Distinct(gs->modal, k, 3);
    for (int i = 0; i < 3; ++i) {
      const double f1 = i < static_cast<int>(p1.size()) ? p1[i] : NAN, f2 = i < static_cast<int>(p2.size()) ? p2[i] : NAN;
      char name[32];
      std::snprintf(name, sizeof name, "%s-%d", kind == 0 ? "bending" : "longitudinal", i + 1);
      std::printf("  %-14s %12s %12s (%+5.0f %%) %14s (%+5.0f %%)\n", name, Hz(meas[i]).c_str(), Hz(f1).c_str(), 100 * (f1 / meas[i] - 1),
                  Hz(f2).c_str(), 100 * (f2 / meas[i] - 1));
      table[0].push_back(kind);
      table[1].push_back(i + 1);
      table[2].push_back(meas[i]);
      table[3].push_back(f1);
      table[4].push_back(f2);
      table[5].push_back(ms);
    }
  }
  const double split = std::fabs(g->modal.modes[1].f_hz - g->modal.modes[0].f_hz);
  std::printf("  x/y split of the first bending pair: %.3g Hz (the unexplained 540 Hz peak is not reproduced)\n", split);

  // ---- static sensitivities --------------------------------------------------------------
  const auto G = g->modal.StaticGain(), Gm = modal.StaticGain();
  auto statics = [&](const char* name, const afm::physics::ScannerGainMatrix& S) {
    const double zc = S(kOutZ, kVz) * kHvAmplifierGain;
    const double range = 2 * 200.0 * (S(kOutX, kVxPlus) - S(kOutX, kVxMinus));
    const double th5 = std::fabs(S(kOutThetaY, kVz) / S(kOutZ, kVz)) * 5e-6;
    std::printf(
        "  %-16s z %7.1f nm per control V (thesis 131) | lateral range %5.1f um at +-200 V (thesis 40) |\n"
        "  %-16s Vz tilt %.3g rad per 5 um of z (thesis 3.3: 2e-5) | 1 mm offset x tilt = %.3g %% of z\n",
        name, zc * 1e9, range * 1e6, "", th5, 1e-3 * th5 / 5e-6 * 100);
  };
  std::printf("\nstatic sensitivities\n");
  statics("geometry model", G);
  statics("modal scanner", Gm);

  std::printf("\n%s", ScannerModelDiscrepancyNote());

  // ---- frequency responses ---------------------------------------------------------------
  std::vector<double> f;
  for (int i = 0; i < static_cast<int>(pts); ++i) f.push_back(fmin * std::pow(fmax / fmin, i / (pts - 1)));
  struct Model {
    std::string name;
    const ScannerModal* m;
  };
  const std::vector<Model> models = {{"geometry", &g->modal}, {"geometry_scaled", &gs->modal}, {"modal", &modal}};
  for (const auto& md : models) {
    std::vector<std::string> header = {"f_hz"};
    std::vector<std::vector<double>> cols = {f};
    for (int j = 0; j < kScannerElectrodes; ++j)
      for (int o = 0; o < kScannerOutputs; ++o) {
        header.push_back(std::string(ScannerElectrodeName(j)) + "->" + ScannerOutputName(o) + "_abs");
        header.push_back(std::string(ScannerElectrodeName(j)) + "->" + ScannerOutputName(o) + "_deg");
        cols.emplace_back();
        cols.emplace_back();
      }
    for (double fi : f) {
      const Eigen::MatrixXcd H = md.m->Response(fi);
      int c = 1;
      for (int j = 0; j < kScannerElectrodes; ++j)
        for (int o = 0; o < kScannerOutputs; ++o) {
          cols[c++].push_back(std::abs(H(o, j)));
          cols[c++].push_back(std::arg(H(o, j)) * 180 / kPi);
        }
    }
    auto st = afm::WriteCsv(out + "/frf_" + md.name + ".csv", header, cols);
    if (!st.ok()) {
      std::cerr << "afm scanner-modes: " << st.message() << "\n";
      return 1;
    }
  }
  {
    std::vector<std::string> header = {"model",
                                       "kind",
                                       "label_index",
                                       "f_hz",
                                       "zeta",
                                       "x_per_vxp_m_per_v",
                                       "thy_per_vxp_rad_per_v",
                                       "z_per_vz_m_per_v",
                                       "thy_per_vz_rad_per_v"};
    std::vector<std::vector<double>> cols(header.size());
    for (size_t mi = 0; mi < models.size(); ++mi) {
      for (size_t i = 0; i < models[mi].m->modes.size(); ++i) {
        const auto& md = models[mi].m->modes[i];
        const double v[] = {double(mi),
                            double(static_cast<int>(md.kind)),
                            double(i),
                            md.f_hz,
                            md.zeta,
                            md.dc_gain(kOutX, kVxPlus),
                            md.dc_gain(kOutThetaY, kVxPlus),
                            md.dc_gain(kOutZ, kVz),
                            md.dc_gain(kOutThetaY, kVz)};
        for (size_t c = 0; c < cols.size(); ++c) cols[c].push_back(v[c]);
      }
    }
    auto st = afm::WriteCsv(out + "/modes.csv", header, cols);
    if (st.ok())
      st = afm::WriteCsv(out + "/predicted_vs_measured.csv",
                         {"kind_0bend_1long", "order", "measured_hz", "model_hz", "model_scaled_hz", "mass_scale"}, table);
    if (!st.ok()) {
      std::cerr << "afm scanner-modes: " << st.message() << "\n";
      return 1;
    }
  }
  afm::Figure fig;
  fig.title = "Scanner frequency responses: geometry model (Appendix A), masses scaled, modal (thesis AFM)";
  struct PanelDef {
    int in, outp;
    const char* title;
    const char* unit;
  };
  const PanelDef defs[] = {{kVxPlus, kOutX, "Vx+ -> x", "|x/Vx+| (m/V)"},
                           {kVxPlus, kOutThetaY, "Vx+ -> theta_y", "|theta_y/Vx+| (rad/V)"},
                           {kVz, kOutZ, "Vz -> z", "|z/Vz| (m/V)"},
                           {kVz, kOutThetaY, "Vz -> theta_y (eccentric coupling, seen by the PSD)", "|theta_y/Vz| (rad/V)"}};
  const char* colors[] = {"#1f77b4", "#2ca02c", "#d62728"};
  for (const auto& d : defs) {
    afm::Panel p;
    p.title = std::string(d.title) + " (dashed lines: measured modes)";
    p.xlabel = "frequency (Hz)";
    p.ylabel = d.unit;
    p.logx = p.logy = true;
    for (size_t mi = 0; mi < models.size(); ++mi) {
      afm::Series s;
      char lab[64];
      std::snprintf(lab, sizeof lab, "geometry, m0 and m_sh x %g", ms);
      s.label = mi == 0   ? (a.get("geometry").empty() ? "geometry, Appendix A" : "geometry, " + a.get("geometry"))
                : mi == 1 ? std::string(lab)
                          : (a.get("modal").empty() ? "modal (thesis default)" : "modal, " + a.get("modal"));
      s.color = colors[mi];
      for (double fi : f) {
        const double v = std::abs(models[mi].m->Response(fi)(d.outp, d.in));
        if (v > 0) {
          s.x.push_back(fi);
          s.y.push_back(v);
        }
      }
      if (!s.x.empty()) p.series.push_back(s);
    }
    const bool longit = d.outp == kOutZ;
    const auto& meas = longit ? MeasuredScannerModes::kLongitudinalHz : MeasuredScannerModes::kBendingHz;
    p.vlines.assign(meas.begin(), meas.end());
    fig.panels.push_back(p);
  }
  auto st = afm::WriteSvg(out + "/scanner_modes.svg", fig);
  if (!st.ok()) {
    std::cerr << "afm scanner-modes: " << st.message() << "\n";
    return 1;
  }
  std::printf(
      "\nwrote %s/{scanner_modes.svg, modes.csv, predicted_vs_measured.csv, frf_geometry.csv, "
      "frf_geometry_scaled.csv, frf_modal.csv}\n",
      out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("scanner-modes", "piezo tube scanner modes: geometry model vs measured, FRFs (thesis 2.3, 4.5)", Run);
