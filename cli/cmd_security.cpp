// `afm security`: the lab's PKI and DDS Security documents for a `--secure` instrument (issue 12;
// docs/services.md "Security"). Certificates and signatures are made with the openssl command
// (Debian's openssl), run without a shell; the documents come from libs/security.
//
//   afm security init DIR [--policy POLICY.json]   a CA, every identity, signed documents
//   afm security issue DIR NAME                    a new key, certificate and permissions (rotation)
//   afm security revoke DIR NAME                   revoke NAME's certificate; the CRL is renewed
//
// DIR/ca/          the CA (ca.key: keep it off the instrument in production), its openssl
//                  database and the CRL
// DIR/identities/NAME/  what a participant of identity NAME needs (`--identity DIR/identities/NAME`):
//                  key.pem (0600), cert.pem, ca.pem, governance.p7s, permissions.p7s, crl.pem
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "afm/core/json.hpp"
#include "afm/security/policy.hpp"
#include "command.hpp"

namespace {

namespace fs = std::filesystem;
namespace sec = afm::security;

// Runs a program (no shell) with its output captured; Ok when it exits 0.
afm::Status Run(const std::vector<std::string>& argv) {
  int pipefd[2];
  if (pipe(pipefd) != 0) return afm::Status::Internal("pipe failed");
  const pid_t pid = fork();
  if (pid < 0) return afm::Status::ResourceExhausted("fork failed");
  if (pid == 0) {
    dup2(pipefd[1], 1);
    dup2(pipefd[1], 2);
    close(pipefd[0]);
    close(pipefd[1]);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    _exit(127);
  }
  close(pipefd[1]);
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = read(pipefd[0], buf, sizeof buf)) > 0;) out.append(buf, static_cast<size_t>(n));
  close(pipefd[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  if (WIFEXITED(st) && WEXITSTATUS(st) == 0) return afm::Status::Ok();
  std::string cmd;
  for (const auto& a : argv) cmd += (cmd.empty() ? "" : " ") + a;
  if (WIFEXITED(st) && WEXITSTATUS(st) == 127) return afm::Status::NotFound(argv[0] + " not found (Debian package openssl)");
  return afm::Status::Internal(cmd + " failed:\n" + out);
}

afm::Status WriteFile(const std::string& path, const std::string& text, mode_t mode = 0644) {
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, mode);
  if (fd < 0) return afm::Status::Io("cannot write " + path);
  const bool ok = write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  close(fd);
  chmod(path.c_str(), mode);
  return ok ? afm::Status::Ok() : afm::Status::Io("cannot write " + path);
}

std::string Utc(std::time_t t) {
  char b[32];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%S", &tm);
  return b;
}

std::string OpensslConfig(const std::string& ca_dir, int days) {
  return "# afm security: the lab CA's openssl configuration (openssl ca)\n"
         "[ ca ]\ndefault_ca = afm_ca\n\n[ afm_ca ]\ndir = " +
         ca_dir +
         "\ndatabase = $dir/index.txt\nserial = $dir/serial\ncrlnumber = $dir/crlnumber\n"
         "new_certs_dir = $dir/issued\ncertificate = $dir/ca.pem\nprivate_key = $dir/ca.key\n"
         "default_md = sha256\ndefault_days = " +
         std::to_string(days) + "\ndefault_crl_days = " + std::to_string(days) +
         "\npolicy = afm_policy\nunique_subject = no\ncopy_extensions = none\n\n"
         "[ afm_policy ]\ncountryName = supplied\norganizationName = supplied\ncommonName = supplied\n";
}

struct Pki {
  std::string dir, ca, cnf;
  sec::Policy policy;
  static afm::Result<Pki> Open(const std::string& dir) {
    Pki p;
    std::error_code ec;
    p.dir = fs::absolute(dir, ec).lexically_normal().string();
    p.ca = p.dir + "/ca";
    p.cnf = p.ca + "/openssl.cnf";
    auto doc = afm::ReadJsonFile(p.dir + "/policy.json");
    if (!doc.ok()) return afm::Status::NotFound(dir + " is not a folder made by `afm security init` (" + doc.message() + ")");
    auto pol = sec::Policy::Parse(*doc);
    if (!pol.ok()) return pol.status();
    p.policy = *pol;
    return p;
  }
  afm::Status Key(const std::string& path) const {
    if (auto s = Run({"openssl", "genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", path}); !s.ok()) return s;
    return chmod(path.c_str(), 0600) == 0 ? afm::Status::Ok() : afm::Status::Io("chmod " + path);
  }
  afm::Status Sign(const std::string& xml, const std::string& p7s) const {
    return Run({"openssl", "smime", "-sign", "-in", xml, "-text", "-out", p7s, "-signer", ca + "/ca.pem", "-inkey", ca + "/ca.key"});
  }
  afm::Status Crl() const {
    if (auto s = Run({"openssl", "ca", "-config", cnf, "-gencrl", "-out", ca + "/crl.pem"}); !s.ok()) return s;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir + "/identities", ec))
      if (e.is_directory()) fs::copy_file(ca + "/crl.pem", e.path() / "crl.pem", fs::copy_options::overwrite_existing, ec);
    return ec ? afm::Status::Io("cannot copy the CRL: " + ec.message()) : afm::Status::Ok();
  }
  // A key, a certificate signed by the CA and a signed permissions document for one identity.
  afm::Status Issue(const sec::Identity& id) const {
    const std::string d = dir + "/identities/" + id.name;
    std::error_code ec;
    fs::create_directories(d, ec);
    if (ec) return afm::Status::Io("cannot create " + d + ": " + ec.message());
    if (auto s = Key(d + "/key.pem"); !s.ok()) return s;
    if (auto s = Run({"openssl", "req", "-new", "-key", d + "/key.pem", "-subj", policy.OpensslSubject(id.name), "-out", d + "/req.csr"});
        !s.ok())
      return s;
    if (auto s = Run({"openssl", "ca", "-batch", "-notext", "-config", cnf, "-in", d + "/req.csr", "-out", d + "/cert.pem"}); !s.ok())
      return s;
    fs::remove(d + "/req.csr", ec);
    const std::time_t now = std::time(nullptr);
    const std::string xml = sec::PermissionsXml(policy, id, Utc(now - 3600), Utc(now + static_cast<std::time_t>(policy.days) * 86400));
    if (auto s = WriteFile(d + "/permissions.xml", xml); !s.ok()) return s;
    if (auto s = Sign(d + "/permissions.xml", d + "/permissions.p7s"); !s.ok()) return s;
    for (const char* f : {"ca.pem", "crl.pem"}) fs::copy_file(ca + "/" + f, d + "/" + f, fs::copy_options::overwrite_existing, ec);
    fs::copy_file(dir + "/governance.p7s", d + "/governance.p7s", fs::copy_options::overwrite_existing, ec);
    if (ec) return afm::Status::Io("cannot copy the CA's files into " + d + ": " + ec.message());
    return WriteFile(d + "/identity.json",
                     afm::Json{{"name", id.name}, {"role", sec::ToString(id.role)}, {"subject", policy.Subject(id.name)}}.dump(2) + "\n");
  }
  std::vector<sec::Identity>::const_iterator Find(const std::vector<sec::Identity>& all, const std::string& name) const {
    return std::find_if(all.begin(), all.end(), [&](const sec::Identity& i) { return i.name == name; });
  }
};

int Fail(const char* what, const afm::Status& s) {
  std::cerr << "afm security " << what << ": " << s.message() << "\n";
  return 1;
}

int Init(const std::vector<std::string>& argv) {
  afm::cli::Args a("security init", "DIR [--policy POLICY.json]");
  a.opt("policy", "", "the security policy (afm-security-policy/1; default: only the services and admin)")
      .epilog(
          "Makes DIR/ca (the lab CA), DIR/governance.p7s and DIR/identities/NAME for every service, admin and each\n"
          "identity of the policy. Refuses a DIR that holds a CA already.");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() != 1) {
    std::cerr << "afm security init: give one DIR\n" << a.help();
    return 2;
  }
  const std::string dir = a.positional()[0];
  afm::Json doc = {{"schema", "afm-security-policy/1"}};
  if (a.has("policy")) {
    auto d = afm::ReadJsonFile(a.get("policy"));
    if (!d.ok()) return Fail("init", d.status());
    doc = *d;
  }
  auto pol = sec::Policy::Parse(doc);
  if (!pol.ok()) {
    std::cerr << "afm security init: " << pol.message() << "\n";
    return 2;
  }
  std::error_code ec;
  if (fs::exists(dir + "/ca/ca.key", ec)) {
    std::cerr << "afm security init: " << dir << " holds a CA already (issue or revoke identities with `afm security issue|revoke`)\n";
    return 2;
  }
  fs::create_directories(dir + "/ca/issued", ec);
  fs::create_directories(dir + "/identities", ec);
  if (ec) return Fail("init", afm::Status::Io("cannot create " + dir + ": " + ec.message()));
  chmod(dir.c_str(), 0700);
  chmod((dir + "/ca").c_str(), 0700);
  if (auto s = WriteFile(dir + "/policy.json", doc.dump(2) + "\n"); !s.ok()) return Fail("init", s);
  auto p = Pki::Open(dir);
  if (!p.ok()) return Fail("init", p.status());
  const sec::Policy& policy = p->policy;
  if (auto s = WriteFile(p->cnf, OpensslConfig(p->ca, policy.days)); !s.ok()) return Fail("init", s);
  if (auto s = WriteFile(p->ca + "/index.txt", ""); !s.ok()) return Fail("init", s);
  if (auto s = WriteFile(p->ca + "/serial", "1000\n"); !s.ok()) return Fail("init", s);
  if (auto s = WriteFile(p->ca + "/crlnumber", "1000\n"); !s.ok()) return Fail("init", s);
  if (auto s = p->Key(p->ca + "/ca.key"); !s.ok()) return Fail("init", s);
  if (auto s = Run({"openssl", "req", "-x509", "-new", "-key", p->ca + "/ca.key", "-sha256", "-days", std::to_string(policy.days), "-subj",
                    "/C=" + policy.country + "/O=" + policy.organization + "/CN=" + policy.organization + " instrument CA", "-out",
                    p->ca + "/ca.pem"});
      !s.ok())
    return Fail("init", s);
  if (auto s = Run({"openssl", "ca", "-config", p->cnf, "-gencrl", "-out", p->ca + "/crl.pem"}); !s.ok()) return Fail("init", s);
  if (auto s = WriteFile(p->dir + "/governance.xml", sec::GovernanceXml()); !s.ok()) return Fail("init", s);
  if (auto s = p->Sign(p->dir + "/governance.xml", p->dir + "/governance.p7s"); !s.ok()) return Fail("init", s);
  for (const auto& id : policy.AllIdentities()) {
    if (auto s = p->Issue(id); !s.ok()) return Fail("init", s);
    std::printf("  %-16s %-9s %s\n", id.name.c_str(), sec::ToString(id.role), policy.Subject(id.name).c_str());
  }
  std::printf(
      "afm security init: CA and %zu identities in %s (valid %d days)\n  start:   afm up --secure %s\n  client:  afm submit "
      "JOB.json --identity %s/identities/NAME\n",
      policy.AllIdentities().size(), p->dir.c_str(), policy.days, p->dir.c_str(), p->dir.c_str());
  return 0;
}

int IssueOrRevoke(const std::vector<std::string>& argv, bool revoke) {
  const char* what = revoke ? "revoke" : "issue";
  afm::cli::Args a(std::string("security ") + what, "DIR NAME");
  a.epilog(revoke ? "Revokes NAME's certificate and renews the CRL in DIR/ca and every DIR/identities/*: restart the instrument\n"
                    "(afm down; afm up --secure DIR) so the services read it. NAME's folder is removed."
                  : "Issues NAME (a service, admin or an identity of DIR/policy.json) a new key, certificate and permissions:\n"
                    "rotation before expiry. The old certificate stays valid until revoked.");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() != 2) {
    std::cerr << "afm security " << what << ": give DIR and NAME\n" << a.help();
    return 2;
  }
  auto p = Pki::Open(a.positional()[0]);
  if (!p.ok()) return Fail(what, p.status());
  const std::string name = a.positional()[1];
  const auto all = p->policy.AllIdentities();
  const auto it = p->Find(all, name);
  if (it == all.end()) {
    std::cerr << "afm security " << what << ": NAME '" << name << "' is not in " << p->dir << "/policy.json (nor a service or admin)\n";
    return 2;
  }
  const std::string d = p->dir + "/identities/" + name;
  if (revoke) {
    std::error_code ec;
    if (!fs::exists(d + "/cert.pem", ec)) {
      std::cerr << "afm security revoke: " << name << " has no certificate in " << d << "\n";
      return 2;
    }
    if (auto s = Run({"openssl", "ca", "-config", p->cnf, "-revoke", d + "/cert.pem"}); !s.ok()) return Fail(what, s);
    fs::remove_all(d, ec);
    if (auto s = p->Crl(); !s.ok()) return Fail(what, s);
    std::printf("afm security revoke: %s revoked; CRL renewed (restart the instrument: afm down; afm up --secure %s)\n", name.c_str(),
                p->dir.c_str());
    return 0;
  }
  if (auto s = p->Issue(*it); !s.ok()) return Fail(what, s);
  std::printf("afm security issue: %s (%s) issued in %s\n", name.c_str(), sec::ToString(it->role), d.c_str());
  return 0;
}

int Security(const std::vector<std::string>& argv) {
  const std::string usage =
      "usage: afm security init DIR [--policy POLICY.json] | issue DIR NAME | revoke DIR NAME\n"
      "  init    a lab CA, an identity for every service, admin and each client of the policy, signed\n"
      "          governance and permissions (DDS Security: PKI-DH, Access-Permissions, AES-GCM-GMAC)\n"
      "  issue   a new key, certificate and permissions for NAME (rotation)\n"
      "  revoke  revoke NAME's certificate (CRL); restart the instrument to apply\n";
  if (argv.empty() || argv[0] == "--help" || argv[0] == "-h") {
    std::cout << usage;
    return argv.empty() ? 2 : 0;
  }
  const std::vector<std::string> rest(argv.begin() + 1, argv.end());
  if (argv[0] == "init") return Init(rest);
  if (argv[0] == "issue") return IssueOrRevoke(rest, false);
  if (argv[0] == "revoke") return IssueOrRevoke(rest, true);
  std::cerr << "afm security: unknown subcommand '" << argv[0] << "'\n" << usage;
  return 2;
}

}  // namespace

AFM_COMMAND("security", "the lab's PKI for a --secure instrument: init, issue (rotate), revoke identities", Security);
