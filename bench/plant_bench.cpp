// Cost of one 60 kHz plant step (instrument-model issue, "Speed"). Rows gathered by bench/run.sh.
#include <benchmark/benchmark.h>

#include <cmath>

#include "afm/physics/modal_plant.hpp"
#include "afm/physics/physical_plant.hpp"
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
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_ThesisRigStep);

// Physical plant (appendix-a profile) held in contact, pressing ~20 nm, with a small 1 kHz
// modulation of Vz so the contact solver works every substep.
static void BM_PhysicalStepInContact(benchmark::State& state) {
  auto prof = LoadProfile("appendix-a");
  PhysicalPlantParams p = prof->physical;
  p.gap0_m = 0.0;
  auto plant = PhysicalPlant::Create(p);
  PlantInput in;
  PlantOutput out;
  for (int k = 0; k < 6000; ++k) {  // settle in contact
    in.vz_V = 0.15 * k / 6000.0;
    (*plant)->Step(in, &out);
  }
  long k = 0;
  for (auto _ : state) {
    in.vz_V = 0.15 + 0.01 * std::sin(0.1047 * static_cast<double>(k++));
    (*plant)->Step(in, &out);
    benchmark::DoNotOptimize(out);
  }
  if (!out.in_contact) state.SkipWithError("left contact");
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_PhysicalStepInContact);

// The CVODE reference of the same model and input (quantisation off in both for comparability).
static void BM_PhysicalReferenceStepInContact(benchmark::State& state) {
  auto prof = LoadProfile("appendix-a");
  PhysicalPlantParams p = prof->physical;
  p.gap0_m = 0.0;
  auto ref = PhysicalReference::Create(p, nullptr, 1e-9);
  PlantInput in;
  PlantOutput out;
  for (int k = 0; k < 600; ++k) {
    in.vz_V = 0.15 * k / 600.0;
    (*ref)->Step(in, &out);
  }
  long k = 0;
  for (auto _ : state) {
    in.vz_V = 0.15 + 0.01 * std::sin(0.1047 * static_cast<double>(k++));
    (*ref)->Step(in, &out);
    benchmark::DoNotOptimize(out);
  }
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_PhysicalReferenceStepInContact);

BENCHMARK_MAIN();
