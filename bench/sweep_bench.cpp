// Sweep throughput (issue 15): `afm sweep` on the local engine (a pool of `afm sim` processes, one
// per core) against the same points run one after the other. Counter points_per_s (wall clock);
// the ratio row of bench/targets.json divides the two (on 2 cores about 2x is the limit).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
const std::string kAfm = std::string(AFM_BIN_DIR) + "/afm";
constexpr int kPoints = 8;

std::string Dir() { return (fs::temp_directory_path() / ("afm-sweep-bench-" + std::to_string(getpid()))).string(); }

// 8 points of tests/data/jobs/small-steps.json (seeds 1..8).
std::string WriteSweep() {
  const std::string d = Dir();
  fs::create_directories(d);
  std::ofstream f(d + "/sweep.json");
  f << R"({"schema": "afm-sweep/1", "base": ")" << AFM_SOURCE_DIR << R"(/tests/data/jobs/small-steps.json",
           "axes": [{"field": "/seed", "values": [1, 2, 3, 4, 5, 6, 7, 8]}]})";
  return d;
}

void BM_SweepLocalEngine(benchmark::State& st) {
  const std::string d = WriteSweep();
  for (auto _ : st) {
    fs::remove_all(d + "/out");
    if (std::system((kAfm + " sweep " + d + "/sweep.json --out " + d + "/out --quiet > /dev/null 2>&1").c_str()) != 0)
      st.SkipWithError("afm sweep failed");
  }
  st.counters["points_per_s"] = benchmark::Counter(static_cast<double>(kPoints) * st.iterations(), benchmark::Counter::kIsRate);
  fs::remove_all(d);
}
BENCHMARK(BM_SweepLocalEngine)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SweepPointsOneAfterTheOther(benchmark::State& st) {
  const std::string d = WriteSweep();
  for (auto _ : st)
    for (int k = 1; k <= kPoints; ++k) {
      const std::string out = d + "/seq" + std::to_string(k);
      if (std::system((kAfm + " sim --job " + AFM_SOURCE_DIR + "/tests/data/jobs/small-steps.json --seed " + std::to_string(k) + " --out " +
                       out + " > /dev/null 2>&1")
                          .c_str()) != 0)
        st.SkipWithError("afm sim failed");
    }
  st.counters["points_per_s"] = benchmark::Counter(static_cast<double>(kPoints) * st.iterations(), benchmark::Counter::kIsRate);
  fs::remove_all(d);
}
BENCHMARK(BM_SweepPointsOneAfterTheOther)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
