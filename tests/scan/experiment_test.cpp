// The injection port (experiment.hpp): a streamed waveform (afm-plant's InjectionBlocks) gives
// the same experiment as the one generated in-process, bit for bit; a lost stream ends the
// experiment with its reason and the tip is released.
#include <gtest/gtest.h>

#include "afm/scan/experiment.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Json SmallJob() {
  return Json{{"schema", "afm-job/1"},
              {"profile", "thesis-rig"},
              {"sample", {{"builtin", "si_steps_530"}, {"phase_um", -0.5}}},
              {"scan", {{"size_um", 2}, {"lines", 2}, {"pixels", 32}, {"speed_um_s", 10}}},
              {"setpoint", {{"psd_V", 0.1}}},
              {"engage", {{"start_gap_nm", 200}, {"speed_um_s", 2}, {"settle_s", 0.02}}},
              {"controller", {{"name", "i"}, {"params", {{"ki", 200}}}}},
              {"seed", 2}};
}
struct Streamed final : InjectionSource {
  std::vector<double> r;
  size_t k = 0, lose_at = SIZE_MAX;
  bool Next(double* v) noexcept override {
    if (k >= lose_at) return false;
    *v = k < r.size() ? r[k] : 0.0;
    ++k;
    return true;
  }
  std::string lost_reason() const override { return "stream lost (test)"; }
};
Result<ExperimentRecord> RunExperimentOf(const InjectionSpec& inj, InjectionSource* src) {
  auto job = Job::FromJson(SmallJob(), "job");
  if (!job.ok()) return job.status();
  auto s = Configure(*job);
  if (!s.ok()) return s.status();
  ExperimentOptions o;
  o.injection = src;
  return RunInjectionExperiment(*s, inj, o);
}
}  // namespace

TEST(InjectionPort, StreamedWaveformGivesTheGeneratedExperimentBitForBit) {
  InjectionSpec inj;
  inj.duration_s = 0.2;
  inj.settle_s = 0.01;
  auto gen = RunExperimentOf(inj, nullptr);
  ASSERT_TRUE(gen.ok()) << gen.message();
  Streamed src;
  src.r = InjectionWaveform(inj, 60000.0);
  auto str = RunExperimentOf(inj, &src);
  ASSERT_TRUE(str.ok()) << str.message();
  EXPECT_FALSE(str->sequence.stopped);
  ASSERT_EQ(gen->r_V.size(), str->r_V.size());
  EXPECT_EQ(gen->r_V, str->r_V);
  EXPECT_EQ(gen->vz_V, str->vz_V);
  EXPECT_EQ(gen->psd_V, str->psd_V);
  // The injection is in the applied Vz: Vz - controller = r (no clamping at 0.02 V RMS).
  for (size_t i = 0; i < str->r_V.size(); ++i) ASSERT_NEAR(str->vz_V[i] - str->controller_V[i], str->r_V[i], 1e-12);
}

TEST(InjectionPort, LostStreamEndsTheExperimentAndReleasesTheTip) {
  InjectionSpec inj;
  inj.duration_s = 0.2;
  inj.settle_s = 0.01;
  Streamed src;
  src.r = InjectionWaveform(inj, 60000.0);
  src.lose_at = 3000;
  auto r = RunExperimentOf(inj, &src);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(r->sequence.stopped);
  EXPECT_EQ(r->sequence.stop_reason, "stream lost (test)");
  EXPECT_LT(r->r_V.size(), src.r.size());
  EXPECT_TRUE(r->sequence.retract.released);
}
