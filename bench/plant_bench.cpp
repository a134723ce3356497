// Cost of one 60 kHz plant step (instrument-model issue, "Speed"). Rows gathered by bench/run.sh.
#include <benchmark/benchmark.h>

#include <cmath>

#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"

using namespace afm::physics;

// thesis-rig (10th-order modal plant) with its band-limited noise and the contact check, driven
// by a slow triangle in Vz so the branch predictor sees a realistic pattern.
static void BM_ThesisRigStep(benchmark::State& state) {
  auto prof = LoadProfile("thesis-rig");
  auto plant = ModalPlant::Create(prof->modal);
  (*plant)->SetSteadyState(0.0, true);
  PlantInput in;
  PlantOutput out;
  long k = 0;
  for (auto _ : state) {
    in.vz_V = 0.5 * std::sin(1e-3 * static_cast<double>(k++));
    (*plant)->Step(in, &out);
    benchmark::DoNotOptimize(out);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["s_per_step"] = benchmark::Counter(
      static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_ThesisRigStep);

BENCHMARK_MAIN();
