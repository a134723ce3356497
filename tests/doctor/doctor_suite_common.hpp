// Shared check of one concealed-effect suite case (quick CI copy of `afm doctor-suite`).
#pragma once
#include <gtest/gtest.h>

#include <cstdio>

#include "afm/doctor/suite.hpp"

// Makes the quick form of case `name` and diagnoses it (signals not kept); fails the test and
// returns false when the case cannot be made or run.
inline bool RunQuickSuiteCase(const std::string& name, uint64_t seed, afm::doctor::SuiteCase* c, afm::doctor::Report* rep,
                              afm::doctor::SuiteResult* res) {
  afm::doctor::SuiteOptions so;
  so.quick = true;
  so.seed = seed;
  auto made = afm::doctor::MakeSuiteCase(name, so);
  EXPECT_TRUE(made.ok()) << made.message();
  if (!made.ok()) return false;
  *c = std::move(*made);
  afm::doctor::Options opt;
  opt.keep_signals = false;
  auto r = afm::doctor::RunSuiteCase(*c, opt, rep);
  EXPECT_TRUE(r.ok()) << r.message();
  if (!r.ok()) return false;
  *res = *r;
  return true;
}

inline void ExpectSuiteCasePasses(const std::string& name, uint64_t seed = 1) {
  afm::doctor::SuiteCase c;
  afm::doctor::Report rep;
  afm::doctor::SuiteResult r;
  if (!RunQuickSuiteCase(name, seed, &c, &rep, &r)) return;
  std::string named;
  for (const auto& f : rep.missing_physics) named += f.effect + (f.selected ? "* " : " ");
  std::printf("%-26s seed %llu: nominal %.3f %% -> best %.3f %%, named [%s] %.2f s; %s\n", name.c_str(),
              static_cast<unsigned long long>(seed), r.fit_nominal, r.fit_best, named.c_str(), r.seconds, r.param_check.c_str());
  EXPECT_TRUE(r.effects_ok) << name << ": named [" << named << "], " << rep.summary;
  EXPECT_TRUE(r.params_ok) << name << ": " << r.param_check;
  EXPECT_TRUE(r.improved_ok) << name << ": held-out fit " << r.fit_nominal << " -> " << r.fit_best;
}
