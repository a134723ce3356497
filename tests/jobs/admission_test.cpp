// Admission at submit (libs/jobs admission.hpp, queue.hpp): the estimate of a job's samples
// against the raster planner and a run, the ceilings and their refusals (field, limit,
// estimate), unknown controllers, names outside the allowed folders, deeply nested documents,
// the queue's capacity (queue_full) and the retention of finished jobs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "afm/jobs/admission.hpp"
#include "afm/jobs/queue.hpp"
#include "afm/jobs/wire.hpp"
#include "afm/scan/sim.hpp"
#include "job_fixtures.hpp"

using namespace afm;
using namespace afm::jobs;
namespace fs = std::filesystem;

namespace {

using test_support::TempDir;
Json Tiny(int lines = 2) { return test_support::TinyJobDoc(lines); }

scan::Job Parse(const Json& j) {
  auto job = scan::Job::FromJson(j, "job");
  EXPECT_TRUE(job.ok()) << job.message();
  return *job;
}

}  // namespace

TEST(Admission, RasterEstimateIsThePlannersCountAndTheTotalBoundsARun) {
  for (const Json& doc : {Tiny(3), [] {
                            Json j = Tiny(4);
                            j["scan"]["kind"] = "ramp";
                            j["scan"]["turn_hold_s"] = 0.001;
                            j["scan"]["line_hold_s"] = 0.002;
                            return j;
                          }()}) {
    const scan::Job job = Parse(doc);
    auto setup = scan::Configure(job);
    ASSERT_TRUE(setup.ok()) << setup.message();
    scan::RasterCalibration cal;
    cal.k_xy_m_per_V = setup->k_xy_m_per_V;
    cal.sample_period_s = setup->plant->sample_period_s();
    auto traj = scan::RasterTrajectory::Create(job.scan, cal);
    ASSERT_TRUE(traj.ok());
    const JobEstimate e = EstimateJob(job);
    EXPECT_EQ(e.raster_samples, static_cast<double>(traj->planned_samples()));
    auto run = scan::RunSim(*setup);
    ASSERT_TRUE(run.ok()) << run.message();
    // Upper bound: the engage's worst case (the whole max_travel at the approach speed) is in it.
    EXPECT_GE(e.samples, static_cast<double>(run->samples));
    EXPECT_LE(e.samples - run->samples, std::ceil(job.engage.max_travel_m / job.engage.speed_m_s * 60000.0) + 10);
    EXPECT_NEAR(e.duration_s, e.samples / 60000.0, 1e-9);
    EXPECT_EQ(e.image_bytes, job.scan.lines * job.scan.pixels * 104.0);
  }
}

TEST(Admission, CeilingsRefuseNamingTheFieldTheLimitAndTheEstimate) {
  AdmissionOptions o;
  EXPECT_TRUE(CheckAdmission(Parse(Tiny()), o).ok());
  // Months of samples: 8192 lines of 1 mm at 1 nm/s.
  Json slow = Tiny();
  slow["scan"] = {{"size_um", 1000}, {"lines", 8192}, {"pixels", 64}, {"speed_um_s", 0.001}};
  const Status s = CheckAdmission(Parse(slow), o);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("job.scan: estimated samples"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("exceed the limit 1e+09 (max_samples)"), std::string::npos) << s.message();
  // Gigabytes of image memory: 8192 x 8192 pixels.
  Json big = Tiny(8192);
  big["scan"]["pixels"] = 8192;
  big["scan"]["speed_um_s"] = 10000;
  const Status m = CheckAdmission(Parse(big), o);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.message().find("job.scan.pixels: estimated image memory bytes 6.97932e+09 exceed the limit 1.07374e+09"), std::string::npos)
      << m.message();
  // Duration and disk, with the ceilings lowered.
  o.max_duration_s = 1;
  EXPECT_NE(CheckAdmission(Parse(Tiny()), o).message().find("(max_duration_s)"), std::string::npos);
  o = AdmissionOptions();
  o.max_disk_bytes = 1000;
  EXPECT_NE(CheckAdmission(Parse(Tiny()), o).message().find("(max_disk_bytes)"), std::string::npos);
  std::string why;
  o.queue_capacity = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(why, "admission.queue_capacity: value 0 out of range [1, 1e+06] (--queue-capacity)");
}

TEST(Admission, UnknownControllersAreRefusedWithTheNamesThatExist) {
  Json j = Tiny();
  j["controller"] = {{"name", "pid2"}};
  const Status s = CheckAdmission(Parse(j), AdmissionOptions());
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("job.controller.name: unknown controller \"pid2\""), std::string::npos) << s.message();
  for (const char* name : {"i", "pi", "pid", "raoc"}) EXPECT_NE(s.message().find(name), std::string::npos) << s.message();
  j["controller"] = {{"name", "i"}, {"params", {{"ki", -5}}}};
  EXPECT_FALSE(CheckAdmission(Parse(j), AdmissionOptions()).ok());
}

TEST(Admission, SubmitRefusesBadNamesDeepDocumentsAndAFullQueue) {
  const std::string d = TempDir("submit");
  auto store = MakeFileStore(d + "/data");
  ASSERT_TRUE(store->Open().ok());
  const PathPolicy files = PathPolicy::Make({d + "/data", std::string(AFM_SOURCE_DIR) + "/profiles"}, d + "/data");
  AdmissionOptions o;
  o.queue_capacity = 3;
  o.retained_finished = 2;
  Queue q(store.get(), o, &files);
  // The known crash: a 300-character profile name (a file name too long for the file system).
  Json j = Tiny();
  j["profile"] = std::string(300, 'p');
  auto a = q.Submit("long", "c", j.dump());
  EXPECT_FALSE(a.accepted);
  EXPECT_EQ(a.refusal, Refusal::kInvalidJob);
  EXPECT_NE(a.reason.find("job.profile: profile \"pppp"), std::string::npos) << a.reason;
  EXPECT_NE(a.reason.find("thesis-rig"), std::string::npos) << a.reason;  // the names that exist
  // A path out of the allowed folders, and the same profile by a path inside them.
  j["profile"] = std::string(AFM_SOURCE_DIR) + "/profiles/../tests/data/../../profiles/../README.md";
  a = q.Submit("dots", "c", j.dump());
  EXPECT_FALSE(a.accepted);
  EXPECT_NE(a.reason.find("outside the allowed folders"), std::string::npos) << a.reason;
  j["profile"] = std::string(AFM_SOURCE_DIR) + "/profiles/thesis-rig.json";
  ASSERT_TRUE(q.Submit("by-path", "c", j.dump()).accepted);
  // A height map that is a FIFO in the data folder: refused at submit, never opened.
  ASSERT_EQ(mkfifo((d + "/data/map.csv").c_str(), 0600), 0);
  j = Tiny();
  j["sample"] = {{"type", "height_map"}, {"path", d + "/data/map.csv"}};
  a = q.Submit("fifo", "c", j.dump());
  EXPECT_FALSE(a.accepted);
  EXPECT_NE(a.reason.find("job.sample.path: "), std::string::npos) << a.reason;
  EXPECT_NE(a.reason.find("not a regular file"), std::string::npos) << a.reason;
  // Nested 100 000 deep: refused by the pre-scan, nothing persisted.
  std::string deep = "{\"schema\": \"afm-job/1\", \"x\": " + std::string(100000, '[') + std::string(100000, ']') + "}";
  a = q.Submit("deep", "c", deep);
  EXPECT_FALSE(a.accepted);
  EXPECT_EQ(a.refusal, Refusal::kLimit);
  EXPECT_EQ(a.reason, "job: nesting depth 100001 exceeds the limit 64");
  EXPECT_EQ(store->Recover().jobs.size(), 1u);
  // Capacity: 3 unfinished jobs (the running one counts), then queue_full.
  ASSERT_TRUE(q.Submit("b", "c", Tiny().dump()).accepted);
  ASSERT_EQ(*q.StartNext(), "by-path");
  ASSERT_TRUE(q.Submit("c", "c", Tiny().dump()).accepted);
  a = q.Submit("d", "c", Tiny().dump());
  EXPECT_FALSE(a.accepted);
  EXPECT_EQ(a.refusal, Refusal::kQueueFull);
  EXPECT_EQ(std::string(ToWire(a.refusal)), "queue_full");
  EXPECT_NE(a.reason.find("the limit 3 (queue_capacity)"), std::string::npos) << a.reason;
  // Finishing frees a place; finished jobs beyond retained_finished leave the memory but are
  // still found (the store's tombstone) and their ids stay used.
  q.Finish("by-path", JobState::kFailed, "test");
  q.EndRunning();
  ASSERT_TRUE(q.Submit("d", "c", Tiny().dump()).accepted);
  q.Cancel("b");
  q.Cancel("c");
  EXPECT_EQ(q.List("").size(), 3u);  // d queued + the 2 retained finished (b, c)
  const auto old = q.Find("by-path");
  ASSERT_TRUE(old.has_value());
  EXPECT_EQ(old->state, JobState::kFailed);
  EXPECT_EQ(old->reason, "test");
  a = q.Submit("by-path", "c", Tiny().dump());
  EXPECT_FALSE(a.accepted);
  EXPECT_EQ(a.refusal, Refusal::kDuplicateId);
}

// afm-scan's command line: the ceilings as options; every option refuses a non-number, a value out
// of its range and (for the counts) a fraction, naming the option and the range.
TEST(Admission, CommandLineCeilingsAreCheckedNamingTheOption) {
  auto parse = [](std::vector<std::string> argv) {
    ArgParser a("afm-scan", "");
    DeclareAdmissionOptions(&a);
    EXPECT_TRUE(a.parse(argv));
    AdmissionOptions o;
    o.max_samples = -7;  // unchanged on a refusal
    const Status st = AdmissionOptionsOf(a, &o);
    EXPECT_EQ(st.ok(), o.max_samples != -7);
    return st.ok() ? Result<AdmissionOptions>(o) : Result<AdmissionOptions>(st);
  };
  const auto d = parse({});
  ASSERT_TRUE(d.ok()) << d.message();
  const AdmissionOptions def;
  EXPECT_EQ(d->max_samples, def.max_samples);
  EXPECT_EQ(d->queue_capacity, def.queue_capacity);
  EXPECT_EQ(d->json.max_bytes, def.json.max_bytes);
  EXPECT_EQ(d->json.max_depth, def.json.max_depth);

  const auto set = parse({"--max-samples", "5e6", "--queue-capacity", "7", "--max-job-depth", "12", "--max-disk-bytes", "1e9"});
  ASSERT_TRUE(set.ok()) << set.message();
  EXPECT_EQ(set->max_samples, 5e6);
  EXPECT_EQ(set->queue_capacity, 7);
  EXPECT_EQ(set->json.max_depth, 12);
  EXPECT_EQ(set->max_disk_bytes, 1e9);

  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--max-samples", "0"}, "--max-samples: value 0 out of range [1, 1e+12]"},
      {{"--max-samples", "nan"}, "--max-samples: must be a number"},
      {{"--max-duration-s", "1e99"}, "--max-duration-s: value 1e+99 out of range"},
      {{"--max-image-bytes", "-1"}, "--max-image-bytes: value -1 out of range"},
      {{"--queue-capacity", "2.5"}, "--queue-capacity: must be a whole number"},
      {{"--queue-capacity", "ten"}, "--queue-capacity: must be a number, got \"ten\""},
      {{"--retained-finished", "-1"}, "--retained-finished: value -1 out of range [0, 1e+07]"},
      {{"--max-job-bytes", "1"}, "--max-job-bytes: value 1 out of range [2,"},
      {{"--max-job-depth", "100000"}, "--max-job-depth: value 100000 out of range [1, 64]"},
      {{"--max-job-bytes", "3e6"}, "--max-job-bytes: value 3e+06 out of range [2, 2.09715e+06]"},
      {{"--max-disk-bytes", ""}, "--max-disk-bytes: must be a number"},
  };
  for (const auto& [argv, want] : bad) {
    const auto r = parse(argv);
    ASSERT_FALSE(r.ok()) << argv[0] << " " << argv[1];
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.message().find(want), std::string::npos) << r.message();
  }
}

// The data folder's quota: a job whose estimated files would take the folder over it is refused
// (limit, naming data_quota_bytes); below it, accepted.
TEST(Admission, TheDataFolderQuotaRefusesNewJobs) {
  const std::string d = TempDir("quota");
  fs::create_directories(d + "/data");
  {
    std::ofstream f(d + "/data/old-results.bin", std::ios::binary);
    f << std::string(3 << 20, 'x');  // 3 MiB held already
  }
  for (const double quota : {3.0 * (1 << 20), 64.0 * (1 << 20)}) {
    auto store = MakeFileStore(d + "/data");
    ASSERT_TRUE(store->Open().ok());
    AdmissionOptions o;
    o.data_quota_bytes = quota;
    std::string why;
    ASSERT_TRUE(o.IsValid(&why)) << why;
    Queue q(store.get(), o);
    const auto a = q.Submit(quota < 4e6 ? "over" : "under", "c", Tiny().dump());
    if (quota < 4e6) {
      EXPECT_FALSE(a.accepted);
      EXPECT_EQ(a.refusal, Refusal::kLimit);
      EXPECT_NE(a.reason.find("data folder: 3.14573e+06 bytes held"), std::string::npos) << a.reason;
      EXPECT_NE(a.reason.find("(data_quota_bytes)"), std::string::npos) << a.reason;
    } else {
      EXPECT_TRUE(a.accepted) << a.reason;
    }
  }
}

// A job's auto_tune adds the procedure's experiments (its approach and the FRF experiment: 12 s of
// closed-loop injection by default, or the open-loop rounds' 3 s x 15) to the samples, the
// instrument time and the disk (18 recorded channels), so that a ceiling sees them at submit.
// The tuned job (its speed chosen after admission) against the same ceilings: its experiments
// are not counted again, and a tuned speed too slow for max_duration_s is refused naming both.
TEST(Admission, TheTunedJobIsCheckedAtItsTunedSpeed) {
  Json doc = Tiny(2);
  doc["auto_tune"] = true;
  const scan::Job fast = Parse(doc);
  AdmissionOptions o;
  scan::Job plain = fast;
  plain.auto_tune.enabled = false;
  o.max_duration_s = EstimateJob(plain).duration_s + 1;
  EXPECT_TRUE(CheckTunedJob(fast, o).ok()) << CheckTunedJob(fast, o).message();  // the experiments are done
  EXPECT_FALSE(CheckAdmission(fast, o).ok());                                    // at submit they count
  scan::Job slow = fast;
  slow.scan.speed_m_s = fast.scan.trace_speed() / 100;
  const Status st = CheckTunedJob(slow, o);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(st.message().rfind("auto_tune: the tuned job (speed ", 0), 0u) << st.message();
  EXPECT_NE(st.message().find("max_duration_s"), std::string::npos) << st.message();
}

TEST(Admission, AutoTuneAddsTheProceduresExperiments) {
  const JobEstimate plain = EstimateJob(Parse(Tiny(2)));
  Json at = Tiny(2);
  at["auto_tune"] = true;
  const JobEstimate closed = EstimateJob(Parse(at));
  EXPECT_GE(closed.samples - plain.samples, 12.05 * 60000.0);
  EXPECT_NEAR(closed.duration_s, closed.samples / 60000.0, 1e-9);
  EXPECT_GE(closed.disk_bytes - plain.disk_bytes, 12.05 * 60000.0 * 18 * 25);
  at["auto_tune"] = Json{{"frf", "open_loop"}};
  const JobEstimate open = EstimateJob(Parse(at));
  EXPECT_GE(open.samples - plain.samples, 45.2 * 60000.0);
  // Step 1 ("air"): its 8.2 s of injection after a 0.4 s hold, recorded like the FRF experiment.
  at["auto_tune"] = Json{{"air", true}};
  const JobEstimate air = EstimateJob(Parse(at));
  EXPECT_GE(air.samples - closed.samples, 8.6 * 60000.0);
  EXPECT_GE(air.disk_bytes - closed.disk_bytes, 8.6 * 60000.0 * 18 * 25);
  EXPECT_NEAR(air.duration_s, air.samples / 60000.0, 1e-9);
  at["auto_tune"] = Json{{"injection", {{"duration_s", 100}}}};
  const JobEstimate longer = EstimateJob(Parse(at));
  EXPECT_GE(longer.samples - plain.samples, 100 * 60000.0);
  // A ceiling refuses it naming the estimate.
  AdmissionOptions o;
  o.max_duration_s = plain.duration_s + 5;
  EXPECT_TRUE(CheckAdmission(Parse(Tiny(2)), o).ok());
  at["auto_tune"] = true;
  const Status st = CheckAdmission(Parse(at), o);
  EXPECT_EQ(st.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(st.message().find("max_duration_s"), std::string::npos) << st.message();
}
