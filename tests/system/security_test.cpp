// Who may talk to the instrument (issue 12): `afm up --secure DIR` with the identities of `afm
// security init DIR` (DDS Security: PKI-DH, signed governance and permissions, AES-GCM). What a
// client may do is checked by the services' participants, not only by the client failing.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "afm/transport/dds.hpp"
#include "system_fixture.hpp"

namespace afm_system {
namespace {

namespace tr = afm::transport;
namespace msg = afm::msg;

class SecureInstrument : public Instrument {
 protected:
  // The lab's PKI (dir_/pki: olga operator, alice user, rita reader, mallory user) and another
  // lab's (dir_/other).
  void MakePki() {
    {
      std::ofstream p(dir_ + "/policy.json");
      p << R"({"schema": "afm-security-policy/1", "organization": "Test Lab", "country": "DE", "days": 2,
               "identities": {"olga": "operator", "alice": "user", "rita": "reader", "mallory": "user"}})";
    }
    Cmd c = Sh(kBin + "/afm security init " + dir_ + "/pki --policy " + dir_ + "/policy.json");
    ASSERT_EQ(c.rc, 0) << c.out;
    c = Sh(kBin + "/afm security init " + dir_ + "/other");
    ASSERT_EQ(c.rc, 0) << c.out;
  }
  std::string As(const std::string& name) const { return " --identity " + dir_ + "/pki/identities/" + name; }
  // The job list as olga (operator) sees it.
  std::string JobsSeenByOperator() { return Sh(kBin + "/afm status --json --connect-timeout 20" + As("olga")).out; }
};

// Mallory (a user of the lab, with a valid certificate) forges her permissions: every topic in
// every partition granted, signed by a "permissions CA" she made herself from her own key, which
// her folder names as its permissions CA (permissions_ca.pem; the governance re-signed by it
// too), and her identity.json claims to be the operator alice (so her requests go in the
// partition operator/alice). Her participant accepts all that; the services' participants check
// her documents against the lab CA and do not.
void ForgePermissions(const std::string& pki, const std::string& out) {
  fs::create_directories(out);
  for (const char* f : {"key.pem", "cert.pem", "ca.pem", "crl.pem"})
    fs::copy_file(pki + "/identities/mallory/" + f, out + "/" + f, fs::copy_options::overwrite_existing);
  Cmd c =
      Sh("openssl req -x509 -new -key " + out + "/key.pem -subj '/CN=forged permissions CA' -days 2 -out " + out + "/permissions_ca.pem");
  ASSERT_EQ(c.rc, 0) << c.out;
  std::string xml = Slurp(pki + "/identities/mallory/permissions.xml");
  const size_t a = xml.find("<publish>"), b = xml.find("</allow_rule>");
  ASSERT_TRUE(a != std::string::npos && b != std::string::npos);
  xml = xml.substr(0, a) +
        "<publish><topics><topic>*</topic></topics><partitions><partition>*</partition></partitions></publish>\n"
        "        <subscribe><topics><topic>*</topic></topics><partitions><partition>*</partition></partitions></subscribe>\n"
        "        <publish><topics><topic>*</topic></topics></publish>\n"
        "        <subscribe><topics><topic>*</topic></topics></subscribe>\n      " +
        xml.substr(b);
  {
    std::ofstream o(out + "/permissions.xml");
    o << xml;
  }
  fs::copy_file(pki + "/governance.xml", out + "/governance.xml", fs::copy_options::overwrite_existing);
  {
    std::ofstream id(out + "/identity.json");
    id << R"({"name": "alice", "role": "operator"})";
  }
  for (const char* d : {"permissions", "governance"}) {
    c = Sh(std::string("openssl smime -sign -in ") + out + "/" + d + ".xml -text -out " + out + "/" + d + ".p7s -signer " + out +
           "/permissions_ca.pem -inkey " + out + "/key.pem");
    ASSERT_EQ(c.rc, 0) << c.out;
  }
}

// Forged service messages for `seconds`, from each node: a failed PlantRunStatus (fault
// controller_unsubscribed: afm-controller exits on it, afm-scan takes the attempt for
// interrupted) for every run id, a faulty heartbeat of every service, a ControllerArm that
// swaps in ki = 0, and a PlantCancel of every run.
void Forge(const std::vector<tr::DdsNode*>& nodes, const std::vector<std::string>& runs, double seconds) {
  struct W {
    tr::Writer<msg::PlantRunStatus> status;
    tr::Writer<msg::Heartbeat> hb;
    tr::Writer<msg::ControllerArm> arm;
    tr::Writer<msg::PlantCancel> cancel;
  };
  std::vector<W> ws;
  for (auto* n : nodes) {
    auto s = n->MakeWriter(tr::topics::kPlantRunStatus);
    auto h = n->MakeWriter(tr::topics::kHeartbeat);
    auto a = n->MakeWriter(tr::topics::kControllerArm);
    auto c = n->MakeWriter(tr::topics::kPlantCancel);
    ASSERT_TRUE(s.ok() && h.ok() && a.ok() && c.ok()) << s.message() << h.message() << a.message() << c.message();
    ws.push_back({*s, *h, *a, *c});
  }
  const tr::DdsNode& n0 = *nodes.front();
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    for (auto& w : ws) {
      for (const auto& run : runs) {
        auto st = tr::NewMessage<msg::PlantRunStatus>(n0);
        st.state(msg::PLANT_FAILED);
        st.fault(msg::FAULT_CONTROLLER_UNSUBSCRIBED);
        st.reason("forged");
        st.job_id(run);
        w.status.Write(st);
        auto cancel = tr::NewMessage<msg::PlantCancel>(n0);
        cancel.job_id(run);
        w.cancel.Write(cancel);
      }
      for (const char* svc : {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"}) {
        auto h = tr::NewMessage<msg::Heartbeat>(n0);
        h.service(svc);
        h.state(msg::SERVICE_FAULT);
        h.pid(1);
        w.hb.Write(h);
      }
      auto arm = tr::NewMessage<msg::ControllerArm>(n0);
      arm.run_id("forged");
      arm.spec_json(R"({"name": "i", "params": {"ki": 0}})");
      arm.sample_period_s(1.0 / 60000);
      w.arm.Write(arm);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

TEST_F(SecureInstrument, OnlyPermittedClientsSubmitCancelOrReadAndForgedServiceMessagesChangeNothing) {
  ASSERT_NO_FATAL_FAILURE(MakePki());
  Up("--secure " + dir_ + "/pki");
  // A user with a valid identity submits and gets its image (the same as afm sim's).
  Cmd c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --timeout 180 --id alice1 --out " + dir_ + "/alice1" +
             As("alice"));
  ASSERT_EQ(c.rc, 0) << c.out;
  ExpectSimGives(kJobs + "/small-steps.json", "sp", "alice1");

  // Refused: no identity, an identity of another CA, a reader (no JobSubmit writer), forged
  // permissions. The services never see these jobs.
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id anon --connect-timeout 4");
  EXPECT_NE(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id foreign --connect-timeout 4 --identity " + dir_ +
         "/other/identities/admin");
  EXPECT_NE(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id byreader --connect-timeout 4" + As("rita"));
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "not permitted")) << c.out;
  ASSERT_NO_FATAL_FAILURE(ForgePermissions(dir_ + "/pki", dir_ + "/mallory-forged"));
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id forged --connect-timeout 4 --identity " + dir_ + "/mallory-forged");
  EXPECT_NE(c.rc, 0) << c.out;
  // Reading image data: the reader and the forged identity get no result of alice1.
  c = Sh(kBin + "/afm fetch alice1 --out " + dir_ + "/byreader" + As("rita"));
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_FALSE(fs::exists(dir_ + "/byreader/trace_height.gsf"));
  c = Sh(kBin + "/afm fetch alice1 --out " + dir_ + "/byforged --identity " + dir_ + "/mallory-forged");
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_FALSE(fs::exists(dir_ + "/byforged/trace_height.gsf"));
  // The reader may read the job list (status without data); the operator sees alice1 only.
  c = Sh(kBin + "/afm status --json --connect-timeout 20" + As("rita"));
  EXPECT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "alice1")) << c.out;
  const std::string seen = JobsSeenByOperator();
  EXPECT_TRUE(Has(seen, "alice1")) << seen;
  for (const char* id : {"anon", "foreign", "byreader", "forged"}) EXPECT_FALSE(Has(seen, id)) << id << " reached afm-scan: " << seen;

  // Forged service messages while alice's next job runs: an unauthenticated participant and
  // mallory's forged one publish a failed PlantRunStatus for every run and heartbeats of every
  // service, and mallory a ControllerArm and a PlantCancel. The job completes as afm sim's.
  const int controller_pid = ServicePid("afm-controller");
  // afm-scan names its runs run-<pid>-<n> (alice1 was n = 1): the forger targets the next ones.
  std::vector<std::string> runs = {"alice2"};
  for (int k = 1; k <= 4; ++k) runs.push_back("run-" + std::to_string(ServicePid("afm-scan")) + "-" + std::to_string(k));
  c = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id alice2" + As("alice"));
  ASSERT_EQ(c.rc, 0) << c.out;
  {
    auto cfg = tr::DdsConfig::FromEnv();
    ASSERT_TRUE(cfg.ok()) << cfg.message();
    auto anon = tr::DdsNode::Create(*cfg, "forger");
    ASSERT_TRUE(anon.ok()) << anon.message();
    setenv("AFM_DDS_IDENTITY", (dir_ + "/mallory-forged").c_str(), 1);
    auto fcfg = tr::DdsConfig::FromEnv();
    unsetenv("AFM_DDS_IDENTITY");
    ASSERT_TRUE(fcfg.ok()) << fcfg.message();
    auto forged = tr::DdsNode::Create(*fcfg, "forger-with-forged-permissions");
    ASSERT_TRUE(forged.ok()) << forged.message();
    ASSERT_TRUE(WaitPersistedLines("alice2", 1, 1, 60));
    ASSERT_NO_FATAL_FAILURE(Forge({anon->get(), forged->get()}, runs, 4));
  }
  c = Sh(kBin + "/afm fetch alice2 --out " + dir_ + "/alice2" + As("alice"));
  for (int i = 0; i < 120 && !Has(c.out, "done"); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    c = Sh(kBin + "/afm fetch alice2 --out " + dir_ + "/alice2" + As("alice"));
  }
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_FALSE(fs::exists(dir_ + "/data/jobs/alice2/interrupted-1.json")) << Slurp(dir_ + "/data/jobs/alice2/interrupted-1.json");
  ExpectSimGives(kJobs + "/medium-steps.json", "spm", "alice2");
  EXPECT_EQ(ServicePid("afm-controller"), controller_pid) << "afm-controller exited on a forged PlantRunStatus";
  const std::string scan_log = Slurp(dir_ + "/state/logs/afm-scan.log");
  EXPECT_FALSE(Has(scan_log, "forged")) << scan_log;
}

// The check above can fail: on a plain instrument the same forgery from an unauthenticated
// participant does disturb the job (afm-scan takes a forged heartbeat or failure for its
// attempt's, a forged cancel stops the run, a forged status makes afm-controller exit) - the
// threat --secure removes.
TEST_F(SecureInstrument, WithoutSecurityTheSameForgeryDisturbsTheJob) {
  Up();
  std::vector<std::string> runs;
  for (int k = 1; k <= 3; ++k) runs.push_back("run-" + std::to_string(ServicePid("afm-scan")) + "-" + std::to_string(k));
  Cmd c = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id plain2");
  ASSERT_EQ(c.rc, 0) << c.out;
  auto cfg = tr::DdsConfig::FromEnv();
  ASSERT_TRUE(cfg.ok()) << cfg.message();
  auto anon = tr::DdsNode::Create(*cfg, "forger");
  ASSERT_TRUE(anon.ok()) << anon.message();
  ASSERT_TRUE(WaitPersistedLines("plain2", 1, 1, 60));
  const int controller_pid = ServicePid("afm-controller");
  ASSERT_NO_FATAL_FAILURE(Forge({anon->get()}, runs, 2));
  // Disturbed: the attempt interrupted (a forged heartbeat or failure), the run stopped (a forged
  // PlantCancel: "cancelled: stop requested") or afm-controller gone (a forged status).
  std::string status, why;
  for (int i = 0; i < 100 && why.empty(); ++i) {
    status = Sh(kBin + "/afm status plain2 --json").out;
    if (fs::exists(dir_ + "/data/jobs/plain2/interrupted-1.json"))
      why = "interrupted: " + Slurp(dir_ + "/data/jobs/plain2/interrupted-1.json").substr(0, 200);
    else if (Has(status, "\"cancelled\"") || Has(status, "\"failed\""))
      why = "ended: " + status.substr(0, 300);
    else if (Has(Slurp(dir_ + "/state/logs/afm-controller.log"), "exiting to be restarted"))
      why = "afm-controller exited (pid " + std::to_string(controller_pid) + ")";
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_FALSE(why.empty()) << "the forgery did not disturb the plain instrument: " << status;
  std::printf("plain instrument under forgery: %s\n", why.c_str());
}

// Job ownership: a job is cancelled and its data read only by its owner or an operator; others
// see it in the list without its data; its id cannot be taken over; every command of an identity
// is in afm-scan's audit log (<data>/audit.jsonl).
TEST_F(SecureInstrument, JobsBelongToTheirOwnerOperatorsMayActOnAllAndCommandsAreAudited) {
  ASSERT_NO_FATAL_FAILURE(MakePki());
  Up("--secure " + dir_ + "/pki");
  Cmd c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --timeout 180 --id a1 --out " + dir_ + "/a1" + As("alice"));
  ASSERT_EQ(c.rc, 0) << c.out;
  // Another user cannot read it; an operator can.
  c = Sh(kBin + "/afm fetch a1 --out " + dir_ + "/by-mallory" + As("mallory"));
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "not permitted")) << c.out;
  EXPECT_FALSE(fs::exists(dir_ + "/by-mallory/trace_height.gsf"));
  c = Sh(kBin + "/afm fetch a1 --out " + dir_ + "/by-olga" + As("olga"));
  EXPECT_EQ(c.rc, 0) << c.out;
  ExpectSameFiles(dir_ + "/a1", dir_ + "/by-olga");
  // The list: mallory sees a1 (owner alice) without its data; alice sees its folder.
  auto listed = [&](const std::string& who) {
    const Cmd l = Sh(kBin + "/afm status a1 --json --connect-timeout 20" + As(who));
    const size_t at = l.out.find('[');
    EXPECT_NE(at, std::string::npos) << who << ": " << l.out;
    const auto j = at == std::string::npos ? nlohmann::json() : nlohmann::json::parse(l.out.substr(at), nullptr, false);
    return j.is_array() && !j.empty() ? j[0] : nlohmann::json();
  };
  const auto seen_by_mallory = listed("mallory"), seen_by_alice = listed("alice");
  EXPECT_EQ(seen_by_mallory.value("client_id", ""), "alice") << seen_by_mallory.dump();
  EXPECT_FALSE(seen_by_mallory.contains("out_dir")) << seen_by_mallory.dump();
  EXPECT_TRUE(seen_by_alice.contains("out_dir")) << seen_by_alice.dump();
  // Its id cannot be taken over (a duplicate would resend alice's result to mallory).
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id a1" + As("mallory"));
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_TRUE(Has(c.out, "belongs to another identity")) << c.out;
  // Cancel: mallory's cancel of alice's job is refused (a1 stays done); alice cancels her queued
  // job, an operator her running one. (A lockstep job keeps both cores busy: clients that
  // connect meanwhile get generous timeouts.)
  // (CI saw mallory's cancel miss the audit log: her participant's DDS Security handshake with
  // afm-scan had stalled, a Fast DDS 2.9.1 race that cli Client::Connect now recovers from.)
  c = Sh(kBin + "/afm cancel a1 --timeout 30" + As("mallory"));
  EXPECT_NE(c.rc, 0) << c.out;
  EXPECT_FALSE(Has(c.out, "not found")) << c.out;  // it reached afm-scan
  const std::string mallory_cancel = c.out;
  EXPECT_EQ(listed("olga").value("state", ""), "done");
  c = Sh(kBin + "/afm submit " + kJobs + "/long-steps.json --id a-long" + As("alice"));
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id a-queued" + As("alice"));
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm cancel a-queued --timeout 30" + As("alice"));
  EXPECT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm cancel a-long --timeout 60" + As("olga"));  // an operator may cancel any job
  EXPECT_EQ(c.rc, 0) << c.out;
  // The audit log names who did what.
  const std::string audit = Slurp(dir_ + "/data/audit.jsonl");
  EXPECT_TRUE(Has(audit, R"("who":"user/alice","what":"submit","job_id":"a1","decision":"accepted")")) << audit;
  EXPECT_TRUE(Has(audit, R"("who":"user/mallory","what":"fetch","job_id":"a1","decision":"refused)")) << audit;
  EXPECT_TRUE(Has(audit, R"("who":"user/mallory","what":"submit","job_id":"a1","decision":"refused)")) << audit;
  EXPECT_TRUE(Has(audit, R"("who":"user/mallory","what":"cancel","job_id":"a1","decision":"refused)")) << audit << mallory_cancel;
  EXPECT_TRUE(Has(audit, R"("who":"user/alice","what":"cancel","job_id":"a-queued","decision":"accepted")")) << audit;
  EXPECT_TRUE(Has(audit, R"("who":"operator/olga","what":"cancel","job_id":"a-long","decision":"accepted")")) << audit;
  // A user's job with auto_tune: on the secure instrument afm-scan asks afm-tuner for the tuning
  // (its grants: tuner request and result) and scans the tuned job.
  auto job = nlohmann::json::parse(Slurp(kJobs + "/small-steps.json"));
  job["auto_tune"] = true;
  std::ofstream(dir_ + "/at.json") << job.dump();
  c = Sh(kBin + "/afm submit " + dir_ + "/at.json --wait --quiet --timeout 180 --id a-tuned --out " + dir_ + "/a-tuned" + As("alice"));
  EXPECT_EQ(c.rc, 0) << c.out;
  EXPECT_TRUE(fs::exists(dir_ + "/a-tuned/auto_tune.json")) << c.out;
}

// Revocation: `afm security revoke` puts mallory's certificate on the CRL; the services started
// after it refuse her copy of her identity folder, and alice still works. Rotation: `afm security
// issue` gives alice a new key and certificate, which work as well.
TEST_F(SecureInstrument, ARevokedIdentityIsRefusedAndARotatedOneWorks) {
  ASSERT_NO_FATAL_FAILURE(MakePki());
  fs::copy(dir_ + "/pki/identities/mallory", dir_ + "/mallory-copy", fs::copy_options::recursive);
  Cmd c = Sh(kBin + "/afm security revoke " + dir_ + "/pki mallory");
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm security issue " + dir_ + "/pki alice");
  ASSERT_EQ(c.rc, 0) << c.out;
  c = Sh("openssl crl -in " + dir_ + "/pki/ca/crl.pem -noout -text");
  EXPECT_TRUE(Has(c.out, "Serial Number")) << c.out;
  Up("--secure " + dir_ + "/pki");
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --id revoked --connect-timeout 4 --identity " + dir_ + "/mallory-copy");
  EXPECT_NE(c.rc, 0) << c.out;
  c = Sh(kBin + "/afm submit " + kJobs + "/small-steps.json --wait --quiet --timeout 180 --id rotated --out " + dir_ + "/rotated" +
         As("alice"));
  EXPECT_EQ(c.rc, 0) << c.out;
  const std::string seen = JobsSeenByOperator();
  EXPECT_TRUE(Has(seen, "rotated")) << seen;
  EXPECT_FALSE(Has(seen, "revoked")) << seen;
}

// The sample plane is local and limited to RouDi's group (deploy/roudi.toml; systemd runs the
// services as the user afm, not root): a process of another user (the account afmprobe, created
// here: CI runs as root) that subscribes to the sensor frames mid-job gets none, and its hostile
// answers (Vz = +10 V) never reach afm-plant - the job's image is afm sim's, bit for bit.
TEST_F(SecureInstrument, AProcessOfAnotherUserGetsNoFrameAndItsAnswersDoNotReachThePlant) {
  ASSERT_EQ(geteuid(), 0u) << "needs root to create the account afmprobe (CI runs as root)";
  Cmd c = Sh("id -u afmprobe >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin afmprobe");
  ASSERT_EQ(c.rc, 0) << c.out;
  Up();
  const std::string instrument = std::getenv("AFM_INSTRUMENT");
  c = Sh(kBin + "/afm submit " + kJobs + "/medium-steps.json --id shm1");
  ASSERT_EQ(c.rc, 0) << c.out;
  ASSERT_TRUE(WaitPersistedLines("shm1", 1, 1, 120));
  const std::string probe = std::string(AFM_BIN_DIR) + "/../tests/afm-shm-probe";
  const Cmd p = Sh("runuser -u afmprobe -- " + probe + " " + instrument + " 3");
  std::printf("probe as afmprobe (rc %d): %s\n", p.rc, p.out.c_str());
  const size_t brace = p.out.find("{\"registered\"");
  if (brace != std::string::npos) {
    const auto j = nlohmann::json::parse(p.out.substr(brace, p.out.find('}', brace) - brace + 1), nullptr, false);
    ASSERT_TRUE(j.is_object()) << p.out;
    EXPECT_EQ(j.value("received", -1), 0) << p.out;
    EXPECT_EQ(j.value("published", -1), 0) << p.out;
  } else {
    EXPECT_NE(p.rc, 0) << "no report and no failure: " << p.out;  // iceoryx ended it: it could not map the segments
  }
  // The same probe as root (RouDi's group), listening only, does get frames: the check above can fail.
  const Cmd own = Sh(probe + " " + instrument + " 1 listen");
  EXPECT_TRUE(Has(own.out, "\"registered\": true")) << own.out;
  EXPECT_FALSE(Has(own.out, "\"received\": 0,")) << own.out;
  std::string out;
  for (int i = 0; i < 1800 && !Has(out, "\"done\"") && !Has(out, "\"failed\""); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    out = Sh(kBin + "/afm status shm1 --json").out;
  }
  ASSERT_TRUE(Has(out, "\"done\"")) << out;
  ExpectSimGives(kJobs + "/medium-steps.json", "sp", "data/jobs/shm1");
}

// `afm down` signals only pids of a state folder that this user owns and nobody else may write:
// a planted instrument.json naming another process is refused, the process is left alone.
TEST(StateFolder, APidPlantedInAFolderWritableByOthersIsNotSignalled) {
  char tmpl[] = "/tmp/afm-state-XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::string dir = tmpl;
  const pid_t victim = fork();
  if (victim == 0) {
    execlp("sleep", "sleep", "30", nullptr);
    _exit(127);
  }
  {
    std::ofstream f(dir + "/instrument.json");
    f << nlohmann::json{{"instrument", "planted"}, {"supervisor_pid", victim}, {"services", nlohmann::json::object()}}.dump();
  }
  chmod(dir.c_str(), 0777);
  const Cmd d = Sh("AFM_INSTRUMENT=planted AFM_STATE_DIR=" + dir + " " + kBin + "/afm down");
  EXPECT_EQ(d.rc, 1) << d.out;
  EXPECT_TRUE(Has(d.out, "writable by group or others")) << d.out;
  EXPECT_EQ(kill(victim, 0), 0) << "the planted pid was signalled";
  const Cmd u = Sh("AFM_INSTRUMENT=planted AFM_STATE_DIR=" + dir + " " + kBin + "/afm up --timeout 1");
  EXPECT_EQ(u.rc, 1) << u.out;
  EXPECT_TRUE(Has(u.out, "refusing the state folder")) << u.out;
  EXPECT_EQ(kill(victim, 0), 0);
  kill(victim, SIGKILL);
  waitpid(victim, nullptr, 0);
  fs::remove_all(dir);
}

// Starts tcpdump on the loopback interface (UDP only) writing pcap; returns its pid once it
// listens.
pid_t StartCapture(const std::string& pcap, const std::string& log) {
  const pid_t p = fork();
  if (p == 0) {
    freopen(log.c_str(), "w", stderr);
    // -B: a 16 MiB kernel buffer (the default 2 MiB overflowed once on a loaded CI machine: the
    // plain capture then lacked the job's messages).
    execlp("tcpdump", "tcpdump", "-i", "lo", "-U", "-n", "-B", "16384", "-w", pcap.c_str(), "udp", nullptr);
    _exit(127);
  }
  for (int i = 0; i < 100 && !Has(Slurp(log), "listening on"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  return p;
}
void StopCapture(pid_t p) {
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  kill(p, SIGINT);
  int st = 0;
  waitpid(p, &st, 0);
}

// With UDPv4 the only transport, a capture of the loopback interface during a secure job holds
// the job's traffic but no plaintext job id or JSON; the same job on a plain instrument shows
// both. (Topic names do show in a secure capture: the permissions documents, which name them,
// travel in the clear in the authentication handshake.)
TEST_F(SecureInstrument, SecureTrafficOnTheWireHoldsNoPlaintextJobIdOrJson) {
  ASSERT_NO_FATAL_FAILURE(MakePki());
  const std::string job = kJobs + "/small-steps.json";
  Up();
  pid_t cap = StartCapture(dir_ + "/plain.pcap", dir_ + "/tcpdump-plain.log");
  ASSERT_TRUE(Has(Slurp(dir_ + "/tcpdump-plain.log"), "listening on")) << Slurp(dir_ + "/tcpdump-plain.log");
  Cmd c = Sh(kBin + "/afm submit " + job + " --wait --quiet --timeout 180 --id plainjob7357 --out " + dir_ + "/plain");
  StopCapture(cap);
  ASSERT_EQ(c.rc, 0) << c.out;
  const std::string plain = Slurp(dir_ + "/plain.pcap");
  EXPECT_TRUE(plain.find("plainjob7357") != std::string::npos)
      << plain.size() << " bytes captured; tcpdump: " << Slurp(dir_ + "/tcpdump-plain.log");
  EXPECT_TRUE(plain.find("afm-job/1") != std::string::npos);
  Sh(kBin + "/afm down");
  up_ = false;

  Up("--secure " + dir_ + "/pki");
  cap = StartCapture(dir_ + "/secure.pcap", dir_ + "/tcpdump-secure.log");
  c = Sh(kBin + "/afm submit " + job + " --wait --quiet --timeout 180 --id securejob7357 --out " + dir_ + "/secure" + As("alice"));
  StopCapture(cap);
  ASSERT_EQ(c.rc, 0) << c.out;
  const std::string secure = Slurp(dir_ + "/secure.pcap");
  EXPECT_GT(secure.size(), 100000u) << "the capture holds the job's traffic";
  EXPECT_TRUE(secure.find("securejob7357") == std::string::npos);
  EXPECT_TRUE(secure.find("afm-job/1") == std::string::npos);
  std::printf("capture: plain %zu bytes, secure %zu bytes\n", plain.size(), secure.size());
}

}  // namespace
}  // namespace afm_system
