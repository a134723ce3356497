// `afm sim --job JOB.json --out DIR`: runs one scan job (schema afm-job/1, docs/job-schema.md) in
// one process: engage, settle, raster scan, retract; writes .gsf images, PNG previews,
// summary.json and a line profile (CSV + SVG). Deterministic for a given seed.
#include <chrono>
#include <cstdio>
#include <iostream>

#include "afm/scan/auto_tune.hpp"
#include "afm/scan/recorder.hpp"
#include "afm/scan/sim.hpp"
#include "command.hpp"

namespace {

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("sim", "--job JOB.json [--out DIR] [--seed N]");
  a.opt("job", "examples/jobs/calibration-steps.json", "the scan job (JSON, schema afm-job/1; see docs/job-schema.md)")
      .opt("out", "out/sim", "output directory")
      .opt("seed", "", "override the job's seed (integer)");
  if (!a.parse(argv)) return a.exit_code();
  auto doc = afm::ReadJsonFile(a.get("job"));
  if (!doc.ok()) {
    std::cerr << "afm sim: " << doc.message() << "\n";
    return 1;
  }
  if (a.has("seed")) {
    double sd = 0;
    if (!a.number_ok("seed", sd, 0, 9007199254740992.0)) return 1;
    (*doc)["seed"] = static_cast<uint64_t>(sd);
  }
  auto job = afm::scan::Job::FromJson(*doc, "job");
  if (!job.ok()) {
    std::cerr << "afm sim: refused: " << job.message() << "\n";
    return 1;
  }
  const std::string out = a.get("out");
  if (job->auto_tune.enabled) {
    // Thesis 6.5 steps 2-5 first (the approach and the FRF experiment's files under out/auto_tune/),
    // then the scan of the tuned job (auto_tune.json beside the images says what was applied).
    if (auto st = afm::scan::Configure(*job); !st.ok()) {
      std::cerr << "afm sim: refused: " << st.message() << "\n";
      return 1;
    }
    if (!afm::cli::EnsureDir(out)) return 1;
    auto tuned = afm::scan::AutoTuneInProcess(*job, out + "/auto_tune");
    if (!tuned.ok()) {
      std::cerr << "afm sim: " << tuned.message() << " (the probe is retracted)\n";
      return 1;
    }
    const afm::Json& ap = tuned->auto_tune_report["applied"];
    std::printf("afm sim: auto_tune (thesis 6.5): ki %.6g 1/s, speed %.4g um/s (range %.4g - %.4g um/s), %.1f s of experiments\n",
                ap["ki_per_s"].get<double>(), ap["speed_um_s"].get<double>(), ap["v_min_um_s"].get<double>(),
                ap["v_max_um_s"].get<double>(), tuned->auto_tune_report["procedure"].value("instrument_s", 0.0));
    job = std::move(tuned);
  }
  auto setup = afm::scan::Configure(*job);
  if (!setup.ok()) {
    std::cerr << "afm sim: refused: " << setup.message() << "\n";
    return 1;
  }
  if (!afm::cli::EnsureDir(out)) return 1;
  const auto t0 = std::chrono::steady_clock::now();
  auto res = afm::scan::RunSim(*setup, job->record ? out + "/" + afm::scan::kRecordingRelPath : std::string());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!res.ok()) {
    std::cerr << "afm sim: " << res.message() << "\n";
    return 1;
  }
  auto st = afm::scan::WriteOutputs(*setup, *res, out);
  if (!st.ok()) {
    std::cerr << "afm sim: " << st.message() << "\n";
    return 1;
  }
  const auto& s = res->summary;
  std::printf("afm sim: %s, controller %s, seed %llu\n", job->profile_name.c_str(), job->controller.value("name", std::string("?")).c_str(),
              (unsigned long long)job->seed);
  std::printf("  engage: set-point %.4f V reached at Vz %.4f V (DC gain %.4f V/V, pull-in %s)\n", res->setpoint_V, res->engage.vz_end_V,
              res->engage.dc_gain_V_per_V, res->engage.pull_in ? "seen" : "none");
  for (const char* d : {"trace", "retrace"}) {
    const auto& dj = s["scan"][d];
    std::printf("  %-7s max error %.4g V (%.4g A), RMS %.4g V; step height %.2f nm (true %.2f nm, %+.2f %%)\n", d,
                dj["max_setpoint_error_V"].get<double>(), dj["max_setpoint_error_A"].get<double>(),
                dj["rms_setpoint_error_V"].get<double>(), dj["steps"]["step_height_image_nm"].get<double>(),
                dj["steps"]["step_height_true_nm"].get<double>(), 100 * dj["steps"]["step_height_rel_error"].get<double>());
  }
  std::printf(
      "  contact losses %llu (%.4g s), max force %.4g nN, scan time %.3f s simulated "
      "(%llu samples in %.2f s wall, %.3g samples/s)\n",
      (unsigned long long)res->contact_losses, res->contact_lost_s, res->max_force_N * 1e9, res->scan_time_s,
      (unsigned long long)res->samples, wall, res->samples / wall);
  std::printf(
      "  wrote %s/{trace,retrace}_{height,height_true_z,error,lateral,sample_truth}.gsf, *.png, "
      "summary.json, line_profile.{csv,svg}\n",
      out.c_str());
  if (job->record)
    std::printf("  recorded the raster (afm-recording/1, every channel): %s/%s\n", out.c_str(), afm::scan::kRecordingRelPath);
  return 0;
}

}  // namespace

AFM_COMMAND("sim", "run a scan job (engage, raster scan, retract) and write images + summary", Run);
