// `afm tune approach --file CURVE` and `afm tune gain ...`: the tuning procedures' analysers on
// files, in this process (no instrument needed; `afm tune approach --job` is cmd_tune.cpp's). approach: contact point, in-contact slope
// (the DC gain when z is in control volts), pull-off, noise and adhesion of a force curve (AFM Workshop export or `afm spectroscopy`
// force_curves.csv). gain: the thesis 6.5 I-gain bisection, set-point and scan-speed range from a measured FRF and the approach's numbers.
#include <cmath>
#include <cstdio>
#include <iostream>

#include "afm/control/loop_analysis.hpp"
#include "afm/core/json.hpp"
#include "afm/tune/curve_file.hpp"
#include "afm/tune/force_curve.hpp"
#include "afm/tune/gain.hpp"
#include "command.hpp"

namespace afm::cli {
namespace {

int Approach(const std::vector<std::string>& argv) {
  Args a("tune approach",
         "--file CURVE [--out DIR] [--k-sigma K]   (on a file; `afm tune approach --job JOB.json` runs the approach on the instrument)");
  a.opt("file", "", "force-curve file: AFM Workshop export or afm spectroscopy force_curves.csv (first point)")
      .opt("out", "out/tune", "directory for approach.json")
      .opt("k-sigma", "3", "contact and adhesion threshold in baseline RMS noise, [1, 20]");
  if (!a.parse(argv)) return a.exit_code();
  if (a.get("file").empty()) {
    std::cerr << "afm tune approach: --file is required\n";
    return 2;
  }
  tune::ForceCurveOptions o;
  if (!a.number_ok("k-sigma", o.k_sigma, 1, 20)) return 2;
  auto d = tune::ReadForceCurveFile(a.get("file"));
  if (!d.ok()) {
    std::cerr << "afm tune approach: " << d.message() << "\n";
    return 2;
  }
  auto r = tune::AnalyzeForceCurve(*d, o);
  if (!r.ok()) {
    std::cerr << "afm tune approach: " << r.message() << "\n";
    return 1;
  }
  Json j = r->ToJson();
  j["source"] = a.get("file");
  if (!EnsureDir(a.get("out"))) return 1;
  if (auto st = WriteJsonFile(a.get("out") + "/approach.json", j); !st.ok()) {
    std::cerr << "afm tune approach: " << st.message() << "\n";
    return 1;
  }
  const bool len = r->z_kind == tune::ZKind::kLength, force = r->y_kind == tune::YKind::kForce;
  const double zs = len ? 1e9 : 1.0, ys = force ? 1e9 : 1.0;
  const char* zu = len ? "nm" : "V";
  const char* yu = force ? "nN" : "V";
  std::printf("contact %.6g %s; slope %.4g %s/%s; noise %.3g %s RMS, %.3g %s p-p\n", r->contact_z * zs, zu, r->slope * ys / zs, yu, zu,
              r->noise_rms * ys, yu, r->noise_pp * ys, yu);
  std::printf("pull-off %.4g %s at %.6g %s (%s); %s\n", r->pull_off_y * ys, yu, r->pull_off_z * zs, zu,
              r->adhesion ? "adhesion" : "no adhesion above the noise", r->released ? "released" : "not released within the retract");
  std::printf("wrote %s/approach.json\n", a.get("out").c_str());
  return 0;
}

int Gain(const std::vector<std::string>& argv) {
  Args a("tune gain",
         "--frf FRF.csv --f-r1 HZ --f-z1 HZ (--approach CURVE | --dc-gain V/V --pull-off V --noise-pp V) --k-zp NM_PER_V "
         "[--setpoint V] [--delta D] [--tip-radius NM] [--tip-half-angle DEG] [--out DIR]   (on files; `afm tune gain --job JOB.json` "
         "measures everything on the instrument)");
  a.opt("frf", "", "measured in-contact FRF Vz -> PSD (CSV: f_hz and re, im or mag_db, phase_deg)")
      .opt("frf-kind", "continuous", "continuous (the plant's) or sampled (u[k] -> y[k] through the loop)")
      .opt("approach", "", "force curve with z in control volts (afm spectroscopy force_curves.csv): DC gain, pull-off, noise")
      .opt("dc-gain", "", "DC gain near zero force, V/V (instead of --approach)")
      .opt("pull-off", "", "pull-off deflection relative to the free baseline, V, <= 0 (instead of --approach)")
      .opt("noise-pp", "", "noise peak to peak, V (instead of --approach)")
      .opt("f-r1", "", "first bending resonance (air sweep), Hz")
      .opt("f-z1", "", "first zero of the in-contact FRF, Hz")
      .opt("k-zp", "", "Z calibration, nm per control volt")
      .opt("setpoint", "", "set-point relative to the free baseline, V (default: pull-off + 3 noise p-p)")
      .opt("delta", "0.4", "|Su| bound delta, (0, 1]")
      .opt("tip-radius", "20", "tip radius, nm, [0, 10000)")
      .opt("tip-half-angle", "20", "tip half-angle, deg, (0, 90)")
      .opt("out", "out/tune", "directory for gain.json");
  if (!a.parse(argv)) return a.exit_code();
  for (const char* req : {"frf", "f-r1", "f-z1", "k-zp"})
    if (a.get(req).empty()) {
      std::cerr << "afm tune gain: --" << req << " is required\n";
      return 2;
    }
  tune::GainInputs in;
  auto frf = control::ReadFrfCsv(a.get("frf"));
  if (!frf.ok()) {
    std::cerr << "afm tune gain: --frf: " << frf.message() << "\n";
    return 2;
  }
  in.frf = std::move(*frf);
  if (a.get("frf-kind") == "sampled")
    in.frf_kind = control::FrfKind::kSampled;
  else if (a.get("frf-kind") != "continuous") {
    std::cerr << "afm tune gain: --frf-kind: continuous or sampled\n";
    return 2;
  }
  double kzp_nm = 0, radius_nm = 20, angle_deg = 20;
  if (!a.number_ok("f-r1", in.f_r1_hz, 1e-3, 1e6) || !a.number_ok("f-z1", in.f_z1_hz, 1e-3, 1e6) ||
      !a.number_ok("k-zp", kzp_nm, 1e-6, 1e6) || !a.number_ok("delta", in.delta, 1e-6, 1) ||
      !a.number_ok("tip-radius", radius_nm, 0, 9999) || !a.number_ok("tip-half-angle", angle_deg, 0.01, 89.99))
    return 2;
  in.k_zp_m_per_V = kzp_nm * 1e-9;
  in.tip_radius_m = radius_nm * 1e-9;
  in.tip_half_angle_rad = angle_deg * 3.14159265358979323846 / 180;
  if (!a.get("approach").empty()) {
    if (!a.get("dc-gain").empty() || !a.get("pull-off").empty() || !a.get("noise-pp").empty()) {
      std::cerr << "afm tune gain: give --approach or --dc-gain/--pull-off/--noise-pp, not both\n";
      return 2;
    }
    auto d = tune::ReadForceCurveFile(a.get("approach"));
    if (!d.ok()) {
      std::cerr << "afm tune gain: --approach: " << d.message() << "\n";
      return 2;
    }
    if (d->z_kind != tune::ZKind::kControl || d->y_kind != tune::YKind::kDeflection) {
      std::cerr << "afm tune gain: --approach: needs z in control volts and the PSD in volts (afm spectroscopy force_curves.csv)\n";
      return 2;
    }
    auto r = tune::AnalyzeForceCurve(*d);
    if (!r.ok()) {
      std::cerr << "afm tune gain: --approach: " << r.message() << "\n";
      return 1;
    }
    in.dc_gain_V_per_V = r->slope;
    in.pull_off_V = r->pull_off_y;
    in.noise_pp_V = r->noise_pp;
  } else {
    if (a.get("dc-gain").empty() || a.get("pull-off").empty() || a.get("noise-pp").empty()) {
      std::cerr << "afm tune gain: --approach or all of --dc-gain, --pull-off, --noise-pp are required\n";
      return 2;
    }
    if (!a.number_ok("dc-gain", in.dc_gain_V_per_V, 1e-9, 1e3) || !a.number_ok("pull-off", in.pull_off_V, -20, 0) ||
        !a.number_ok("noise-pp", in.noise_pp_V, 0, 20))
      return 2;
  }
  if (!a.get("setpoint").empty() && !a.number_ok("setpoint", in.setpoint_V, -20, 20)) return 2;
  auto s = tune::SelectIGain(in);
  if (!s.ok()) {
    std::cerr << "afm tune gain: " << s.message() << "\n";
    return s.status().code() == StatusCode::kInvalidArgument ? 2 : 1;
  }
  Json j = s->ToJson();
  j["inputs"] = {{"dc_gain_V_per_V", in.dc_gain_V_per_V},
                 {"pull_off_V", in.pull_off_V},
                 {"noise_pp_V", in.noise_pp_V},
                 {"f_r1_hz", in.f_r1_hz},
                 {"f_z1_hz", in.f_z1_hz},
                 {"delta", in.delta},
                 {"k_zp_nm_per_V", kzp_nm},
                 {"tip_radius_nm", radius_nm},
                 {"tip_half_angle_deg", angle_deg}};
  if (!EnsureDir(a.get("out"))) return 1;
  if (auto st = WriteJsonFile(a.get("out") + "/gain.json", j); !st.ok()) {
    std::cerr << "afm tune gain: " << st.message() << "\n";
    return 1;
  }
  std::printf("ki %.0f 1/s (Su -3 dB %.1f Hz); set-point %.4f V (%.4f V above pull-off); scan speed %.3g - %.3g um/s\n", s->ki_per_s,
              s->w3db_hz, s->setpoint_V, s->margin_V, s->v_min_m_s * 1e6, s->v_max_m_s * 1e6);
  std::printf("wrote %s/gain.json\n", a.get("out").c_str());
  return 0;
}

}  // namespace

// The procedures that need no instrument; -1: not one of them.
int TuneLocal(const std::vector<std::string>& argv) {
  if (argv.empty()) return -1;
  const std::vector<std::string> rest(argv.begin() + 1, argv.end());
  if (argv[0] == "approach") {
    // On the instrument (--job) through afm-tuner: cmd_tune.cpp.
    for (const auto& s : rest)
      if (s == "--job" || s.rfind("--job=", 0) == 0) return -1;
    return Approach(rest);
  }
  if (argv[0] == "gain") {
    for (const auto& s : rest)
      if (s == "--job" || s.rfind("--job=", 0) == 0) return -1;  // on the instrument: cmd_tune.cpp
    return Gain(rest);
  }
  return -1;
}

}  // namespace afm::cli
