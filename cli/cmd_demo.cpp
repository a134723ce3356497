// `afm demo`: the main job of ./deploy/demo.sh - regenerates the thesis figures of the instrument
// model for the built-in default instrument and runs the default scan job (calibration steps on
// thesis-rig, in one process), one folder per command, and prints where the results are. Each step is an ordinary `afm` subcommand, so any
// figure can be re-run alone.
#include <chrono>
#include <cstdio>
#include <iostream>

#include "command.hpp"

namespace {

struct Step {
  const char* command;
  const char* what;
  std::vector<std::string> extra;
};

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("demo", "[--out DIR]");
  a.opt("out", "out/demo", "output directory (one sub-folder per figure)");
  if (!a.parse(argv)) return a.exit_code();
  const std::string out = a.get("out");
  if (!afm::cli::EnsureDir(out)) return 1;
  const std::vector<Step> steps = {
      {"force-curve", "Maugis-Dugdale force-separation and force curves (Fig. 4-1, 4-2, 6-2, 6-3)", {}},
      {"scanner-modes", "piezo tube scanner modes, geometry vs measured (Fig. 4-3)", {}},
      {"contact-frf", "in-contact Vz -> PSD response, pole-zero flipping (Fig. 4-5, 4-6)", {}},
      {"frf", "thesis-rig Vz -> PSD, time-domain plant vs analytic (6.9.2)", {}},
      {"creep", "creep step and double step, LTI vs logarithmic (Fig. 4-28 to 4-30)", {}},
      {"hysteresis", "hysteresis loops and nonlinear sensitivity (Fig. 4-21 to 4-24)", {}},
      {"cantilever", "cantilever modes and thermal noise (2.4, App. A)", {}},
      {"sample", "calibration steps and tip dilation (Fig. 6-34)", {}},
      {"sim",
       "the default scan job: thesis-rig imaging the Si calibration steps (in one process)",
       {"--job", "examples/jobs/calibration-steps.json"}},
  };
  int failed = 0;
  for (const auto& s : steps) {
    auto it = afm::cli::Registry().find(s.command);
    std::printf("\n=== afm %s: %s\n", s.command, s.what);
    std::fflush(stdout);
    if (it == afm::cli::Registry().end()) {
      std::printf("    (command not available in this build)\n");
      ++failed;
      continue;
    }
    std::vector<std::string> args = {"--out", out + "/" + s.command};
    args.insert(args.end(), s.extra.begin(), s.extra.end());
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = it->second.run(args);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("    -> %s/%s (%.1f s)%s\n", out.c_str(), s.command, dt, rc ? "  FAILED" : "");
    failed += rc ? 1 : 0;
  }
  std::printf("\ndemo: %zu figure sets in %s, %d failed\n", steps.size(), out.c_str(), failed);
  return failed ? 1 : 0;
}

}  // namespace

AFM_COMMAND("demo", "the main job: regenerate the thesis figures (./deploy/demo.sh)", Run);
