// Item "tune", third part: the air procedure (scan::RunAirProcedure, thesis 6.5 step 1: "in air,
// excite bending, find w_r1 and its peak") in one process on thesis-rig-air (the modal plant with
// its out-of-contact path, physics/air_path.hpp) and on the physical appendix-a, scored against
// the scanners' first bending mode, which only this scoring reads.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "afm/physics/scanner.hpp"
#include "afm/scan/air_run.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::Air() {
  struct Case {
    const char* id;
    const char* profile;
  };
  std::ostringstream n;
  n << "scan::RunAirProcedure (the probe held 200 nm above a flat sample at the engage start, 8 s of band-limited white noise, "
       "0.2 V RMS below 2 kHz, added to Vz; FRF r -> PSD; the lowest peak 3 x above its surroundings) against the scanner's first "
       "bending mode: ";
  for (const Case& c : {Case{"air_thesis_rig_air", "thesis-rig-air"}, Case{"air_appendix_a", "appendix-a"}}) {
    JobSpec js;
    js.profile = c.profile;
    js.sample = Json{{"builtin", "flat"}};
    js.size_um = 2;
    js.lines = 2;
    js.pixels = 32;
    js.seed = o.seed;
    js.speed_um_s = 2;
    js.setpoint_psd_V = 0.1;
    js.controller = {{"name", "i"}, {"params", {{"ki", 300}}}};
    js.start_gap_nm = 200;
    auto job = Job::FromJson(js.ToJson(), c.id);
    if (!job.ok()) return job.status();
    const std::string dir = (std::filesystem::temp_directory_path() / ("afm-reproduce-air-" + std::to_string(::getpid()))).string();
    auto a = RunAirProcedure(*job, Json::object(), dir);
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    if (!a.ok()) return a.status().WithPrefix(c.id);
    // Truth, for the score only: the air path's mode (modal) or the scanner's (physical).
    auto p = physics::LoadProfile(c.profile);
    if (!p.ok()) return p.status();
    double truth = NAN;
    if (p->kind == "modal") {
      truth = p->modal.air.bending_f_hz;
    } else {
      const int m = p->physical.scanner.DominantMode(physics::ScannerModeKind::kBending, physics::kOutThetaY, physics::kVz);
      if (m >= 0) truth = p->physical.scanner.modes[m].f_hz;
    }
    const double err = std::fabs(a->air.f_r1_hz / truth - 1) / 0.02;
    n << c.profile << " " << FormatFixed(a->air.f_r1_hz, 2) << " Hz (truth " << FormatFixed(truth, 0) << "), peak "
      << FormatNumber(a->air.peak_V_per_V, 3) << " V/V, coherence " << FormatFixed(a->air.coherence_at_peak, 3) << "; ";
    rep.rows.push_back(Row(c.id, std::string("air procedure (6.5 step 1) on ") + c.profile + ": first bending resonance", "Hz", NAN,
                           a->air.f_r1_hz, "", ""));
    rep.rows.push_back(Row(std::string(c.id) + "_error",
                           std::string("air procedure on ") + c.profile + ": abs(f_r1 / truth - 1) in units of 2 %", "bounds", NAN, err,
                           "<= 1", ""));
    rep.details[c.id] = a->ToJson();
    rep.details[c.id].erase("frf");
    rep.details[c.id].erase("recording");
  }
  rep.identification.push_back({"air procedure (6.5 step 1)", n.str() + "ours = the error in units of 2 %"});
  return Status::Ok();
}

}  // namespace afm::scan::repro
