// `afm reproduce`: the thesis's control and scanning results (issue 4 items 1-4) regenerated in one
// process on thesis-rig / thesis-rig-creep: writes reproduction.md (table, notes, plots),
// reproduction.json (rows {"id","quantity","unit","thesis","ours","threshold","pass"}) and
// reproduction/*.svg into --out (default docs). The experiments are afm/scan/reproduce.hpp.
#include <cstdio>
#include <iostream>
#include <sstream>

#include "afm/core/json.hpp"
#include "afm/scan/reproduce.hpp"
#include "command.hpp"

namespace {

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("reproduce", "[--quick] [--out DIR]");
  a.flag("quick", "short runs (few short lines; the creep experiment is run in full), as the tests use")
      .opt("out", "docs", "output directory: reproduction.md, reproduction.json, reproduction/*.svg")
      .opt("only", "", "comma-separated subset of experiments: raoc, creep, pid, ff, vs, tune, zcal (default: all)")
      .opt("seed", "1", "seed of every noise stream")
      .opt("raoc-tuning", "",
           "RAOC tuning JSON overriding RaocTuning fields (p_over_fr1, observer_over_fr1, "
           "rate_over_wr1, robust_share, integral_ratio, adaptation_rate_over_wr1, y_ref_V, g_over_wr1_V)")
      .opt("raoc-lines", "0", "raster lines of the RAOC vs I runs (0: 1 with --quick, else 4)")
      .flag("quiet", "no progress lines");
  if (!a.parse(argv)) return a.exit_code();
  afm::scan::ReproduceOptions o;
  o.quick = a.has("quick");
  o.verbose = !a.has("quiet");
  double seed = 1;
  if (!a.number_ok("seed", seed, 0, 9007199254740992.0)) return 2;
  o.seed = static_cast<uint64_t>(seed);
  double rl = 0;
  if (!a.number_ok("raoc-lines", rl, 0, 1024)) return 2;
  o.raoc_lines = static_cast<int>(rl);
  std::stringstream ss(a.get("only"));
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) {
      if (item != "raoc" && item != "creep" && item != "pid" && item != "ff" && item != "vs" && item != "tune" && item != "zcal") {
        std::cerr << "afm reproduce: --only: unknown experiment \"" << item << "\" (raoc, creep, pid, ff, vs, tune, zcal)\n";
        return 2;
      }
      o.only.push_back(item);
    }
  if (a.has("raoc-tuning")) {
    afm::Json j;
    try {
      j = afm::Json::parse(a.get("raoc-tuning"));
    } catch (const std::exception& e) {
      std::cerr << "afm reproduce: --raoc-tuning: " << e.what() << "\n";
      return 2;
    }
    auto& t = o.raoc_tuning;
    const std::pair<const char*, double*> fields[] = {{"p_over_fr1", &t.p_over_fr1},
                                                      {"observer_over_fr1", &t.observer_over_fr1},
                                                      {"rate_over_wr1", &t.rate_over_wr1},
                                                      {"robust_share", &t.robust_share},
                                                      {"integral_ratio", &t.integral_ratio},
                                                      {"adaptation_rate_over_wr1", &t.adaptation_rate_over_wr1},
                                                      {"y_ref_V", &t.y_ref_V},
                                                      {"g_over_wr1_V", &t.g_over_wr1_V}};
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool known = false;
      for (const auto& [k, ptr] : fields)
        if (it.key() == k && it.value().is_number()) {
          *ptr = it.value().get<double>();
          known = true;
        }
      if (!known) {
        std::cerr << "afm reproduce: --raoc-tuning: unknown or non-numeric field " << it.key() << "\n";
        return 2;
      }
    }
  }
  auto r = afm::scan::Reproduce(o);
  if (!r.ok()) {
    std::cerr << "afm reproduce: " << r.message() << "\n";
    return 1;
  }
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;
  if (auto st = afm::scan::WriteReproduction(*r, out); !st.ok()) {
    std::cerr << "afm reproduce: " << st.message() << "\n";
    return 1;
  }
  for (const auto& [what, how] : r->identification) std::printf("identified %s:\n  %s\n", what.c_str(), how.c_str());
  std::printf("%-34s %10s %10s %10s %6s\n", "id", "thesis", "ours", "threshold", "pass");
  int failed = 0;
  for (const auto& row : r->rows) {
    std::printf("%-34s %10.4g %10.4g %10s %6s  %s\n", row.id.c_str(), row.thesis, row.ours, row.threshold.c_str(),
                row.has_threshold ? (row.pass ? "yes" : "NO") : "", row.unit.c_str());
    if (row.has_threshold && !row.pass) ++failed;
  }
  std::printf("%.1f s; wrote %s/reproduction.md, %s/reproduction.json, %s/reproduction/*.svg; %d threshold(s) not met\n", r->seconds,
              out.c_str(), out.c_str(), out.c_str(), failed);
  return 0;
}

}  // namespace

AFM_COMMAND("reproduce", "regenerate the thesis reproduction table (RAOC vs I, creep compensation, PID vs I, feedforward, variable speed)",
            Run);
