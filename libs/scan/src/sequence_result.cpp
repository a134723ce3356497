// SequenceResult as afm-sequence-result/1 JSON (sim.hpp): every double round-trips bit for bit.
#include "afm/scan/sim.hpp"

namespace afm::scan {

Json SequenceResult::ToJson() const {
  Json j;
  j["schema"] = "afm-sequence-result/1";
  j["psd_V_per_m"] = psd_V_per_m;
  j["k_zp_m_per_V"] = k_zp_m_per_V;
  j["k_xy_m_per_V"] = k_xy_m_per_V;
  j["k_cantilever_N_per_m"] = k_cantilever_N_per_m;
  j["k_xy_source"] = k_xy_source;
  j["setpoint_defl_V"] = setpoint_defl_V;
  j["engage"] = {{"reached", engage.reached},
                 {"baseline_V", engage.baseline_V},
                 {"baseline_rms_V", engage.baseline_rms_V},
                 {"vz_contact_V", engage.vz_contact_V},
                 {"vz_end_V", engage.vz_end_V},
                 {"psd_end_V", engage.psd_end_V},
                 {"pull_in", engage.pull_in},
                 {"pull_in_defl_V", engage.pull_in_defl_V},
                 {"pull_in_vz_V", engage.pull_in_vz_V},
                 {"dc_gain_V_per_V", engage.dc_gain_V_per_V},
                 {"time_s", engage.time_s}};
  j["retract"] = {{"pull_off_defl_V", retract.pull_off_defl_V},
                  {"pull_off_vz_V", retract.pull_off_vz_V},
                  {"released", retract.released},
                  {"time_s", retract.time_s}};
  j["setpoint_V"] = setpoint_V;
  j["e_rms0_V"] = e_rms0_V;
  j["n_epp_V"] = n_epp_V;
  j["vz_ref_V"] = vz_ref_V;
  j["z_ref_m"] = z_ref_m;
  j["scan_time_s"] = scan_time_s;
  j["planned_scan_time_s"] = planned_scan_time_s;
  j["samples"] = samples;
  j["raster_samples"] = raster_samples;
  j["pass_speeds_m_s"] = pass_speeds_m_s;
  j["saturated_samples"] = saturated_samples;
  j["invalid_samples"] = invalid_samples;
  j["no_answer_samples"] = no_answer_samples;
  j["plan_wait_samples"] = plan_wait_samples;
  if (start_line > 0) j["start_line"] = start_line;  // a resumed raster (absent: line 0, as before)
  j["stopped"] = stopped;
  j["stop_reason"] = stop_reason;
  return j;
}

Result<SequenceResult> SequenceResult::FromJson(const Json& j) {
  try {
    if (!j.is_object() || j.value("schema", std::string()) != "afm-sequence-result/1")
      return Status::InvalidArgument("sequence result: expected schema afm-sequence-result/1");
    SequenceResult r;
    r.psd_V_per_m = j.at("psd_V_per_m").get<double>();
    r.k_zp_m_per_V = j.at("k_zp_m_per_V").get<double>();
    r.k_xy_m_per_V = j.at("k_xy_m_per_V").get<double>();
    r.k_cantilever_N_per_m = j.at("k_cantilever_N_per_m").get<double>();
    r.k_xy_source = j.at("k_xy_source").get<std::string>();
    r.setpoint_defl_V = j.at("setpoint_defl_V").get<double>();
    const Json& e = j.at("engage");
    r.engage.reached = e.at("reached").get<bool>();
    r.engage.baseline_V = e.at("baseline_V").get<double>();
    r.engage.baseline_rms_V = e.at("baseline_rms_V").get<double>();
    r.engage.vz_contact_V = e.at("vz_contact_V").get<double>();
    r.engage.vz_end_V = e.at("vz_end_V").get<double>();
    r.engage.psd_end_V = e.at("psd_end_V").get<double>();
    r.engage.pull_in = e.at("pull_in").get<bool>();
    r.engage.pull_in_defl_V = e.at("pull_in_defl_V").get<double>();
    r.engage.pull_in_vz_V = e.at("pull_in_vz_V").get<double>();
    r.engage.dc_gain_V_per_V = e.at("dc_gain_V_per_V").get<double>();
    r.engage.time_s = e.at("time_s").get<double>();
    const Json& t = j.at("retract");
    r.retract.pull_off_defl_V = t.at("pull_off_defl_V").get<double>();
    r.retract.pull_off_vz_V = t.at("pull_off_vz_V").get<double>();
    r.retract.released = t.at("released").get<bool>();
    r.retract.time_s = t.at("time_s").get<double>();
    r.setpoint_V = j.at("setpoint_V").get<double>();
    r.e_rms0_V = j.at("e_rms0_V").get<double>();
    r.n_epp_V = j.at("n_epp_V").get<double>();
    r.vz_ref_V = j.at("vz_ref_V").get<double>();
    r.z_ref_m = j.at("z_ref_m").get<double>();
    r.scan_time_s = j.at("scan_time_s").get<double>();
    r.planned_scan_time_s = j.at("planned_scan_time_s").get<double>();
    r.samples = j.at("samples").get<uint64_t>();
    r.raster_samples = j.at("raster_samples").get<uint64_t>();
    r.pass_speeds_m_s = j.at("pass_speeds_m_s").get<std::vector<double>>();
    r.saturated_samples = j.at("saturated_samples").get<uint64_t>();
    r.invalid_samples = j.at("invalid_samples").get<uint64_t>();
    r.no_answer_samples = j.at("no_answer_samples").get<uint64_t>();
    r.plan_wait_samples = j.value("plan_wait_samples", uint64_t{0});
    r.start_line = j.value("start_line", 0);
    r.stopped = j.at("stopped").get<bool>();
    r.stop_reason = j.at("stop_reason").get<std::string>();
    return r;
  } catch (const std::exception& ex) {
    return Status::InvalidArgument(std::string("sequence result: ") + ex.what());
  }
}

}  // namespace afm::scan
