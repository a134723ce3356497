// The approach/retract plant run; contract in approach_run.hpp.
#include "afm/scan/approach_run.hpp"

#include <algorithm>
#include <filesystem>

#include "afm/core/json_limits.hpp"
#include "afm/core/plot.hpp"
#include "afm/scan/sequence.hpp"
#include "afm/scan/trajectory.hpp"

namespace afm::scan {

Result<ApproachRun> ReadApproachRun(const std::string& run_id, const std::string& json, const PathPolicy& files) {
  if (!IsSafeId(run_id)) return Status::InvalidArgument("job_id: '" + run_id.substr(0, 80) + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ .)");
  auto doc = ParseJsonText(json, kPlantRunJsonLimits, "job_json");
  if (!doc.ok()) return doc.status();
  if (!doc->is_object() || !doc->contains("job") || !doc->contains("record_dir") || doc->size() != 2)
    return Status::InvalidArgument("approach: expected {\"job\", \"record_dir\"}");
  const Json& rd = (*doc)["record_dir"];
  if (!rd.is_string() || rd.get<std::string>().empty() || rd.get<std::string>()[0] != '/')
    return Status::InvalidArgument("approach.record_dir: an absolute directory is required");
  ApproachRun out;
  auto dir = files.ResolveWriteDir(rd.get<std::string>(), "approach.record_dir");
  if (!dir.ok()) return dir.status();
  out.record_dir = *dir;
  auto job = Job::FromJson((*doc)["job"], "job", &files);
  if (!job.ok()) return job.status();
  if (!job->replay_recording.empty()) return Status::InvalidArgument("job.replay: an approach runs on the instrument, not on a replay");
  out.job = std::move(*job);
  return out;
}

Result<ApproachRunResult> RunApproachCurve(SimSetup& s, const std::string& dir) {
  physics::Plant& plant = *s.plant;
  plant.Reset(s.job.seed);
  (void)plant.Preset(s.vz_start_V, false);
  loop::LoopState st;
  st.vz_V = s.vz_start_V;
  SpectroscopyParams p;
  p.start_gap_m = s.job.engage.start_gap_m;
  p.speed_m_s = s.job.engage.speed_m_s;
  p.trigger_defl_V = s.setpoint_defl_V;
  p.retract_m = std::max(300e-9, s.job.retract_m);
  p.dwell_s = 0.0;
  p.retract_to_start = true;
  // Where the job's engage starts (its first pixel): the start gap is set there (Configure).
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = plant.sample_period_s();
  auto traj = RasterTrajectory::Create(s.job.scan, cal);
  if (!traj.ok()) return traj.status();
  double vx0 = 0, vy0 = 0;
  traj->Position(0.0, 0, &vx0, &vy0);
  p.center_x_m = vx0 * s.k_xy_m_per_V;
  p.center_y_m = vy0 * s.k_xy_m_per_V;
  auto res = Spectroscopy(plant, &st, p, s.k_xy_m_per_V, s.k_cantilever_N_per_m);
  if (!res.ok()) return res.status();
  const ForceCurveResult& r = res->front();
  std::vector<double> cp, cph, ct, cvz, cpsd;
  for (int ph = 0; ph < 2; ++ph) {
    const Curve& c = ph == 0 ? r.approach : r.retract;
    for (size_t k = 0; k < c.size(); ++k) {
      cp.push_back(0);
      cph.push_back(ph);
      ct.push_back(c.t_s[k]);
      cvz.push_back(c.vz_V[k]);
      cpsd.push_back(c.psd_V[k]);
    }
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::Io(dir + ": " + ec.message());
  ApproachRunResult out;
  out.csv = dir + "/force_curves.csv";
  AFM_RETURN_IF_ERROR(WriteCsv(out.csv, {"point", "phase(0=approach,1=retract)", "t_s", "vz_V", "psd_V"}, {cp, cph, ct, cvz, cpsd}));
  out.triggered = r.triggered;
  out.samples = cp.size();
  out.seconds = out.samples * plant.sample_period_s();
  return out;
}

}  // namespace afm::scan
