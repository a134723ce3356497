// Clients of another DDS vendor (issue 12): programs built with Cyclone DDS from idl/afm.idl alone
// (examples/cyclone-client) against the running instrument, whose services use Fast DDS.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include "system_fixture.hpp"

namespace afm_system {
namespace {

// A Cyclone DDS client follows the status, receives every ImageLine (it submits once its
// ImageLine reader has matched: lines are live, volatile data) and the final JobResult: its files
// are the instrument's, bit for bit, and afm sim's. Submitting at once is the next test's.
TEST_F(Instrument, CycloneClientFollowsTheJobAndGetsEveryImageLineAndItsFiles) {
  Up();
  const Cmd c = Sh(kBin + "/afm-cyclone-client " + kJobs + "/small-steps.json --id cyc --out " + dir_ + "/cyc --timeout 120");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "cyc accepted after")) << c.out;
  EXPECT_TRUE(Has(c.out, "status scanning")) << c.out;
  // small-steps.json: 8 lines, each published as an ImageLine and taken by the client.
  EXPECT_TRUE(Has(c.out, "cyc done after")) << c.out;
  EXPECT_TRUE(Has(c.out, ": 8 image lines (last 7)")) << c.out;
  ExpectSameFiles(dir_ + "/data/jobs/cyc", dir_ + "/cyc");
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "cyc");
  // A refused job is answered too: the refusal names the field.
  {
    std::ofstream bad(dir_ + "/bad.json");
    auto j = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
    j["scan"]["lines"] = -4;
    bad << j.dump();
  }
  const Cmd r = Sh(kBin + "/afm-cyclone-client " + dir_ + "/bad.json --id cycbad --timeout 30");
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_TRUE(Has(r.out, "cycbad refused after")) << r.out;
  EXPECT_TRUE(Has(r.out, "lines")) << r.out;
  // A client whose result reader joins only after the job ended (JobResult is volatile) gets the
  // result by asking for it (JobQuery QUERY_RESULT): the same files.
  const Cmd l =
      Sh(kBin + "/afm-cyclone-client " + kJobs + "/small-steps.json --id cyclate --late-result --out " + dir_ + "/cyclate --timeout 120");
  ASSERT_EQ(l.rc, 0) << l.out;
  EXPECT_TRUE(Has(l.out, "cyclate done after")) << l.out;
  EXPECT_TRUE(Has(l.out, "the result asked for again")) << l.out;
  ExpectSameFiles(dir_ + "/data/jobs/cyclate", dir_ + "/cyclate");
}

// Ten Cyclone clients, each started and submitting at once (--at-once), and the CLI's `afm submit`
// (which no longer waits for discovery to settle) all get their ack, their job done and its
// result (by query when the volatile result went before discovery).
TEST_F(Instrument, ClientsThatSubmitAtOnceAfterStartAllGetTheirAck) {
  Up();
  std::vector<pid_t> kids;
  for (int i = 0; i < 10; ++i) {
    const pid_t p = fork();
    if (p == 0) {
      const std::string log = dir_ + "/c" + std::to_string(i) + ".log";
      freopen(log.c_str(), "w", stdout);
      freopen(log.c_str(), "a", stderr);
      const std::string id = "now" + std::to_string(i);
      execl((kBin + "/afm-cyclone-client").c_str(), "afm-cyclone-client", (kJobs + "/small-steps.json").c_str(), "--id", id.c_str(),
            "--out", (dir_ + "/" + id).c_str(), "--timeout", "200", "--at-once", nullptr);
      _exit(127);
    }
    kids.push_back(p);
  }
  const Cmd s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id fast");
  EXPECT_EQ(s.rc, 0) << s.out;
  EXPECT_TRUE(Has(s.out, "accepted fast")) << s.out;
  for (size_t i = 0; i < kids.size(); ++i) {
    int st = 0;
    waitpid(kids[i], &st, 0);
    const std::string log = Slurp(dir_ + "/c" + std::to_string(i) + ".log");
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
    EXPECT_TRUE(Has(log, "accepted after")) << log;
    EXPECT_TRUE(Has(log, " done after ")) << log;
  }
}

// An external controller that speaks Cyclone DDS for arm/ack and iceoryx for the samples runs a
// whole job; its integral controller is the registry's "i": the image is afm sim's.
TEST_F(Instrument, CycloneExternalControllerRunsAWholeJob) {
  Up("--external-controller");
  const pid_t ext = fork();
  if (ext == 0) {
    const std::string log = dir_ + "/cyclone-controller.log";
    freopen(log.c_str(), "w", stdout);
    execl((kBin + "/afm-cyclone-controller").c_str(), "afm-cyclone-controller", nullptr);
    _exit(127);
  }
  const Cmd s = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --id cext --out " + dir_ + "/cext");
  kill(ext, SIGINT);
  int st = 0;
  waitpid(ext, &st, 0);
  const std::string elog = Slurp(dir_ + "/cyclone-controller.log");
  ASSERT_EQ(s.rc, 0) << s.out << elog;
  EXPECT_TRUE(Has(elog, "cyclone controller: arm run-")) << elog;
  EXPECT_TRUE(Has(elog, ": ok")) << elog;
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << elog;
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "cext");
}

}  // namespace
}  // namespace afm_system
