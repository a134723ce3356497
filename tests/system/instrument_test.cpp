// The networked instrument with real processes, a real RouDi and real DDS: every test brings an
// instrument up with `afm up` (its own DDS domain, instrument name, state and data folders),
// talks to it only through the `afm` client commands (DDS), and takes it down in TearDown, also
// when the test failed. Only one RouDi can run on a machine: ctest runs these tests under one
// resource lock, and a test refuses to start when another RouDi is already running (the fixture:
// tests/system/system_fixture.hpp).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/statvfs.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "afm/control/loop_analysis.hpp"
#include "afm/core/json.hpp"
#include "afm/physics/profile.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/approach_run.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/scan/creep_procedure.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/open_loop_frf.hpp"
#include "afm/scan/raoc_procedure.hpp"
#include "afm/scan/sim.hpp"
#include "afm/signal/lti.hpp"
#include "afm/tune/curve_file.hpp"
#include "afm/tune/force_curve.hpp"
#include "system_fixture.hpp"

namespace {

using namespace afm_system;

// `afm sweep --engine instrument` (issue 15): the points go as jobs to the running instrument
// (lockstep) and the table and every point's files equal the local engine's (afm sim); run again,
// the finished points are skipped.
TEST_F(Instrument, SweepOnTheInstrumentGivesTheLocalEnginesTable) {
  Up();
  {
    std::ofstream f(dir_ + "/sweep.json");
    f << R"({"schema": "afm-sweep/1", "base": ")" << kJobs << R"(/small-steps.json",
             "axes": [{"field": "/seed", "values": [3, 4]}, {"field": "/controller/params/ki", "values": [600]}]})";
  }
  Cmd c = Sh(kBin + "/afm sweep " + dir_ + "/sweep.json --out " + dir_ + "/local --quiet");
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm sweep " + dir_ + "/sweep.json --out " + dir_ + "/inst --engine instrument --quiet");
  ASSERT_EQ(c.rc, 0) << c.out << Slurp(dir_ + "/inst/points/p00000/sim.log");
  EXPECT_TRUE(Has(c.out, "2 points: 2 run now, 0 done before, 0 failed")) << c.out;
  EXPECT_EQ(Slurp(dir_ + "/local/sweep.csv"), Slurp(dir_ + "/inst/sweep.csv"));
  for (const char* p : {"/points/p00000", "/points/p00001"}) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_ + "/local" + p)) {
      const std::string name = e.path().filename().string();
      if (name == "point.json" || name == "sim.log") continue;  // wall time; the engine's own log
      EXPECT_TRUE(Slurp(e.path().string()) == Slurp(dir_ + "/inst" + p + "/" + name)) << p << "/" << name;
      ++n;
    }
    EXPECT_GE(n, 19) << p;
  }
  c = Sh(kBin + "/afm sweep " + dir_ + "/sweep.json --out " + dir_ + "/inst --engine instrument --quiet");
  EXPECT_TRUE(Has(c.out, "2 points: 0 run now, 2 done before")) << c.out;
  c = Sh(kBin + "/afm sweep " + dir_ + "/sweep.json --out " + dir_ + "/x --engine instrument --instruments 'bad name'");
  EXPECT_EQ(c.rc, 2) << c.out;
  EXPECT_TRUE(Has(c.out, "--instruments")) << c.out;
}

TEST_F(Instrument, LockstepJobIsBitIdenticalToAfmSim) {
  Up();
  // A second `afm up` on the running instrument says so and does nothing.
  const Cmd again = Sh(kBin + "/afm up --data " + dir_ + "/data");
  EXPECT_EQ(again.rc, 0);
  EXPECT_NE(again.out.find("already running"), std::string::npos) << again.out;
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(kJobs + "/small-steps.json", "e2e", "mp", "sp"));
  auto sum = nlohmann::json::parse(Slurp(dir_ + "/mp/summary.json"));
  EXPECT_EQ(sum["contact_losses"].get<int>(), 0);
  EXPECT_NEAR(sum["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>(), 530.0, 530.0 * 0.03);
  // The result can be fetched again, and the status lists the job as done.
  const Cmd f = Sh(kBin + "/afm fetch e2e --out " + dir_ + "/fetched");
  ASSERT_EQ(f.rc, 0) << f.out;
  ExpectSameFiles(dir_ + "/sp", dir_ + "/fetched");
  const Cmd st = Sh(kBin + "/afm status e2e");
  EXPECT_EQ(st.rc, 0) << st.out;
  EXPECT_NE(st.out.find("done"), std::string::npos) << st.out;
  for (const char* svc : {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"})
    EXPECT_NE(st.out.find(std::string(svc) + " "), std::string::npos) << st.out;
  EXPECT_EQ(st.out.find("no heartbeat"), std::string::npos) << st.out;
  // Line plans with feedback: afm-scan plans each pass of a variable-speed ramp raster at 30
  // degrees from the error of the pass before (seen in the plant's recorded samples); afm-plant
  // plays the plans. With creep compensation the height image comes from the command before the
  // filter (ActuatorFrame::vz_height_V, through afm-controller and afm-plant). Still
  // bit-identical to the one-process run, and so is the job's recording (options.record: every
  // channel of the raster as afm-recording/1, kept on the instrument).
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(kJobs + "/small-variable-creep-record.json", "vs", "vs", "vsp"));
  ExpectSameFiles(dir_ + "/vsp/recording", dir_ + "/data/jobs/vs/recording", 2);
  EXPECT_FALSE(fs::exists(dir_ + "/vs/recording"));  // not sent over DDS
  auto vsum = nlohmann::json::parse(Slurp(dir_ + "/vs/summary.json"));
  ASSERT_TRUE(vsum.contains("variable_speed")) << vsum.dump();
  // The rules did change the speed.
  EXPECT_LT(vsum["variable_speed"]["min_speed_um_s"].get<double>(), vsum["variable_speed"]["max_speed_um_s"].get<double>())
      << vsum["variable_speed"].dump();
  // afm-plant's replay backend: the recording played back through the four processes (open
  // loop) gives afm sim's replay of it, bit for bit, and the recorded images.
  {
    std::ofstream rj(dir_ + "/replay.json");
    rj << nlohmann::json{{"schema", "afm-job/1"}, {"replay", {{"recording", dir_ + "/data/jobs/vs/recording/recording.json"}}}}.dump();
  }
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(dir_ + "/replay.json", "replay", "rp", "rsp"));
  auto rsum = nlohmann::json::parse(Slurp(dir_ + "/rp/summary.json"));
  EXPECT_NEAR(rsum["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>(),
              vsum["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>(), 1e-6);
}

// The issue's end-to-end case: the default job (calibration steps on thesis-rig, 64 x 128,
// 7.7 M samples; about a minute across processes here).
TEST_F(Instrument, DefaultJobEndToEndIsBitIdenticalToAfmSim) {
  Up();
  const std::string job = std::string(AFM_SOURCE_DIR) + "/examples/jobs/calibration-steps.json";
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(job, "default", "mp", "sp"));
  auto sum = nlohmann::json::parse(Slurp(dir_ + "/mp/summary.json"));
  EXPECT_EQ(sum["contact_losses"].get<int>(), 0);
  EXPECT_NEAR(sum["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>(), 530.0, 530.0 * 0.01);
}

TEST_F(Instrument, RefusesMalformedJobsNamingTheField) {
  Up();
  const std::string bad = dir_ + "/bad.json";
  {
    auto j = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
    j["scan"]["lines"] = 0;
    std::ofstream(bad) << j.dump();
  }
  Cmd c = Sh(kBin + "/afm submit " + bad);
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("refused"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("job.scan.lines"), std::string::npos) << c.out;
  {
    auto j = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
    j["scan"]["bogus_field"] = 1;
    std::ofstream(bad) << j.dump();
  }
  c = Sh(kBin + "/afm submit " + bad);
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("bogus_field"), std::string::npos) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id ../../etc");
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("job_id"), std::string::npos) << c.out;
  // The same id with the same document gets the same answer; with another document it is refused.
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id once");
  EXPECT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id once");
  EXPECT_EQ(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("already accepted"), std::string::npos) << c.out;
  {
    auto j = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
    j["seed"] = 4;
    std::ofstream(bad) << j.dump();
  }
  c = Sh(kBin + "/afm submit " + bad + " --id once");
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("job_id: 'once'"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("different document"), std::string::npos) << c.out;
}

// Issue 11, bad input at the edge: a 300-character profile name (once an uncaught filesystem
// exception that aborted afm-scan), a profile path climbing out of the allowed folders and a
// job document nested 100 000 deep (sent unchecked) are refused with a named reason; afm-scan
// stays up (same pid) and runs the next good job; nothing of them is in the persisted queue, and
// afm-scan restarted from that queue runs a good job again.
TEST_F(Instrument, BadInputIsRefusedAndTheServiceStaysUp) {
  Up();
  const int scan_pid = ServicePid("afm-scan");
  auto job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  const std::string bad = dir_ + "/bad.json";
  job["profile"] = std::string(300, 'p');
  std::ofstream(bad) << job.dump();
  Cmd c = Sh(kBin + "/afm submit " + bad + " --id long-profile");
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("refused (invalid_job): job.profile: profile \"pppp"), std::string::npos) << c.out;
  EXPECT_NE(c.out.find("thesis-rig"), std::string::npos) << c.out;  // the names that exist
  job["profile"] = dir_ + "/data/../../../etc/passwd";
  std::ofstream(bad) << job.dump();
  c = Sh(kBin + "/afm submit " + bad + " --id dots");
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("outside the allowed folders"), std::string::npos) << c.out;
  const std::string deep = dir_ + "/deep.json";
  std::ofstream(deep) << "{\"schema\": \"afm-job/1\", \"x\": " << std::string(100000, '[') << std::string(100000, ']') << "}";
  c = Sh(kBin + "/afm submit " + deep);  // afm submit itself refuses to read it
  EXPECT_EQ(c.rc, 2);
  EXPECT_NE(c.out.find("nesting depth 100001 exceeds the limit 64"), std::string::npos) << c.out;
  c = Sh(kBin + "/afm submit " + deep + " --raw --id deep");  // sent as it is: afm-scan refuses it
  EXPECT_NE(c.rc, 0);
  EXPECT_NE(c.out.find("refused (limit): job: nesting depth 100001 exceeds the limit 64"), std::string::npos) << c.out;
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(kJobs + "/small-steps.json", "good", "good", "gsp"));
  EXPECT_EQ(ServicePid("afm-scan"), scan_pid);
  EXPECT_EQ(kill(scan_pid, 0), 0);
  EXPECT_TRUE(fs::is_empty(dir_ + "/data/queue"));
  // afm-scan stopped and started again by the supervisor (from its persisted queue) runs the next job.
  kill(scan_pid, SIGTERM);
  for (int i = 0; i < 100 && kill(scan_pid, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const Cmd up = Sh(kBin + "/afm up --data " + dir_ + "/data");  // waits until it is healthy again
  ASSERT_EQ(up.rc, 0) << up.out;
  EXPECT_TRUE(Has(SupervisionLine("afm-scan"), "restarts 1 (last: exit code 0")) << up.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id after-restart --out " + dir_ + "/again");
  EXPECT_EQ(c.rc, 0) << c.out;
}

TEST_F(Instrument, TwoClientsSubmittingAtOnceBothGetTheirImage) {
  Up();
  Cmd a, b;
  std::thread ta([&] { a = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id ca --out " + dir_ + "/ca"); });
  std::thread tb([&] { b = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id cb --out " + dir_ + "/cb"); });
  ta.join();
  tb.join();
  ASSERT_EQ(a.rc, 0) << a.out;
  ASSERT_EQ(b.rc, 0) << b.out;
  // Same job and seed: the same image, whichever ran first.
  ExpectSameFiles(dir_ + "/ca", dir_ + "/cb");
}

TEST_F(Instrument, CancelInTheMiddleOfAScan) {
  Up();
  Cmd s = Sh(kBin + "/afm submit " + kJobs + "/long-steps.json --id long");
  ASSERT_EQ(s.rc, 0) << s.out;
  // Wait until it scans a few lines.
  bool scanning = false;
  for (int i = 0; i < 300 && !scanning; ++i) {
    const Cmd st = Sh(kBin + "/afm status long --json");
    scanning = st.out.find("\"scanning\"") != std::string::npos && st.out.find("\"line\": 0") == std::string::npos;
    if (!scanning) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(scanning);
  const Cmd c = Sh(kBin + "/afm cancel long");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("cancelled"), std::string::npos) << c.out;
  // The partial images are kept; the summary says the raster was stopped and Z retracted.
  const Cmd f = Sh(kBin + "/afm fetch long --out " + dir_ + "/long");
  ASSERT_TRUE(fs::exists(dir_ + "/long/summary.json")) << f.out;
  auto sum = nlohmann::json::parse(Slurp(dir_ + "/long/summary.json"));
  EXPECT_EQ(sum.value("stopped", std::string()), "stop requested");
  EXPECT_TRUE(sum["retract"]["released"].get<bool>());
  // The instrument takes the next job normally.
  s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id after --out " + dir_ + "/after");
  EXPECT_EQ(s.rc, 0) << s.out;
}

TEST_F(Instrument, ExternalControllerReplacesTheBuiltInOneForAWholeJob) {
  Up("--external-controller");  // the supervisor starts no afm-controller
  EXPECT_TRUE(Has(Sh(kBin + "/afm status").out, "afm-controller  not supervised"));
  const pid_t ext = fork();
  if (ext == 0) {
    const std::string log = dir_ + "/external.log";
    freopen(log.c_str(), "w", stdout);
    execl((kBin + "/afm-external-controller").c_str(), "afm-external-controller", nullptr);
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const Cmd s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id ext --out " + dir_ + "/ext");
  kill(ext, SIGINT);
  int st = 0;
  waitpid(ext, &st, 0);
  ASSERT_EQ(s.rc, 0) << s.out << Slurp(dir_ + "/external.log");
  const std::string elog = Slurp(dir_ + "/external.log");
  EXPECT_NE(elog.find("external controller: arm run-"), std::string::npos) << elog;
  EXPECT_NE(elog.find(": ok"), std::string::npos) << elog;
  // The external integral controller does the same arithmetic as the registry's "i": the image
  // is the one of `afm sim`.
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "ext");
}

// Polls `afm status ID --json` until pred(out) or about timeout_s.
std::string WaitStatus(const std::string& id, const std::function<bool(const std::string&)>& pred, double timeout_s) {
  std::string out;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout_s) {
    out = Sh(kBin + "/afm status " + id + " --json").out;
    if (pred(out)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return out;
}

// A frozen controller (SIGSTOP): the plant retracts Z after the lockstep timeout and reports it;
// afm-scan keeps the accepted job (queued, "interrupted ... waiting for afm-controller") and runs
// it again when a controller is back (here after `afm up`); the re-run is the image of `afm sim`.
TEST_F(Instrument, SilentControllerInterruptsTheJobWhichRunsAgainWhenItIsBack) {
  Up();
  Cmd s = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id silent");
  ASSERT_EQ(s.rc, 0) << s.out;
  ASSERT_TRUE(WaitPersistedLines("silent", 1, 1, 120)) << "no line of the first attempt";
  std::string out;
  const int pid = ServicePid("afm-controller");
  kill(pid, SIGSTOP);  // the controller freezes: no more answers, no more heartbeats
  out = WaitStatus(
      "silent", [](const std::string& o) { return Has(o, "waiting for afm-controller") || Has(o, "\"failed\""); }, 30);
  kill(pid, SIGCONT);
  ASSERT_TRUE(Has(out, "waiting for afm-controller")) << out;
  EXPECT_TRUE(Has(out, "controller silent")) << out;
  EXPECT_TRUE(Has(out, "retracted")) << out;
  EXPECT_TRUE(Has(out, "\"queued\"")) << out;  // still accepted
  // The plant's report of the interrupted attempt: the tip was released.
  const std::string rep = dir_ + "/data/jobs/silent/interrupted-1.json";
  ASSERT_TRUE(fs::exists(rep));
  auto ir = nlohmann::json::parse(Slurp(rep));
  EXPECT_TRUE(ir["sequence"]["retract"]["released"].get<bool>()) << ir.dump().substr(0, 300);
  // RouDi's process monitoring has meanwhile taken the frozen controller for dead and released
  // its ports; the resumed controller finds out (afm-plant reports it cannot see it) and exits.
  // `afm up`, run every few seconds as a supervisor would, starts a fresh one.
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 240) {
    out = WaitStatus(
        "silent", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 3);
    if (Has(out, "\"done\"") || Has(out, "\"failed\"")) break;
    const Cmd up = Sh(kBin + "/afm up --data " + dir_ + "/data");
    ASSERT_EQ(up.rc, 0) << up.out;
  }
  ASSERT_TRUE(Has(out, "\"done\"")) << out;
  ASSERT_EQ(Sh(kBin + "/afm fetch silent --out " + dir_ + "/silent").rc, 0);
  ExpectSimGives(kJobs + "/medium-steps.json", "sp", "silent");
}

// A job waiting to run again can be cancelled: it ends cancelled and is not run again.
TEST_F(Instrument, JobWaitingToRunAgainCanBeCancelled) {
  Up();
  ASSERT_EQ(Sh(kBin + "/afm submit " + kJobs + "/long-steps.json --id waiting").rc, 0);
  std::string out = WaitStatus(
      "waiting", [](const std::string& o) { return Has(o, "\"scanning\""); }, 60);
  ASSERT_TRUE(Has(out, "\"scanning\"")) << out;
  const int pid = ServicePid("afm-controller");
  kill(pid, SIGSTOP);
  out = WaitStatus(
      "waiting", [](const std::string& o) { return Has(o, "waiting for afm-controller"); }, 30);
  const Cmd c = Sh(kBin + "/afm cancel waiting");
  out = WaitStatus(
      "waiting", [](const std::string& o) { return Has(o, "\"cancelled\""); }, 30);
  kill(pid, SIGCONT);
  EXPECT_EQ(c.rc, 0) << c.out;
  ASSERT_TRUE(Has(out, "\"cancelled\"")) << out;
  // The instrument recovers (afm up restarts a controller RouDi took for dead) and the next job
  // runs; the cancelled one stays cancelled.
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  ASSERT_EQ(Sh(kBin + "/afm up --data " + dir_ + "/data").rc, 0);
  Cmd s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id next");
  ASSERT_EQ(s.rc, 0) << s.out;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 120) {
    out = WaitStatus(
        "next", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 3);
    if (Has(out, "\"done\"") || Has(out, "\"failed\"")) break;
    ASSERT_EQ(Sh(kBin + "/afm up --data " + dir_ + "/data").rc, 0);
  }
  EXPECT_TRUE(Has(out, "\"done\"")) << out;
  EXPECT_TRUE(Has(Sh(kBin + "/afm status waiting --json").out, "\"cancelled\""));
}

// kill -9 of afm-controller, then of afm-plant, in the middle of a scan: the supervisor restarts
// the dead service (afm status counts it) and the accepted job runs again to the image of `afm sim`.
TEST_F(Instrument, AcceptedJobSurvivesKill9OfTheControllerAndOfThePlant) {
  Up();
  ASSERT_EQ(Sh(kBin + "/afm sim --job " + kJobs + "/medium-steps.json --out " + dir_ + "/sp").rc, 0);
  for (const std::string victim : {"afm-controller", "afm-plant"}) {
    const std::string id = "k9-" + victim;
    Cmd s = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id " + id);
    ASSERT_EQ(s.rc, 0) << s.out;
    ASSERT_TRUE(WaitPersistedLines(id, 1, 1, 120)) << victim << ": no line of the first attempt";
    const int victim_pid = ServicePid(victim);
    kill(victim_pid, SIGKILL);
    std::string out = WaitStatus(
        id, [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 180);
    ASSERT_TRUE(Has(out, "\"done\"")) << victim << ": " << out;
    ASSERT_TRUE(fs::exists(dir_ + "/data/jobs/" + id + "/interrupted-1.json")) << victim;
    if (victim == "afm-controller") {  // the loss bound, as the plant measured it (lockstep, --timeout-s 2)
      const auto ir = nlohmann::json::parse(Slurp(dir_ + "/data/jobs/" + id + "/interrupted-1.json"));
      const auto& cl = ir["sequence"]["controller_loss"];
      ASSERT_TRUE(cl.is_object()) << ir.dump().substr(0, 600);
      EXPECT_EQ(cl["samples_after_last_answer"].get<uint64_t>(), 1u);  // the unanswered sample; Z retracts at the next
      EXPECT_GE(cl["wall_s_after_last_answer"].get<double>(), 1.9);
      EXPECT_LE(cl["wall_s_after_last_answer"].get<double>(), 4.0);
      EXPECT_TRUE(ir["sequence"]["retract"]["released"].get<bool>());
      std::printf(
          "[kill -9 afm-controller] Z retracted %llu sample (%.4f ms of instrument time) after the last answer, %.3f s of wall time\n",
          static_cast<unsigned long long>(cl["samples_after_last_answer"].get<uint64_t>()),
          cl["instrument_ms_after_last_answer"].get<double>(), cl["wall_s_after_last_answer"].get<double>());
    }
    ASSERT_EQ(Sh(kBin + "/afm fetch " + id + " --out " + dir_ + "/" + id).rc, 0);
    ExpectSameFiles(dir_ + "/sp", dir_ + "/" + id);
    // The supervisor saw the kill and restarted the victim. (Once in CI the restarted afm-plant
    // then timed out registering at a RouDi that hung cleaning up after the kill; the supervisor
    // restarted RouDi and every service, so the count can be above 1 and the last exit differ.)
    const std::string sup = Slurp(dir_ + "/state/logs/supervisor.log");
    EXPECT_TRUE(Has(sup, (victim + " (pid " + std::to_string(victim_pid) + ") killed by signal 9").c_str())) << sup;
    EXPECT_TRUE(Has(SupervisionLine(victim), "restarts ") && !Has(SupervisionLine(victim), "restarts 0")) << SupervisionLine(victim);
  }
}

TEST_F(Instrument, TunerMeasuresTheInContactFrfThroughTheInjectionPort) {
  Up("--allow " + std::string(AFM_TEST_DATA_DIR));  // the doctor below reads a recording of tests/data
  const Cmd t = Sh(kBin + "/afm tune frf --job " + kJobs + "/small-steps.json --out " + dir_ + "/frf");
  ASSERT_EQ(t.rc, 0) << t.out;
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/frf/report.json"));
  // The waveform came from afm-tuner as InjectionBlocks over shared memory, none late (lockstep).
  EXPECT_EQ(rep["injection_source"], "shm");
  EXPECT_EQ(rep["injection_late_samples"].get<uint64_t>(), 0u);
  // The recording the plant made is an afm-recording/1 with every channel.
  const std::string rec = rep["recording"].get<std::string>();
  auto side = nlohmann::json::parse(Slurp(rec));
  EXPECT_EQ(side["format"], "afm-recording/1");
  EXPECT_EQ(side["input"], "vz_V");
  const auto& f = rep["frf"];
  const auto fh = f["f_hz"].get<std::vector<double>>();
  const auto mag = f["mag_V_per_V"].get<std::vector<double>>();
  const auto coh = f["coherence_ry"].get<std::vector<double>>();
  ASSERT_GT(fh.size(), 100u);
  // Below the first bending mode |G| is the in-contact DC gain the engage identified (+-5 %).
  const double dc = rep["engage_dc_gain_V_per_V"].get<double>();
  double lo = 0;
  int nlo = 0;
  for (size_t i = 0; i < fh.size(); ++i)
    if (fh[i] < 100) {
      lo += mag[i];
      ++nlo;
    }
  ASSERT_GT(nlo, 3);
  EXPECT_NEAR(lo / nlo, dc, 0.05 * dc);
  // thesis-rig's first bending pair: a resonance (pole) below an anti-resonance (zero) near 400 Hz.
  size_t ipk = 0, imn = 0;
  for (size_t i = 0; i < fh.size(); ++i) {
    if (fh[i] < 250 || fh[i] > 600) continue;
    if (ipk == 0 || mag[i] > mag[ipk]) ipk = i;
    if (imn == 0 || mag[i] < mag[imn]) imn = i;
  }
  EXPECT_GT(fh[ipk], 330);
  EXPECT_LT(fh[ipk], fh[imn]);
  EXPECT_LT(fh[imn], 480);
  EXPECT_GT(mag[ipk], 2.5 * dc);
  std::vector<double> c = coh;
  std::sort(c.begin(), c.end());
  EXPECT_GT(c[c.size() / 2], 0.95);
  // The doctor over DDS on a recording of the instrument's machine.
  const Cmd d = Sh(kBin + "/afm tune doctor --recording " + std::string(AFM_TEST_DATA_DIR) +
                   "/piezo-hysteresis-150V-1Hz/recording.json --out " + dir_ + "/doc");
  ASSERT_EQ(d.rc, 0) << d.out;
  auto drep = nlohmann::json::parse(Slurp(dir_ + "/doc/report.json"));
  EXPECT_NE(drep.dump().find("hysteresis"), std::string::npos);
  // The doctor on an experiment the plant records first (request: the job, no recording).
  const Cmd d2 = Sh(kBin + "/afm tune doctor --job " + kJobs + "/small-steps.json --out " + dir_ + "/doc2");
  ASSERT_EQ(d2.rc, 0) << d2.out;
  auto r2 = nlohmann::json::parse(Slurp(dir_ + "/doc2/report.json"));
  ASSERT_TRUE(r2.contains("recording") && r2.contains("mismatch")) << r2.dump().substr(0, 400);
  const std::string rec2 = r2["recording"].get<std::string>();
  EXPECT_EQ(rec2.rfind(dir_ + "/data/recordings/", 0), 0u) << rec2;
  EXPECT_EQ(nlohmann::json::parse(Slurp(rec2))["format"], "afm-recording/1");
  EXPECT_NE(rec2, rec);
  // Neither or both of recording and job: refused.
  const Cmd bad = Sh(kBin + "/afm tune doctor --out " + dir_ + "/doc3");
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--recording"), std::string::npos) << bad.out;
}

// Thesis 6.5 step 2 as the instrument's procedure: `afm tune approach` has afm-plant run one
// open-loop approach/retract and afm-tuner analyse the measured curve. On thesis-rig the DC gain
// near zero force and the pull-off are the profile's (0.3 V/V, -0.42 V; truth known to the test
// only), and the numbers are exactly those of the same library calls in this process. The stop
// reasons: no contact within the Z range; contact but the set-point not reached.
TEST_F(Instrument, TuneApproachMeasuresDcGainAndPullOffAsInProcess) {
  Up();
  const std::string job_path = kJobs + "/small-steps.json";
  const Cmd t = Sh(kBin + "/afm tune approach --job " + job_path + " --out " + dir_ + "/ap");
  ASSERT_EQ(t.rc, 0) << t.out;
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/ap/report.json"));
  EXPECT_EQ(rep["schema"], "afm-approach/1");
  EXPECT_NEAR(rep["dc_gain_V_per_V"].get<double>(), 0.3, 0.006);
  EXPECT_NEAR(rep["pull_off_V"].get<double>(), -0.42, 0.02);
  EXPECT_TRUE(rep["analysis"]["adhesion"].get<bool>());
  const std::string curve = rep["curve"].get<std::string>();
  EXPECT_EQ(curve.rfind(dir_ + "/data/recordings/", 0), 0u) << curve;
  // The same in this process: Configure, RunApproachCurve, the analyser.
  auto job = afm::scan::Job::Load(job_path);
  ASSERT_TRUE(job.ok()) << job.message();
  auto setup = afm::scan::Configure(*job);
  ASSERT_TRUE(setup.ok()) << setup.message();
  auto run = afm::scan::RunApproachCurve(*setup, dir_ + "/inproc");
  ASSERT_TRUE(run.ok()) << run.message();
  auto d = afm::tune::ReadForceCurveFile(run->csv);
  ASSERT_TRUE(d.ok()) << d.message();
  auto a = afm::tune::AnalyzeForceCurve(*d);
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_EQ(Slurp(run->csv), Slurp(curve));
  EXPECT_EQ(a->ToJson().dump(), rep["analysis"].dump());
  // No contact: a physical instrument 2 um above the sample reaches +10 V (1.31 um) untouched.
  nlohmann::json far = nlohmann::json::parse(Slurp(job_path));
  far["profile"] = "appendix-a";
  far["sample"] = {{"builtin", "flat"}};
  far["engage"]["start_gap_nm"] = 2000;
  std::ofstream(dir_ + "/far.json") << far.dump();
  const Cmd nc = Sh(kBin + "/afm tune approach --job " + dir_ + "/far.json --out " + dir_ + "/ap2");
  EXPECT_EQ(nc.rc, 1) << nc.out;
  EXPECT_TRUE(Has(nc.out, "no contact")) << nc.out;
  // Contact, but a set-point the Z range cannot reach (0.3 V/V over at most 10 V).
  nlohmann::json deep = nlohmann::json::parse(Slurp(job_path));
  deep["setpoint"]["psd_V"] = 9.0;
  std::ofstream(dir_ + "/deep.json") << deep.dump();
  const Cmd sp = Sh(kBin + "/afm tune approach --job " + dir_ + "/deep.json --out " + dir_ + "/ap3");
  EXPECT_EQ(sp.rc, 1) << sp.out;
  EXPECT_TRUE(Has(sp.out, "set-point not reached")) << sp.out;
  // The instrument serves the next request.
  EXPECT_EQ(Sh(kBin + "/afm tune approach --job " + job_path + " --out " + dir_ + "/ap4").rc, 0);
}

// Thesis 6.5 steps 2-5 on the instrument (`afm tune gain --job`): approach, in-contact FRF through
// the injection port, the first resonance and zero from it, the bisection, set-point and speeds.
// Checked against thesis-rig's truth, known to the test only (profiles/thesis-rig.json): resonance
// within 2 %, zero within 5 %, DC gain within 5 %, pull-off within 10 %; the chosen gain meets
// |Su| < delta / DCgain above w0 on the true plant; the experiments take less than 60 s of
// instrument time.
TEST_F(Instrument, TuneGainChoosesTheIGainFromMeasurementsOnly) {
  Up();
  const Cmd t = Sh(kBin + "/afm tune gain --job " + kJobs + "/small-steps.json --out " + dir_ + "/gain");
  ASSERT_EQ(t.rc, 0) << t.out;
  std::printf("%s", t.out.c_str());
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/gain/report.json"));
  EXPECT_EQ(rep["schema"], "afm-gain/1");
  EXPECT_NEAR(rep["frf"]["f_r1_hz"].get<double>(), 380, 0.02 * 380);
  EXPECT_NEAR(rep["frf"]["f_z1_hz"].get<double>(), 430, 0.05 * 430);
  EXPECT_NEAR(rep["approach"]["dc_gain_V_per_V"].get<double>(), 0.3, 0.05 * 0.3);
  EXPECT_NEAR(rep["approach"]["pull_off_V"].get<double>(), -0.42, 0.1 * 0.42);
  EXPECT_LT(rep["instrument_s"].get<double>(), 60);
  const double ki = rep["ki_per_s"].get<double>();
  // On the true plant (the profile's transfer function), as the loop runs it.
  auto doc = afm::ReadJsonFile(std::string(AFM_SOURCE_DIR) + "/profiles/thesis-rig.json");
  ASSERT_TRUE(doc.ok());
  auto g = afm::signal::ModalTf::FromJson((*doc)["modal"]["transfer_function"], "tf");
  ASSERT_TRUE(g.ok());
  auto su_above = [&](double k) {
    afm::control::ControllerLti c = afm::control::UnitIntegral(1.0 / 60000.0);
    c.C *= k;
    c.D *= k;
    auto r = afm::control::AnalyzeLoop(c, *g);
    EXPECT_TRUE(r.ok());
    double m = 0;
    for (size_t i = 0; i < r->f_hz.size(); ++i)
      if (r->f_hz[i] > 380) m = std::max(m, std::abs(r->Su[i]) * 0.3);
    return m;
  };
  EXPECT_LT(su_above(ki), 0.4) << "ki " << ki;
  EXPECT_GE(su_above(1.1 * ki), 0.4) << "ki " << ki;
  // The same procedure in this process (scan::RunGainProcedure): the same numbers, bit for bit.
  auto job = afm::scan::Job::Load(kJobs + "/small-steps.json");
  ASSERT_TRUE(job.ok());
  auto inproc = afm::scan::RunGainProcedure(*job, nlohmann::json::object(), {}, dir_ + "/inproc-gain");
  ASSERT_TRUE(inproc.ok()) << inproc.message();
  const nlohmann::json ij = inproc->ToJson();
  for (const char* k : {"ki_per_s", "w3db_hz", "setpoint_V", "v_min_um_s", "v_max_um_s"}) EXPECT_EQ(ij[k], rep[k]) << k;
  EXPECT_EQ(ij["approach"], rep["approach"]);
  EXPECT_EQ(ij["selection"], rep["selection"]);
  EXPECT_EQ(ij["frf"]["f_r1_hz"], rep["frf"]["f_r1_hz"]);
  std::printf("[tune gain] ki %.0f 1/s: max |Su| DCgain above w0 on the true plant %.3f (x1.1: %.3f)\n", ki, su_above(ki),
              su_above(1.1 * ki));
  EXPECT_GT(rep["v_max_um_s"].get<double>(), rep["v_min_um_s"].get<double>());
  // Step 1 first (--air) on thesis-rig-air: the air run's resonance is the bisection's w_r1, as in
  // this process, bit for bit.
  {
    nlohmann::json air_job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
    air_job["profile"] = "thesis-rig-air";
    std::ofstream(dir_ + "/air-job.json") << air_job.dump();
    const Cmd ta = Sh(kBin + "/afm tune gain --air --job " + dir_ + "/air-job.json --out " + dir_ + "/gain-air");
    ASSERT_EQ(ta.rc, 0) << ta.out;
    auto ra = nlohmann::json::parse(Slurp(dir_ + "/gain-air/report.json"));
    EXPECT_NEAR(ra["air"]["f_r1_hz"].get<double>(), 380, 0.02 * 380);
    EXPECT_EQ(ra["inputs"]["f_r1_from"], "air");
    auto aj = afm::scan::Job::FromJson(air_job);
    ASSERT_TRUE(aj.ok());
    afm::scan::GainProcedureOptions ao;
    ao.air = true;
    auto ia = afm::scan::RunGainProcedure(*aj, nlohmann::json::object(), ao, dir_ + "/inproc-gain-air");
    ASSERT_TRUE(ia.ok()) << ia.message();
    const nlohmann::json iaj = ia->ToJson();
    EXPECT_EQ(iaj["air"]["f_r1_hz"], ra["air"]["f_r1_hz"]);
    EXPECT_EQ(iaj["selection"], ra["selection"]);
    nlohmann::json service_inputs = ra["inputs"];
    service_inputs.erase("setpoint");  // the service's note of the request's set-point choice
    EXPECT_EQ(iaj["inputs"], service_inputs);
  }
  // Stop reason: a perturbation too small to measure the FRF.
  std::ofstream(dir_ + "/tiny.json") << nlohmann::json{{"amplitude_V", 1e-6}, {"duration_s", 0.5}}.dump();
  const Cmd low = Sh(kBin + "/afm tune gain --job " + kJobs + "/small-steps.json --injection " + dir_ + "/tiny.json --out " + dir_ + "/g2");
  EXPECT_EQ(low.rc, 1) << low.out;
  EXPECT_TRUE(Has(low.out, "SNR too low")) << low.out;
}

// TUNE_RAOC (thesis 6.9.1) through the services: from the measurements only, the first pole-zero
// pair with its dampings, the RAOC's parameters and bounds, the frozen loop's gain margin, the
// speed and the smallest set-point - the numbers of scan::RunRaocProcedure in this process, bit for
// bit. The design then scans the job to the end.
TEST_F(Instrument, TuneRaocDesignsTheControllerFromMeasurementsAsInProcess) {
  Up();
  const Cmd t = Sh(kBin + "/afm tune raoc --job " + kJobs + "/small-steps.json --out " + dir_ + "/raoc");
  ASSERT_EQ(t.rc, 0) << t.out;
  std::printf("%s", t.out.c_str());
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/raoc/report.json"));
  EXPECT_EQ(rep["schema"], "afm-raoc/1");
  EXPECT_NEAR(rep["fit"]["f_r1_hz"].get<double>(), 380, 0.02 * 380);
  EXPECT_NEAR(rep["fit"]["f_z1_hz"].get<double>(), 430, 0.05 * 430);
  EXPECT_NEAR(rep["fit"]["zeta_r1"].get<double>(), 0.02, 0.5 * 0.02);
  EXPECT_GE(rep["frozen_loop"]["gain_margin_db"].get<double>(), 6.0);
  auto job = afm::scan::Job::Load(kJobs + "/small-steps.json");
  ASSERT_TRUE(job.ok());
  auto inproc = afm::scan::RunRaocProcedure(*job, nlohmann::json::object(), {}, {}, dir_ + "/inproc-raoc");
  ASSERT_TRUE(inproc.ok()) << inproc.message();
  const nlohmann::json ij = inproc->ToJson();
  for (const char* k : {"fit", "controller", "frozen_loop", "speed_um_s", "setpoint_V", "dy_psd_V"}) EXPECT_EQ(ij[k], rep[k]) << k;
  // The designed controller scans the job.
  auto scan_job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  scan_job["controller"] = rep["controller"];
  std::ofstream(dir_ + "/raoc-job.json") << scan_job.dump();
  const Cmd s = Sh(kBin + "/afm submit " + dir_ + "/raoc-job.json --wait --quiet --id raocscan --out " + dir_ + "/raocscan");
  EXPECT_EQ(s.rc, 0) << s.out;
  EXPECT_TRUE(Has(s.out, "raocscan done")) << s.out;
  // A hostile margin is refused before anything runs, naming the option and its range (the stop
  // reasons themselves: tests/scan/raoc_procedure_test.cpp).
  const Cmd hi = Sh(kBin + "/afm tune raoc --job " + kJobs + "/small-steps.json --min-gain-margin-db 1e300 --out " + dir_ + "/raoc40");
  EXPECT_EQ(hi.rc, 2) << hi.out;
  EXPECT_TRUE(Has(hi.out, "min-gain-margin-db")) << hi.out;
}

// TUNE_CREEP (thesis 5.2.3) through the services, on thesis-rig-creep with short records: the
// approach, the drift out of contact, the step in contact - the numbers of scan::RunCreepProcedure
// in this process, bit for bit; the job with the filter it writes is one the instrument accepts.
// The identification's accuracy and the stop reasons: tests/scan/creep_procedure_test.cpp.
TEST_F(Instrument, TuneCreepIdentifiesTheScannersCreepFromMeasurementsOnly) {
  Up();
  nlohmann::json job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  job["profile"] = "thesis-rig-creep";
  std::ofstream(dir_ + "/creep-job.json") << job.dump();
  const nlohmann::json opt{{"drift_hold_s", 3}, {"min_record_s", 3}, {"max_record_s", 10}, {"baseline_s", 2}};
  std::ofstream(dir_ + "/creep-options.json") << opt.dump();
  const Cmd t =
      Sh(kBin + "/afm tune creep --job " + dir_ + "/creep-job.json --options " + dir_ + "/creep-options.json --out " + dir_ + "/creep");
  ASSERT_EQ(t.rc, 0) << t.out;
  std::printf("%s", t.out.c_str());
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/creep/report.json"));
  EXPECT_EQ(rep["schema"], "afm-creep/1");
  EXPECT_NEAR(rep["drift"]["rate_A_per_s"].get<double>(), 1.4, 0.1 * 1.4);
  auto sj = afm::scan::Job::FromJson(job);
  ASSERT_TRUE(sj.ok());
  auto o = afm::scan::CreepProcedureOptions::FromJson(opt, "options");
  ASSERT_TRUE(o.ok()) << o.message();
  auto inproc = afm::scan::RunCreepProcedure(*sj, *o, dir_ + "/inproc-creep");
  ASSERT_TRUE(inproc.ok()) << inproc.message();
  const nlohmann::json ij = inproc->ToJson(o->rolloff_hz);
  for (const char* k :
       {"approach", "drift", "step_V", "record_s", "model", "orders", "chosen_order", "creep_compensation", "record", "instrument_s"})
    EXPECT_EQ(ij[k], rep[k]) << k;
  // The filter handed to the controller: the instrument scans the job with it.
  const Cmd s = Sh(kBin + "/afm submit " + dir_ + "/creep/job-with-creep-compensation.json --wait --quiet --id creepscan --out " + dir_ +
                   "/creepscan");
  EXPECT_EQ(s.rc, 0) << s.out;
  EXPECT_TRUE(Has(s.out, "creepscan done")) << s.out;
  // Hostile options are refused naming the field and its range.
  std::ofstream(dir_ + "/bad-options.json") << nlohmann::json{{"snr", -1}}.dump();
  const Cmd bad =
      Sh(kBin + "/afm tune creep --job " + dir_ + "/creep-job.json --options " + dir_ + "/bad-options.json --out " + dir_ + "/c2");
  EXPECT_EQ(bad.rc, 1) << bad.out;
  EXPECT_TRUE(Has(bad.out, "request.options.snr")) << bad.out;
}

// Thesis 6.5 step 1 on the instrument (`afm tune air --job`): afm-plant holds the probe retracted
// at the job's engage start and adds afm-tuner's waveform to Vz (PLANT_RUN_AIR, no controller
// armed). The first bending resonance within 2 % of thesis-rig-air's (the truth, known to the test
// only); the same numbers bit for bit as scan::RunAirProcedure in this process; the stop reason
// "contact detected" with a start gap the excitation crosses; the instrument serves the next one.
TEST_F(Instrument, TuneAirFindsTheFirstBendingResonanceAsInProcess) {
  Up();
  nlohmann::json job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  job["profile"] = "thesis-rig-air";
  job["sample"] = {{"builtin", "flat"}};
  std::ofstream(dir_ + "/air.json") << job.dump();
  const Cmd t = Sh(kBin + "/afm tune air --job " + dir_ + "/air.json --out " + dir_ + "/air");
  ASSERT_EQ(t.rc, 0) << t.out;
  std::printf("%s", t.out.c_str());
  EXPECT_TRUE(Has(t.out, "\"f_r1_hz\"")) << t.out;  // the result JSON is printed
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/air/report.json"));
  EXPECT_EQ(rep["schema"], "afm-air/1");
  auto prof = afm::physics::LoadProfile("thesis-rig-air");
  ASSERT_TRUE(prof.ok());
  const double truth = prof->modal.air.bending_f_hz;
  EXPECT_NEAR(rep["f_r1_hz"].get<double>(), truth, 0.02 * truth);
  EXPECT_EQ(rep["recording"].get<std::string>().rfind(dir_ + "/data/recordings/", 0), 0u) << rep["recording"];
  // The same procedure in this process: the same numbers, bit for bit.
  auto j = afm::scan::Job::FromJson(job);
  ASSERT_TRUE(j.ok()) << j.message();
  auto inproc = afm::scan::RunAirProcedure(*j, nlohmann::json::object(), dir_ + "/inproc-air");
  ASSERT_TRUE(inproc.ok()) << inproc.message();
  const nlohmann::json ij = inproc->ToJson();
  for (const char* k : {"f_r1_hz", "peak_V_per_V", "zeta", "background_V_per_V", "coherence_at_peak", "median_coherence", "dc_departure_V",
                        "baseline_V", "baseline_rms_V", "vz_hold_V", "instrument_s", "frf", "injection"})
    EXPECT_EQ(ij[k], rep[k]) << k;
  std::printf("[tune air] f_r1 %.2f Hz (truth %.0f), peak %.4g V/V, instrument %.2f s, wall %.2f s\n", rep["f_r1_hz"].get<double>(), truth,
              rep["peak_V_per_V"].get<double>(), rep["instrument_s"].get<double>(), rep["wall_s"].get<double>());
  // Stop reason: 20 nm of start gap and 0.3 V RMS of excitation (40 nm of z per sigma).
  nlohmann::json near = job;
  near["engage"]["start_gap_nm"] = 20;
  std::ofstream(dir_ + "/near.json") << near.dump();
  std::ofstream(dir_ + "/big.json") << nlohmann::json{{"amplitude_V", 0.3}, {"duration_s", 1.0}}.dump();
  const Cmd c = Sh(kBin + "/afm tune air --job " + dir_ + "/near.json --injection " + dir_ + "/big.json --out " + dir_ + "/air2");
  EXPECT_EQ(c.rc, 1) << c.out;
  EXPECT_TRUE(Has(c.out, "contact detected")) << c.out;
  EXPECT_TRUE(Has(c.out, "the probe is retracted")) << c.out;
  EXPECT_EQ(Sh(kBin + "/afm tune air --job " + dir_ + "/air.json --out " + dir_ + "/air3").rc, 0);
}

// Thesis 6.5 step 3 on the instrument (`afm tune frf --open-loop`): afm-tuner has afm-plant run the
// approach, then open-loop injection experiments sized from it (an I of gain 0 holds Vz) until
// the averages pass; the first resonance and zero within 2 % / 5 % of thesis-rig's truth (known
// to the test only), and every number equal to scan::RunOpenLoopFrf's in this process.
TEST_F(Instrument, TuneFrfOpenLoopMeasuresThePlantAsInProcess) {
  Up();
  const Cmd t = Sh(kBin + "/afm tune frf --open-loop --job " + kJobs + "/small-steps.json --out " + dir_ + "/ol");
  ASSERT_EQ(t.rc, 0) << t.out;
  std::printf("%s", t.out.c_str());
  auto rep = nlohmann::json::parse(Slurp(dir_ + "/ol/report.json"));
  EXPECT_EQ(rep["schema"], "afm-open-loop-frf/1");
  EXPECT_NEAR(rep["f_r1_hz"].get<double>(), 380, 0.02 * 380);
  EXPECT_NEAR(rep["f_z1_hz"].get<double>(), 430, 0.05 * 430);
  EXPECT_TRUE(fs::exists(dir_ + "/ol/frf.csv"));
  auto job = afm::scan::Job::Load(kJobs + "/small-steps.json");
  ASSERT_TRUE(job.ok());
  auto inproc = afm::scan::RunOpenLoopFrf(*job, nlohmann::json::object(), {}, dir_ + "/inproc-ol");
  ASSERT_TRUE(inproc.ok()) << inproc.message();
  const nlohmann::json ij = inproc->ToJson();
  for (const char* k : {"modes", "rounds", "injection", "frf", "approach", "margin_V"}) EXPECT_EQ(ij[k], rep[k]) << k;
  EXPECT_EQ(ij["setpoint_defl_V"], rep["setpoint_defl_V"]);
  // The gain procedure on it (`afm tune gain --open-loop`): the selection of scan::RunGainProcedure
  // with the open-loop FRF, bit for bit.
  const Cmd g = Sh(kBin + "/afm tune gain --open-loop --job " + kJobs + "/small-steps.json --out " + dir_ + "/olg");
  ASSERT_EQ(g.rc, 0) << g.out;
  std::printf("%s", g.out.c_str());
  auto grep_ = nlohmann::json::parse(Slurp(dir_ + "/olg/report.json"));
  EXPECT_EQ(grep_["frf"]["experiment"], "open_loop");
  afm::scan::GainProcedureOptions go;
  go.open_loop_frf = true;
  auto ig = afm::scan::RunGainProcedure(*job, nlohmann::json::object(), go, dir_ + "/inproc-olg");
  ASSERT_TRUE(ig.ok()) << ig.message();
  const nlohmann::json igj = ig->ToJson();
  for (const char* k : {"ki_per_s", "w3db_hz", "setpoint_V", "v_min_um_s", "v_max_um_s", "selection", "approach"})
    EXPECT_EQ(igj[k], grep_[k]) << k;
  EXPECT_EQ(igj["frf"]["f_z1_hz"], grep_["frf"]["f_z1_hz"]);
  // Hostile options are refused before anything runs, naming the field and its range.
  std::ofstream(dir_ + "/bad.json") << nlohmann::json{{"max_rounds", 1e9}}.dump();
  const Cmd bad = Sh(kBin + "/afm tune frf --open-loop --open-loop-options " + dir_ + "/bad.json --job " + kJobs +
                     "/small-steps.json --out " + dir_ + "/bad");
  EXPECT_EQ(bad.rc, 1) << bad.out;
  EXPECT_TRUE(Has(bad.out, "request.open_loop_options.max_rounds")) << bad.out;
}

// A job with "auto_tune" (thesis 6.5 steps 2-5 before the scan): afm-scan asks afm-tuner for
// TUNE_GAIN on the job's own document (approach and in-contact FRF through afm-plant), then scans
// the tuned job - an I of the selected gain at half the selected v_max. Every file equals `afm
// sim`'s of the same job (which tunes in one process) bit for bit, and auto_tune.json's "applied"
// too (its "procedure" holds the instrument's paths and times). A stop reason of the procedure
// ends the job failed with it; a cancel during the tuning ends the tuner's plant run, and the
// instrument runs the next job.
TEST_F(Instrument, AutoTuneJobTunesThenScansAsAfmSim) {
  Up();
  auto job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  job["auto_tune"] = true;
  std::ofstream(dir_ + "/at.json") << job.dump();
  const Cmd s = Sh(kBin + "/afm submit " + dir_ + "/at.json --wait --quiet --id tuned --out " + dir_ + "/tuned");
  ASSERT_EQ(s.rc, 0) << s.out;
  const Cmd sim = Sh(kBin + "/afm sim --job " + dir_ + "/at.json --out " + dir_ + "/sp");
  ASSERT_EQ(sim.rc, 0) << sim.out;
  std::printf("%s", sim.out.c_str());
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir_ + "/sp")) {
    const std::string name = e.path().filename().string();
    if (!e.is_regular_file() || name == "auto_tune.json") continue;
    ASSERT_TRUE(fs::exists(dir_ + "/tuned/" + name)) << name;
    EXPECT_TRUE(Slurp(e.path().string()) == Slurp(dir_ + "/tuned/" + name)) << name << " differs";
    ++n;
  }
  EXPECT_GE(n, 19);
  auto at = nlohmann::json::parse(Slurp(dir_ + "/tuned/auto_tune.json"));
  auto ap = nlohmann::json::parse(Slurp(dir_ + "/sp/auto_tune.json"));
  EXPECT_EQ(at["schema"], "afm-auto-tune/1");
  EXPECT_EQ(at["applied"], ap["applied"]);
  EXPECT_EQ(at["procedure"]["selection"], ap["procedure"]["selection"]);
  EXPECT_NEAR(at["procedure"]["frf"]["f_r1_hz"].get<double>(), 380, 0.02 * 380);  // thesis-rig's truth
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir_ + "/tuned/summary.json"))["contact_losses"].get<int>(), 0);
  // A stop reason: the job's own injection too small to measure the FRF.
  job["auto_tune"] = {{"injection", {{"amplitude_V", 1e-6}, {"duration_s", 0.5}}}};
  std::ofstream(dir_ + "/low.json") << job.dump();
  const Cmd low = Sh(kBin + "/afm submit " + dir_ + "/low.json --wait --quiet --id low --out " + dir_ + "/low");
  EXPECT_NE(low.rc, 0) << low.out;
  EXPECT_TRUE(Has(low.out, "auto_tune: SNR too low")) << low.out;
  // A cancel while it tunes (a 60 s injection experiment).
  job["auto_tune"] = {{"injection", {{"duration_s", 60}}}};
  std::ofstream(dir_ + "/long.json") << job.dump();
  ASSERT_EQ(Sh(kBin + "/afm submit " + dir_ + "/long.json --id longtune").rc, 0);
  bool tuning = false;
  for (int i = 0; i < 300 && !tuning; ++i) {
    tuning = Has(Sh(kBin + "/afm status longtune").out, "auto_tune: measuring");
    if (!tuning) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(tuning);
  std::this_thread::sleep_for(std::chrono::seconds(3));  // into the approach or the experiment
  const auto t0 = std::chrono::steady_clock::now();
  const Cmd c = Sh(kBin + "/afm cancel longtune");
  EXPECT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "cancelled")) << c.out;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30);  // not the 60 s experiment
  const Cmd next = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id afterTune --out " + dir_ + "/after");
  EXPECT_EQ(next.rc, 0) << next.out;
}

// kill -9 of afm-tuner during an `afm tune frf` experiment: the client's request ends (exit 3,
// "afm-tuner restarted" or "no heartbeat") within seconds; afm-plant, whose injection blocks stop,
// ends the experiment with Z retracted (FAULT_INJECTION_LOST); the supervisor restarts the tuner
// and the next request succeeds.
TEST_F(Instrument, Kill9OfTheTunerDuringAnFrfEndsTheRequestAndTheNextOneWorks) {
  Up();
  Cmd tune;
  std::thread client([&] { tune = Sh(kBin + "/afm tune frf --job " + kJobs + "/small-steps.json --out " + dir_ + "/frf1"); });
  const std::string plant_log = dir_ + "/state/logs/afm-plant.log";
  bool running = false;
  for (int i = 0; i < 1200 && !running; ++i) {
    running = Has(Slurp(plant_log), "run tune-");
    if (!running) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  const int tuner = ServicePid("afm-tuner");
  ASSERT_TRUE(running) << Slurp(plant_log);
  kill(tuner, SIGKILL);
  const auto t_kill = std::chrono::steady_clock::now();
  client.join();
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
  EXPECT_EQ(tune.rc, 3) << tune.out;
  EXPECT_TRUE(Has(tune.out, "afm-tuner restarted during the request") || Has(tune.out, "no heartbeat of afm-tuner")) << tune.out;
  EXPECT_LT(waited, 20.0);
  std::string plog;
  for (int i = 0; i < 200 && !Has(plog, "failed (injection_lost)"); ++i) {
    plog = Slurp(plant_log);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(Has(plog, "failed (injection_lost)")) << plog;
  ASSERT_EQ(Sh(kBin + "/afm up --data " + dir_ + "/data").rc, 0);  // waits until the tuner is back
  EXPECT_TRUE(Has(SupervisionLine("afm-tuner"), "restarts 1 (last: killed by signal 9")) << SupervisionLine("afm-tuner");
  const Cmd again = Sh(kBin + "/afm tune frf --job " + kJobs + "/small-steps.json --out " + dir_ + "/frf2");
  EXPECT_EQ(again.rc, 0) << again.out;
  EXPECT_TRUE(fs::exists(dir_ + "/frf2/report.json"));
}

// kill -9 of RouDi and every service: the supervisor starts RouDi again (it recovers its stale
// lock) and every service with it; `afm up` waits until all are healthy. kill -9 of the
// supervisor as well: `afm up` starts the instrument afresh. Jobs run after both.
TEST_F(Instrument, ComesBackUpAfterKill9OfRoudiAndEveryService) {
  Up();
  auto st = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
  for (auto& [name, pid] : st["services"].items()) kill(pid.get<int>(), SIGKILL);
  kill(st["roudi_pid"].get<int>(), SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  Cmd c = Sh(kBin + "/afm up --data " + dir_ + "/data --timeout 90");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "already running")) << c.out;
  EXPECT_TRUE(Has(c.out, "RouDi restarts 1")) << c.out;
  auto st2 = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
  EXPECT_NE(st2["roudi_pid"], st["roudi_pid"]);
  Cmd s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id again --out " + dir_ + "/again");
  ASSERT_EQ(s.rc, 0) << s.out;
  // The supervisor: nothing would restart a service; `afm up` stops what is left, starts afresh.
  kill(st2["supervisor_pid"].get<int>(), SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  c = Sh(kBin + "/afm up --data " + dir_ + "/data");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "has no supervisor")) << c.out;
  s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id third --out " + dir_ + "/third");
  ASSERT_EQ(s.rc, 0) << s.out;
}

// Two instruments on one machine (issue 15; cli/roudi_lease.hpp): the second `afm up` uses the
// first one's RouDi instead of refusing, each runs a job, and the same job gives the same files
// on both. kill -9 of their RouDi: both come back on one new RouDi and run jobs. `afm down` of
// the instrument whose supervisor started RouDi leaves the other running (it runs a job after);
// the last `afm down` stops RouDi and removes the record.
TEST_F(Instrument, TwoInstrumentsShareOneRoudiAndStopIndependently) {
  const std::string record = dir_ + "/roudi.json";
  setenv("AFM_ROUDI_RECORD", record.c_str(), 1);  // both instruments (the second inherits it)
  Up();
  const int domain_b = 200 + std::atoi(getenv("AFM_DDS_DOMAIN")) % 30;
  const std::string b = "env AFM_INSTRUMENT=" + std::string(getenv("AFM_INSTRUMENT")) + "b AFM_DDS_DOMAIN=" + std::to_string(domain_b) +
                        " AFM_STATE_DIR=" + dir_ + "/state-b ";
  struct DownB {  // the second instrument goes down also when an assertion ends the test
    std::string cmd;
    bool up = false;
    ~DownB() {
      if (up) Sh(cmd);
    }
  } down_b{b + kBin + "/afm down"};
  Cmd c = Sh(b + kBin + "/afm up --data " + dir_ + "/data-b --timeout 60");
  ASSERT_EQ(c.rc, 0) << c.out;
  down_b.up = true;
  auto sa = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
  auto sb = nlohmann::json::parse(Slurp(dir_ + "/state-b/instrument.json"));
  EXPECT_EQ(sa["roudi_pid"], sb["roudi_pid"]) << "two RouDis";
  EXPECT_EQ(sa["own_roudi"], true);
  EXPECT_EQ(sb["own_roudi"], false);
  auto rec = nlohmann::json::parse(Slurp(record));
  EXPECT_EQ(rec["pid"], sa["roudi_pid"]);
  EXPECT_EQ(rec["users"].size(), 2u) << rec.dump();
  Cmd ja = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id on-a --out " + dir_ + "/ja");
  Cmd jb = Sh(b + kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id on-b --out " + dir_ + "/jb");
  ASSERT_EQ(ja.rc, 0) << ja.out;
  ASSERT_EQ(jb.rc, 0) << jb.out;
  ExpectSameFiles(dir_ + "/ja", dir_ + "/jb", 10);
  // kill -9 of the shared RouDi: both supervisors recover onto one new RouDi.
  kill(sa["roudi_pid"].get<int>(), SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  c = Sh(kBin + "/afm up --data " + dir_ + "/data --timeout 90");
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(b + kBin + "/afm up --data " + dir_ + "/data-b --timeout 90");
  ASSERT_EQ(c.rc, 0) << c.out;
  sa = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
  sb = nlohmann::json::parse(Slurp(dir_ + "/state-b/instrument.json"));
  EXPECT_EQ(sa["roudi_pid"], sb["roudi_pid"]) << "two RouDis after the recovery";
  EXPECT_EQ(sa["roudi_restarts"], 1);
  EXPECT_EQ(sb["roudi_restarts"], 1);
  rec = nlohmann::json::parse(Slurp(record));
  EXPECT_EQ(rec["generation"], 2) << rec.dump();
  ja = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id on-a-2 --out " + dir_ + "/ja2");
  jb = Sh(b + kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id on-b-2 --out " + dir_ + "/jb2");
  EXPECT_EQ(ja.rc, 0) << ja.out;
  EXPECT_EQ(jb.rc, 0) << jb.out;
  // Down the instrument whose supervisor started the RouDi: the other keeps it and runs on.
  const int owner_is_a = sa["own_roudi"].get<bool>();
  const std::string first = owner_is_a ? "" : b, second = owner_is_a ? b : "";
  const int roudi = sa["roudi_pid"].get<int>();
  c = Sh(first + kBin + "/afm down");
  ASSERT_EQ(c.rc, 0) << c.out;
  if (!owner_is_a) down_b.up = false;
  EXPECT_EQ(kill(roudi, 0), 0) << "RouDi stopped with the first instrument";
  EXPECT_TRUE(RoudiRunning());
  Cmd j3 = Sh(second + kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id after-down --out " + dir_ + "/j3");
  EXPECT_EQ(j3.rc, 0) << j3.out;
  c = Sh(second + kBin + "/afm down");
  EXPECT_EQ(c.rc, 0) << c.out;
  if (owner_is_a) down_b.up = false;
  up_ = false;
  for (int i = 0; i < 100 && RoudiRunning(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(RoudiRunning()) << "RouDi still answers after the last afm down";
  EXPECT_FALSE(fs::exists(record)) << Slurp(record);
}

TEST_F(Instrument, AcceptedJobsSurviveKill9OfAfmScan) {
  Up();
  Cmd s = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id first");
  ASSERT_EQ(s.rc, 0) << s.out;
  s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id second");
  ASSERT_EQ(s.rc, 0) << s.out;
  ASSERT_TRUE(WaitPersistedLines("first", 1, 1, 120)) << "no line of the first attempt";
  kill(ServicePid("afm-scan"), SIGKILL);
  // The supervisor restarts it; afm-scan re-runs both accepted jobs from its queue.
  bool done = false;
  std::string out;
  for (int i = 0; i < 1200 && !done; ++i) {
    out = Sh(kBin + "/afm status --json").out;
    done = out.find("\"failed\"") != std::string::npos ||
           (out.find("\"first\"") != std::string::npos && out.find("\"second\"") != std::string::npos &&
            out.find("\"queued\"") == std::string::npos && out.find("\"scanning\"") == std::string::npos &&
            out.find("\"engaging\"") == std::string::npos && out.find("\"retracting\"") == std::string::npos);
    if (!done) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(done) << out;
  EXPECT_EQ(out.find("\"failed\""), std::string::npos) << out;
  // The re-run is complete and deterministic: the image of `afm sim`.
  ASSERT_EQ(Sh(kBin + "/afm fetch first --out " + dir_ + "/first").rc, 0);
  ASSERT_EQ(Sh(kBin + "/afm sim --job " + kJobs + "/medium-steps.json --out " + dir_ + "/sp").rc, 0);
  ExpectSameFiles(dir_ + "/sp", dir_ + "/first");
  EXPECT_EQ(Sh(kBin + "/afm fetch second --out " + dir_ + "/second").rc, 0);
  // The attempt count survived the restart: the kill ended attempt 1 of "first", attempt 2 ran.
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir_ + "/data/retired/first.json"))["attempts"].get<int>(), 2);
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir_ + "/data/retired/second.json"))["attempts"].get<int>(), 1);
  EXPECT_TRUE(fs::exists(dir_ + "/data/jobs/first/lines/attempt-2.jsonl"));
  EXPECT_TRUE(Has(SupervisionLine("afm-scan"), "restarts 1 (last: killed by signal 9")) << SupervisionLine("afm-scan");
}

// `afm down` during a scan: afm-scan cancels the plant run (Z retracted), records the attempt as
// interrupted with the plant's sequence result and keeps the job in its journal with the lines
// finished so far; the supervisor stops everything. After `afm up` the job runs again to the
// image of `afm sim`.
TEST_F(Instrument, AfmDownDuringAScanRetractsAndLeavesTheJobInterrupted) {
  Up();
  // The long job: `afm down` stops afm-tuner first, and must still find this one scanning.
  ASSERT_EQ(Sh(kBin + "/afm submit " + kJobs + "/long-steps.json --id downed").rc, 0);
  ASSERT_TRUE(WaitPersistedLines("downed", 1, 1, 120)) << "no line of the first attempt";
  const Cmd d = Sh(kBin + "/afm down");
  ASSERT_EQ(d.rc, 0) << d.out;
  up_ = false;
  EXPECT_TRUE(Has(d.out, "stopped the instrument")) << d.out;
  EXPECT_FALSE(RoudiRunning());
  const std::string rep = dir_ + "/data/jobs/downed/interrupted-1.json";
  ASSERT_TRUE(fs::exists(rep)) << Slurp(dir_ + "/state/logs/afm-scan.log");
  auto ir = nlohmann::json::parse(Slurp(rep));
  EXPECT_TRUE(Has(ir["reason"].get<std::string>(), "afm-scan was stopped (SIGTERM or SIGINT)")) << ir.dump().substr(0, 400);
  EXPECT_TRUE(Has(ir["reason"].get<std::string>(), "afm-plant ended the run")) << ir.dump().substr(0, 400);
  ASSERT_TRUE(ir.contains("sequence")) << ir.dump().substr(0, 400);
  EXPECT_TRUE(ir["sequence"]["retract"]["released"].get<bool>()) << ir.dump().substr(0, 400);
  EXPECT_FALSE(Slurp(dir_ + "/data/jobs/downed/lines/attempt-1.jsonl").empty());
  bool journalled = false;  // still accepted: its entry queue/<order>-downed.json
  for (const auto& e : fs::directory_iterator(dir_ + "/data/queue")) journalled = journalled || Has(e.path().string(), "-downed.json");
  EXPECT_TRUE(journalled);
  Up();
  const std::string out = WaitStatus(
      "downed", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 180);
  ASSERT_TRUE(Has(out, "\"done\"")) << out;
  ASSERT_EQ(Sh(kBin + "/afm fetch downed --out " + dir_ + "/downed").rc, 0);
  ExpectSimGives(kJobs + "/long-steps.json", "sp", "downed");
}

// A client on "another machine": its own network namespace, connected to the services by a veth
// pair, DDS over UDP between the two addresses.
TEST_F(Instrument, ClientInAnotherNetworkNamespaceCompletesAJob) {
  if (geteuid() != 0 || Sh("command -v ip").rc != 0) GTEST_SKIP() << "needs root and iproute2 (CI has both)";
  const std::string ns = "afmc" + std::to_string(getpid() % 100000);
  const std::string va = "va" + std::to_string(getpid() % 100000), vb = "vb" + std::to_string(getpid() % 100000);
  const std::string net = "10.213." + std::to_string(getpid() % 200 + 1);
  const std::string host = net + ".1", client = net + ".2";
  Sh("ip netns del " + ns);
  ASSERT_EQ(Sh("ip netns add " + ns).rc, 0);
  struct Cleanup {
    std::string ns, va;
    ~Cleanup() {
      Sh("ip link del " + va);
      Sh("ip netns del " + ns);
    }
  };
  static std::unique_ptr<Cleanup> cleanup;  // runs after TearDown's `afm down` (next test or exit)
  cleanup.reset(new Cleanup{ns, va});
  ASSERT_EQ(Sh("ip link add " + va + " type veth peer name " + vb).rc, 0);
  ASSERT_EQ(Sh("ip link set " + vb + " netns " + ns).rc, 0);
  // Multicast (DDS discovery) must leave through the veth on both sides, not the default route.
  const Cmd ra = Sh("ip addr add " + host + "/24 dev " + va + " && ip link set " + va + " up && ip route add 239.255.0.0/16 dev " + va);
  ASSERT_EQ(ra.rc, 0) << ra.out;
  ASSERT_EQ(Sh("ip netns exec " + ns + " sh -c 'ip addr add " + client + "/24 dev " + vb + " && ip link set " + vb +
               " up && ip link set lo up && ip route add 239.255.0.0/16 dev " + vb + "'")
                .rc,
            0);
  // The services bind DDS to the veth address of their namespace; the client to its own.
  setenv("AFM_DDS_INTERFACES", host.c_str(), 1);
  setenv("AFM_DDS_PEERS", (host + "," + client).c_str(), 1);
  Up();
  const std::string env = "AFM_DDS_INTERFACES=" + client + " AFM_DDS_PEERS=" + host + "," + client;
  const Cmd s = Sh("ip netns exec " + ns + " env " + env + " " + kBin + "/afm submit " + kJobs +
                   "/small-steps.json --wait --quiet --id remote --out " + dir_ + "/remote");
  ASSERT_EQ(s.rc, 0) << s.out;
  const Cmd sim = Sh(kBin + "/afm sim --job " + kJobs + "/small-steps.json --out " + dir_ + "/sp");
  ASSERT_EQ(sim.rc, 0);
  ExpectSameFiles(dir_ + "/sp", dir_ + "/remote");
}

// The lines done of the one job `afm status ID --json` printed after the services (-1: none).
int LinesDone(const std::string& status_out) {
  const size_t at = status_out.find("\n[");
  if (at == std::string::npos) return -1;
  const auto j = nlohmann::json::parse(status_out.substr(at + 1), nullptr, false);
  return j.is_array() && j.size() == 1 && j[0].contains("line") ? j[0]["line"].get<int>() : -1;
}

// A copy of a test job with fields changed (written into the test's folder); returns its path.
std::string JobWith(const std::string& dir, const std::string& name, const std::string& base, const nlohmann::json& patch) {
  auto j = nlohmann::json::parse(Slurp(kJobs + "/" + base));
  j.merge_patch(patch);
  const std::string p = dir + "/" + name + ".json";
  std::ofstream(p) << j.dump();
  return p;
}

// Idempotent submission: the same id and document get the same answer (the result of the job
// that ran, also after a restart of the instrument); another document under the id is refused;
// the job's results are not overwritten.
TEST_F(Instrument, SubmissionIsIdempotentAndAnIdIsNeverReusedAcrossRestarts) {
  Up();
  const std::string job = kJobs + "/small-steps.json";
  ASSERT_NO_FATAL_FAILURE(ExpectInstrumentGivesSim(job, "idem", "first", "sp"));
  const std::string kept = Slurp(dir_ + "/data/jobs/idem/trace_height.gsf");
  const std::string other = JobWith(dir_, "other", "small-steps.json", {{"seed", 4}});
  for (int session = 0; session < 2; ++session) {
    const std::string out = dir_ + "/again" + std::to_string(session);
    const Cmd again = Sh(kBin + "/afm submit " + job + " --wait --quiet --id idem --out " + out);
    ASSERT_EQ(again.rc, 0) << again.out;
    EXPECT_TRUE(Has(again.out, "already accepted")) << again.out;
    ExpectSameFiles(dir_ + "/sp", out);
    const Cmd refused = Sh(kBin + "/afm submit " + other + " --id idem");
    EXPECT_NE(refused.rc, 0);
    EXPECT_TRUE(Has(refused.out, "job_id: 'idem'") && Has(refused.out, "different document")) << refused.out;
    if (session == 0) {  // the whole instrument restarts on the same data folder
      ASSERT_EQ(Sh(kBin + "/afm down").rc, 0);
      Up();
    }
  }
  EXPECT_TRUE(Slurp(dir_ + "/data/jobs/idem/trace_height.gsf") == kept);
}

// `afm fetch` of a running job answers "not finished" (exit 3, no files); the owner's
// `afm submit --wait` goes on and gets the whole result.
TEST_F(Instrument, AResultQueryOfARunningJobAnswersNotFinishedAndTheOwnersWaitGoesOn) {
  Up();
  // 160 lines (about 6 s in lockstep here): CI once saw a 48-line job end before the fetch's
  // participant had found afm-scan, and the fetch then got the finished result.
  const std::string job = JobWith(dir_, "mid", "long-steps.json", {{"scan", {{"lines", 160}}}});
  std::atomic<bool> ended{false};
  Cmd w;
  std::thread owner([&] {
    w = Sh(kBin + "/afm submit " + job + " --wait --quiet --id running --out " + dir_ + "/running");
    ended = true;
  });
  const std::string out = WaitStatus(
      "running", [](const std::string& o) { return Has(o, "\"scanning\"") || Has(o, "\"done\"") || Has(o, "\"failed\""); }, 60);
  EXPECT_TRUE(Has(out, "\"scanning\"")) << out;
  const Cmd f = Sh(kBin + "/afm fetch running --out " + dir_ + "/early");
  EXPECT_EQ(f.rc, 3) << f.out;
  EXPECT_TRUE(Has(f.out, "not finished: scanning")) << f.out;
  EXPECT_FALSE(fs::exists(dir_ + "/early/summary.json"));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const std::string still = Sh(kBin + "/afm status running --json").out;
  if (Has(still, "\"scanning\"") || Has(still, "\"retracting\"")) {
    EXPECT_FALSE(ended.load()) << w.out;  // the job goes on, and so does its owner's wait
  }
  owner.join();
  EXPECT_EQ(w.rc, 0) << w.out;
  EXPECT_TRUE(fs::exists(dir_ + "/running/summary.json")) << w.out;
}

// "interruption": "fail": a frozen controller ends the job failed at once (no retry); the lines
// finished before are in the job folder, marked incomplete, and reach the client with the result.
TEST_F(Instrument, InterruptionFailEndsTheJobWithItsFinishedLinesMarkedIncomplete) {
  Up();
  const std::string job = JobWith(dir_, "brittle", "long-steps.json", {{"interruption", "fail"}});
  ASSERT_EQ(Sh(kBin + "/afm submit " + job + " --id brittle").rc, 0);
  std::string out = WaitStatus(
      "brittle", [](const std::string& o) { return LinesDone(o) >= 3 || Has(o, "\"done\"") || Has(o, "\"failed\""); }, 60);
  ASSERT_TRUE(Has(out, "\"scanning\"")) << out;
  const int pid = ServicePid("afm-controller");
  kill(pid, SIGSTOP);
  out = WaitStatus(
      "brittle", [](const std::string& o) { return Has(o, "\"failed\"") || Has(o, "\"done\""); }, 30);
  kill(pid, SIGCONT);
  ASSERT_TRUE(Has(out, "\"failed\"")) << out;
  EXPECT_TRUE(Has(out, "interruption: fail")) << out;
  EXPECT_TRUE(Has(out, "controller silent")) << out;
  const Cmd f = Sh(kBin + "/afm fetch brittle --out " + dir_ + "/brittle");
  EXPECT_EQ(f.rc, 1) << f.out;  // not ok, but with its files
  ASSERT_TRUE(fs::exists(dir_ + "/brittle/incomplete.json")) << f.out;
  const auto inc = nlohmann::json::parse(Slurp(dir_ + "/brittle/incomplete.json"));
  EXPECT_FALSE(inc["complete"].get<bool>());
  EXPECT_EQ(inc["lines"].get<int>(), 160);
  const int done = inc["lines_done"].get<int>();
  EXPECT_GE(done, 3);
  EXPECT_LT(done, 160);
  std::istringstream rows(Slurp(dir_ + "/brittle/partial_lines.jsonl"));
  int n = 0;
  for (std::string row; std::getline(rows, row); ++n) {
    const auto r = nlohmann::json::parse(row);
    EXPECT_EQ(r["line"].get<int>(), n);
    EXPECT_EQ(r["trace_m"].size(), 32u);
  }
  EXPECT_EQ(n, done);
  EXPECT_TRUE(Slurp(dir_ + "/brittle/partial_lines.jsonl") == Slurp(dir_ + "/data/jobs/brittle/lines/attempt-1.jsonl"));
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir_ + "/data/retired/brittle.json"))["attempts"].get<int>(), 1);  // not run again
}

// "interruption": "resume": kill -9 of afm-controller after some lines; the supervisor restarts it
// and the job's next attempt starts its raster at the first line not finished, engaged there. The
// lines before are the first attempt's, byte for byte; the summary states the seam; the image
// measures the sample as the uninterrupted run (afm sim) does.
TEST_F(Instrument, InterruptionResumeTakesTheJobOnAtTheFirstLineNotFinished) {
  Up();
  const std::string job = JobWith(dir_, "resumable", "medium-steps.json", {{"interruption", "resume"}});
  ASSERT_EQ(Sh(kBin + "/afm sim --job " + job + " --out " + dir_ + "/sim").rc, 0);
  ASSERT_EQ(Sh(kBin + "/afm submit " + job + " --id resumable").rc, 0);
  ASSERT_TRUE(WaitPersistedLines("resumable", 1, 5, 240)) << "not 5 lines of the first attempt";
  kill(ServicePid("afm-controller"), SIGKILL);
  const std::string out = WaitStatus(
      "resumable", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 240);
  ASSERT_TRUE(Has(out, "\"done\"")) << out;
  const std::string jd = dir_ + "/data/jobs/resumable";
  std::vector<std::string> rows1, rows2;
  {
    std::istringstream a(Slurp(jd + "/lines/attempt-1.jsonl")), b(Slurp(jd + "/lines/attempt-2.jsonl"));
    for (std::string r; std::getline(a, r);) rows1.push_back(r);
    for (std::string r; std::getline(b, r);) rows2.push_back(r);
  }
  const int from = static_cast<int>(rows1.size());
  ASSERT_GE(from, 5);
  ASSERT_LT(from, 40);
  ASSERT_EQ(rows2.size(), 40u);
  for (int l = 0; l < from; ++l) EXPECT_EQ(rows1[l], rows2[l]) << "line " << l << " taken over";
  for (int l = from; l < 40; ++l) EXPECT_EQ(nlohmann::json::parse(rows2[l])["resume"]["attempt"].get<int>(), 2) << "line " << l;
  const auto sum = nlohmann::json::parse(Slurp(jd + "/summary.json"));
  const auto ref = nlohmann::json::parse(Slurp(dir_ + "/sim/summary.json"));
  ASSERT_TRUE(sum.contains("resumed")) << sum.dump().substr(0, 400);
  EXPECT_EQ(sum["resumed"]["from_line"].get<int>(), from);
  EXPECT_EQ(sum["resumed"]["scanned_by"],
            nlohmann::json::parse("[[1, 0, " + std::to_string(from - 1) + "], [2, " + std::to_string(from) + ", 39]]"));
  // Constant speed: every line has the samples of the uninterrupted run, so the counts add up.
  EXPECT_EQ(sum["scan"]["trace"]["samples"], ref["scan"]["trace"]["samples"]);
  const double h = sum["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>() * 1e-9;
  const double h_ref = ref["scan"]["trace"]["steps"]["step_height_image_nm"].get<double>() * 1e-9;
  EXPECT_NEAR(h, h_ref, 0.02 * h_ref) << "step height of the resumed image against afm sim's";
  EXPECT_EQ(nlohmann::json::parse(Slurp(dir_ + "/data/retired/resumable.json"))["attempts"].get<int>(), 2);
  std::printf(
      "[resume] attempt 2 took the raster on at line %d of 40: seam step %.3g m (median line step %.3g m), step height %.4g m "
      "(afm sim %.4g m)\n",
      from, sum["resumed"]["seam_step_m"].get<double>(), sum["resumed"]["median_line_step_m"].get<double>(), h, h_ref);
}

// The sample loop never blocks on the recorder, on the whole instrument (real-time clock): afm-scan
// frozen (SIGSTOP) for 0.5 s in the middle of a scan takes no RecordBlocks; afm-plant ends the run
// when the recorder is 5 632 samples behind (94 ms), retracts Z and fails it record_stalled with
// at most 5 888 samples not taken. (Longer than about 1.5 s and RouDi's process monitoring takes
// the frozen afm-scan for dead; lockstep waits --record-timeout-s, 10 s, so lockstep is tested in
// shm_bounds_test.) An attempt that the busy machine interrupts otherwise (a real-time controller
// late too often) is frozen again, up to 3. The job is then cancelled: on this 2-core machine a
// real-time attempt is interrupted by any other load (the `afm status` polls of WaitStatus are
// enough; docs/services.md), so its end is not asserted to be done.
// The real-time options on (issue 15; afm/core/realtime.hpp): afm-plant's run thread and
// afm-controller's loop SCHED_FIFO on CPU 0 with memory locked, the other CPU left to DDS, the
// recorder and the heartbeats. Three real-time jobs, each with an `afm status` started every
// 0.5 s beside it (the load that interrupts real-time attempts without the options:
// docs/services.md), all end done, and the services say which options took effect. Hostile
// option values are refused by afm up naming the option.
TEST_F(Instrument, RealtimeJobsWithTheRealtimeOptionsEndDoneUnderClientPolling) {
  for (const char* bad : {"--rt-plant fifo=99", "--rt-controller cpu=100000", "--rt-plant nice=5"}) {
    const Cmd c = Sh(kBin + "/afm up --data " + dir_ + "/data " + bad);
    EXPECT_EQ(c.rc, 2) << bad << ": " << c.out;
    EXPECT_TRUE(Has(c.out, std::string(bad).substr(0, std::string(bad).find(' ')).c_str())) << c.out;
  }
  Up("--clock realtime --rt-plant fifo=80,cpu=0,mlock --rt-controller fifo=80,cpu=0,mlock");
  std::string attempts;
  for (int k = 0; k < 3; ++k) {
    const std::string id = "rt-" + std::to_string(k);
    ASSERT_EQ(Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id " + id).rc, 0);
    std::string state;
    nlohmann::json row;
    for (int i = 0; i < 240 && state != "done" && state != "failed" && state != "cancelled"; ++i) {
      const Cmd st = Sh(kBin + "/afm status --json");  // the services, then the job list as JSON
      const size_t from = st.out.find("\n[");
      const auto j = nlohmann::json::parse(from == std::string::npos ? std::string() : st.out.substr(from + 1), nullptr, false);
      if (j.is_array())  // the job list (afm-scan's JobList rows)
        for (const auto& r : j)
          if (r.is_object() && r.value("job_id", "") == id) row = r, state = r.value("state", "");
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    EXPECT_EQ(state, "done") << row.dump();
    attempts += (k ? ", " : "") + (row.is_object() ? std::to_string(row.value("attempts", 0)) : std::string("?"));
  }
  std::printf("[rt] attempts of the three jobs: %s\n", attempts.c_str());
  const std::string plant = Slurp(dir_ + "/state/logs/afm-plant.log"), ctl = Slurp(dir_ + "/state/logs/afm-controller.log");
  EXPECT_TRUE(Has(plant, "real-time options fifo=80,cpu=0,mlock")) << plant.substr(0, 2000);
  EXPECT_TRUE(Has(ctl, "real-time options fifo=80,cpu=0,mlock")) << ctl.substr(0, 2000);
  EXPECT_FALSE(Has(plant, "warning: --rt")) << "an option was refused: " << plant.substr(0, 2000);
  EXPECT_FALSE(Has(ctl, "warning: --rt")) << "an option was refused: " << ctl.substr(0, 2000);
}

TEST_F(Instrument, FrozenAfmScanStallsTheRecordStreamAndThePlantRetractsWithinTheBound) {
  Up("--clock realtime");
  // medium-steps.json (40 lines): an attempt that real time under load (fuzz_ci beside the system
  // tests) interrupts early leaves the next attempts enough raster to freeze afm-scan in.
  ASSERT_EQ(Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id frozen").rc, 0);
  const int scan = ServicePid("afm-scan");
  nlohmann::json stalled;
  std::string reasons;
  for (int attempt = 1; attempt <= 4 && stalled.is_null(); ++attempt) {
    if (!WaitPersistedLines("frozen", attempt, 1, 120)) break;
    kill(scan, SIGSTOP);
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    kill(scan, SIGCONT);
    const std::string rep = dir_ + "/data/jobs/frozen/interrupted-" + std::to_string(attempt) + ".json";
    for (int i = 0; i < 3000 && !fs::exists(rep); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!fs::exists(rep)) break;  // the attempt was not interrupted
    const auto ir = nlohmann::json::parse(Slurp(rep));
    reasons += "attempt " + std::to_string(attempt) + ": " + ir["reason"].get<std::string>() + "\n";
    if (Has(ir["reason"].get<std::string>(), "record consumer stalled")) stalled = ir;
  }
  ASSERT_FALSE(stalled.is_null()) << "no attempt ended record_stalled:\n" << reasons;
  ASSERT_TRUE(stalled["sequence"].contains("record_stalled_samples")) << stalled.dump().substr(0, 600);
  const uint64_t behind = stalled["sequence"]["record_stalled_samples"].get<uint64_t>();
  EXPECT_LE(behind, 5888u);
  EXPECT_GT(behind, 5632u - 512u);
  EXPECT_TRUE(stalled["sequence"]["retract"]["released"].get<bool>());
  std::printf("[frozen afm-scan, real time] afm-plant stopped the run %llu samples ahead of the recorder (bound 5 888), tip released\n",
              static_cast<unsigned long long>(behind));
  ASSERT_EQ(Sh(kBin + "/afm cancel frozen").rc, 0);
  const std::string out = WaitStatus(
      "frozen", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\"") || Has(o, "\"cancelled\""); }, 120);
  EXPECT_TRUE(Has(out, "\"done\"") || Has(out, "\"failed\"") || Has(out, "\"cancelled\"")) << out << reasons;  // it ends
}

// The controller-loss bound read from the recording of a kill -9: an options.record job with
// interruption "fail" keeps the recording of its raster up to the cut. kill -9 of afm-controller
// mid-scan: after the last answered sample the recording holds the samples the plant sent without
// an answer (actuator_flags kActNoAnswer, bit 16) before the raster ended and Z was retracted; in
// lockstep the plant waits --timeout-s (2 s) for the one unanswered sample, then retracts. The
// plant's own account (interrupted-1.json, controller_loss) says the same.
TEST_F(Instrument, ControllerLossBoundReadFromTheRecordingOfAKill9) {
  Up();
  const std::string job = JobWith(dir_, "recorded", "medium-steps.json", {{"interruption", "fail"}, {"options", {{"record", true}}}});
  ASSERT_EQ(Sh(kBin + "/afm submit " + job + " --id recorded").rc, 0);
  ASSERT_TRUE(WaitPersistedLines("recorded", 1, 2, 240)) << "no lines of the first attempt";
  kill(ServicePid("afm-controller"), SIGKILL);
  const std::string out = WaitStatus(
      "recorded", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 120);
  ASSERT_TRUE(Has(out, "\"failed\"")) << out;
  const std::string rec = dir_ + "/data/jobs/recorded/recording/recording.csv";
  ASSERT_TRUE(fs::exists(rec)) << out;
  std::istringstream in(Slurp(rec));
  std::string header;
  ASSERT_TRUE(static_cast<bool>(std::getline(in, header)));
  int flags_col = -1, col = 0;
  {
    std::istringstream h(header);
    for (std::string name; std::getline(h, name, ','); ++col)
      if (name == "actuator_flags") flags_col = col;
  }
  ASSERT_GE(flags_col, 0) << header;
  uint64_t rows = 0, last_answered = 0, unanswered_after = 0;
  for (std::string row; std::getline(in, row);) {
    std::istringstream r(row);
    std::string v;
    for (int c = 0; c <= flags_col && std::getline(r, v, ','); ++c) {}
    ++rows;
    const auto flags = static_cast<uint32_t>(std::stoul(v));
    if (flags & (1u << 16)) {
      ++unanswered_after;
    } else {
      last_answered = rows;
      unanswered_after = 0;
    }
  }
  ASSERT_GT(rows, 2u * 24000u) << "the recording ends before the 2 lines persisted";
  EXPECT_EQ(last_answered + unanswered_after, rows);
  EXPECT_EQ(unanswered_after, 1u) << "samples recorded after the last answer";
  const auto ir = nlohmann::json::parse(Slurp(dir_ + "/data/jobs/recorded/interrupted-1.json"));
  EXPECT_EQ(ir["sequence"]["controller_loss"]["samples_after_last_answer"].get<uint64_t>(), unanswered_after);
  EXPECT_TRUE(ir["sequence"]["retract"]["released"].get<bool>());
  std::printf(
      "[kill -9 afm-controller, recording] %llu raster samples recorded, the last answered at %llu, %llu after it "
      "(%.4f ms at 60 kHz) before the raster ended and Z retracted\n",
      static_cast<unsigned long long>(rows), static_cast<unsigned long long>(last_answered),
      static_cast<unsigned long long>(unanswered_after), unanswered_after / 60.0);
}

// A data folder on a small tmpfs, filled up: the result files do not fit. The attempt fails with
// the file system's reason, the lines it persisted stay, nothing half-written is left, the job
// stays accepted and runs again; with space freed it completes with the image of `afm sim`.
TEST_F(Instrument, DiskFullFailsTheAttemptKeepsItsLinesAndTheJobRunsAgain) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to mount a tmpfs (CI runs as root)";
  const std::string data = dir_ + "/data";
  fs::create_directories(data);
  const Cmd m = Sh("mount -t tmpfs -o size=256k tmpfs " + data);
  if (m.rc != 0) GTEST_SKIP() << "cannot mount a tmpfs here: " << m.out;
  tmpfs_ = data;
  Up();
  // Leave 40 KiB: the journal entry and the 8 persisted lines fit, the ~20 result files do not.
  struct statvfs v {};
  ASSERT_EQ(statvfs(data.c_str(), &v), 0);
  const uint64_t free_b = static_cast<uint64_t>(v.f_bavail) * v.f_frsize;
  ASSERT_GT(free_b, 64u * 1024);
  {
    std::ofstream filler(data + "/filler", std::ios::binary);
    const std::string block(4096, '\0');
    for (uint64_t w = 0; w + 40 * 1024 < free_b; w += block.size()) filler << block;
  }
  ASSERT_EQ(Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id full").rc, 0);
  std::string out = WaitStatus(
      "full", [](const std::string& o) { return Has(o, "No space left on device") || Has(o, "\"done\"") || Has(o, "\"failed\""); }, 60);
  ASSERT_TRUE(Has(out, "No space left on device")) << out;
  {  // still accepted: waiting to run again, or (a slow poll) already in its next attempt
    const auto j = nlohmann::json::parse(out.substr(std::min(out.find("\n["), out.size())), nullptr, false);  // after the table
    ASSERT_TRUE(j.is_array() && j.size() == 1) << out;
    EXPECT_TRUE(j[0].value("state", "") == "queued" || j[0].value("attempts", 0) >= 2) << out;
  }
  std::istringstream rows(Slurp(data + "/jobs/full/lines/attempt-1.jsonl"));
  int n = 0;
  for (std::string row; std::getline(rows, row);) ++n;
  EXPECT_EQ(n, 8);
  EXPECT_FALSE(fs::exists(data + "/jobs/full/summary.json"));
  fs::remove(data + "/filler");
  out = WaitStatus(
      "full", [](const std::string& o) { return Has(o, "\"done\"") || Has(o, "\"failed\""); }, 60);
  ASSERT_TRUE(Has(out, "\"done\"")) << out;
  ASSERT_EQ(Sh(kBin + "/afm fetch full --out " + dir_ + "/full").rc, 0);
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "full");
}

}  // namespace
