// The model doctor's cost per recording (issue 14 section 3 asks < 10 s for 120 000 samples on
// this 2-core machine with every candidate): CPU seconds of Diagnose on the suite's
// 120 000-sample weak-extra-mode recording (60 kHz, 10th-order thesis-rig nominal).
#include <benchmark/benchmark.h>

#include <ctime>

#include "afm/doctor/doctor.hpp"
#include "afm/doctor/suite.hpp"

namespace {

double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

void BM_DoctorDiagnose120k(benchmark::State& state) {
  afm::doctor::SuiteOptions so;
  so.quick = false;
  auto c = afm::doctor::MakeSuiteCase("weak_extra_mode", so);
  if (!c.ok()) {
    state.SkipWithError(c.message().c_str());
    return;
  }
  afm::doctor::Options o;
  o.keep_signals = false;
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = CpuSeconds();
    auto r = afm::doctor::Diagnose(c->rec, o);
    cpu += CpuSeconds() - c0;
    if (!r.ok()) {
      state.SkipWithError(r.message().c_str());
      return;
    }
    benchmark::DoNotOptimize(r->missing_physics.size());
  }
  state.counters["cpu_s_per_recording"] = cpu / static_cast<double>(state.iterations());
  state.counters["samples"] = static_cast<double>(c->rec.size());
}
BENCHMARK(BM_DoctorDiagnose120k)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
