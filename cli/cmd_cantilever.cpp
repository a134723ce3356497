// `afm cantilever`: the built-in cantilevers (thesis 2.4, 4.3, App. A, Ch. 3) with their
// Euler-Bernoulli modes, static stiffness in both modulus conventions (plate E/(1-v^2), plain E),
// optical-lever slope factors, torsion and thermal noise; CSV tables and an SVG of the mode shapes
// and the thermal deflection spectrum of one cantilever.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/cantilever.hpp"
#include "afm/physics/noise.hpp"
#include "command.hpp"

namespace {

using namespace afm;
using namespace afm::physics;

struct Row {
  CantileverParams p;
  Cantilever c, plain, plate;
};

Result<Row> Build(const CantileverParams& p) {
  auto c = Cantilever::Create(p);
  if (!c.ok()) return c.status();
  CantileverParams a = p, b = p;
  a.convention = ModulusConvention::kPlain;
  b.convention = ModulusConvention::kPlate;
  auto ca = Cantilever::Create(a), cb = Cantilever::Create(b);
  if (!ca.ok()) return ca.status();
  if (!cb.ok()) return cb.status();
  return Row{p, *c, *ca, *cb};
}

int Run(const std::vector<std::string>& argv) {
  cli::Args a("cantilever", "[options]");
  a.opt("modes", "3", "flexural modes per cantilever")
      .opt("temperature-k", "295", "temperature for the thermal noise, K")
      .opt("shape", "appendix_a", "cantilever whose mode shapes and thermal spectrum are plotted (a built-in name)")
      .opt("json", "", "extra cantilever JSON file (CantileverParams) added to the table (and plotted if --shape custom)")
      .opt("out", "out/cantilever", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  double modes_d, T;
  if (!a.number_ok("modes", modes_d, 1, 50) || !a.number_ok("temperature-k", T, 0.001, 2000)) return 2;
  const int modes = static_cast<int>(modes_d);
  std::vector<CantileverParams> list;
  for (const auto& n : BuiltInCantileverNames()) {
    CantileverParams p = *BuiltInCantilever(n);
    p.modes = modes;
    list.push_back(p);
  }
  if (!a.get("json").empty()) {
    auto j = ReadJsonFile(a.get("json"));
    if (!j.ok()) {
      std::cerr << "afm cantilever: " << j.message() << "\n";
      return 1;
    }
    auto p = CantileverParams::FromJson(*j, "cantilever");
    if (!p.ok()) {
      std::cerr << "afm cantilever: " << p.message() << "\n";
      return 1;
    }
    CantileverParams q = *p;
    if (q.name == "appendix_a") q.name = "custom";
    list.push_back(q);
  }
  std::vector<Row> rows;
  for (const auto& p : list) {
    auto r = Build(p);
    if (!r.ok()) {
      std::cerr << "afm cantilever: " << p.name << ": " << r.message() << "\n";
      return 1;
    }
    rows.push_back(*r);
  }
  const std::string out = a.get("out");
  if (!cli::EnsureDir(out)) return 1;

  // ---- table -------------------------------------------------------------------------------
  std::printf("cantilevers (plate modulus E/(1-v^2) is the default convention; 'plain' uses E)\n");
  std::printf("%-19s %-15s %-7s %9s %9s %9s %9s %9s %9s %7s %7s %9s %8s %8s\n", "name", "L x w x t um", "conv", "f1 kHz", "f1 plain",
              "f1 plate", "kc N/m", "kc plain", "kc plate", "k1/kc", "zeta1", "ft1 kHz", "zth A", "zth1 A");
  std::ofstream csv(out + "/cantilevers.csv");
  csv << "name,length_um,width_um,thickness_um,convention,given,f1_hz,f1_plain_hz,f1_plate_hz,kc_n_per_m,"
         "kc_plain_n_per_m,kc_plate_n_per_m,k1_n_per_m,zeta1,static_slope_per_deflection_per_m,"
         "mode1_slope_per_deflection_per_m,torsion_f1_hz,twist_stiffness_n_m_per_rad,thermal_rms_m,"
         "thermal_rms_mode1_m";
  for (int i = 1; i <= modes; ++i) csv << ",f" << i << "_hz";
  csv << "\n";
  for (const Row& r : rows) {
    const auto& m = r.c.flexural_modes();
    const bool given = r.p.given_f1_hz > 0;
    char dims[96];
    std::snprintf(dims, sizeof dims, "%gx%gx%g", r.p.length_m * 1e6, r.p.width_m * 1e6, r.p.thickness_m * 1e6);
    const char* conv = given ? "given" : r.p.convention == ModulusConvention::kPlate ? "plate" : "plain";
    std::printf("%-19s %-15s %-7s %9.4g %9.4g %9.4g %9.4g %9.4g %9.4g %7.4f %7.4f %9.4g %8.2f %8.2f\n", r.p.name.c_str(), dims, conv,
                m[0].f_hz / 1e3, r.plain.flexural_modes()[0].f_hz / 1e3, r.plate.flexural_modes()[0].f_hz / 1e3,
                r.c.static_stiffness_n_per_m(), r.plain.static_stiffness_n_per_m(), r.plate.static_stiffness_n_per_m(),
                m[0].modal_stiffness_n_per_m / r.c.static_stiffness_n_per_m(), m[0].zeta, r.c.Torsion(1).f_hz / 1e3,
                r.c.ThermalDeflectionRms(T) / kAngstrom, r.c.ModeThermalRms(0, T) / kAngstrom);
    csv << r.p.name << "," << r.p.length_m * 1e6 << "," << r.p.width_m * 1e6 << "," << r.p.thickness_m * 1e6 << "," << conv << ","
        << (given ? 1 : 0) << "," << m[0].f_hz << "," << r.plain.flexural_modes()[0].f_hz << "," << r.plate.flexural_modes()[0].f_hz << ","
        << r.c.static_stiffness_n_per_m() << "," << r.plain.static_stiffness_n_per_m() << "," << r.plate.static_stiffness_n_per_m() << ","
        << m[0].modal_stiffness_n_per_m << "," << m[0].zeta << "," << r.c.StaticSlopePerDeflection() << ","
        << r.c.ModalSlopePerDeflection(0) << "," << r.c.Torsion(1).f_hz << "," << r.c.twist_stiffness_n_m_per_rad() << ","
        << r.c.ThermalDeflectionRms(T) << "," << r.c.ModeThermalRms(0, T);
    for (const auto& md : m) csv << "," << md.f_hz;
    csv << "\n";
  }
  csv.close();
  std::printf(
      "(given: f1 and kc are inputs - the intro's Si3N4 13 kHz / 0.2 N/m; its geometry is assumed and only\n"
      " sets slope and torsion. zth: thermal RMS sqrt(kB T/kc) at %.0f K; zth1: mode 1 alone, sqrt(kB T/k1).)\n",
      T);
  for (const Row& r : rows) {
    std::printf("  %-19s modes:", r.p.name.c_str());
    for (const auto& md : r.c.flexural_modes()) std::printf(" %.4g Hz (bL %.4f)", md.f_hz, md.beta_l);
    std::printf("\n");
  }
  const Row& A = rows[0];
  const double L = A.p.length_m;
  std::printf("Appendix A: f1 %.2f kHz / kc %.4f N/m (plate), %.2f kHz / %.4f N/m (plain); thesis 11.5/0.038, 11.0/0.0345\n",
              A.plate.flexural_modes()[0].f_hz / 1e3, A.plate.static_stiffness_n_per_m(), A.plain.flexural_modes()[0].f_hz / 1e3,
              A.plain.static_stiffness_n_per_m());
  std::printf("optical lever: slope per tip deflection %.4f/L static, %.4f/L mode 1\n", A.c.StaticSlopePerDeflection() * L,
              A.c.ModalSlopePerDeflection(0) * L);
  for (const Row& r : rows)
    if (r.p.name == "piezoresistive_ch3") {
      CantileverParams q = r.p;
      q.modes = 10;
      const Cantilever pz = *Cantilever::Create(q);
      const auto h = pz.StateSpace().Response(std::complex<double>(0, TwoPi(200.0)));
      std::printf(
          "Ch. 3 accelerometer cantilever: f_c %.1f Hz (thesis 785), tip/scanner displacement at 200 Hz %.4f "
          "(thesis 0.1)\n",
          pz.flexural_modes()[0].f_hz, std::abs(h(cantilever_io::kDeflection, cantilever_io::kBaseDisplacement)));
    }

  // ---- mode shapes and thermal spectrum of one cantilever ------------------------------------
  const Row* sel = nullptr;
  for (const Row& r : rows)
    if (r.p.name == a.get("shape")) sel = &r;
  if (!sel) {
    std::cerr << "afm cantilever: --shape " << a.get("shape") << " is not in the table\n";
    return 2;
  }
  const Cantilever& c = sel->c;
  std::vector<std::string> hdr = {"xi"};
  std::vector<std::vector<double>> cols(1);
  Figure fig;
  fig.title = "cantilever " + sel->p.name;
  Panel shapes;
  shapes.title = "tip-normalised mode shapes phi_i(x/L)";
  shapes.xlabel = "x / L";
  shapes.ylabel = "phi_i";
  for (int i = 0; i < c.modes(); ++i) {
    hdr.push_back("phi" + std::to_string(i + 1));
    cols.emplace_back();
  }
  const int N = 201;
  for (int k = 0; k < N; ++k) {
    const double xi = static_cast<double>(k) / (N - 1);
    cols[0].push_back(xi);
    for (int i = 0; i < c.modes(); ++i) cols[i + 1].push_back(c.shape(i).Phi(xi));
  }
  for (int i = 0; i < c.modes(); ++i) {
    char lab[64];
    std::snprintf(lab, sizeof lab, "mode %d, %.4g kHz", i + 1, c.flexural_modes()[i].f_hz / 1e3);
    shapes.series.push_back(Series{lab, cols[0], cols[i + 1], ""});
  }
  fig.panels.push_back(shapes);
  auto st = WriteCsv(out + "/mode_shapes_" + sel->p.name + ".csv", hdr, cols);
  if (!st.ok()) {
    std::cerr << "afm cantilever: " << st.message() << "\n";
    return 1;
  }

  // Thermal deflection spectrum at the probe: sum_i |H_i(f)|^2 4 kB T C_ii (independent modal forces).
  const signal::StateSpace ss = c.StateSpace();
  const signal::Mat C = c.DampingMatrix();
  std::vector<double> f, asd, asd1;
  const double f1 = c.flexural_modes()[0].f_hz;
  const int nf = 4000;
  for (int k = 0; k < nf; ++k) {
    const double fk = f1 * 1e-2 * std::pow(10.0, 4.0 * k / (nf - 1.0));
    const auto H = ss.Response(std::complex<double>(0, TwoPi(fk)));
    double s = 0, s1 = 0;
    for (int i = 0; i < c.modes(); ++i) {
      const double term = std::norm(H(cantilever_io::kDeflection, cantilever_io::kModalForce0 + i)) * 4 * kBoltzmann * T * C(i, i);
      s += term;
      if (i == 0) s1 = term;
    }
    f.push_back(fk);
    asd.push_back(std::sqrt(s) * 1e15);  // fm/sqrt(Hz)
    asd1.push_back(std::sqrt(s1) * 1e15);
  }
  Panel th;
  th.title = "thermal deflection noise at the probe";
  th.xlabel = "frequency, Hz";
  th.ylabel = "fm / sqrt(Hz)";
  th.logx = th.logy = true;
  th.series.push_back(Series{"all modes", f, asd, ""});
  th.series.push_back(Series{"mode 1 only", f, asd1, "", true});
  fig.panels.push_back(th);
  st = WriteCsv(out + "/thermal_asd_" + sel->p.name + ".csv", {"f_hz", "asd_fm_per_rthz", "asd_mode1_fm_per_rthz"}, {f, asd, asd1});
  if (!st.ok()) {
    std::cerr << "afm cantilever: " << st.message() << "\n";
    return 1;
  }
  st = WriteSvg(out + "/cantilever_" + sel->p.name + ".svg", fig);
  if (!st.ok()) {
    std::cerr << "afm cantilever: " << st.message() << "\n";
    return 1;
  }
  // Check of the spectrum: its integral vs kB T sum 1/k_i.
  double var = 0;
  for (size_t k = 1; k < f.size(); ++k) var += 0.5 * (std::pow(asd[k] * 1e-15, 2) + std::pow(asd[k - 1] * 1e-15, 2)) * (f[k] - f[k - 1]);
  std::printf("%s: thermal spectrum integral (f1/100 .. 100 f1) %.3g m RMS vs kB T sum 1/k_i %.3g m\n", sel->p.name.c_str(), std::sqrt(var),
              std::sqrt(kBoltzmann * T * c.ModalStaticCompliance()));
  std::printf("wrote %s/cantilevers.csv, mode_shapes_%s.csv, thermal_asd_%s.csv, cantilever_%s.svg\n", out.c_str(), sel->p.name.c_str(),
              sel->p.name.c_str(), sel->p.name.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("cantilever", "built-in cantilevers: modes, stiffness (both conventions), thermal noise", Run);
