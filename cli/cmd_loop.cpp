// `afm loop`: loop analysis of a controller on a plant model or a measured FRF (thesis 6.3-6.5):
// Bode of L, |S|, |T|, |Su| (SVG + CSV), gain and phase margins, crossover, -3 dB bandwidth of Su;
// optionally the highest I gain keeping a gain margin and the thesis 6.5 I-gain bisection.
// Sampled-data convention: see afm/control/loop_analysis.hpp (ZOH, computation delay d samples).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/raoc.hpp"
#include "afm/control/registry.hpp"
#include "afm/core/json.hpp"
#include "afm/core/plot.hpp"
#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"
#include "afm/physics/profile.hpp"
#include "command.hpp"

namespace {

using afm::Json;
using afm::kPi;
using namespace afm::control;

// --plant: a built-in profile name or a JSON file holding either a profile (kind modal) or a bare
// ModalTf ({"gain", "poles", ...}).
afm::Result<afm::signal::ModalTf> LoadPlant(const std::string& spec, std::string* origin) {
  auto prof = afm::physics::LoadProfile(spec);
  if (prof.ok()) {
    if (prof->kind != "modal")
      return afm::Status::InvalidArgument("profile " + prof->name + " is not a modal plant (kind " + prof->kind + ")");
    *origin = "profile " + prof->name;
    return prof->modal.tf;
  }
  auto doc = afm::ReadJsonFile(spec);
  if (!doc.ok()) return prof.status();
  if (doc->contains("gain")) {
    *origin = "transfer function " + spec;
    return afm::signal::ModalTf::FromJson(doc.value(), "plant");
  }
  return prof.status();
}

// Parameters: inline JSON or a file name.
afm::Result<Json> LoadParams(const std::string& s) {
  if (s.empty()) return Json::object();
  const size_t i = s.find_first_not_of(" \t\n");
  if (i != std::string::npos && s[i] == '{') {
    try {
      return Json::parse(s);
    } catch (const std::exception& e) {
      return afm::Status::InvalidArgument(std::string("--params: invalid JSON: ") + e.what());
    }
  }
  return afm::ReadJsonFile(s);
}

// First complex pole pair and zero pair of the model (the characteristics a real instrument would
// measure: used only when not given on the command line).
void FirstPair(const afm::signal::ModalTf& g, double* fr, double* zr, double* fz, double* zz) {
  *fr = *zr = *fz = *zz = NAN;
  for (const auto& p : g.poles)
    if (std::isnan(*fr) || p.f_hz < *fr) {
      *fr = p.f_hz;
      *zr = p.zeta;
    }
  for (const auto& z : g.zeros)
    if (std::isnan(*fz) || z.f_hz < *fz) {
      *fz = z.f_hz;
      *zz = z.zeta;
    }
}

double Db(std::complex<double> x) { return 20.0 * std::log10(std::abs(x)); }
double Deg(std::complex<double> x) { return std::arg(x) * 180.0 / kPi; }

// A margin for the table: "none" (no crossing), "inf" (either sign) or the number.
std::string Num(double x, int prec = 4) {
  if (std::isnan(x)) return "none";
  if (std::isinf(x)) return "inf";
  return afm::FormatNumber(x, prec);
}

Json MarginsJson(const LoopMargins& m) {
  auto num = [](double x) { return std::isfinite(x) ? Json(x) : Json(nullptr); };
  Json j;
  j["gain_margin_db"] = num(m.gain_margin_db);
  j["gm_freq_hz"] = num(m.gm_freq_hz);
  j["gain_reduction_margin_db"] = num(m.gain_reduction_margin_db);
  j["gr_freq_hz"] = num(m.gr_freq_hz);
  j["phase_margin_deg"] = num(m.phase_margin_deg);
  j["pm_freq_hz"] = num(m.pm_freq_hz);
  j["crossover_hz"] = num(m.crossover_hz);
  j["su_low_freq_V_per_V"] = num(m.su_low_freq);
  j["su_bandwidth_hz"] = num(m.su_bandwidth_hz);
  j["s_peak_db"] = num(m.s_peak_db);
  j["s_peak_hz"] = num(m.s_peak_hz);
  j["t_peak_db"] = num(m.t_peak_db);
  j["su_peak_V_per_V"] = num(m.su_peak);
  j["su_peak_hz"] = num(m.su_peak_hz);
  j["stability_known"] = m.stability_known;
  j["stable"] = m.stable;
  j["max_closed_loop_pole_radius"] = num(m.max_pole_radius);
  j["phase_crossings_hz"] = m.phase_crossings_hz;
  j["gain_crossings_hz"] = m.gain_crossings_hz;
  return j;
}

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("loop", "[options]");
  a.opt("controller", "i", "controller name (registry: i, pi, pid, creep_comp, feedforward, raoc)")
      .opt("params", "", "controller parameters: inline JSON or a JSON file (default for i: the 6 dB-margin gain)")
      .opt("plant", "thesis-rig", "plant: built-in profile name, profile JSON file, or ModalTf JSON file")
      .opt("frf", "", "CSV of a measured plant FRF (f_hz + re,im or mag_db,phase_deg); replaces --plant for the analysis")
      .flag("frf-sampled", "the FRF was measured through the sampled loop (u[k] -> y[k]): no ZOH factor")
      .opt("delay-samples", "1", "computation delay between ADC sample and DAC update, samples (0 = lockstep simulation)")
      .opt("fs", "60000", "loop sample rate, Hz")
      .opt("fmin", "0.1", "lowest analysis frequency, Hz")
      .opt("fmax", "0", "highest analysis frequency, Hz (0: Nyquist)")
      .opt("points", "3000", "log-spaced frequencies")
      .opt("gm-db", "6", "gain margin for the highest-I-gain search, dB")
      .flag("tune", "run the thesis 6.5 I-gain bisection on the plant's FRF")
      .opt("delta", "0.4", "bisection: |Su| < delta/DCgain above w0")
      .opt("fr1", "", "bisection/RAOC: first resonance, Hz (default: the model's lowest pole pair)")
      .opt("fz1", "", "bisection/RAOC: zero frequency, Hz (default: the model's lowest zero pair)")
      .opt("dc-gain", "", "bisection/RAOC: DC gain, V/V (default: the model's)")
      .flag("raoc-design", "controller raoc: build its parameters from the characteristics (6.9.1) instead of --params")
      .opt("out", "out/loop", "output directory");
  if (!a.parse(argv)) return a.exit_code();
  double fs, fmin, fmax, pts, gm, delta, dly;
  if (!a.number_ok("fs", fs, 1.0, 1e8) || !a.number_ok("fmin", fmin, 1e-6, fs / 2) || !a.number_ok("fmax", fmax, 0.0, fs / 2) ||
      !a.number_ok("points", pts, 10, 200000) || !a.number_ok("gm-db", gm, 0.0, 60.0) || !a.number_ok("delta", delta, 1e-3, 10.0) ||
      !a.number_ok("delay-samples", dly, 0, 100))
    return 2;
  LoopOptions o;
  o.dt_s = 1.0 / fs;
  o.computation_delay_samples = static_cast<int>(dly);
  o.f_min_hz = fmin;
  o.f_max_hz = fmax;
  o.points = static_cast<int>(pts);
  if (auto s = o.Validate(); !s.ok()) {
    std::cerr << "afm loop: " << s.message() << "\n";
    return 2;
  }
  std::string origin;
  auto plant = LoadPlant(a.get("plant"), &origin);
  if (!plant.ok()) {
    std::cerr << "afm loop: --plant: " << plant.message() << "\n";
    return 1;
  }
  const afm::signal::ModalTf& g = plant.value();
  double fr, zr, fz, zz;
  FirstPair(g, &fr, &zr, &fz, &zz);
  double dc = g.gain;
  if (a.has("fr1") && !a.number_ok("fr1", fr, 1e-3, fs / 2)) return 2;
  if (a.has("fz1") && !a.number_ok("fz1", fz, 1e-3, fs / 2)) return 2;
  if (a.has("dc-gain") && !a.number_ok("dc-gain", dc, 1e-9, 1e9)) return 2;
  if (!afm::cli::EnsureDir(a.get("out"))) return 1;
  const std::string out = a.get("out");
  Json summary;
  summary["plant"] = origin;
  summary["convention"] = "ZOH at " + Num(fs, 6) + " Hz, computation delay " + std::to_string(o.computation_delay_samples) + " sample(s)";

  // Highest I gain for the margin (model plant).
  auto g6 = HighestIGainForMargin(g, gm, o);
  if (g6.ok()) {
    std::printf(
        "highest I gain with %.1f dB gain margin on %s: ki = %.1f 1/s (GM %.2f dB at %.1f Hz, "
        "crossover %.1f Hz, Su -3 dB %.1f Hz, %s)\n",
        gm, origin.c_str(), g6->gain, g6->gm_db, g6->gm_freq_hz, g6->crossover_hz, g6->su_bandwidth_hz, g6->stable ? "stable" : "UNSTABLE");
    summary["i_gain_for_margin"] = {{"gain_margin_db", gm},
                                    {"ki_per_s", g6->gain},
                                    {"achieved_gm_db", g6->gm_db},
                                    {"gm_freq_hz", g6->gm_freq_hz},
                                    {"crossover_hz", g6->crossover_hz},
                                    {"su_bandwidth_hz", g6->su_bandwidth_hz},
                                    {"stable", g6->stable}};
  } else {
    std::printf("highest I gain: %s\n", g6.message().c_str());
  }

  // Controller.
  const std::string name = a.get("controller");
  Json params;
  if (name == "raoc" && a.has("raoc-design")) {
    RaocCharacteristics ch;
    ch.dc_gain_V_per_V = dc;
    ch.f_r1_hz = fr;
    ch.zeta_r1 = std::isnan(zr) ? 0.02 : zr;
    ch.f_z1_hz = fz;
    ch.zeta_z1 = std::isnan(zz) ? 0.02 : zz;
    auto j = RaocDesignFromCharacteristics(ch);
    if (!j.ok()) {
      std::cerr << "afm loop: " << j.message() << "\n";
      return 1;
    }
    params = j.value();
  } else if (!a.get("params").empty()) {
    auto p = LoadParams(a.get("params"));
    if (!p.ok()) {
      std::cerr << "afm loop: --params: " << p.message() << "\n";
      return 2;
    }
    params = p.value();
  } else if (name == "i" && g6.ok()) {
    params = {{"ki", g6->gain}};
  } else {
    std::cerr << "afm loop: --params required for controller " << name << "\n";
    return 2;
  }
  ControllerContext ctx;
  ctx.sample_period_s = o.dt_s;
  ctx.max_samples_per_pass = 16;
  auto c = ControllerRegistry::Create(name, params, ctx);
  if (!c.ok()) {
    std::cerr << "afm loop: " << c.message() << "\n";
    return 2;
  }
  auto lin = (*c)->Linearize();
  if (!lin.ok()) {
    std::cerr << "afm loop: " << lin.message() << "\n";
    return 1;
  }
  summary["controller"] = {{"name", name}, {"params", params}};
  if (name == "raoc") summary["controller"]["linearisation"] = "frozen estimates (nominal), adaptation off";

  afm::Result<LoopReport> rep = afm::Status::Internal("loop: no report computed");
  Frf frf;
  const bool use_frf = !a.get("frf").empty();
  if (use_frf) {
    auto f = ReadFrfCsv(a.get("frf"));
    if (!f.ok()) {
      std::cerr << "afm loop: --frf: " << f.message() << "\n";
      return 1;
    }
    frf = f.value();
    rep = AnalyzeLoopFrf(lin.value(), frf, o, a.has("frf-sampled") ? FrfKind::kSampled : FrfKind::kContinuous);
    summary["frf"] = a.get("frf");
  } else {
    rep = AnalyzeLoop(lin.value(), g, o);
  }
  if (!rep.ok()) {
    std::cerr << "afm loop: " << rep.message() << "\n";
    return 1;
  }
  const LoopReport& r = rep.value();
  const LoopMargins& m = r.margins;
  summary["margins"] = MarginsJson(m);
  std::printf(
      "%s on %s: gain margin %s dB at %s Hz (gain reduction margin %s dB), phase margin %s deg, "
      "crossover %s Hz, Su -3 dB bandwidth %s Hz, peak |S| %s dB at %s Hz, %s\n",
      name.c_str(), use_frf ? ("FRF " + a.get("frf")).c_str() : origin.c_str(), Num(m.gain_margin_db).c_str(), Num(m.gm_freq_hz).c_str(),
      Num(m.gain_reduction_margin_db).c_str(), Num(m.phase_margin_deg).c_str(), Num(m.crossover_hz).c_str(), Num(m.su_bandwidth_hz).c_str(),
      Num(m.s_peak_db, 3).c_str(), Num(m.s_peak_hz).c_str(),
      m.stability_known ? (m.stable ? "closed loop stable" : "closed loop UNSTABLE") : "stability not known (FRF)");

  // Thesis 6.5 bisection on the FRF (measured, or the model's as an ideal measurement).
  if (a.has("tune")) {
    const Frf tf = use_frf ? frf : FrfFromModel(g, LogSpace(1.0, std::min(20000.0, 0.45 * fs), 2000));
    BisectionOptions bo;
    bo.delta = delta;
    bo.kind = use_frf && a.has("frf-sampled") ? FrfKind::kSampled : FrfKind::kContinuous;
    auto b = TuneIGainBisection(tf, fr, fz, dc, bo, o);
    if (!b.ok()) {
      std::cerr << "afm loop: bisection: " << b.message() << "\n";
      return 1;
    }
    std::printf(
        "thesis 6.5 bisection (delta %.2f, w_r1 %.1f Hz, w_z1 %.1f Hz, DC gain %.3f V/V): "
        "ki = %.1f 1/s, w-3dB = %.1f Hz after %zu tests\n",
        delta, fr, fz, dc, b->ki, b->w3db_hz, b->steps.size());
    std::printf("  passing:");
    for (double k : b->passing) std::printf(" %.1f", k);
    std::printf("\n  failing:");
    for (double k : b->failing) std::printf(" %.1f", k);
    std::printf("\n");
    Json steps = Json::array();
    for (const auto& st : b->steps)
      steps.push_back({{"ki_per_s", st.ki},
                       {"w3db_hz", std::isfinite(st.w3db_hz) ? Json(st.w3db_hz) : Json(nullptr)},
                       {"su_max_above_w0_V_per_V", st.su_max_above_w0},
                       {"pass", st.pass},
                       {"reason", st.reason}});
    summary["bisection"] = {{"delta", delta},        {"f_r1_hz", fr},         {"f_z1_hz", fz},
                            {"dc_gain_V_per_V", dc}, {"ki_per_s", b->ki},     {"w3db_hz", b->w3db_hz},
                            {"passing", b->passing}, {"failing", b->failing}, {"steps", steps}};
  }

  // Curves.
  std::vector<double> f = r.f_hz, lmag, lph, smag, tmag, sumag, cmag;
  for (size_t i = 0; i < f.size(); ++i) {
    lmag.push_back(Db(r.L[i]));
    double ph = Deg(r.L[i]);  // unwrapped along the grid
    if (i > 0) {
      while (ph - lph.back() > 180.0) ph -= 360.0;
      while (ph - lph.back() < -180.0) ph += 360.0;
    }
    lph.push_back(ph);
    smag.push_back(Db(r.S[i]));
    tmag.push_back(Db(r.T[i]));
    sumag.push_back(Db(r.Su[i]));
    cmag.push_back(Db(r.C[i]));
  }
  auto st = afm::WriteCsv(out + "/loop.csv", {"f_hz", "L_db", "L_phase_deg", "S_db", "T_db", "Su_db", "C_db"},
                          {f, lmag, lph, smag, tmag, sumag, cmag});
  if (!st.ok()) {
    std::cerr << "afm loop: " << st.message() << "\n";
    return 1;
  }
  afm::Figure fig;
  fig.title =
      "afm loop: " + name + " on " + (use_frf ? "FRF " + a.get("frf") : origin) + " (" + summary["convention"].get<std::string>() + ")";
  auto panel = [](const std::string& title, const std::string& ylabel) {
    return afm::Panel{.title = title, .xlabel = "frequency (Hz)", .ylabel = ylabel, .logx = true};
  };
  auto series = [&f](const std::string& label, const std::vector<double>& y, bool dashed = false) {
    return afm::Series{label, f, y, "", dashed};
  };
  afm::Panel pl = panel("loop gain L = P C: magnitude", "|L| (dB)");
  pl.series.push_back(series("|L|", lmag));
  pl.hlines = {0.0};
  if (std::isfinite(m.crossover_hz)) pl.vlines.push_back(m.crossover_hz);
  afm::Panel pp = panel("loop gain L: phase", "arg L (deg)");
  pp.series.push_back(series("arg L", lph));
  pp.hlines = {-540.0, -180.0, 180.0};
  afm::Panel ps = panel("sensitivities", "magnitude (dB)");
  ps.series.push_back(series("|S| (d_o -> error)", smag));
  ps.series.push_back(series("|T|", tmag, true));
  afm::Panel pu = panel("control sensitivity Su = -C/(1+L) (d_o -> Vz: the image)", "|Su| (dB, V/V)");
  pu.series.push_back(series("|Su|", sumag));
  if (std::isfinite(m.su_bandwidth_hz)) pu.vlines.push_back(m.su_bandwidth_hz);
  if (a.has("tune")) pu.hlines.push_back(20.0 * std::log10(delta / dc));
  fig.panels = {pl, pp, ps, pu};
  st = afm::WriteSvg(out + "/loop.svg", fig);
  if (!st.ok()) {
    std::cerr << "afm loop: " << st.message() << "\n";
    return 1;
  }
  st = afm::WriteJsonFile(out + "/summary.json", summary);
  if (!st.ok()) {
    std::cerr << "afm loop: " << st.message() << "\n";
    return 1;
  }
  std::printf("wrote %s/loop.csv, %s/loop.svg, %s/summary.json\n", out.c_str(), out.c_str(), out.c_str());
  return 0;
}

AFM_COMMAND("loop", "loop gain, sensitivities, margins of a controller on a plant; I-gain selection (6.5)", Run);

}  // namespace
