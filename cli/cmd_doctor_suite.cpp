// `afm doctor-suite`: generate the concealed-effect recordings with the project's own instrument
// model, diagnose each and print the table (model-doctor issue, "Prove it"). `--quick` is the
// CI copy (short records); without it the full-length suite runs. `--random` runs the randomised
// suite instead (issue 14: every case drawn at random, rates per class; doctor/random_suite.hpp)
// and writes random.json and random.md.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/doctor/random_suite.hpp"
#include "afm/doctor/suite.hpp"
#include "command.hpp"

namespace {

std::string Join(const std::vector<std::string>& v) {
  if (v.empty()) return "-";
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "+" : "") + v[i];
  return s;
}

std::string Pct(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", x);
  return b;
}

// The randomised suite: draws per class, rates table (stdout, random.md) and every run (random.json).
int RunRandom(const afm::cli::Args& a, uint64_t seed) {
  double draws, jobs, nmin, nmax, tol;
  if (!a.number_ok("draws", draws, 1, 100000) || !a.number_ok("jobs", jobs, 1, 64) || !a.number_ok("min-samples", nmin, 64, 2e6) ||
      !a.number_ok("max-samples", nmax, 64, 2e6) || !a.number_ok("param-tolerance", tol, 0, 10))
    return 2;
  afm::doctor::RandomSuiteOptions o;
  o.min_samples = nmin;
  o.max_samples = nmax;
  std::string err;
  if (!o.IsValid(&err)) {
    std::cerr << "afm doctor-suite: " << err << " (--min-samples, --max-samples)\n";
    return 2;
  }
  std::vector<std::string> classes = afm::doctor::RandomClassNames();
  if (!a.get("classes").empty()) {
    classes = afm::cli::SplitComma(a.get("classes"));
    const auto all = afm::doctor::RandomClassNames();
    for (const auto& c : classes)
      if (std::find(all.begin(), all.end(), c) == all.end()) {
        std::cerr << "afm doctor-suite: --classes: unknown class \"" << c << "\"; classes: " << Join(all) << "\n";
        return 2;
      }
  }
  const std::string out = a.has("out") ? a.get("out") : "out/doctor-random";
  if (!afm::cli::EnsureDir(out)) return 1;
  afm::doctor::Options opt;
  opt.keep_signals = false;
  std::printf("%-36s %4s %7s %9s  %-36s %-36s %8s %8s %7s %6s\n", "class", "draw", "rows", "fs_Hz", "truth", "selected", "best%", "gap",
              "perr", "time_s");
  auto runs = afm::doctor::RunRandomSuite(
      classes, static_cast<int>(draws), seed, o, opt, static_cast<int>(jobs), [&](const afm::doctor::RandomRun& r) {
        if (!r.status.ok()) {
          std::printf("%-36s %4d ERROR %s\n", r.cls.c_str(), r.draw, r.status.message().c_str());
        } else {
          std::printf("%-36s %4d %7zu %9.4g  %-36s %-36s %8.3f %8.3f %7.3g %6.2f\n", r.cls.c_str(), r.draw,
                      static_cast<size_t>(r.c.drawn.value("samples", 0.0)), r.c.drawn.value("sample_rate_hz", 0.0), Join(r.c.truth).c_str(),
                      Join(r.score.selected).c_str(), r.score.fit_best_percent, r.score.gap_points, r.score.max_param_error,
                      r.score.seconds);
        }
        std::fflush(stdout);
      });
  if (a.has("recordings"))  // the drawn recordings (drawn again: the runs keep no signals)
    for (const auto& r : runs) {
      auto c = afm::doctor::DrawRandomCase(r.cls, seed, r.draw, o);
      const std::string dir = out + "/" + r.cls + "/" + std::to_string(r.draw);
      if (c.ok() && afm::cli::EnsureDir(dir)) afm::recording::WriteRecording(dir + "/recording.json", c->rec);
    }
  afm::Json jr = afm::Json::array(), jc = afm::Json::array();
  for (const auto& r : runs) {
    afm::Json j{{"class", r.cls}, {"draw", r.draw}, {"ok", r.status.ok()}};
    if (!r.status.ok()) {
      j["error"] = r.status.message();
    } else {
      j["truth"] = r.c.truth;
      j["truth_parameters"] = r.c.truth_parameters;
      j["drawn"] = r.c.drawn;
      j["redraws"] = r.c.redraws;
      j["selected"] = r.score.selected;
      j["effects_equal"] = r.score.effects_equal;
      j["max_param_error"] = std::isfinite(r.score.max_param_error) ? afm::Json(r.score.max_param_error) : afm::Json();
      j["param_errors"] = r.score.param_errors;
      j["fit_best_percent"] = r.score.fit_best_percent;
      j["fit_perfect_percent"] = r.score.fit_perfect_percent;
      j["gap_points"] = r.score.gap_points;
      j["seconds"] = r.score.seconds;
      j["summary"] = r.summary;
    }
    jr.push_back(j);
  }
  std::ostringstream md;
  md << "| class | draws | effects = truth | parameters within " << Pct(100 * tol)
     << " % | null false alarms | median gap to perfect (points) | median time (s) | redraws (invisible) | errors |\n";
  md << "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& c : classes) {
    const auto s = afm::doctor::SummarizeRandomClass(c, runs, tol);
    const bool null = c.rfind("null", 0) == 0;
    md << "| " << c << " | " << s.draws << " | " << s.effects_equal << "/" << s.draws << " | "
       << (null ? std::string("-") : std::to_string(s.params_within) + "/" + std::to_string(s.draws)) << " | "
       << (null ? std::to_string(s.draws - s.errors - s.effects_equal) + "/" + std::to_string(s.draws) : std::string("-")) << " | "
       << Pct(s.median_gap_points) << " | " << Pct(s.median_seconds) << " | " << s.redraws << " | " << s.errors << " |\n";
    jc.push_back({{"class", c},
                  {"draws", s.draws},
                  {"effects_equal", s.effects_equal},
                  {"params_within", s.params_within},
                  {"errors", s.errors},
                  {"redraws", s.redraws},
                  {"median_gap_points", std::isfinite(s.median_gap_points) ? afm::Json(s.median_gap_points) : afm::Json()},
                  {"median_seconds", std::isfinite(s.median_seconds) ? afm::Json(s.median_seconds) : afm::Json()}});
  }
  afm::Json doc{{"format", "afm-doctor-random/1"},
                {"seed", seed},
                {"draws_per_class", static_cast<int>(draws)},
                {"min_samples", nmin},
                {"max_samples", nmax},
                {"param_tolerance", tol},
                {"classes", jc},
                {"runs", jr}};
  afm::Status st = afm::WriteJsonFile(out + "/random.json", doc);
  std::ofstream(out + "/random.md") << md.str();
  std::printf("\n%s\nwrote %s/random.json and %s/random.md\n", md.str().c_str(), out.c_str(), out.c_str());
  if (!st.ok()) {
    std::cerr << "afm doctor-suite: " << st.message() << "\n";
    return 1;
  }
  return 0;
}

int RunSuite(const std::vector<std::string>& argv) {
  afm::cli::Args a("doctor-suite",
                   "[--quick] [--seed N] [--cases a,b,..] [--out DIR] [--recordings] | --random [--draws N] [--seed S] [--classes a,b] "
                   "[--jobs J] [--min-samples N] [--max-samples N]");
  a.flag("quick", "short records (the CI copy of the suite)")
      .opt("seed", "1", "seed of the inputs, noise and hidden parameter variation (integer >= 0)")
      .opt("cases", "", "comma-separated case names (default: all)")
      .opt("out", "out/doctor-suite",
           "directory for suite.csv, suite.svg and per-case reports (--random: random.json, random.md; default out/doctor-random)")
      .flag("recordings", "also write each generated recording (sidecar + CSV; --random: OUT/CLASS/DRAW/) and its plots")
      .flag("list", "list the case names and what each hides, then exit")
      .flag("random", "the randomised suite: draws per class at random, rates per class (random.json, random.md)")
      .opt("draws", "30", "--random: draws per class (integer in [1, 100000])")
      .opt("classes", "", "--random: comma-separated classes (default: all; see --random --list)")
      .opt("jobs", "1", "--random: draws diagnosed at once (threads, [1, 64])")
      .opt("min-samples", "10000", "--random: shortest record, samples [64, 2e6]")
      .opt("max-samples", "120000", "--random: longest record, samples [64, 2e6]")
      .opt("param-tolerance", "0.1", "--random: relative parameter error counted as within ([0, 10])");
  if (!a.parse(argv)) return a.exit_code();
  double seedd;
  if (!a.number_ok("seed", seedd, 0, 1e15)) return 2;
  afm::doctor::SuiteOptions so;
  so.quick = a.has("quick");
  so.seed = static_cast<uint64_t>(seedd);
  if (a.has("random")) {
    if (a.has("list")) {
      for (const auto& c : afm::doctor::RandomClassNames()) std::printf("%s\n", c.c_str());
      return 0;
    }
    return RunRandom(a, so.seed);
  }
  std::vector<std::string> names = afm::doctor::SuiteCaseNames();
  if (a.has("list")) {
    for (const auto& n : names) {
      auto c = afm::doctor::MakeSuiteCase(n, so);
      std::printf("%-28s %-34s %s\n", n.c_str(), c.ok() ? Join(c->truth).c_str() : "?",
                  c.ok() ? c->concealment.c_str() : c.message().c_str());
    }
    return 0;
  }
  if (!a.get("cases").empty()) {
    names = afm::cli::SplitComma(a.get("cases"));
  }
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;
  std::printf("%-26s %6s %8s  %-30s %-30s %8s %8s %7s  %s\n", "case", "rows", "fs_Hz", "truth", "named (selected)", "nominal%", "best%",
              "time_s", "result / parameters");
  int passed = 0, failed = 0;
  double total = 0;
  std::vector<std::vector<double>> cols(5);
  afm::Series sn, sb;
  sn.label = "nominal (gain, offset re-estimated)";
  sn.markers = true;
  sb.label = "with the named effects";
  sb.markers = true;
  for (size_t i = 0; i < names.size(); ++i) {
    auto c = afm::doctor::MakeSuiteCase(names[i], so);
    if (!c.ok()) {
      std::cerr << "afm doctor-suite: " << c.message() << "\n";
      return 2;
    }
    afm::doctor::Report rep;
    afm::doctor::Options opt;
    opt.keep_signals = a.has("recordings");
    auto r = afm::doctor::RunSuiteCase(*c, opt, &rep);
    if (!r.ok()) {
      std::printf("%-26s ERROR %s\n", names[i].c_str(), r.message().c_str());
      ++failed;
      continue;
    }
    total += r->seconds;
    r->pass() ? ++passed : ++failed;
    std::string res = r->pass() ? "PASS" : "FAIL";
    if (!r->effects_ok)
      res += " (effects)";
    else if (!r->params_ok)
      res += " (parameters)";
    else if (!r->improved_ok)
      res += " (fit)";
    std::printf("%-26s %6zu %8g  %-30s %-30s %8.3f %8.3f %7.2f  %s %s\n", r->name.c_str(), r->samples, r->sample_rate_hz,
                Join(r->truth).c_str(), Join(r->named).c_str(), r->fit_nominal, r->fit_best, r->seconds, res.c_str(),
                r->param_check.c_str());
    std::fflush(stdout);
    const std::string dir = out + "/" + names[i];
    if (afm::cli::EnsureDir(dir)) {
      afm::WriteJsonFile(dir + "/report.json", rep.ToJson());
      if (a.has("recordings")) {
        afm::recording::WriteRecording(dir + "/recording.json", c->rec);
        afm::doctor::WritePlots(rep, dir + "/plots");
      }
    }
    cols[0].push_back(static_cast<double>(i));
    cols[1].push_back(r->fit_nominal);
    cols[2].push_back(r->fit_best);
    cols[3].push_back(r->seconds);
    cols[4].push_back(r->pass() ? 1.0 : 0.0);
    sn.x.push_back(static_cast<double>(i));
    sn.y.push_back(r->fit_nominal);
    sb.x.push_back(static_cast<double>(i));
    sb.y.push_back(r->fit_best);
  }
  afm::WriteCsv(out + "/suite.csv", {"case_index", "fit_nominal_percent", "fit_best_percent", "seconds", "pass"}, cols);
  afm::Figure f;
  f.title = "Concealed-effect suite: held-out fit per case (index = row of the table)";
  afm::Panel p;
  p.xlabel = "case index";
  p.ylabel = "held-out fit (%)";
  p.series = {sn, sb};
  f.panels.push_back(p);
  afm::WriteSvg(out + "/suite.svg", f);
  std::printf("%d passed, %d failed\n", passed, failed);
  std::printf("total diagnosis time %.1f s (%s suite), tables in %s/suite.csv, plot %s/suite.svg\n", total, so.quick ? "quick" : "full",
              out.c_str(), out.c_str());
  return failed == 0 ? 0 : 1;
}

}  // namespace

AFM_COMMAND("doctor-suite", "run the model doctor on the concealed-effect suite and print its table", RunSuite);
