// Closed-loop simulation throughput (control-and-scanning issue, "Speed"): samples per second of
// loop::RunLoop = plant step + sensor frame + in-process link + controller update, while raster
// scanning the 530 nm calibration steps. Goals: >= 1e6 samples/s for thesis-rig with I,
// >= 2e5 samples/s for the physical plant.
#include <benchmark/benchmark.h>

#include "afm/control/raoc.hpp"
#include "afm/control/registry.hpp"
#include "afm/loop/loop.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/sim.hpp"
#include "afm/scan/trajectory.hpp"

using namespace afm;

namespace {

void RunBench(benchmark::State& state, const std::string& profile, const Json& spec, double gap0_m,
              const std::string& sample_name = "si_steps_530") {
  auto prof = physics::LoadProfile(profile);
  if (!prof.ok()) {
    state.SkipWithError(prof.message().c_str());
    return;
  }
  auto sp = physics::BuiltInSample(sample_name);
  auto sample = physics::Sample::Create(*sp);
  prof->modal.gap0_m = gap0_m;
  prof->physical.gap0_m = gap0_m;
  auto plant = physics::CreatePlant(*prof, &*sample);
  if (!plant.ok()) {
    state.SkipWithError(plant.message().c_str());
    return;
  }
  control::ControllerContext ctx;
  ctx.sample_period_s = (*plant)->sample_period_s();
  auto c = control::ControllerRegistry::CreateFromSpec(spec, ctx);
  if (!c.ok()) {
    state.SkipWithError(c.message().c_str());
    return;
  }
  scan::RasterParams rp;
  rp.lines = 8192;  // 327 M samples at 30 um/s: never ends within the benchmark
  rp.speed_m_s = 30e-6;
  scan::RasterCalibration cal;
  cal.setpoint_V = 0.1;
  auto traj = scan::RasterTrajectory::Create(rp, cal);
  if (!traj.ok()) {
    state.SkipWithError(traj.message().c_str());
    return;
  }
  loop::InProcessLink link(c->get());
  loop::LoopState st;
  (*plant)->Reset(1);
  const uint64_t chunk = 60000;
  uint64_t total = 0;
  for (auto _ : state) {
    loop::RunLoop(**plant, link, *traj, &st, nullptr, chunk);
    total += chunk;
  }
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(total), benchmark::Counter::kIsRate);
  if (!st.last.in_contact) state.counters["out_of_contact_at_end"] = 1;
}

}  // namespace

static void BM_LoopThesisRigI(benchmark::State& s) { RunBench(s, "thesis-rig", Json{{"name", "i"}, {"params", {{"ki", 700}}}}, -50e-9); }
BENCHMARK(BM_LoopThesisRigI)->Unit(benchmark::kMillisecond);

static void BM_LoopThesisRigRaoc(benchmark::State& s) {
  // Design from the characteristics (6.9.1 defaults: DC gain 0.3 V/V, 380 Hz / 430 Hz pair).
  auto params = control::RaocDesignFromCharacteristics(control::RaocCharacteristics{});
  if (!params.ok()) {
    s.SkipWithError(params.message().c_str());
    return;
  }
  RunBench(s, "thesis-rig", Json{{"name", "raoc"}, {"params", *params}}, -50e-9);
}
BENCHMARK(BM_LoopThesisRigRaoc)->Unit(benchmark::kMillisecond);

static void BM_LoopPhysicalI(benchmark::State& s) {
  RunBench(s, "appendix-a", Json{{"name", "i"}, {"params", {{"ki", 500}}}}, -20e-9, "flat");
}
BENCHMARK(BM_LoopPhysicalI)->Unit(benchmark::kMillisecond);

// A whole 256 x 256 image at 1 line/s on thesis-rig with I (15.4 M samples; goal < 20 s):
// examples/jobs/steps-256x256-1hz.json through Configure + RunSim (engage, raster, retract,
// image assembly and metrics; files not written).
static void BM_Image256x256At1Hz(benchmark::State& s) {
  auto job = scan::Job::Load(std::string(AFM_SOURCE_DIR) + "/examples/jobs/steps-256x256-1hz.json");
  if (!job.ok()) {
    s.SkipWithError(job.message().c_str());
    return;
  }
  double samples = 0;
  for (auto _ : s) {
    auto setup = scan::Configure(*job);
    if (!setup.ok()) {
      s.SkipWithError(setup.message().c_str());
      return;
    }
    auto r = scan::RunSim(*setup);
    if (!r.ok()) {
      s.SkipWithError(r.message().c_str());
      return;
    }
    samples = static_cast<double>(r->samples);
  }
  s.counters["samples"] = samples;
}
BENCHMARK(BM_Image256x256At1Hz)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

BENCHMARK_MAIN();
