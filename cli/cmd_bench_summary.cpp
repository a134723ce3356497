// `afm bench-summary`: gathers Google Benchmark JSON outputs into the project's one table of
// numbers, targets and verdicts (build/bench/summary.json: rows {name, value, unit, target,
// better, ok}).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>

#include "afm/core/json.hpp"
#include "command.hpp"

namespace {

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("bench-summary", "[options] BENCH_JSON...");
  a.opt("targets", "bench/targets.json", "rows: benchmark, counter, scale, unit, target, better")
      .opt("out", "build/bench/summary.json", "summary file to write");
  if (!a.parse(argv)) return a.exit_code();
  auto targets = afm::ReadJsonFile(a.get("targets"));
  if (!targets.ok()) {
    std::cerr << targets.message() << "\n";
    return 1;
  }
  // benchmark name -> its JSON entry (aggregate-free runs).
  std::map<std::string, afm::Json> runs;
  for (const auto& f : a.positional()) {
    auto j = afm::ReadJsonFile(f);
    if (!j.ok()) {
      std::cerr << j.message() << "\n";
      return 1;
    }
    for (const auto& b : (*j)["benchmarks"]) runs[b.value("name", "")] = b;
  }
  afm::Json rows = afm::Json::array();
  int failed = 0;
  std::printf("%-58s %14s %-10s %10s %s\n", "benchmark", "value", "unit", "target", "ok");
  for (const auto& t : (*targets)["rows"]) {
    afm::Json row;
    row["name"] = t["name"];
    row["unit"] = t["unit"];
    row["target"] = t["target"];
    row["better"] = t["better"];
    const std::string bn = t["benchmark"];
    double value = NAN;
    if (auto it = runs.find(bn); it != runs.end()) {
      const std::string c = t["counter"];
      if (it->second.contains(c)) value = it->second[c].get<double>() * t.value("scale", 1.0);
    }
    if (t.contains("divide_by")) {
      const afm::Json& d = t["divide_by"];
      auto it = runs.find(d.value("benchmark", std::string()));
      const std::string c = d.value("counter", std::string());
      double den = NAN;
      if (it != runs.end() && it->second.contains(c)) den = it->second[c].get<double>();
      value = (std::isfinite(den) && den != 0) ? value / den : NAN;
    }
    const bool lower = t["better"] == "lower";
    const double target = t["target"];
    const bool ok = std::isfinite(value) && (lower ? value <= target : value >= target);
    row["value"] = std::isfinite(value) ? afm::Json(value) : afm::Json(nullptr);
    row["ok"] = ok;
    if (t.contains("ratio_of")) row["ratio_of"] = t["ratio_of"];
    failed += ok ? 0 : 1;
    rows.push_back(row);
    std::printf("%-58s %14.4g %-10s %s%9.4g %s\n", row["name"].get<std::string>().c_str(), value, row["unit"].get<std::string>().c_str(),
                lower ? "<=" : ">=", target, ok ? "yes" : (std::isfinite(value) ? "NO" : "missing"));
  }
  auto st = afm::WriteJsonFile(a.get("out"), rows);
  if (!st.ok()) {
    std::cerr << st.message() << "\n";
    return 1;
  }
  std::printf("\nwrote %s (%d of %zu rows miss their target)\n", a.get("out").c_str(), failed, rows.size());
  return 0;
}

}  // namespace

AFM_COMMAND("bench-summary", "gather benchmark results into build/bench/summary.json", Run);
