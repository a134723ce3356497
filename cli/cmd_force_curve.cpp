// `afm force-curve`: probe-sample forces of thesis 2.2 for one tip-sample pair (defaults: the
// Fig. 4-1 values) - (a) the composite force-separation curve (Maugis-Dugdale in contact, van
// der Waals out of contact) for several lambda, non-dimensional and dimensional (Fig. 4-1);
// (b) the quasi-static approach/retract curve of a cantilever with its pull-in and pull-off
// jumps (Fig. 4-2); (c) zero-deformation / pull-off force ratio against lambda (Fig. 6-2);
// (d) contact radius against force (Fig. 6-3). CSV + SVG per figure, summary on stdout.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/contact.hpp"
#include "command.hpp"

namespace {

using namespace afm::physics;

const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#e377c2"};

afm::Panel MakePanel(const std::string& title, const std::string& xlabel, const std::string& ylabel) {
  afm::Panel p;
  p.title = title;
  p.xlabel = xlabel;
  p.ylabel = ylabel;
  return p;
}

afm::Series MakeSeries(const std::string& label, const std::string& color, bool dashed = false, bool markers = false) {
  return afm::Series{label, {}, {}, color, dashed, markers};
}

bool ParseList(const std::string& s, std::vector<double>* out) {
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0') return false;
    out->push_back(v);
  }
  return !out->empty();
}

// MD curve for one lambda, A from 0 up to P = p_max (dense near A = 0).
struct NdCurve {
  std::vector<double> A, P, D;
  std::vector<int> stable;  // 1: displacement-stable contact branch (A >= loss_A)
};

NdCurve MdCurve(double lambda, const MdKeyPoints& kp, double p_max, int n) {
  double A_hi = std::max(2.0, std::cbrt(std::max(p_max, 0.0)) + 2.0);
  while (MaugisDugdale::SolveNd(lambda, A_hi).P < p_max) A_hi *= 1.5;
  NdCurve c;
  for (int i = 0; i <= n; ++i) {
    const double A = A_hi * std::pow(double(i) / n, 2);
    const MdPoint q = MaugisDugdale::SolveNd(lambda, A);
    if (q.P > p_max) break;
    c.A.push_back(A);
    c.P.push_back(q.P);
    c.D.push_back(q.D);
    c.stable.push_back(A >= kp.loss_A ? 1 : 0);
  }
  return c;
}

int Fail(const std::string& msg) {
  std::cerr << "afm force-curve: " << msg << "\n";
  return 1;
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("force-curve", "[options]");
  a.opt("tip-radius-nm", "20", "tip radius R1, nm")
      .opt("sample-radius-nm", "inf", "sample radius R2, nm (inf = flat)")
      .opt("tip-modulus-gpa", "169", "tip Young's modulus E1, GPa")
      .opt("sample-modulus-gpa", "6", "sample Young's modulus E2, GPa (thesis 4.6.2: glass 0.06, PDMS 0.0025)")
      .opt("tip-poisson", "0.3", "tip Poisson ratio v1")
      .opt("sample-poisson", "0.27", "sample Poisson ratio v2")
      .opt("work-of-adhesion", "0.1", "Dupre work of adhesion w, J/m^2")
      .opt("dugdale-stress-mpa", "500", "Dugdale stress sigma0, MPa")
      .opt("hamaker", "1e-19", "Hamaker constant H, J")
      .opt("model", "maugis_dugdale", "force law of the cantilever curve (b): maugis_dugdale, dmt or hertz")
      .opt("kc", "0.038", "cantilever stiffness, N/m (Appendix A cantilever)")
      .opt("start-gap-nm", "20", "approach starts at base position z = -gap, nm")
      .opt("max-force-nn", "20", "approach turns into retract at this force, nN")
      .opt("points", "2000", "samples per direction of the cantilever curve")
      .opt("lambdas", "0.1,0.3,1,3,10", "extra Maugis lambda values for (a) and (d) (sigma0 scaled)")
      .opt("out", "out/force-curve", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  double r1, r2, e1, e2, v1, v2, w, s0, H, kc, gap, fmax, pts;
  if (!a.number_ok("tip-radius-nm", r1, 1e-3, 1e6) || !a.number_ok("sample-radius-nm", r2, 1e-3, INFINITY) ||
      !a.number_ok("tip-modulus-gpa", e1, 1e-9, INFINITY) || !a.number_ok("sample-modulus-gpa", e2, 1e-9, INFINITY) ||
      !a.number_ok("tip-poisson", v1, -0.999, 0.5) || !a.number_ok("sample-poisson", v2, -0.999, 0.5) ||
      !a.number_ok("work-of-adhesion", w, 1e-9, 10) || !a.number_ok("dugdale-stress-mpa", s0, 1e-9, 1e6) ||
      !a.number_ok("hamaker", H, 1e-30, 1e-16) || !a.number_ok("kc", kc, 1e-9, 1e3) || !a.number_ok("start-gap-nm", gap, 1e-3, 1e4) ||
      !a.number_ok("max-force-nn", fmax, 1e-6, 1e6) || !a.number_ok("points", pts, 10, 1e6))
    return 2;
  std::vector<double> lambdas;
  if (!ParseList(a.get("lambdas"), &lambdas)) return Fail("--lambdas must be a comma-separated list of numbers");
  for (double l : lambdas)
    if (!(l >= MaugisDugdale::kMinLambda && l <= MaugisDugdale::kMaxLambda))
      return Fail("--lambdas: " + std::to_string(l) + " outside [1e-3, 1e4]");
  const std::string model = a.get("model");
  if (model != "maugis_dugdale" && model != "dmt" && model != "hertz") return Fail("--model must be maugis_dugdale, dmt or hertz");

  MaugisDugdaleParams mp;
  mp.tip_radius_m = r1 * 1e-9;
  mp.sample_radius_m = r2 * 1e-9;
  mp.tip_modulus_pa = e1 * 1e9;
  mp.sample_modulus_pa = e2 * 1e9;
  mp.tip_poisson = v1;
  mp.sample_poisson = v2;
  mp.work_of_adhesion_j_per_m2 = w;
  mp.dugdale_stress_pa = s0 * 1e6;
  mp.hamaker_j = H;
  auto mdr = MaugisDugdale::Create(mp);
  if (!mdr.ok()) return Fail(mdr.message());
  const MaugisDugdale& md = *mdr;
  const double lam0 = md.lambda(), fs = md.force_scale_n(), as = md.radius_scale_m(), ds = md.delta_scale_m();
  const MdKeyPointsSi k = md.KeyPoints();

  ContactLawParams lp;
  lp.material = mp;
  auto mdlaw = ContactLaw::Create(lp);
  if (!mdlaw.ok()) return Fail(mdlaw.message());
  lp.model = model == "dmt" ? ContactModel::kDmt : model == "hertz" ? ContactModel::kHertz : ContactModel::kMaugisDugdale;
  auto law = lp.model == ContactModel::kMaugisDugdale ? mdlaw : ContactLaw::Create(lp);
  if (!law.ok()) return Fail(law.message());
  ForceCurveParams fp;
  fp.kc_n_per_m = kc;
  fp.start_gap_m = gap * 1e-9;
  fp.max_force_n = fmax * 1e-9;
  fp.points = static_cast<int>(pts);
  auto fcr = ComputeForceCurve(*law, fp);
  if (!fcr.ok()) return Fail(fcr.message());
  const ForceCurveResult& fc = *fcr;
  // The Fig. 4-1 instability points belong to the MD law; recompute them if (b) used another.
  auto fc_md = lp.model == ContactModel::kMaugisDugdale ? fcr : ComputeForceCurve(*mdlaw, fp);

  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;

  // ---- summary ------------------------------------------------------------------------------
  std::printf("tip-sample pair: R = %.4g nm, E* = %.4g GPa, K = %.4g GPa, w = %.4g J/m^2, sigma0 = %.4g MPa, H = %.3g J\n",
              mp.ReducedRadius() * 1e9, mp.ReducedModulus() / 1e9, mp.K() / 1e9, w, s0, H);
  std::printf("Maugis lambda = %.4f   scales: force pi w R = %.4g nN, radius %.4g nm, indentation %.4g nm\n", lam0, fs * 1e9, as * 1e9,
              ds * 1e9);
  std::printf("pull-off force (load-controlled, min F): %.4f nN = %.4f pi w R at a = %.3f nm, delta = %.4f nm\n", k.pull_off_force_n * 1e9,
              k.pull_off_force_n / fs, k.pull_off_radius_m * 1e9, k.pull_off_delta_m * 1e9);
  std::printf(
      "point of contact (A -> 0): delta = %.4f nm, F = %.4f nN; branch end (fixed-grip loss): delta = %.4f nm, "
      "F = %.4f nN, a = %.3f nm\n",
      k.contact_delta_m * 1e9, k.contact_force_n * 1e9, k.loss_delta_m * 1e9, k.loss_force_n * 1e9, k.loss_radius_m * 1e9);
  std::printf("zero-deformation force: %.4f nN (a = %.3f nm), ratio to pull-off %.4f\n", k.zero_def_force_n * 1e9,
              k.zero_def_radius_m * 1e9, k.zero_def_ratio);
  std::printf("vdW offset s0 = %.4f nm; MD table error %.2e of |pull-off| (max at interval midpoints)\n", mdlaw->vdw_offset_m() * 1e9,
              mdlaw->table_max_force_error_n() / std::abs(mdlaw->pull_off_force_n()));
  std::printf("cantilever curve (%s, kc = %g N/m):\n", model.c_str(), kc);
  auto pj = [](const char* name, const ForceCurveJump& j) {
    std::printf("  %-8s z = %9.3f nm (%s): delta %.4f -> %.4f nm, force %.4f -> %.4f nN, deflection %.3f -> %.3f nm\n", name, j.z_m * 1e9,
                j.instability ? "gradient = kc" : "contact-state change", j.delta_before_m * 1e9, j.delta_after_m * 1e9,
                j.force_before_n * 1e9, j.force_after_n * 1e9, j.deflection_before_m * 1e9, j.deflection_after_m * 1e9);
  };
  pj("pull-in", fc.pull_in);
  pj("pull-off", fc.pull_off);
  std::printf("  pull-off force %.4f nN; hysteresis %.3f nm in z, %.4g J per cycle; turn-around z = %.3f nm\n", fc.pull_off_force_n * 1e9,
              fc.hysteresis_z_m * 1e9, fc.hysteresis_energy_j, fc.turn_z_m * 1e9);

  // ---- (a) Fig. 4-1: force-separation ------------------------------------------------------
  std::vector<double> lam_all = {lam0};
  for (double l : lambdas)
    if (std::abs(l - lam0) > 1e-6 * lam0) lam_all.push_back(l);
  // vdW branch in non-dimensional form: P = -h / (d0 + D0 - D)^2, h = H R/(6 F_s d_s^2), the same
  // for every lambda at fixed scales; d0 = sqrt(h/|P0|).
  const double hnd = H * mp.ReducedRadius() / (6.0 * fs * ds * ds);
  std::vector<std::vector<double>> cols(7);  // lambda, A, P, D, branch, F_nN, delta_nm
  afm::Panel pa = MakePanel("non-dimensional: P = F/(pi w R) vs D (Maugis scales); dashed: fixed-grip unstable part",
                            "D = delta (K^2/(pi^2 w^2 R))^(1/3)  (negative = gap)", "P");
  afm::Panel pb =
      MakePanel("dimensional (these scales); markers: instability points for kc", "delta, nm  (negative = gap)", "force on tip, nN");
  pa.xmin = -3;
  pa.xmax = 3;
  pa.ymin = -2.2;
  pa.ymax = 3;
  pb.xmin = -3 * ds * 1e9;
  pb.xmax = 3 * ds * 1e9;
  pb.ymin = -2.2 * fs * 1e9;
  pb.ymax = 3 * fs * 1e9;
  for (size_t li = 0; li < lam_all.size(); ++li) {
    const double lam = lam_all[li];
    const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(lam);
    const NdCurve c = MdCurve(lam, kp, 3.5, 600);
    const std::string color = kColors[li % 8];
    char lab[64];
    std::snprintf(lab, sizeof lab, "lambda %.3g%s", lam, li == 0 ? " (these parameters)" : "");
    afm::Series st = MakeSeries(lab, color), un = MakeSeries("", color, true), vw = MakeSeries("", color, true);
    afm::Series st2 = st, un2 = un, vw2 = vw;
    for (size_t i = 0; i < c.A.size(); ++i) {
      afm::Series& s = c.stable[i] ? st : un;
      afm::Series& s2 = c.stable[i] ? st2 : un2;
      s.x.push_back(c.D[i]);
      s.y.push_back(c.P[i]);
      s2.x.push_back(c.D[i] * ds * 1e9);
      s2.y.push_back(c.P[i] * fs * 1e9);
      const double row[7] = {lam, c.A[i], c.P[i], c.D[i], double(c.stable[i]), c.P[i] * fs * 1e9, c.D[i] * ds * 1e9};
      for (int j = 0; j < 7; ++j) cols[j].push_back(row[j]);
    }
    // Unstable part joins the stable one at loss_A.
    if (!un.x.empty() && !st.x.empty()) {
      un.x.push_back(st.x.front());
      un.y.push_back(st.y.front());
      un2.x.push_back(st2.x.front());
      un2.y.push_back(st2.y.front());
    }
    const double d0 = std::sqrt(hnd / std::abs(kp.contact_P));
    for (int i = 0; i <= 200; ++i) {
      const double D = kp.contact_D - 3.5 * i / 200.0;
      const double q = d0 + kp.contact_D - D;
      const double P = -hnd / (q * q);
      vw.x.push_back(D);
      vw.y.push_back(P);
      vw2.x.push_back(D * ds * 1e9);
      vw2.y.push_back(P * fs * 1e9);
      const double row[7] = {lam, 0.0, P, D, -1.0, P * fs * 1e9, D * ds * 1e9};
      for (int j = 0; j < 7; ++j) cols[j].push_back(row[j]);
    }
    vw.dashed = false;
    vw2.dashed = false;
    pa.series.push_back(st);
    if (!un.x.empty()) pa.series.push_back(un);
    pa.series.push_back(vw);
    pb.series.push_back(st2);
    if (!un2.x.empty()) pb.series.push_back(un2);
    pb.series.push_back(vw2);
  }
  if (fc_md.ok()) {
    afm::Series mk = MakeSeries("pull-in / pull-off points (kc)", "#000000", false, true);
    afm::Series mkn = mk;
    for (const ForceCurveJump* j : {&fc_md->pull_in, &fc_md->pull_off}) {
      mk.x.push_back(j->delta_before_m * 1e9);
      mk.y.push_back(j->force_before_n * 1e9);
      mkn.x.push_back(j->delta_before_m / ds);
      mkn.y.push_back(j->force_before_n / fs);
    }
    pa.series.push_back(mkn);
    pb.series.push_back(mk);
  }
  pa.hlines = {0.0};
  pb.hlines = {0.0};
  afm::Figure f41{"Fig. 4-1: quasi-static force-separation curve (Maugis-Dugdale + van der Waals)", {pa, pb}};
  auto st = afm::WriteCsv(out + "/fig4-1_force_separation.csv",
                          {"lambda", "A", "P", "D", "branch(1 stable,0 unstable,-1 vdW)", "force_nN", "delta_nm"}, cols);
  if (!st.ok()) return Fail(st.message());
  st = afm::WriteSvg(out + "/fig4-1_force_separation.svg", f41);
  if (!st.ok()) return Fail(st.message());

  // ---- (b) Fig. 4-2: cantilever approach / retract --------------------------------------------
  {
    std::vector<std::vector<double>> c(6);
    afm::Series ap = MakeSeries("approach", "#1f77b4"), re = MakeSeries("retract", "#d62728");
    for (int dir = 0; dir < 2; ++dir) {
      const ForceCurveBranch& b = dir == 0 ? fc.approach : fc.retract;
      afm::Series& s = dir == 0 ? ap : re;
      for (size_t i = 0; i < b.z_m.size(); ++i) {
        const double row[6] = {double(dir),        b.z_m[i] * 1e9,     b.deflection_m[i] * 1e9,
                               b.force_n[i] * 1e9, b.delta_m[i] * 1e9, double(b.in_contact[i])};
        for (int j = 0; j < 6; ++j) c[j].push_back(row[j]);
        s.x.push_back(b.z_m[i] * 1e9);
        s.y.push_back(b.force_n[i] * 1e9);
      }
    }
    afm::Panel p1 = MakePanel("cantilever force (= kc x deflection) vs base position; kc = " + a.get("kc") + " N/m, " + model,
                              "base position z, nm (towards the sample)", "force on tip, nN");
    p1.series = {ap, re};
    p1.vlines = {fc.pull_in.z_m * 1e9, fc.pull_off.z_m * 1e9};
    p1.hlines = {0.0};
    afm::Panel p2 = p1;
    p2.title = "zoom on the pull-in jump";
    const double zc = fc.pull_in.z_m * 1e9;
    p2.xmin = zc - 10;
    p2.xmax = zc + 10;
    double lo = 0, hi = 0;
    for (const auto& s : p1.series)
      for (size_t i = 0; i < s.x.size(); ++i)
        if (s.x[i] >= p2.xmin && s.x[i] <= p2.xmax) {
          lo = std::min(lo, s.y[i]);
          hi = std::max(hi, s.y[i]);
        }
    p2.ymin = lo - 0.1 * (hi - lo + 1e-3);
    p2.ymax = hi + 0.1 * (hi - lo + 1e-3);
    p2.vlines = {zc};
    afm::Figure f42{"Fig. 4-2: quasi-static approach / retract with pull-in and pull-off jumps", {p1, p2}};
    st = afm::WriteCsv(out + "/fig4-2_force_curve.csv",
                       {"direction(0 approach,1 retract)", "z_nm", "deflection_nm", "force_nN", "delta_nm", "in_contact"}, c);
    if (!st.ok()) return Fail(st.message());
    st = afm::WriteSvg(out + "/fig4-2_force_curve.svg", f42);
    if (!st.ok()) return Fail(st.message());
  }

  // ---- (c) Fig. 6-2: zero-deformation / pull-off ratio ---------------------------------------
  {
    std::vector<std::vector<double>> c(7);
    afm::Series r = MakeSeries("zero-deformation / pull-off", "#1f77b4"), po = MakeSeries("pull-off P", "#d62728"),
                zd = MakeSeries("zero-deformation P", "#2ca02c"), fg = MakeSeries("fixed-grip loss P", "#9467bd", true);
    for (int i = 0; i <= 60; ++i) {
      const double lam = std::pow(10.0, -3.0 + 6.0 * i / 60.0);
      const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(lam);
      const double row[7] = {lam, kp.pull_off_P, kp.zero_def_P, kp.zero_def_ratio, kp.loss_P, kp.loss_D, kp.contact_D};
      for (int j = 0; j < 7; ++j) c[j].push_back(row[j]);
      r.x.push_back(lam);
      r.y.push_back(kp.zero_def_ratio);
      po.x.push_back(lam);
      po.y.push_back(kp.pull_off_P);
      zd.x.push_back(lam);
      zd.y.push_back(kp.zero_def_P);
      fg.x.push_back(lam);
      fg.y.push_back(kp.loss_P);
    }
    afm::Panel p1 = MakePanel("ratio of zero-deformation force to pull-off force", "Maugis lambda", "ratio");
    p1.logx = true;
    p1.series = {r};
    p1.hlines = {0.89, 8.0 / 9.0};
    p1.vlines = {0.1, lam0};
    afm::Panel p2 = MakePanel("non-dimensional forces (JKR: -1.5, -4/3, -5/6; DMT: -2)", "Maugis lambda", "P = F/(pi w R)");
    p2.logx = true;
    p2.series = {po, zd, fg};
    p2.vlines = {lam0};
    afm::Figure f62{"Fig. 6-2: zero-deformation force / pull-off force vs lambda", {p1, p2}};
    st = afm::WriteCsv(out + "/fig6-2_zero_deformation_ratio.csv",
                       {"lambda", "pull_off_P", "zero_def_P", "ratio", "loss_P", "loss_D", "contact_D"}, c);
    if (!st.ok()) return Fail(st.message());
    st = afm::WriteSvg(out + "/fig6-2_zero_deformation_ratio.svg", f62);
    if (!st.ok()) return Fail(st.message());
  }

  // ---- (d) Fig. 6-3: contact radius vs force -------------------------------------------------
  {
    std::vector<std::vector<double>> c(6);  // lambda, P, A, force_nN, radius_nm, stable
    afm::Panel p1 = MakePanel("non-dimensional contact radius A vs force P (dashed: fixed-grip unstable part)", "P = F/(pi w R)",
                              "A = a (K/(pi w R^2))^(1/3)");
    afm::Panel p2 =
        MakePanel("these parameters: tabulated law (markers) over the direct solution", "force on tip, nN", "contact radius, nm");
    for (size_t li = 0; li < lam_all.size(); ++li) {
      const double lam = lam_all[li];
      const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(lam);
      const NdCurve cv = MdCurve(lam, kp, 6.0, 600);
      char lab[64];
      std::snprintf(lab, sizeof lab, "lambda %.3g", lam);
      afm::Series s = MakeSeries(lab, kColors[li % 8]), u = MakeSeries("", kColors[li % 8], true);
      for (size_t i = 0; i < cv.A.size(); ++i) {
        (cv.stable[i] ? s : u).x.push_back(cv.P[i]);
        (cv.stable[i] ? s : u).y.push_back(cv.A[i]);
        const double row[6] = {lam, cv.P[i], cv.A[i], cv.P[i] * fs * 1e9, cv.A[i] * as * 1e9, double(cv.stable[i])};
        for (int j = 0; j < 6; ++j) c[j].push_back(row[j]);
      }
      if (!u.x.empty() && !s.x.empty()) {
        u.x.push_back(s.x.front());
        u.y.push_back(s.y.front());
      }
      p1.series.push_back(s);
      if (!u.x.empty()) p1.series.push_back(u);
      if (li == 0) {
        afm::Series d = MakeSeries("direct MD", kColors[0]);
        for (size_t i = 0; i < cv.A.size(); ++i)
          if (cv.stable[i]) {
            d.x.push_back(cv.P[i] * fs * 1e9);
            d.y.push_back(cv.A[i] * as * 1e9);
          }
        afm::Series t = MakeSeries("ContactLaw table", "#000000", false, true);
        const double lo = mdlaw->loss_delta_m(), hi = mdlaw->loss_delta_m() + 6.0 * ds;
        for (int i = 0; i <= 60; ++i) {
          const ContactForce cf = mdlaw->EvaluateBranch(lo + (hi - lo) * std::pow(i / 60.0, 2), true);
          if (cf.force_n > 6.0 * fs) break;
          t.x.push_back(cf.force_n * 1e9);
          t.y.push_back(cf.contact_radius_m * 1e9);
        }
        p2.series = {d, t};
      }
    }
    p1.vlines = {0.0};
    p2.vlines = {0.0};
    afm::Figure f63{"Fig. 6-3: contact radius vs contact force", {p1, p2}};
    st = afm::WriteCsv(out + "/fig6-3_contact_radius.csv", {"lambda", "P", "A", "force_nN", "radius_nm", "stable"}, c);
    if (!st.ok()) return Fail(st.message());
    st = afm::WriteSvg(out + "/fig6-3_contact_radius.svg", f63);
    if (!st.ok()) return Fail(st.message());
  }
  std::printf(
      "wrote %s/{fig4-1_force_separation,fig4-2_force_curve,fig6-2_zero_deformation_ratio,"
      "fig6-3_contact_radius}.{csv,svg}\n",
      out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("force-curve", "probe-sample forces: Maugis-Dugdale/vdW curves, approach-retract jumps (Fig. 4-1, 4-2, 6-2, 6-3)", Run);
