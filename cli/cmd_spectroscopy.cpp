// `afm spectroscopy`: force-distance curves (approach to a trigger, dwell, retract) at a point or
// on a grid, through the same closed loop as a scan. Writes force_curves.csv (every sample of
// every curve), points.csv (pull-in, pull-off, in-contact slope per point), force_curve.svg (the
// first point's curves) and prints the extracted numbers.
#include <cmath>
#include <cstdio>
#include <iostream>

#include "afm/core/plot.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/sequence.hpp"
#include "command.hpp"

namespace {
using namespace afm;

int Fail(const std::string& m) {
  std::cerr << "afm spectroscopy: " << m << "\n";
  return 1;
}

int Run(const std::vector<std::string>& argv) {
  cli::Args a("spectroscopy", "[--profile NAME|FILE] [--sample NAME] [--trigger-V V] [--grid NX,NY --size-um S]");
  a.opt("profile", "appendix-a", "instrument profile (built-in name or JSON file)")
      .opt("sample", "flat", "built-in sample name (flat, si_steps_530, grating_sin, ...)")
      .opt("start-gap-nm", "100", "tip-surface gap at the start, nm")
      .opt("speed-um-s", "1", "approach and retract speed, um/s")
      .opt("trigger-V", "0.2", "deflection signal above the free baseline that ends the approach, V")
      .opt("dwell-s", "0", "dwell at the trigger, s")
      .opt("retract-nm", "300", "retract distance below the trigger point, nm")
      .opt("grid", "1,1", "points NX,NY over the area (1,1: one point at the centre)")
      .opt("size-um", "0", "grid extent, um")
      .opt("seed", "1", "noise seed")
      .opt("out", "out/spectroscopy", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  Json spec = Json::object();
  double v = 0;
  if (!a.number_ok("start-gap-nm", v, 0, 1e5)) return 1;
  spec["start_gap_nm"] = v;
  if (!a.number_ok("speed-um-s", v, 1e-6, 1000)) return 1;
  spec["speed_um_s"] = v;
  if (!a.number_ok("trigger-V", v, 1e-9, 20)) return 1;
  spec["trigger_V"] = v;
  if (!a.number_ok("dwell-s", v, 0, 10)) return 1;
  spec["dwell_s"] = v;
  if (!a.number_ok("retract-nm", v, 1e-3, 1e5)) return 1;
  spec["retract_nm"] = v;
  if (!a.number_ok("size-um", v, 0, 1000)) return 1;
  spec["size_um"] = v;
  int gx = 1, gy = 1;
  if (std::sscanf(a.get("grid").c_str(), "%d,%d", &gx, &gy) != 2) return Fail("--grid: expected NX,NY");
  spec["grid"] = {gx, gy};
  double seed = 1;
  if (!a.number_ok("seed", seed, 0, 9007199254740992.0)) return 1;
  auto sp = scan::SpectroscopyParams::FromJson(spec, "spectroscopy");
  if (!sp.ok()) return Fail(sp.message());
  auto prof = physics::LoadProfile(a.get("profile"));
  if (!prof.ok()) return Fail(prof.message());
  auto smp = physics::BuiltInSample(a.get("sample"));
  if (!smp.ok()) return Fail(smp.message());
  auto sample = physics::Sample::Create(*smp);
  if (!sample.ok()) return Fail(sample.message());
  const double gap0 = sp->start_gap_m + sample->Height(0, 0);
  prof->modal.gap0_m = gap0;
  prof->physical.gap0_m = gap0;
  auto plant = physics::CreatePlant(*prof, &*sample);
  if (!plant.ok()) return Fail(plant.message());
  const physics::PlantCalibration facts = (*plant)->calibration();
  double k_xy = facts.k_xy_m_per_V, k_c = facts.k_cantilever_N_per_m;
  if (!std::isfinite(k_xy)) {
    physics::PlantInput in;
    physics::PlantOutput o;
    in.vx_V = 1.0;
    for (int k = 0; k < 3000; ++k) (*plant)->Step(in, &o);
    k_xy = o.x_m;  // lateral calibration: x after 50 ms at 1 V
  }
  (*plant)->Reset(static_cast<uint64_t>(seed));
  loop::LoopState st;
  auto res = scan::Spectroscopy(**plant, &st, *sp, k_xy, k_c);
  if (!res.ok()) return Fail(res.message());
  const std::string out = a.get("out");
  if (!cli::EnsureDir(out)) return 1;
  const double kzp = (*plant)->k_zp_m_per_V(), spm = (*plant)->psd_V_per_m();
  std::vector<double> cp, cph, ct, cvz, cz, cpsd, cdef, cf;
  std::vector<double> px, py, ptrig, ppi, ppiF, ppiz, ppoF, ppoz, pslope, pslopem;
  for (size_t i = 0; i < res->size(); ++i) {
    const auto& r = (*res)[i];
    const double vz0 = r.approach.size() ? r.approach.vz_V[0] : 0;
    for (int ph = 0; ph < 2; ++ph) {
      const scan::Curve& c = ph == 0 ? r.approach : r.retract;
      for (size_t k = 0; k < c.size(); ++k) {
        cp.push_back(double(i));
        cph.push_back(ph);
        ct.push_back(c.t_s[k]);
        cvz.push_back(c.vz_V[k]);
        cz.push_back(kzp * (c.vz_V[k] - vz0) * 1e9);
        cpsd.push_back(c.psd_V[k]);
        cdef.push_back((c.psd_V[k] - r.baseline_V) / spm * 1e9);
        cf.push_back(k_c * (c.psd_V[k] - r.baseline_V) / spm * 1e9);
      }
    }
    px.push_back(r.x_m * 1e6);
    py.push_back(r.y_m * 1e6);
    ptrig.push_back(r.triggered);
    ppi.push_back(r.pull_in);
    ppiF.push_back(r.pull_in_force_N * 1e9);
    ppiz.push_back(r.pull_in_z_m * 1e9);
    ppoF.push_back(r.pull_off_force_N * 1e9);
    ppoz.push_back(r.pull_off_z_m * 1e9);
    pslope.push_back(r.slope_V_per_V);
    pslopem.push_back(r.slope_m_per_m);
  }
  Status s = WriteCsv(out + "/force_curves.csv",
                      {"point", "phase(0=approach,1=retract)", "t_s", "vz_V", "z_piezo_nm", "psd_V", "deflection_nm", "force_nN"},
                      {cp, cph, ct, cvz, cz, cpsd, cdef, cf});
  if (!s.ok()) return Fail(s.message());
  s = WriteCsv(out + "/points.csv",
               {"x_um", "y_um", "triggered", "pull_in", "pull_in_force_nN", "pull_in_z_nm", "pull_off_force_nN", "pull_off_z_nm",
                "slope_V_per_V", "slope_m_per_m"},
               {px, py, ptrig, ppi, ppiF, ppiz, ppoF, ppoz, pslope, pslopem});
  if (!s.ok()) return Fail(s.message());
  // Plot of the first point.
  const auto& r0 = res->front();
  Figure fig;
  fig.title = "afm spectroscopy (" + a.get("profile") + ", " + a.get("sample") + ")";
  Panel p;
  p.title = "force against piezo extension (point 0)";
  p.xlabel = "piezo z extension (nm)";
  p.ylabel = "force from measured deflection (nN)";
  for (int ph = 0; ph < 2; ++ph) {
    const scan::Curve& c = ph == 0 ? r0.approach : r0.retract;
    Series se;
    se.label = ph == 0 ? "approach" : "retract";
    se.color = ph == 0 ? "#1f77b4" : "#d62728";
    const double vz0 = r0.approach.size() ? r0.approach.vz_V[0] : 0;
    const size_t stride = std::max<size_t>(1, c.size() / 4000);
    for (size_t k = 0; k < c.size(); k += stride) {
      se.x.push_back(kzp * (c.vz_V[k] - vz0) * 1e9);
      se.y.push_back(k_c * (c.psd_V[k] - r0.baseline_V) / spm * 1e9);
    }
    p.series.push_back(se);
  }
  p.hlines = {0.0};
  fig.panels = {p};
  s = WriteSvg(out + "/force_curve.svg", fig);
  if (!s.ok()) return Fail(s.message());
  std::printf("afm spectroscopy: %s on %s, %zu point(s), trigger %.3g V\n", a.get("profile").c_str(), a.get("sample").c_str(), res->size(),
              sp->trigger_defl_V);
  std::printf(
      "  point 0: pull-in %s (%.4g nN at z %.2f nm), pull-off %.4g nN at z %.2f nm, "
      "in-contact slope %.4g V/V (%.4g m/m)\n",
      r0.pull_in ? "seen" : "none", r0.pull_in_force_N * 1e9, r0.pull_in_z_m * 1e9, r0.pull_off_force_N * 1e9, r0.pull_off_z_m * 1e9,
      r0.slope_V_per_V, r0.slope_m_per_m);
  std::printf("  wrote %s/force_curves.csv, points.csv, force_curve.svg\n", out.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("spectroscopy", "force-distance curves (approach/retract) at a point or on a grid", Run);
