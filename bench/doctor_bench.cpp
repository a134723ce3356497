// The model doctor's cost per recording (issue 14 section 3 asks < 10 s for 120 000 samples on
// this 2-core machine with every candidate): CPU seconds of Diagnose on the suite's
// 120 000-sample weak-extra-mode recording (60 kHz, 10th-order thesis-rig nominal), and on a
// 120 000-sample Bouc-Wen benchmark recording (doctor/benchmarks.hpp: 750 Hz, 15 periods of an
// 8000-sample multisine, 50 N RMS), where the nonlinearity test fires and the restoring-force
// candidates run (issue 14 part 2).
#include <benchmark/benchmark.h>

#include <ctime>

#include "afm/doctor/benchmarks.hpp"
#include "afm/doctor/doctor.hpp"
#include "afm/doctor/suite.hpp"

namespace {

double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

// CPU seconds of Diagnose on rec (one iteration), as counters.
void DiagnoseCounters(benchmark::State& state, const afm::recording::Recording& rec) {
  afm::doctor::Options o;
  o.keep_signals = false;
  double cpu = 0;
  for (auto _ : state) {
    const double c0 = CpuSeconds();
    auto r = afm::doctor::Diagnose(rec, o);
    cpu += CpuSeconds() - c0;
    if (!r.ok()) {
      state.SkipWithError(r.message().c_str());
      return;
    }
    benchmark::DoNotOptimize(r->missing_physics.size());
  }
  state.counters["cpu_s_per_recording"] = cpu / static_cast<double>(state.iterations());
  state.counters["samples"] = static_cast<double>(rec.size());
}

void BM_DoctorDiagnose120k(benchmark::State& state) {
  afm::doctor::SuiteOptions so;
  so.quick = false;
  auto c = afm::doctor::MakeSuiteCase("weak_extra_mode", so);
  if (!c.ok()) {
    state.SkipWithError(c.message().c_str());
    return;
  }
  DiagnoseCounters(state, c->rec);
}
BENCHMARK(BM_DoctorDiagnose120k)->Unit(benchmark::kSecond)->Iterations(1);

void BM_DoctorDiagnoseBoucWen120k(benchmark::State& state) {
  afm::doctor::MultisineOptions mo;
  mo.period_samples = 8000;
  mo.periods = 15;
  auto u = afm::doctor::Multisine(mo);
  if (!u.ok()) {
    state.SkipWithError(u.message().c_str());
    return;
  }
  afm::doctor::OscillatorRecordingOptions ro;
  ro.noise_rms_m = 5e-6;
  auto rec = afm::doctor::OscillatorRecording(afm::doctor::BoucWenBenchmark(), *u, ro);
  if (!rec.ok()) {
    state.SkipWithError(rec.message().c_str());
    return;
  }
  DiagnoseCounters(state, *rec);
}
BENCHMARK(BM_DoctorDiagnoseBoucWen120k)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
