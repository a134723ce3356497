// `afm doctor-suite`: generate the concealed-effect recordings with the project's own instrument
// model, diagnose each and print the table (model-doctor issue, "Prove it"). `--quick` is the
// CI copy (short records); without it the full-length suite runs.
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/core/plot.hpp"
#include "afm/doctor/suite.hpp"
#include "command.hpp"

namespace {

std::string Join(const std::vector<std::string>& v) {
  if (v.empty()) return "-";
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "+" : "") + v[i];
  return s;
}

int RunSuite(const std::vector<std::string>& argv) {
  afm::cli::Args a("doctor-suite", "[--quick] [--seed N] [--cases a,b,..] [--out DIR] [--recordings]");
  a.flag("quick", "short records (the CI copy of the suite)")
      .opt("seed", "1", "seed of the inputs, noise and hidden parameter variation (integer >= 0)")
      .opt("cases", "", "comma-separated case names (default: all)")
      .opt("out", "out/doctor-suite", "directory for suite.csv, suite.svg and per-case reports")
      .flag("recordings", "also write each generated recording (sidecar + CSV) and its plots")
      .flag("list", "list the case names and what each hides, then exit");
  if (!a.parse(argv)) return a.exit_code();
  double seedd;
  if (!a.number_ok("seed", seedd, 0, 1e15)) return 2;
  afm::doctor::SuiteOptions so;
  so.quick = a.has("quick");
  so.seed = static_cast<uint64_t>(seedd);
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
    names.clear();
    std::stringstream ss(a.get("cases"));
    std::string item;
    while (std::getline(ss, item, ','))
      if (!item.empty()) names.push_back(item);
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
