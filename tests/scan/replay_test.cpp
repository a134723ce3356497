// Replay (afm-plant's second backend, replay.hpp): a raster recorded with options.record played
// back gives the recorded images (to the CSV's 10 digits), whatever controller answers; the
// controller's answers are the ones it would have given on the recorded signal.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/scan/recorder.hpp"
#include "afm/scan/replay.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Json RecordedJob() {
  return Json{{"schema", "afm-job/1"},
              {"profile", "thesis-rig"},
              {"sample", {{"builtin", "si_steps_530"}, {"phase_um", -0.5}}},
              {"scan", {{"size_um", 2}, {"lines", 3}, {"pixels", 32}, {"speed_um_s", 20}}},
              {"setpoint", {{"psd_V", 0.1}}},
              {"engage", {{"start_gap_nm", 200}, {"speed_um_s", 2}, {"settle_s", 0.02}}},
              {"controller", {{"name", "i"}, {"params", {{"ki", 700}}}}},
              {"options", {{"record", true}}},
              {"seed", 4}};
}
Result<SimResult> RunJobJson(const Json& j, const std::string& record = "") {
  auto job = Job::FromJson(j, "job");
  if (!job.ok()) return job.status();
  auto s = Configure(*job);
  if (!s.ok()) return s.status();
  return RunSim(*s, record);
}
double MaxAbsDiff(const Image& a, const Image& b) {
  double m = 0;
  for (size_t i = 0; i < a.z.size(); ++i) m = std::max(m, std::fabs(a.z[i] - b.z[i]));
  return a.z.size() == b.z.size() ? m : 1e300;
}
}  // namespace

TEST(Replay, ReproducesTheRecordedImagesWhateverTheController) {
  const std::string dir = ::testing::TempDir() + "/replay_rec";
  auto orig = RunJobJson(RecordedJob(), dir + "/recording/recording.json");
  ASSERT_TRUE(orig.ok()) << orig.message();
  const std::string side = dir + "/recording/recording.json";
  // Replay with the recorded controller, and with a (much worse) other one: same images.
  for (const Json& ctl : {Json(), Json{{"name", "i"}, {"params", {{"ki", 50}}}}}) {
    Json rj = {{"schema", "afm-job/1"}, {"replay", {{"recording", side}}}};
    if (!ctl.is_null()) rj["controller"] = ctl;
    auto rep = RunJobJson(rj);
    ASSERT_TRUE(rep.ok()) << rep.message();
    EXPECT_EQ(rep->summary["replay"], side);
    EXPECT_DOUBLE_EQ(rep->scan_time_s, orig->scan_time_s);
    for (int d = 0; d < 2; ++d) {
      EXPECT_LT(MaxAbsDiff(orig->images[d][kHeightVz], rep->images[d][kHeightVz]), 1e-15);  // m
      EXPECT_LT(MaxAbsDiff(orig->images[d][kHeightZ], rep->images[d][kHeightZ]), 1e-15);
      EXPECT_LT(MaxAbsDiff(orig->images[d][kError], rep->images[d][kError]), 1e-9);  // V
      EXPECT_LT(MaxAbsDiff(orig->images[d][kTruth], rep->images[d][kTruth]), 1e-15);
    }
    EXPECT_NEAR(rep->steps[kTrace].height_image_m, orig->steps[kTrace].height_image_m, 1e-12);
  }
}

TEST(Replay, TheControllerAnswersTheRecordedSignalOpenLoop) {
  const std::string dir = ::testing::TempDir() + "/replay_open";
  ASSERT_TRUE(RunJobJson(RecordedJob(), dir + "/recording/recording.json").ok());
  auto job = Job::FromJson({{"schema", "afm-job/1"}, {"replay", {{"recording", dir + "/recording/recording.json"}}}}, "job");
  ASSERT_TRUE(job.ok()) << job.message();
  EXPECT_FALSE(job->record);  // a replay does not record itself again
  auto s = Configure(*job);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_NE(s->replay, nullptr);  // the recording the job's plant plays
  const RasterRecording& R = *s->replay;
  struct Sink final : loop::SampleSink {
    std::vector<double> vz, answer;
    void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput&) noexcept override {
      vz.push_back(f.vz_applied_V);
      answer.push_back(a.vz_V);
    }
  } sink;
  struct Obs final : SequenceObserver {
    loop::SampleSink* s;
    loop::SampleSink* BeginRaster(const RasterStart&) override { return s; }
  } obs;
  obs.s = &sink;
  SequenceOptions o;
  o.observer = &obs;
  auto q = RunSequence(*s, o);
  ASSERT_TRUE(q.ok()) << q.message();
  ASSERT_EQ(sink.vz.size(), R.size());
  EXPECT_EQ(q->raster_samples, R.size());
  // The frames carry the recorded command; the same controller on the same signal, started
  // bumplessly from the recorded command, answers (almost) what was recorded one sample later.
  double worst = 0;
  for (size_t k = 0; k + 1 < R.size(); ++k) {
    ASSERT_EQ(sink.vz[k], R.vz_V[k]);
    worst = std::max(worst, std::fabs(sink.answer[k] - R.vz_V[k + 1]));
  }
  EXPECT_LT(worst, 1e-6);
}

TEST(Replay, RefusesWhatCannotBeReplayedNamingTheField) {
  auto bad = Job::FromJson({{"schema", "afm-job/1"}, {"replay", {{"recording", "/nonexistent/rec.json"}}}}, "job");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("job.replay.recording"), std::string::npos) << bad.message();
  // The measured piezo recording has no job: not a raster recording.
  auto piezo = Job::FromJson(
      {{"schema", "afm-job/1"}, {"replay", {{"recording", std::string(AFM_TEST_DATA_DIR) + "/piezo-hysteresis-150V-1Hz/recording.json"}}}},
      "job");
  ASSERT_FALSE(piezo.ok());
  EXPECT_NE(piezo.message().find("options.record"), std::string::npos) << piezo.message();
  // Fields other than controller and seed are the recording's: refused.
  auto extra = Job::FromJson({{"schema", "afm-job/1"}, {"replay", {{"recording", "x"}}}, {"scan", Json::object()}}, "job");
  ASSERT_FALSE(extra.ok());
  EXPECT_NE(extra.message().find("job.scan"), std::string::npos) << extra.message();
}
