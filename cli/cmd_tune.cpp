// `afm tune frf --job JOB.json [--injection INJ.json] [--out DIR]`: asks the instrument's afm-tuner
// over DDS to measure the in-contact frequency response Vz -> PSD through afm-plant's injection
// port (the job gives instrument, sample, set-point and the holding controller), and writes the
// FRF (frf.csv, frf.svg, report.json). The recording stays on the instrument (its path is printed).
// `afm tune doctor --recording PATH | --job JOB.json [--injection INJ.json] [--nominal NOM.json]`
// runs the model doctor on the instrument's machine, on a recording there or on an injection
// experiment afm-plant records first.
// `afm tune air --job JOB.json [--injection INJ.json] [--out DIR]` (thesis 6.5 step 1): afm-plant
// excites Vz out of contact, the probe retracted at the job's engage start; prints the result
// (afm-air/1: the first bending resonance and its peak as the PSD sees it) as JSON.
// `afm tune creep --job JOB.json [--options O.json] [--out DIR]` (thesis 5.2.3): the approach, the
// drift out of contact and a Vz step in contact; writes report.json (afm-creep/1), creep.csv and
// creep.svg (the record and the fit) and job-with-creep-compensation.json (the job with the filter).
#include <cmath>
#include <cstdio>
#include <iostream>

#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/core/plot.hpp"
#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace afm::cli {
int TuneLocal(const std::vector<std::string>& argv);
}

namespace {

using afm::Json;
namespace t = afm::transport;

// A column of a report from the network: an array of finite numbers (false: anything else).
bool Column(const Json& j, const char* key, std::vector<double>* out) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array()) return false;
  out->clear();
  for (const auto& v : *it) {
    if (!v.is_number() || !std::isfinite(v.get<double>())) return false;
    out->push_back(v.get<double>());
  }
  return true;
}

int Tune(const std::vector<std::string>& argv) {
  // approach and gain run here on files (cmd_tune_local.cpp).
  if (const int rc = afm::cli::TuneLocal(argv); rc >= 0) return rc;
  afm::cli::Args a("tune",
                   "air --job JOB.json [--injection INJ.json] | approach --job JOB.json [--out DIR] | gain --job JOB.json [--injection "
                   "INJ.json] [--delta D] [--setpoint job|smallest] [--air] | "
                   "raoc --job JOB.json [--injection INJ.json] [--min-gain-margin-db G] | creep --job JOB.json [--options O.json] | "
                   "approach --file CURVE | gain --frf FRF.csv ... (files: afm tune approach|gain "
                   "--help) | frf --job JOB.json [--injection INJ.json] [--open-loop [--open-loop-options O.json]] [--out DIR] | doctor "
                   "(--recording PATH | --job JOB.json "
                   "[--injection INJ.json]) [--nominal NOM.json]");
  a.opt("job", "",
        "air: the instrument, sample and engage start (the probe is held there, retracted) (afm-job/1); "
        "approach: the instrument, sample, set-point (the trigger) and engage of the approach/retract (afm-job/1); "
        "frf, gain, raoc, doctor: the job whose instrument, sample, set-point and controller hold contact (afm-job/1); "
        "creep: the instrument, sample and set-point the step starts from (afm-job/1; its controller engages, then an I of gain 0 "
        "holds Vz); "
        "doctor: the injection experiment is recorded first")
      .opt(
          "injection", "",
          "frf, gain, air, doctor: injection spec JSON file (kind, amplitude_V, f_min_hz, f_max_hz, duration_s, ...; gain: 12 s and 10 kHz "
          "unless given; air: noise 0.2 V RMS, 8 s, 50 Hz - 5 kHz unless given)")
      .opt("recording", "", "doctor: sidecar path of a recording on the instrument's machine")
      .opt("nominal", "", "doctor: nominal model JSON file (the forms of afm-recording/1's nominal); default the recording's")
      .opt("delta", "0.4", "gain: the |Su| bound delta, (0, 1]")
      .opt("setpoint", "job", "gain: job (the job's set-point) or smallest (pull-off + 3 noise p-p)")
      .flag("open-loop",
            "frf, gain, raoc: thesis 6.5 step 3 - the approach, then open-loop injection experiments at the set-point (an I of gain 0 "
            "holds Vz), the "
            "perturbation sized from the approach, averages added until coherence and random error pass; the first resonance and zero")
      .opt("open-loop-options", "",
           "frf --open-loop: JSON file {deflection_fraction, min_coherence, max_random_error, max_rounds, first_duration_s}")
      .flag("air",
            "gain, raoc: thesis 6.5 step 1 first - the scanner excited out of contact at the job's engage start (as tune air); "
            "its first bending resonance is the bisection's w_r1")
      .opt("options", "",
           "creep: JSON file of the procedure's options {snr, min_snr, creep_fraction, ramp_s, drift_hold_s, baseline_s, drift_budget, "
           "min_record_s, max_record_s, fit_start_s, min_order, max_order, rolloff_hz, max_pole_hz} (docs/tuning.md)")
      .opt("min-gain-margin-db", "6", "raoc: the gain margin the design's frozen loop must keep on the measured FRF, [0, 40] dB")
      .opt("out", "out/tune", "directory for report.json (and frf.csv, frf.svg)")
      .opt("timeout", "900", "seconds to wait for the answer, [1, 86400]");
  if (!a.parse(argv)) return a.exit_code();
  afm::msg::TuneKind tune_kind = afm::msg::TUNE_FRF;
  if (a.positional().size() != 1 || !t::Parse(a.positional()[0], &tune_kind)) {
    std::cerr << "afm tune: expected the kind: air, approach, gain, raoc, creep, frf or doctor (see --help)\n";
    return 2;
  }
  double timeout = 900;
  if (!a.number_ok("timeout", timeout, 1, 86400)) return 2;
  const std::string kind = a.positional()[0];
  Json req;
  auto read = [&](const char* opt, const char* field) -> bool {
    if (a.get(opt).empty()) return true;
    auto v = afm::ReadJsonFile(a.get(opt));
    if (!v.ok()) {
      std::cerr << "afm tune: --" << opt << ": " << v.message() << "\n";
      return false;
    }
    req[field] = *v;
    return true;
  };
  const bool gain_like = tune_kind == afm::msg::TUNE_GAIN || tune_kind == afm::msg::TUNE_RAOC;
  if (!a.get("options").empty() && tune_kind != afm::msg::TUNE_CREEP) {
    std::cerr << "afm tune " << kind << ": --options is an option of creep\n";
    return 2;
  }
  if (tune_kind == afm::msg::TUNE_CREEP) {
    if (a.get("job").empty()) {
      std::cerr << "afm tune creep: --job is required\n";
      return 2;
    }
    if (!read("job", "job") || !read("options", "options")) return 2;
  } else if (tune_kind == afm::msg::TUNE_FRF || tune_kind == afm::msg::TUNE_APPROACH || gain_like || tune_kind == afm::msg::TUNE_AIR) {
    if (a.get("job").empty()) {
      std::cerr << "afm tune " << kind << ": --job is required\n";
      return 2;
    }
    if (!read("job", "job")) return 2;
    if (tune_kind != afm::msg::TUNE_APPROACH && !read("injection", "injection")) return 2;
    if (a.has("open-loop") || !a.get("open-loop-options").empty()) {
      if (tune_kind != afm::msg::TUNE_FRF && !gain_like) {
        std::cerr << "afm tune " << kind << ": --open-loop and --open-loop-options are options of frf, gain and raoc\n";
        return 2;
      }
      if (tune_kind == afm::msg::TUNE_FRF)
        req["open_loop"] = true;
      else
        req["frf"] = "open_loop";  // 6.5 step 3 at the set-point instead of the closed-loop injection FRF
      if (!read("open-loop-options", "open_loop_options")) return 2;
    }
    if (gain_like) {
      double delta = 0.4;
      if (!a.number_ok("delta", delta, 1e-3, 1)) return 2;
      req["delta"] = delta;
      if (a.get("setpoint") != "job" && a.get("setpoint") != "smallest") {
        std::cerr << "afm tune " << kind << ": --setpoint: job or smallest\n";
        return 2;
      }
      req["setpoint"] = a.get("setpoint");
      if (a.has("air")) req["air"] = true;
    } else if (a.has("air")) {
      std::cerr << "afm tune " << kind << ": --air is an option of gain and raoc\n";
      return 2;
    }
    if (tune_kind == afm::msg::TUNE_RAOC) {
      double gm = 6;
      if (!a.number_ok("min-gain-margin-db", gm, 0, 40)) return 2;
      req["min_gain_margin_db"] = gm;
    }
  } else {
    if (a.get("recording").empty() == a.get("job").empty()) {
      std::cerr << "afm tune doctor: give either --recording (a recording on the instrument) or --job (an experiment to record first)\n";
      return 2;
    }
    if (!a.get("recording").empty()) {
      req["recording"] = a.get("recording");
    } else {
      Json exp;
      auto job = afm::ReadJsonFile(a.get("job"));
      if (!job.ok()) {
        std::cerr << "afm tune: --job: " << job.message() << "\n";
        return 2;
      }
      exp["job"] = *job;
      if (!a.get("injection").empty()) {
        auto inj = afm::ReadJsonFile(a.get("injection"));
        if (!inj.ok()) {
          std::cerr << "afm tune: --injection: " << inj.message() << "\n";
          return 2;
        }
        exp["injection"] = *inj;
      }
      req["experiment"] = exp;
    }
    if (!read("nominal", "nominal")) return 2;
  }
  auto c = afm::cli::Client::Connect("afm-tune", {"afm-tuner"}, 20);
  if (!c.ok()) {
    std::cerr << "afm tune: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto w = n.MakeWriter<afm::msg::TuneRequest>(t::topics::kTuneRequest);
  auto r = n.MakeReader<afm::msg::TuneResult>(t::topics::kTuneResult);
  auto hb = n.MakeReader<afm::msg::Heartbeat>(t::topics::kHeartbeat);
  if (!w.ok() || !r.ok() || !hb.ok()) return 1;
  if (!afm::cli::Client::WaitMatched(c->Remaining(20), *w, *r)) {
    std::cerr << "afm tune: no afm-tuner of instrument '" << n.instrument() << "' found on DDS\n";
    return 1;
  }
  // The tuner that will serve the request: its pid, from its heartbeat (transient local), so that
  // a restart during the request is seen below.
  afm::msg::Heartbeat h;
  long tuner_pid = 0;
  for (const double tw = afm::cli::Now(); tuner_pid == 0 && afm::cli::Now() - tw < 5;) {
    hb->Wait(std::chrono::milliseconds(50));
    while (hb->Take(&h))
      if (t::ForMe(n, h) && h.service() == "afm-tuner") tuner_pid = h.pid();
  }
  auto m = t::NewMessage<afm::msg::TuneRequest>(n);
  m.request_id(t::NewId("tune"));
  m.kind(tune_kind);
  m.request_json(req.dump());
  const double t0 = afm::cli::Now();
  w->Write(m);
  afm::msg::TuneResult res;
  // afm-tuner keeps no request across a restart: a new pid, or no heartbeat for kTunerSilentS, ends
  // the wait (exit 3: the request is lost, send it again).
  constexpr double kTunerSilentS = 6.0;
  double tuner_seen = t0;
  while (afm::cli::Now() - t0 < timeout) {
    r->Wait(std::chrono::milliseconds(100));
    while (hb->Take(&h)) {
      if (!t::ForMe(n, h) || h.service() != "afm-tuner") continue;
      if (tuner_pid != 0 && h.pid() != tuner_pid) {
        std::cerr << "afm tune: afm-tuner restarted during the request (pid " << tuner_pid << " -> " << h.pid()
                  << "); the request is lost: send it again\n";
        return 3;
      }
      tuner_pid = h.pid();
      tuner_seen = afm::cli::Now();
    }
    if (afm::cli::Now() - tuner_seen > kTunerSilentS) {
      std::cerr << "afm tune: no heartbeat of afm-tuner for " << kTunerSilentS << " s (pid " << tuner_pid
                << "): it stopped during the request; send it again\n";
      return 3;
    }
    while (r->Take(&res)) {
      if (!t::ForMe(n, res) || res.request_id() != m.request_id()) continue;
      if (!res.ok()) {
        std::cerr << "afm tune: " << kind << " failed: " << res.reason() << "\n";
        return 1;
      }
      const std::string out = a.get("out");
      if (!afm::cli::EnsureDir(out)) return 1;
      auto parsed = afm::ParseJsonText(res.report_json(), afm::kReplyJsonLimits, "TuneResult.report_json");
      if (!parsed.ok() || !parsed->is_object()) {
        std::cerr << "afm tune: afm-tuner's report is unusable: " << (parsed.ok() ? "not an object" : parsed.message()) << "\n";
        return 1;
      }
      const Json& rep = *parsed;
      if (auto st = afm::WriteJsonFile(out + "/report.json", rep); !st.ok()) {
        std::cerr << "afm tune: " << st.message() << "\n";
        return 1;
      }
      std::printf("afm tune: %s done in %.1f s; report %s/report.json\n", kind.c_str(), afm::cli::Now() - t0, out.c_str());
      if (tune_kind == afm::msg::TUNE_FRF) {
        std::vector<double> fh, mag, ph, coh;
        const Json f = rep.value("frf", Json::object());
        if (!Column(f, "f_hz", &fh) || !Column(f, "mag_V_per_V", &mag) || !Column(f, "phase_deg", &ph) ||
            !Column(f, "coherence_ry", &coh) || mag.size() != fh.size() || ph.size() != fh.size() || coh.size() != fh.size()) {
          std::cerr << "afm tune: the report's frf is not four columns of numbers of one length (report.json written)\n";
          return 1;
        }
        std::vector<double> db(mag.size());
        for (size_t i = 0; i < mag.size(); ++i) db[i] = 20 * std::log10(std::max(mag[i], 1e-300));
        afm::WriteCsv(out + "/frf.csv", {"f_hz", "mag_V_per_V", "mag_dB", "phase_deg", "coherence_ry"}, {fh, mag, db, ph, coh});
        afm::Figure fig;
        fig.title = "Vz -> PSD measured through the injection port (" + rep.value("recording", std::string()) + ")";
        afm::Panel p1, p2, p3;
        p1.title = "magnitude";
        p1.xlabel = "f (Hz)";
        p1.ylabel = "|G| (dB, V/V)";
        p1.logx = true;
        p1.series.push_back({"measured", fh, db, "#1f77b4"});
        p2.title = "phase";
        p2.xlabel = "f (Hz)";
        p2.ylabel = "deg";
        p2.logx = true;
        p2.series.push_back({"measured", fh, ph, "#1f77b4"});
        p3.title = "coherence of injection and PSD";
        p3.xlabel = "f (Hz)";
        p3.ylabel = "coherence";
        p3.logx = true;
        p3.series.push_back({"r -> psd", fh, coh, "#2ca02c"});
        fig.panels = {p1, p2, p3};
        afm::WriteSvg(out + "/frf.svg", fig);
        if (rep.value("schema", std::string()) == "afm-open-loop-frf/1")
          std::printf("  recording  %s (the passing round's)\n  frf        %s/frf.csv, %s/frf.svg (%zu bins)\n",
                      rep.value("recording", std::string()).c_str(), out.c_str(), out.c_str(), fh.size());
        else
          std::printf("  recording  %s (%llu samples)\n  frf        %s/frf.csv, %s/frf.svg (%zu bins, engage DC gain %.4f V/V)\n",
                      rep.value("recording", std::string()).c_str(), (unsigned long long)rep.value("samples", 0ull), out.c_str(),
                      out.c_str(), fh.size(), rep.value("engage_dc_gain_V_per_V", 0.0));
      }
      if (tune_kind == afm::msg::TUNE_FRF && rep.value("schema", std::string()) == "afm-open-loop-frf/1") {
        auto num = [&](const Json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan(""); };
        const Json rounds = rep.value("rounds", Json::array());
        const Json last = rounds.empty() ? Json::object() : rounds.back();
        std::printf(
            "  open loop: %zu round(s), last %.3g s (%d averages): median coherence %.3f, random error %.3f; perturbation %.4g V RMS\n"
            "  first resonance %.1f Hz, zero %.1f Hz; %.1f s of instrument time\n",
            rounds.size(), num(last, "duration_s"), static_cast<int>(num(last, "segments")), num(last, "coherence_median_below_2khz"),
            num(last, "random_error_median_below_2khz"), num(rep.value("injection", Json::object()), "amplitude_V"), num(rep, "f_r1_hz"),
            num(rep, "f_z1_hz"), num(rep, "instrument_s"));
      }
      if (tune_kind == afm::msg::TUNE_GAIN) {
        auto num = [&](const Json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan(""); };
        const Json f = rep.value("frf", Json::object());
        std::printf(
            "  measured: DC gain %.4f V/V, pull-off %.4f V, first resonance %.1f Hz, zero %.1f Hz\n"
            "  selected: ki %.0f 1/s (Su -3 dB %.1f Hz), set-point %.4f V, scan speed %.3g - %.3g um/s\n",
            num(rep.value("approach", Json::object()), "dc_gain_V_per_V"), num(rep.value("approach", Json::object()), "pull_off_V"),
            num(f, "f_r1_hz"), num(f, "f_z1_hz"), num(rep, "ki_per_s"), num(rep, "w3db_hz"), num(rep, "setpoint_V"), num(rep, "v_min_um_s"),
            num(rep, "v_max_um_s"));
      }
      if (tune_kind == afm::msg::TUNE_RAOC) {
        auto num = [&](const Json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan(""); };
        const Json f = rep.value("fit", Json::object());
        const Json fl = rep.value("frozen_loop", Json::object());
        std::printf(
            "  fitted pair: DC gain %.4f V/V, resonance %.1f Hz (zeta %.4f), zero %.1f Hz (zeta %.4f)\n"
            "  RAOC design: frozen-loop gain margin %.1f dB, phase margin %.0f deg; speed 4 R_p f_r1 %.3g um/s, smallest set-point %.4f V\n"
            "  controller  %s/report.json: .controller (use it as the job's \"controller\")\n",
            num(f, "dc_gain_V_per_V"), num(f, "f_r1_hz"), num(f, "zeta_r1"), num(f, "f_z1_hz"), num(f, "zeta_z1"),
            num(fl, "gain_margin_db"), num(fl, "phase_margin_deg"), num(rep, "speed_um_s"), num(rep, "setpoint_V"), out.c_str());
      }
      if (tune_kind == afm::msg::TUNE_CREEP) {
        auto num = [&](const Json& j, const char* k) { return j.contains(k) && j[k].is_number() ? j[k].get<double>() : std::nan(""); };
        const Json rec = rep.value("record", Json::object());
        std::vector<double> t, y, yf;
        if (!Column(rec, "t_s", &t) || !Column(rec, "psd_detrended_V", &y) || !Column(rec, "fit_V", &yf) || y.size() != t.size() ||
            yf.size() != t.size()) {
          std::cerr << "afm tune: the report's record is not three columns of numbers of one length (report.json written)\n";
          return 1;
        }
        afm::WriteCsv(out + "/creep.csv", {"t_s", "psd_detrended_V", "fit_V"}, {t, y, yf});
        const double ts = num(rec, "t_step_s");
        std::vector<double> ta, ya, fa;
        for (size_t i = 0; i < t.size(); ++i)
          if (t[i] > ts + 1e-3) {
            ta.push_back(t[i] - ts);
            ya.push_back(y[i]);
            fa.push_back(yf[i]);
          }
        afm::Figure fig;
        fig.title = "Vz step in contact (drift removed) and the fitted creep model with the approach's tail";
        afm::Panel p;
        p.xlabel = "time after the step (s)";
        p.ylabel = "PSD (V)";
        p.logx = true;
        p.series.push_back({"recorded (1 kHz means)", ta, ya, "#1f77b4"});
        p.series.push_back({"fit", ta, fa, "#d62728"});
        fig.panels = {p};
        afm::WriteSvg(out + "/creep.svg", fig);
        if (rep.contains("job_with_creep_compensation"))
          (void)afm::WriteJsonFile(out + "/job-with-creep-compensation.json", rep["job_with_creep_compensation"]);
        const Json d = rep.value("drift", Json::object());
        std::printf(
            "  step %.4f V (|y_s - y_po| %.4f V), drift %.3g A/s, record %.1f s; creep %.3g mV (SNR %.1f), order %d, fast fraction "
            "%.4f\n  job      %s/job-with-creep-compensation.json (options.creep_compensation set)\n  record   %s/creep.csv, "
            "%s/creep.svg\n",
            num(rep, "step_V"), num(rep, "step_defl_V"), num(d, "rate_A_per_s"), num(rep, "record_s"), 1e3 * num(rep, "creep_V"),
            num(rep, "measured_snr"), static_cast<int>(num(rep, "chosen_order")), num(rep.value("model", Json::object()), "fast_fraction"),
            out.c_str(), out.c_str(), out.c_str());
      }
      if (tune_kind == afm::msg::TUNE_AIR) {
        Json shown = rep;
        shown.erase("frf");  // the FRF's columns are in report.json
        std::printf("%s\n", shown.dump(2).c_str());
      }
      if (tune_kind == afm::msg::TUNE_APPROACH) {
        auto num = [&](const char* k) { return rep.contains(k) && rep[k].is_number() ? rep[k].get<double>() : std::nan(""); };
        std::printf(
            "  DC gain %.4f V/V near zero force; pull-off %.4f V; noise %.3g mV p-p, %.3g mV RMS; contact at Vz %.4f V\n"
            "  curve    %s\n",
            num("dc_gain_V_per_V"), num("pull_off_V"), 1e3 * num("noise_pp_V"), 1e3 * num("noise_rms_V"), num("contact_vz_V"),
            rep.value("curve", std::string()).c_str());
      }
      return 0;
    }
  }
  std::cerr << "afm tune: no answer within " << timeout << " s\n";
  return 1;
}

}  // namespace

AFM_COMMAND("tune",
            "tuning procedures: approach and gain on files; frf, gain, raoc, air, creep and doctor through the instrument's afm-tuner",
            Tune);
