// `afm doctor`: diagnose a recording (afm-recording/1) against its nominal model and report
// what physics the model leaves out (model-doctor issue). A thin wrapper of afm::doctor::Diagnose.
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/doctor/doctor.hpp"
#include "command.hpp"

namespace {

int RunDoctor(const std::vector<std::string>& argv) {
  afm::cli::Args a("doctor", "--recording REC.json --report REPORT.json [--plots DIR]");
  a.opt("recording", "", "sidecar of the recording to diagnose (afm-recording/1 JSON)")
      .opt("report", "", "where to write the JSON report (default: <out>/report.json)")
      .opt("plots", "", "directory for the SVG plots and signals.csv (none if not given)")
      .opt("out", "out/doctor", "directory for report.json when --report is not given")
      .opt("held-out-fraction", "0.3", "contiguous part of the record held out for scoring, [0.25, 0.5]")
      .opt("held-out", "end", "which end of the record is held out: end | start")
      .opt("candidates", "", "comma-separated effects to try (default: all)")
      .opt("max-effects", "2", "effects combined in the best model, [1, 3]")
      .opt("min-z", "5", "significance of a held-out improvement (projection z), [1, 100]")
      .opt("min-reduction", "0.02", "smallest held-out MSE reduction that counts, [0, 0.5]")
      .opt("play-operators", "8", "play operators of the hysteresis candidate, [2, 24]");
  if (!a.parse(argv)) return a.exit_code();
  if (a.get("recording").empty()) {
    std::cerr << "afm doctor: --recording is required (see --help)\n";
    return 2;
  }
  afm::doctor::Options o;
  double v;
  if (!a.number_ok("held-out-fraction", v, 0.25, 0.5)) return 2;
  o.held_out_fraction = v;
  o.held_out = a.get("held-out");
  o.candidates = afm::cli::SplitComma(a.get("candidates"));
  if (!a.number_ok("max-effects", v, 1, 3)) return 2;
  o.max_effects = static_cast<int>(v);
  if (!a.number_ok("min-z", v, 1, 100)) return 2;
  o.min_z = v;
  if (!a.number_ok("min-reduction", v, 0, 0.5)) return 2;
  o.min_mse_reduction = v;
  if (!a.number_ok("play-operators", v, 2, 24)) return 2;
  o.play_operators = static_cast<int>(v);
  o.keep_signals = a.has("plots");
  if (auto st = o.Validate(); !st.ok()) {
    std::cerr << "afm doctor: " << st.message() << "\n";
    return 2;
  }
  // The lateral channels (x_m, y_m, else vx_V, vy_V) are read when the recording has them, for
  // the lateral-coupling candidate; a recording without them is read as it is.
  auto rec = afm::recording::LoadRecording(a.get("recording"), {"x_m", "y_m"});
  if (!rec.ok()) rec = afm::recording::LoadRecording(a.get("recording"), {"vx_V", "vy_V"});
  if (!rec.ok()) rec = afm::recording::LoadRecording(a.get("recording"));
  if (!rec.ok()) {
    std::cerr << "afm doctor: " << rec.message() << "\n";
    return 1;
  }
  auto rep = afm::doctor::Diagnose(*rec, o);
  if (!rep.ok()) {
    std::cerr << "afm doctor: " << rep.message() << "\n";
    return 1;
  }
  std::string report = a.get("report");
  if (report.empty()) {
    if (!afm::cli::EnsureDir(a.get("out"))) return 1;
    report = a.get("out") + "/report.json";
  }
  if (auto st = afm::WriteJsonFile(report, rep->ToJson()); !st.ok()) {
    std::cerr << "afm doctor: " << st.message() << "\n";
    return 1;
  }
  if (a.has("plots")) {
    if (auto st = afm::doctor::WritePlots(*rep, a.get("plots")); !st.ok()) {
      std::cerr << "afm doctor: " << st.message() << "\n";
      return 1;
    }
  }
  const auto& r = *rep;
  std::printf("recording   %s (%zu samples at %g Hz)\n", a.get("recording").c_str(), rec->size(), rec->sample_rate_hz);
  std::printf("calibration gain %.6g -> %.6g, offset %.6g -> %.6g (re-estimated)\n", r.gain_nominal, r.gain_estimated, r.offset_nominal,
              r.offset_estimated);
  std::printf("held out    %s\n", r.validation.c_str());
  std::printf("fit         nominal as given %.2f %%, nominal re-estimated %.2f %%, best %.2f %% (held out)\n",
              r.fit_nominal_as_given_percent, r.fit_nominal_percent, r.fit_best_percent);
  std::printf("mismatch    %s\n", r.mismatch ? "yes" : "no");
  for (const auto& f : r.missing_physics)
    std::printf("  %-26s %-11s fit %.2f %% (%+.2f points)  %s\n", f.effect.c_str(), f.selected ? "selected" : "alternative", f.fit_percent,
                f.improvement_points, f.variant.c_str());
  // The fitted model's parameters with their 1-sigma uncertainty (doctor/uncertainty.hpp).
  for (const auto& p : r.best_model.value("uncertainty", afm::Json::object()).value("parameters", afm::Json::array()))
    std::printf("  parameter %-24s %.6g +- %.2g %s\n", p.value("name", std::string()).c_str(), p.value("value", 0.0), p.value("std", 0.0),
                p.value("unit", std::string()).c_str());
  std::printf("located     %s\n", r.located.summary.c_str());
  std::printf("candidates  ");
  for (const auto& s : r.candidates) std::printf("%s %.2f %% (%.2f s); ", s.effect.c_str(), s.fit_percent, s.seconds);
  std::printf("\ntime        %.2f s\nreport      %s\n", r.seconds, report.c_str());
  if (a.has("plots")) std::printf("plots       %s/{overview,residual,spectrum,residual_vs_input}.svg\n", a.get("plots").c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("doctor", "diagnose a recording: what physics the nominal model leaves out", RunDoctor);
