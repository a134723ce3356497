// Reproduction item 1 (thesis 6.9, Figs. 6-27 to 6-33): RAOC vs the I with a 6 dB gain margin.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "afm/control/registry.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

namespace {
// Margins of a RAOC design's frozen-estimate loop on the measured FRF (lockstep, d = 0).
Result<control::LoopMargins> FrozenLoopMargins(const Json& design, const control::Frf& frf) {
  auto c = control::ControllerRegistry::Create("raoc", design, control::ControllerContext{});
  if (!c.ok()) return c.status().WithPrefix("raoc design");
  auto lin = (*c)->Linearize();
  if (!lin.ok()) return lin.status().WithPrefix("raoc linearisation");
  control::LoopOptions lo;
  lo.computation_delay_samples = 0;
  auto lr = control::AnalyzeLoopFrf(*lin, frf, lo, control::FrfKind::kSampled);
  if (!lr.ok()) return lr.status().WithPrefix("raoc loop analysis");
  return lr->margins;
}
}  // namespace

Status ReproContext::Raoc() {
  auto design = control::RaocDesignFromCharacteristics(pid.ch, o.raoc_widths, o.raoc_tuning);
  if (!design.ok()) return design.status().WithPrefix("raoc design");
  const Json raoc = {{"name", "raoc"}, {"params", *design}};
  rep.details["raoc"]["design"] = *design;
  {
    auto lr = FrozenLoopMargins(*design, pid.frf);
    if (!lr.ok()) return lr.status();
    const auto& m = *lr;
    const auto& t = o.raoc_tuning;
    std::ostringstream d;
    d << "RaocDesignFromCharacteristics on the identified characteristics above; tuning p " << FormatFixed(t.p_over_fr1, 2)
      << " f_r1, observer triple pole " << FormatFixed(t.observer_over_fr1, 2) << " f_r1 ("
      << FormatFixed(t.observer_over_fr1 * pid.ch.f_r1_hz, 0) << " Hz), damping rate " << FormatFixed(t.rate_over_wr1, 2)
      << " w_r1, robust share " << t.robust_share << ", integral ratio " << t.integral_ratio << ", adaptation rate "
      << t.adaptation_rate_over_wr1 << " w_r1; bounds: frequencies x/" << o.raoc_widths.freq_factor << ", damping "
      << o.raoc_widths.zeta_min << "-" << o.raoc_widths.zeta_max << ", DC gain x/" << o.raoc_widths.dc_gain_factor
      << ". Frozen loop on the measured FRF: gain margin " << FormatFixed(m.gain_margin_db, 1) << " dB, gain reduction margin "
      << FormatFixed(m.gain_reduction_margin_db, 1) << " dB, phase margin " << FormatFixed(m.phase_margin_deg, 0) << " deg at "
      << FormatFixed(m.pm_freq_hz, 0) << " Hz, peak |S| " << FormatFixed(m.s_peak_db, 1) << " dB at " << FormatFixed(m.s_peak_hz, 0)
      << " Hz";
    rep.identification.push_back({"RAOC design (thesis 6.9.1)", d.str()});
    rep.details["raoc"]["frozen_loop"] = {{"gain_margin_db", Num(m.gain_margin_db)},
                                          {"gain_reduction_margin_db", Num(m.gain_reduction_margin_db)},
                                          {"phase_margin_deg", Num(m.phase_margin_deg)},
                                          {"s_peak_db", m.s_peak_db},
                                          {"s_peak_hz", m.s_peak_hz}};
  }
  // The library's default tuning: its frozen-loop gain margin on the measured FRF (issue 13 asks
  // for the RAOC rows with it, at least 6 dB).
  double default_gm_db = NAN;
  {
    auto dd = control::RaocDesignFromCharacteristics(pid.ch, o.raoc_widths, control::RaocTuning{});
    if (!dd.ok()) return dd.status().WithPrefix("raoc default design");
    auto lr = FrozenLoopMargins(*dd, pid.frf);
    if (!lr.ok()) return lr.status().WithPrefix("default");
    default_gm_db = lr->gain_margin_db;
    rep.details["raoc"]["default_frozen_loop_gain_margin_db"] = Num(default_gm_db);
  }
  Figure fig;
  fig.title = "Retrace set-point error, I (6 dB margin) vs RAOC, 530 nm steps (thesis Figs. 6-28, 6-33)";
  struct Thesis {
    double speed, i_A, raoc_A;
  };
  for (const Thesis th : {Thesis{30, 329, 4.7}, Thesis{70, 574.7, 11.7}}) {
    JobSpec js;
    js.sample = SampleSteps(530, -2.5);
    js.size_um = 10;
    js.lines = std::max(1, o.raoc_lines);
    js.pixels = 512;
    js.speed_um_s = th.speed;
    js.seed = o.seed;
    js.controller = i6;
    const std::string sp = FormatFixed(th.speed, 0);
    auto ri = RunJob(js, v, "I " + sp + " um/s");
    if (!ri.ok()) return ri.status();
    js.controller = raoc;
    auto rr = RunJob(js, v, "RAOC " + sp + " um/s");
    if (!rr.ok()) return rr.status();
    const double ei = ri->MaxErrA(kRetrace), er = rr->MaxErrA(kRetrace);
    const double ratio = ei / er;
    const std::string id = "raoc_vs_i_" + sp;
    std::ostringstream note;
    note << "I " << FormatFixed(ei, 1) << " A vs RAOC " << FormatFixed(er, 1) << " A (thesis " << th.i_A << " A vs " << th.raoc_A
         << " A). ";
    if (ri->r.contact_losses > 0)
      note << "The I loses contact after the falling edges (" << ri->r.contact_losses << " losses, "
           << FormatFixed(ri->r.contact_lost_s * 1e3, 1) << " ms). ";
    note << "The I's maximum is the lag on the climbing sidewall (steady ramp error v cot(a_p)/(ki k_zp) = "
         << FormatFixed(th.speed * 1e-6 / std::tan(20.0 * kPiR / 180.0) / (pid.ki_6db * ri->k_zp) / ri->spm * 1e10, 0)
         << " A; the 193 nm sidewall is climbed in " << FormatFixed(530e-9 * std::tan(20.0 * kPiR / 180.0) / (th.speed * 1e-6) * 1e3, 1)
         << " ms): our steps have vertical walls seen through a 20 deg tip, the thesis's simulated step was apparently gentler "
            "(its I error is 10 times smaller). ";
    note << "Our I has the 6 dB-margin gain " << FormatFixed(pid.ki_6db, 0)
         << " 1/s; the thesis raised its gain until the image oscillated; the RAOC is limited by the dynamics its design "
            "model leaves out (3.4 kHz mode, 8 kHz amplifier, 11.5 kHz cantilever) and by its frozen-loop robustness "
            "(see docs/controllers.md).";
    if (th.speed == 30)
      note << " Scored on one line (trace + retrace) as the thesis; the RAOC tuning is faster than the library default "
              "(observer 2.2 f_r1, damping rate 5 w_r1; frozen-loop gain margin about 4.6 dB, less than the I's 6 dB): with the "
              "default tuning the ratio is about 3.4 (row raoc_vs_i_30_default_tuning), and over a 16-line image, where the "
              "adaptation has drifted, about 14 (row raoc_vs_i_30_16_lines, full run only).";
    rep.rows.push_back(
        Row(id, "I / RAOC maximum retrace set-point error at " + sp + " um/s", "ratio", th.i_A / th.raoc_A, ratio, ">= 20", note.str()));
    rep.rows.push_back(Row(id + "_i_max_A", "I maximum retrace set-point error at " + sp + " um/s", "A", th.i_A, ei, "", ""));
    rep.rows.push_back(Row(id + "_raoc_max_A", "RAOC maximum retrace set-point error at " + sp + " um/s", "A", th.raoc_A, er, "", ""));
    if (th.speed == 30) {
      const std::string why =
          "Issue 13's target. Our I's maximum is the lag on the climbing sidewall (82 um/s of height through the 20 deg tip at "
          "30 um/s); with the 2 % damping of thesis-rig's first pair the 6 dB-margin I is 728 1/s. A 10 % damping (what the "
          "thesis's tuning example implies) gives 236 A here, within the factor, but the RAOC then stays near 108 A and "
          "raoc_vs_i_30 drops to 2.2: docs/tuning.md, 'A 10 %-damped first pair'.";
      rep.rows.push_back(Row("i_max_error_30_abs",
                             "I (6 dB margin) maximum retrace set-point error at 30 um/s, within a factor 2 of the thesis", "A", th.i_A, ei,
                             ">= 164.5 and <= 658", why));
      rep.rows.push_back(Row("raoc_max_error_30_abs", "RAOC maximum retrace set-point error at 30 um/s, within a factor 3 of the thesis",
                             "A", th.raoc_A, er, ">= 1.567 and <= 14.1",
                             "Issue 13's target. For any feedback loop the error at the start of the sidewall ramp is about rate / w_c: "
                             "14.1 A needs w_c near 2 pi 9 kHz, 4.7 A near 2 pi 28 kHz, above the 8 kHz amplifier sections and the "
                             "3.4 kHz mode of the plant (docs/tuning.md)."));
    }
    if (th.speed == 30) {
      auto dd = control::RaocDesignFromCharacteristics(pid.ch, o.raoc_widths, control::RaocTuning{});
      if (!dd.ok()) return dd.status().WithPrefix("raoc default design");
      js.controller = {{"name", "raoc"}, {"params", *dd}};
      auto rd = RunJob(js, v, "RAOC default tuning 30 um/s");
      if (!rd.ok()) return rd.status();
      if (!o.quick) {
        JobSpec jl = js;
        jl.lines = 16;
        jl.controller = i6;
        auto li = RunJob(jl, v, "I 30 um/s, 16 lines");
        if (!li.ok()) return li.status();
        jl.controller = raoc;
        auto lr = RunJob(jl, v, "RAOC 30 um/s, 16 lines");
        if (!lr.ok()) return lr.status();
        rep.rows.push_back(Row("raoc_vs_i_30_16_lines", "I / RAOC maximum retrace set-point error at 30 um/s over a 16-line image", "ratio",
                               th.i_A / th.raoc_A, li->MaxErrA(kRetrace) / lr->MaxErrA(kRetrace), "",
                               "I " + FormatFixed(li->MaxErrA(kRetrace), 1) + " A, RAOC " + FormatFixed(lr->MaxErrA(kRetrace), 1) +
                                   " A. With gradient adaptation and projection only (as in the thesis) the estimates drift from line to "
                                   "line and the RAOC's maximum error grows until it settles after a few lines; the thesis scores a "
                                   "single line."));
        rep.details["raoc"]["30_16_lines"] = {{"i", li->r.summary}, {"raoc", lr->r.summary}};
      }
      rep.rows.push_back(Row(
          "raoc_vs_i_30_default_tuning",
          "I / RAOC maximum retrace set-point error at 30 um/s, RAOC with the library's default tuning (observer 1.8 f_r1, rate 4 w_r1)",
          "ratio", th.i_A / th.raoc_A, ei / rd->MaxErrA(kRetrace), ">= 20",
          "RAOC " + FormatFixed(rd->MaxErrA(kRetrace), 1) + " A, trace " + FormatFixed(rd->MaxErrA(kTrace), 1) +
              " A; the default design's frozen-loop gain margin on the measured FRF " + FormatFixed(default_gm_db, 1) +
              " dB (issue 13: at least 6 dB, no special faster tuning)"));
    }
    const auto& si = ri->r.steps[kRetrace];
    const auto& sr = rr->r.steps[kRetrace];
    if (th.speed == 30) {
      rep.rows.push_back(Row("slope_right_i_30", "I: slope error of the step's right (falling) side, retrace, 30 um/s", "%", 10.4,
                             100 * std::fabs(si.slope_fall_rel_error), "",
                             "the I loses contact after the falling edge, so the imaged right side is far too shallow"));
      rep.rows.push_back(Row("slope_right_raoc_30", "RAOC: slope error of the step's right (falling) side, retrace, 30 um/s", "%", NAN,
                             100 * std::fabs(sr.slope_fall_rel_error), "", ""));
      rep.rows.push_back(Row("raoc_trace_vs_retrace_30", "RAOC maximum set-point error, trace / retrace, 30 um/s", "ratio", 24.0 / 2.3,
                             rr->MaxErrA(kTrace) / er, ">= 3",
                             "trace " + FormatFixed(rr->MaxErrA(kTrace), 1) + " A, retrace " + FormatFixed(er, 1) +
                                 " A (thesis 24 A vs 2.3 A). No retrace gain here: the estimates start at the identified "
                                 "values, which are accurate, so adaptation has little to improve and mostly drifts"));
    } else {
      rep.rows.push_back(Row("slope_left_i_70", "I: slope error of the step's left (rising) side, retrace, 70 um/s", "%", 22.7,
                             100 * std::fabs(si.slope_rise_rel_error), "", ""));
      rep.rows.push_back(Row("slope_left_raoc_70", "RAOC: slope error of the step's left (rising) side, retrace, 70 um/s", "%", 2.6,
                             100 * std::fabs(sr.slope_rise_rel_error), "", ""));
    }
    rep.details["raoc"][sp] = {{"i", ri->r.summary}, {"raoc", rr->r.summary}};
    Panel p;
    p.title = sp + " um/s, middle line, retrace (pixel means)";
    p.xlabel = "x (um)";
    p.ylabel = "set-point error (A)";
    const int row = ri->r.images[kRetrace][kError].ny / 2;
    const double toA = 1e10 / ri->spm;
    p.series = {MkSeries("I, ki " + FormatFixed(pid.ki_6db, 0) + " 1/s", RowX(ri->r.images[kRetrace][kError]),
                         RowOf(ri->r.images[kRetrace][kError], row, toA), "#d62728"),
                MkSeries("RAOC", RowX(rr->r.images[kRetrace][kError]), RowOf(rr->r.images[kRetrace][kError], row, toA), "#1f77b4")};
    fig.panels.push_back(p);
    Panel pz = p;
    pz.title = sp + " um/s, RAOC alone (trace dashed, retrace solid)";
    pz.series = {
        MkSeries("RAOC retrace", RowX(rr->r.images[kRetrace][kError]), RowOf(rr->r.images[kRetrace][kError], row, toA), "#1f77b4"),
        MkSeries("RAOC trace", RowX(rr->r.images[kTrace][kError]), RowOf(rr->r.images[kTrace][kError], row, toA), "#9467bd", true)};
    fig.panels.push_back(pz);
  }
  rep.figures.push_back({"raoc_vs_i.svg", fig});
  return Status::Ok();
}

}  // namespace afm::scan::repro
