// Item "zcal" (thesis Ch. 3, issue 13's z_calibration_full_range): the full-range vertical
// calibration with the piezoresistive cantilever (scan::RunZCalibration) on thesis-rig-zcal,
// scored against the plant's static z, which only this scoring reads.
#include <cmath>
#include <sstream>

#include "afm/physics/modal_plant.hpp"
#include "afm/scan/zcal_procedure.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::ZCal() {
  auto prof = physics::LoadProfile("thesis-rig-zcal");
  if (!prof.ok()) return prof.status();
  ZCalOptions zo;
  zo.seed = o.seed;
  auto r = RunZCalibration(*prof, zo);
  if (!r.ok()) return r.status();
  // Truth: the plant's static z at Vz, far from the sample as the procedure ran.
  auto true_z = [&](double vz) -> double {
    physics::ModalPlantParams mp = prof->modal;
    mp.gap0_m += zo.coarse_retract_um * 1e-6;
    auto p = physics::ModalPlant::Create(mp, nullptr);
    if (!p.ok()) return NAN;
    (*p)->Reset(1);
    (void)(*p)->Preset(vz, false);
    physics::PlantInput in;
    in.vz_V = vz;
    physics::PlantOutput out;
    (*p)->Step(in, &out);
    return out.z_m;
  };
  const double zp = true_z(10.0), zm = true_z(-10.0);
  const double err_new = 100 * std::max(std::fabs(r->Map(10.0) - zp) / std::fabs(zp), std::fabs(r->Map(-10.0) - zm) / std::fabs(zm));
  const double err_conv = 100 * std::max(std::fabs(r->k_conventional_m_per_V * 10.0 - zp) / std::fabs(zp),
                                         std::fabs(-r->k_conventional_m_per_V * 10.0 - zm) / std::fabs(zm));
  double worst = 0;
  for (double v = -10; v <= 10 + 1e-9; v += 0.5) worst = std::max(worst, std::fabs(r->Map(v) - true_z(v)) / std::fabs(zp));
  std::ostringstream n;
  n << "scan::RunZCalibration on thesis-rig-zcal (thesis-rig with the PZT-5H sensitivity of sensitivity.hpp on Vz and the thesis's "
       "design cantilever, f_c 785 Hz, Q 5, 2.9 nm RMS in 100-400 Hz): acceleration sensitivity from the flip "
    << FormatNumber(r->accel_sensitivity_V_per_m_s2, 4) << " V/(m/s^2); resonance from a 150 Hz - 2 kHz sweep " << FormatFixed(r->f_c_hz, 2)
    << " Hz, Q " << FormatFixed(r->q, 3) << " (profile 785, 5); the 200 Hz amplitude sweep 0.5-10 V and an odd degree-7 map of its "
    << "fundamentals; full range z(+10 V) = " << FormatFixed(zp * 1e9, 1) << " nm. The new map errs by " << FormatFixed(err_new, 3)
    << " % at full range (at most " << FormatFixed(100 * worst, 3) << " % of the full range anywhere on -10..10 V); the conventional "
    << "calibration (the instrument's k_zp " << FormatFixed(r->k_conventional_m_per_V * 1e9, 1)
    << " nm/V, the low-field sensitivity a small step-height standard gives) by " << FormatFixed(err_conv, 2)
    << " % (thesis 3.3: 20-25 % from a linear calibration; 4.8: 24 % for a line fitted to the low-voltage points). The plant's "
       "sensitivity is an odd quintic and the map an odd degree-7 polynomial, a form that contains it: the map's error is the "
       "bridge's noise and the identified f_c, Q and sensitivity, not a mismatch of form. Not modelled: hysteresis (the map is the "
       "loops' centre line), the base's offsets from the scanner's axis and its bending angle (3.3: 0.4 + 0.4 + 0.2 + 0.3 %), "
       "the scanner's own dynamics at 200 Hz (the modal plant's z is static in Vz).";
  // The check (Ch. 3: "a step-height standard imaged" with both calibrations): a 1500 nm step
  // standard scanned on thesis-rig-zcal (its Vz spans most of the range); the height image of the
  // command read through k_zp (conventional) and through the map, against the sample's truth.
  JobSpec js;
  js.profile = "thesis-rig-zcal";
  js.sample = SampleSteps(1500, -2.5, 10);
  js.seed = o.seed;
  // At full range the PZT-5H's sensitivity is 2.16 x the low-field one, and so the loop's gain:
  // 250 1/s, about a third of thesis-rig's 6 dB gain (728 1/s), keeps the margin there.
  constexpr double kKi = 250;
  js.controller = Json{{"name", "i"}, {"params", {{"ki", kKi}}}};
  js.pixels = 256;
  js.lines = 1;
  js.size_um = 10;
  js.speed_um_s = 2;
  js.start_gap_nm = 20;
  js.settle_s = 0.5;
  auto run = RunJob(js, v, "zcal step standard");
  if (!run.ok()) return run.status();
  const Image& hv = run->r.images[kTrace][kHeightVz];
  const Image& truth = run->r.images[kTrace][kTruth];
  const StepMetrics conv_steps = MeasureSteps(hv, truth, false, 8);
  Image mapped = hv;
  const double kzp = r->k_conventional_m_per_V, vref = run->r.vz_ref_V;
  for (double& z : mapped.z) z = -(r->Map(vref - z / kzp) - r->Map(vref));
  const StepMetrics map_steps = MeasureSteps(mapped, truth, false, 8);
  const double step_conv = 100 * std::fabs(conv_steps.height_rel_error), step_map = 100 * std::fabs(map_steps.height_rel_error);
  n << " Step-height standard (1500 nm steps, 10 um line at 2 um/s on thesis-rig-zcal, I of ki " << FormatFixed(kKi, 0) << " 1/s, "
    << run->r.contact_losses << " contact losses): through k_zp " << FormatFixed(conv_steps.height_image_m * 1e9, 1) << " nm ("
    << FormatFixed(step_conv, 2) << " % off), through the map " << FormatFixed(map_steps.height_image_m * 1e9, 1) << " nm ("
    << FormatFixed(step_map, 2) << " % off), truth " << FormatFixed(map_steps.height_true_m * 1e9, 1) << " nm";
  rep.rows.push_back(Row("z_calibration_step_standard_map", "1500 nm step standard read through the full-range map: height error", "%", NAN,
                         step_map, "< 1", ""));
  rep.rows.push_back(Row("z_calibration_step_standard_conventional", "1500 nm step standard read through k_zp: height error", "%", NAN,
                         step_conv, "", ""));
  rep.rows.push_back(Row("z_calibration_full_range", "full-range Z calibration with the piezoresistive cantilever: error at full range",
                         "%", 1.0, err_new, "< 1", n.str()));
  rep.rows.push_back(Row("z_calibration_conventional_full_range", "conventional (small-range, linear) Z calibration: error at full range",
                         "%", 24.0, err_conv, ">= 20 and <= 25", ""));
  rep.details["zcal"] = r->ToJson();
  rep.identification.push_back({"full-range Z calibration (thesis Ch. 3)", n.str()});
  return Status::Ok();
}

}  // namespace afm::scan::repro
