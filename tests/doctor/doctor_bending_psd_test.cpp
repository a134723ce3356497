// The doctor finds the bending_psd effect (physics/bending_psd.hpp) in a recording made with it
// on: the thesis-rig modal plant out of contact (gap0 1 um: the free cantilever while Vz steps,
// as before an approach) with its PSD noise, diagnosed against the profile's nominal model
// without the effect. The PSD then reads the tilt of the holder only, a ring at the bending mode
// after each Vz step (at 380 Hz, the nominal's own first pole: the nominal with a re-estimated
// gain absorbs most of it, and moved zeros (contact_stiffness) come close, 97.9 % held out); the
// verdict must name bending_psd first, with f_hz within 2 %, zeta within 20 % and the strength
// within 5 % of the truth, and the held-out fit must improve (measured: 65.0 % -> 99.6 %).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "afm/core/rng.hpp"
#include "afm/doctor/doctor.hpp"
#include "afm/physics/profile.hpp"
#include "afm/recording/recording.hpp"

using namespace afm;

TEST(DoctorBendingPsd, NamedFirstOutOfContactAndHeldOutFitImproves) {
  auto base = physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(base.ok()) << base.message();
  Json doc = base->doc;
  doc["modal"]["gap0_nm"] = 1000.0;
  doc["modal"]["bending_psd"] = {{"f_hz", 380.0}, {"zeta", 0.02}, {"strength_V_per_V", 0.01}};
  auto prof = physics::ParseProfile(doc, "test");
  ASSERT_TRUE(prof.ok()) << prof.message();
  auto plant = physics::CreatePlant(*prof);
  ASSERT_TRUE(plant.ok()) << plant.message();
  const double fs = prof->modal.sample_rate_hz;
  const size_t n = 40000;
  // Vz: random levels held 20-80 ms (every step excites the ring), within +-5 V.
  Rng rng(7, "doctor_bending_psd_test");
  recording::Recording rec;
  rec.sample_rate_hz = fs;
  rec.input_name = "vz_V";
  rec.output_name = "psd_V";
  rec.nominal = prof->modal.tf;
  rec.extra_names = {"in_contact"};
  rec.extra.resize(1);
  // The doctor's sample convention (suite.cpp): y[0] is the output at rest at t_0, y[k + 1] the
  // output at t_{k+1} after the input u[k] was held over [t_k, t_{k+1}).
  (*plant)->Reset(3);
  ASSERT_TRUE((*plant)->Preset(0.0, false).ok());
  physics::PlantInput in;
  physics::PlantOutput out;
  (*plant)->Step(in, &out);
  double level = 0;
  size_t next = 0;
  for (size_t k = 0; k < n; ++k) {
    ASSERT_FALSE(out.in_contact);
    rec.y.push_back(out.psd_V);
    rec.extra[0].push_back(out.in_contact ? 1.0 : 0.0);
    if (k == next) {
      level = 5.0 * (2.0 * rng.Uniform() - 1.0);
      next = k + static_cast<size_t>(fs * (0.02 + 0.06 * rng.Uniform()));
    }
    rec.u.push_back(level);
    in.vz_V = level;
    (*plant)->Step(in, &out);
  }
  doctor::Options opt;
  opt.keep_signals = false;
  auto rep = doctor::Diagnose(rec, opt);
  ASSERT_TRUE(rep.ok()) << rep.message();
  std::printf("%s\n", rep->summary.c_str());
  for (const auto& f : rep->missing_physics)
    std::printf("  %s%s %s\n", f.effect.c_str(), f.selected ? "*" : "", f.parameters.dump().c_str());
  ASSERT_TRUE(rep->mismatch) << rep->summary;
  ASSERT_FALSE(rep->missing_physics.empty());
  const auto& f = rep->missing_physics[0];
  EXPECT_EQ(f.effect, "bending_psd") << rep->summary;
  EXPECT_TRUE(f.selected);
  if (f.effect == "bending_psd") {
    EXPECT_NEAR(f.parameters.at("f_hz").get<double>(), 380.0, 0.02 * 380.0);
    EXPECT_NEAR(f.parameters.at("zeta").get<double>(), 0.02, 0.2 * 0.02);
    EXPECT_NEAR(f.parameters.at("strength_V_per_V").get<double>(), 0.01, 0.05 * 0.01);
  }
  EXPECT_GT(rep->fit_best_percent, rep->fit_nominal_percent + 1.0);
}
