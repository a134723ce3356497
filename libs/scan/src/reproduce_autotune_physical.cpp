// Item "tune", fourth part: the instrument's own gain procedure (scan::RunGainProcedure, thesis 6.5
// steps 2-5) on the physical appendix-a (Appendix A scanner, cantilever and Maugis-Dugdale
// contact), scored against truths only this scoring reads:
//   - f_r1: the scanner's longitudinal (extension) mode in Z, the profile's (at the scan centre the
//     PSD sees no bending in Z, so the first in-contact resonance is the extension, 4.6 kHz);
//   - f_z1 and the plant for the |Su| criterion: the FRF of the same plant without its 14-bit DAC
//     and 16-bit ADC (quantize false), from a 4 x longer injection (48 s), its pair as the
//     procedure reads pairs (FirstModesOf);
//   - DC gain: the plant's calibration, psd_V_per_m x k_zp (a stiff contact);
//   - pull-off: the Maugis-Dugdale force curve of the plant's contact law and cantilever
//     (physics::ComputeForceCurve), the deflection just before the pull-off jump, in PSD volts.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "afm/control/loop_analysis.hpp"
#include "afm/physics/contact.hpp"
#include "afm/physics/physical_plant.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/sim.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

namespace {
struct PhysicalTruth {
  double f_r1_hz = NAN, f_z1_hz = NAN, dc_V_per_V = NAN, pull_off_V = NAN;
  MeasuredFrf frf;  // without the converters
};

Result<PhysicalTruth> TruthOf(const JobSpec& js, const std::string& dir) {
  PhysicalTruth t;
  auto p = physics::LoadProfile(js.profile);
  if (!p.ok()) return p.status();
  const int m = p->physical.scanner.DominantMode(physics::ScannerModeKind::kLongitudinal, physics::kOutZ, physics::kVz);
  if (m < 0) return Status::FailedPrecondition("appendix-a: no longitudinal mode in Z");
  t.f_r1_hz = p->physical.scanner.modes[m].f_hz;
  // The plant without its converters, as a profile file for the job.
  Json doc = p->doc;
  doc["physical"]["quantize"] = false;
  doc["name"] = "appendix-a-unquantized";
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/appendix-a-unquantized.json";
  AFM_RETURN_IF_ERROR(WriteJsonFile(path, doc));
  JobSpec jt = js;
  jt.profile = path;
  auto job = Job::FromJson(jt.ToJson(), "truth");
  if (!job.ok()) return job.status();
  auto s = Configure(*job);
  if (!s.ok()) return s.status();
  t.dc_V_per_V = s->plant->psd_V_per_m() * s->plant->k_zp_m_per_V();
  const auto* pp = dynamic_cast<const physics::PhysicalPlant*>(s->plant.get());
  if (pp == nullptr) return Status::Internal("appendix-a: not a physical plant");
  physics::ForceCurveParams fp;
  fp.kc_n_per_m = pp->calibration().k_cantilever_N_per_m;
  auto fc = physics::ComputeForceCurve(pp->contact_law(), fp);
  if (!fc.ok()) return fc.status().WithPrefix("appendix-a force curve");
  t.pull_off_V = -std::fabs(fc->pull_off.deflection_before_m) * s->plant->psd_V_per_m();
  auto inj = InjectionSpec::FromJson(GainProcedureInjection(Json{{"duration_s", 48.0}}), "injection");
  if (!inj.ok()) return inj.status();
  auto rec = RunInjectionExperiment(*s, *inj, ExperimentOptions{});
  if (!rec.ok()) return rec.status().WithPrefix("appendix-a truth FRF");
  t.frf = FrfFromInjection(*rec, inj->f_min_hz, inj->f_max_hz);
  auto modes = FirstModesOf(t.frf, t.dc_V_per_V);
  if (!modes.ok()) return modes.status().WithPrefix("appendix-a truth FRF");
  t.f_z1_hz = modes->f_z1_hz;
  return t;
}
}  // namespace

Status ReproContext::AutoTunePhysical() {
  JobSpec js;
  js.profile = "appendix-a";
  js.sample = SampleSteps(100, 0, 4);
  js.size_um = 4;
  js.lines = o.quick ? 2 : 8;
  js.pixels = 256;
  js.seed = o.seed;
  js.speed_um_s = 10;
  js.setpoint_psd_V = 0.1;
  js.controller = {{"name", "i"}, {"params", {{"ki", 300}}}};  // holds contact during the FRF experiment
  js.start_gap_nm = 100;
  auto job = Job::FromJson(js.ToJson(), "autotune_physical");
  if (!job.ok()) return job.status();
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("afm-reproduce-autotune-physical-" + std::to_string(::getpid()))).string();
  const double t0 = Now();
  auto g = RunGainProcedure(*job, Json::object(), GainProcedureOptions{}, dir);
  auto truth = g.ok() ? TruthOf(js, dir) : Result<PhysicalTruth>(g.status());
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  if (!g.ok()) return g.status().WithPrefix("auto tune (appendix-a)");
  if (!truth.ok()) return truth.status();
  if (v) std::fprintf(stderr, "auto tune procedure (appendix-a) and its truth: %.1f s\n", Now() - t0);
  const PhysicalTruth& tr = *truth;
  const tune::GainSelection& s = g->selection;
  const double e_fr = std::fabs(g->modes.f_r1_hz / tr.f_r1_hz - 1) / 0.02, e_fz = std::fabs(g->modes.f_z1_hz / tr.f_z1_hz - 1) / 0.05;
  const double e_dc = std::fabs(g->approach.slope / tr.dc_V_per_V - 1) / 0.05;
  const double e_po = std::fabs(g->approach.pull_off_y / tr.pull_off_V - 1) / 0.10;
  // |Su| DCgain above w0 on the plant's own FRF (sampled, the procedure's loop convention).
  const control::Frf tf = FrfWithDcGain(tr.frf, tr.dc_V_per_V);
  const double w0 = std::min(tr.f_r1_hz, tr.f_z1_hz);
  auto su_above = [&](double k) -> double {
    control::ControllerLti c = control::UnitIntegral(1.0 / 60000.0);
    c.C *= k;
    c.D *= k;
    auto r = control::AnalyzeLoopFrf(c, tf, control::LoopOptions{}, control::FrfKind::kSampled);
    return r.ok() ? SuCriterion(*r, w0, tr.dc_V_per_V) : NAN;
  };
  const double su = su_above(s.ki_per_s), su11 = su_above(1.1 * s.ki_per_s);
  const double v_um_s = 0.5 * s.v_max_m_s * 1e6;
  JobSpec jt = js;
  jt.controller = {{"name", "i"}, {"params", {{"ki", s.ki_per_s}}}};
  jt.speed_um_s = v_um_s;
  auto rt = RunJob(jt, v, "auto-tuned I (appendix-a)");
  if (!rt.ok()) return rt.status();
  JobSpec jv = jt;
  jv.controller = {{"name", "pid"}, {"params", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}}}};
  jv.setpoint_psd_V = 1.0;
  auto rv = RunJob(jv, v, "vendor PID at the auto-tuned speed (appendix-a)");
  if (!rv.ok()) return rv.status();
  const double ht = HeightErrRms(*rt, kTrace), hv = HeightErrRms(*rv, kTrace);
  const double losses = static_cast<double>(rt->r.contact_losses);
  const double worst =
      std::max({e_fr, e_fz, e_dc, e_po, su / 0.4, 0.4 / su11, losses > 0 ? 2.0 : 0.0, 1.5 / (hv / ht), g->instrument_s / 60.0});
  std::ostringstream n;
  n << "scan::RunGainProcedure on appendix-a (approach, 12 s injection experiment, modes, bisection) from the measured signals: f_r1 "
    << FormatFixed(g->modes.f_r1_hz, 1) << " Hz (truth " << FormatFixed(tr.f_r1_hz, 0) << ", the scanner's extension mode), f_z1 "
    << FormatFixed(g->modes.f_z1_hz, 1) << " Hz (" << FormatFixed(tr.f_z1_hz, 1) << ", the FRF without the converters), DC gain "
    << FormatFixed(g->approach.slope, 4) << " V/V (" << FormatFixed(tr.dc_V_per_V, 4) << "), pull-off "
    << FormatFixed(g->approach.pull_off_y, 4) << " V (" << FormatFixed(tr.pull_off_V, 4) << ", the Maugis-Dugdale force curve); ki "
    << FormatFixed(s.ki_per_s, 0) << " 1/s: max |Su| DCgain above w0 on the plant " << FormatFixed(su, 3)
    << " (x1.1: " << FormatFixed(su11, 3) << "; bound 0.4, a 2 dB gain margin scored as its share of it); speeds "
    << FormatFixed(s.v_min_m_s * 1e6, 1) << " - " << FormatFixed(s.v_max_m_s * 1e6, 1)
    << " um/s at the 0.1 V set-point; 100 nm steps scanned at half v_max (" << FormatFixed(v_um_s, 1) << " um/s): " << rt->r.contact_losses
    << " contact losses, RMS height error " << FormatFixed(ht * 1e9, 2) << " nm against the vendor PID's " << FormatFixed(hv * 1e9, 2)
    << " nm at the same speed (1 V set-point); experiments " << FormatFixed(g->instrument_s, 1)
    << " s of instrument time (bound 60 s). ours = the worst criterion in units of its bound (<= 1: all met). Mode oscillation is "
       "not scored.";
  rep.rows.push_back(Row("auto_tune_physical",
                         "instrument's 6.5 procedure on the physical appendix-a: worst of its criteria in units of their bounds "
                         "(resonance 2 %, zero 5 %, DC gain 5 %, pull-off 10 %, Su bound met and broken at 1.1 x, no contact loss, "
                         "1.5 x the vendor PID, 60 s)",
                         "bounds", NAN, worst, "<= 1", n.str()));
  rep.rows.push_back(Row("auto_tune_physical_ki", "instrument's 6.5 procedure on appendix-a: I gain", "1/s", NAN, s.ki_per_s, "", ""));
  rep.rows.push_back(Row("auto_tune_physical_height_ratio",
                         "appendix-a: RMS image height error, vendor PID / auto-tuned I at the auto-tuned speed", "ratio", NAN, hv / ht, "",
                         ""));
  rep.details["auto_tune_physical"] = {{"procedure", g->ToJson()}, {"su_above_w0", su}, {"su_above_w0_1_1", su11}};
  rep.identification.push_back({"instrument's 6.5 procedure (appendix-a)", n.str()});
  return Status::Ok();
}

}  // namespace afm::scan::repro
