// `afm web`: the live view of the instrument in a browser (issue 15; docs/web.md). The HTTP API,
// the page, users, sessions and the Origin/CSRF checks are libs/web's (no transport there); this
// file is the adapter: cpp-httplib serves web::App, and DDS participants (transport::DdsNode)
// feed web::LiveState and carry the submits, cancels and fetches of web::Backend.
//
// Plain instrument: one participant for everything. With --users the page allows logged-in users
// to submit and cancel (as that participant: a plain instrument has no identities). --secure:
// the view's own participant uses AFM_DDS_IDENTITY (or --identity; a reader is enough: heartbeats,
// job status and list) and each web user's commands and image lines go through a participant of
// the user's own DDS identity (the users file's "identity"), made at the user's first command.
//
// `afm web passwd FILE NAME [--user-identity DIR]`: adds or replaces user NAME in the users file
// (afm-web-users/1), the password read from the first line of standard input.
#include <signal.h>

#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/scan/job.hpp"
#include "afm/transport/messages.hpp"
#include "afm/web/app.hpp"
#include "command.hpp"
#include "instrument.hpp"

// Last: it includes <resolv.h>, whose macro _res breaks Eigen (afm/scan/job.hpp) included after it.
#include <httplib.h>

namespace {

using afm::Json;
using afm::Result;
using afm::Status;
namespace t = afm::transport;
namespace web = afm::web;

std::atomic<bool> g_stop{false};
httplib::Server* g_server = nullptr;
void OnSignal(int) {
  g_stop = true;
  if (g_server != nullptr) g_server->stop();
}

// One DDS participant of the view: the view's own (identity "" or the view's) or a web user's.
// A pump thread takes every sample and feeds LiveState; Submit, Cancel and Fetch wait for their
// replies (taken by the pump) on a condition variable.
class Link {
 public:
  // full: the user endpoints too (submit, cancel, ack, image lines, results); the view's own
  // participant on a secure instrument has only heartbeats, status, query and list (a reader).
  // lists: this participant asks afm-scan for the job list every 2 s (the view's own one).
  static Result<std::unique_ptr<Link>> Make(const t::DdsConfig& cfg, const std::string& role, const std::string& owner, bool full,
                                            web::LiveState* live, bool lists = true) {
    auto node = t::DdsNode::Create(cfg, role);
    if (!node.ok()) return node.status();
    std::unique_ptr<Link> l(new Link);
    l->node_ = std::move(*node);
    l->owner_ = owner;
    l->live_ = live;
    l->full_ = full;
    l->lists_ = lists;
    auto& n = *l->node_;
    auto hb = n.MakeReader(t::topics::kHeartbeat);
    auto st = n.MakeReader(t::topics::kJobStatus);
    auto q = n.MakeWriter(t::topics::kJobQuery);
    auto list = n.MakeReader(t::topics::kJobList);
    for (const Status& s : {hb.status(), st.status(), q.status(), list.status()})
      if (!s.ok()) return s;
    l->hb_ = *hb, l->st_ = *st, l->q_ = *q, l->list_ = *list;
    if (full) {
      auto sub = n.MakeWriter(t::topics::kJobSubmit);
      auto ack = n.MakeReader(t::topics::kJobAck);
      auto cancel = n.MakeWriter(t::topics::kJobCancel);
      auto lines = n.MakeReader(t::topics::kImageLine);
      auto res = n.MakeReader(t::topics::kJobResult);
      for (const Status& s : {sub.status(), ack.status(), cancel.status(), lines.status(), res.status()})
        if (!s.ok()) return s;
      l->sub_ = *sub, l->ack_ = *ack, l->cancel_ = *cancel, l->lines_ = *lines, l->res_ = *res;
    }
    l->pump_ = std::thread([p = l.get()] { p->Pump(); });
    return l;
  }
  ~Link() {
    stop_ = true;
    if (pump_.joinable()) pump_.join();
  }

  Result<web::SubmitReply> Submit(const std::string& id, const std::string& job_json) {
    if (!t::WaitMatched(
            10, 0.01, [] { return g_stop.load(); }, sub_))
      return Status::Unavailable("no afm-scan of instrument '" + node_->instrument() + "' found on DDS within 10 s");
    auto s = t::NewMessage<afm::msg::JobSubmit>(*node_);
    s.job_id(id);
    s.client_id(t::NewId("web"));
    s.job_json(job_json);
    sub_.Write(s);
    std::unique_lock<std::mutex> lk(mu_);
    const auto key = id + "\n" + s.client_id();
    if (!cv_.wait_for(lk, std::chrono::seconds(10), [&] { return acks_.count(key) > 0; }))
      return Status::Unavailable("no acknowledgement of " + id + " from afm-scan within 10 s");
    const afm::msg::JobAck a = acks_[key];
    acks_.erase(key);
    web::SubmitReply r;
    r.accepted = a.accepted();
    r.refusal = a.accepted() ? "" : t::ToString(a.refusal());
    r.reason = a.reason();
    r.queue_position = a.queue_position();
    return r;
  }

  Result<std::string> Cancel(const std::string& id) {
    if (!t::WaitMatched(
            10, 0.01, [] { return g_stop.load(); }, cancel_))
      return Status::Unavailable("no afm-scan of instrument '" + node_->instrument() + "' found on DDS within 10 s");
    auto m = t::NewMessage<afm::msg::JobCancel>(*node_);
    m.job_id(id);
    m.client_id(t::NewId("web"));
    cancel_.Write(m);
    for (const double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 15;) {
      auto j = live_->Job(id);
      if (j.ok() && (j->state == "cancelled" || j->state == "done" || j->state == "failed")) return j->state;
      afm::cli::SleepMs(50);
    }
    return Status::DeadlineExceeded("job " + id + " did not reach a final state within 15 s of the cancel");
  }

  Result<web::JobFiles> Fetch(const std::string& id) {
    if (!t::WaitMatched(
            10, 0.01, [] { return g_stop.load(); }, q_))
      return Status::Unavailable("no afm-scan of instrument '" + node_->instrument() + "' found on DDS within 10 s");
    auto q = t::NewMessage<afm::msg::JobQuery>(*node_);
    q.request_id(t::NewId("webfetch"));
    q.job_id(id);
    q.what(afm::msg::QUERY_RESULT);
    {
      std::lock_guard<std::mutex> lk(mu_);
      fetching_[id] = true;
    }
    q_.Write(q);
    std::unique_lock<std::mutex> lk(mu_);
    double sent = afm::cli::Now();
    for (const double t0 = sent; afm::cli::Now() - t0 < 30;) {
      if (cv_.wait_for(lk, std::chrono::milliseconds(200), [&] { return fetched_.count(id) > 0; })) break;
      if (afm::cli::Now() - sent > 2) {
        lk.unlock();
        q_.Write(q);
        lk.lock();
        sent = afm::cli::Now();
      }
    }
    fetching_.erase(id);
    if (fetched_.count(id) == 0) return Status::Unavailable("no answer of afm-scan for " + id + " within 30 s");
    const afm::msg::JobResult r = fetched_[id];
    fetched_.erase(id);
    if (!t::IsFinal(r.state()) && r.state() != afm::msg::JOB_UNKNOWN) return Status::FailedPrecondition(r.reason());
    if (r.state() == afm::msg::JOB_UNKNOWN && r.files().empty())
      return Status::NotFound("afm-scan: job '" + id + "' " + (r.reason().empty() ? "unknown" : r.reason()));
    return FilesOf(r);
  }

  t::DdsNode& node() { return *node_; }

 private:
  Link() = default;
  static web::JobFiles FilesOf(const afm::msg::JobResult& r) {
    web::JobFiles f;
    f.job_id = r.job_id();
    f.state = t::ToString(r.state());
    f.reason = r.reason();
    f.ok = r.ok();
    f.summary_json = r.summary_json();
    for (const auto& rf : r.files())
      if (web::ValidFileName(rf.name())) f.files.emplace_back(rf.name(), std::string(rf.data().begin(), rf.data().end()));
    return f;
  }

  void Pump() {
    afm::msg::Heartbeat h;
    afm::msg::JobStatus js;
    afm::msg::JobList jl;
    afm::msg::ImageLine il;
    afm::msg::JobAck ja;
    afm::msg::JobResult jr;
    double last_query = -1e9;
    std::string list_request;
    while (!stop_ && !g_stop) {
      bool any = false;
      // afm-scan's job list every 2 s: jobs submitted elsewhere or before this view started.
      if (lists_ && afm::cli::Now() - last_query > 2 && q_.matched() > 0) {
        auto q = t::NewMessage<afm::msg::JobQuery>(*node_);
        list_request = t::NewId("weblist");
        q.request_id(list_request);
        q.what(afm::msg::QUERY_STATUS);
        q_.Write(q);
        last_query = afm::cli::Now();
      }
      while (hb_.Take(&h)) {
        any = true;
        if (!t::SchemaOk(h)) continue;  // every instrument of the domain is listed
        live_->OnHeartbeat(
            web::ServiceView{h.instrument(), h.service(), t::ToString(h.state()), h.detail(), h.pid(), h.uptime_s(), afm::cli::Now()});
      }
      while (st_.Take(&js)) {
        any = true;
        if (!t::ForMe(*node_, js)) continue;
        web::JobView v;
        v.job_id = js.job_id();
        v.state = t::ToString(js.state());
        v.line = js.line();
        v.lines = js.lines();
        v.progress = js.progress();
        v.eta_s = js.eta_s();
        v.reason = js.reason();
        v.out_dir = js.out_dir();
        live_->OnJobStatus(v);
      }
      while (list_.Take(&jl)) {
        any = true;
        if (!t::ForMe(*node_, jl) || jl.request_id() != list_request) continue;
        auto parsed = afm::ParseJsonText(jl.jobs_json(), afm::kReplyJsonLimits, "JobList.jobs_json");
        if (parsed.ok()) live_->OnJobList(*parsed);
      }
      if (full_) {
        while (lines_.Take(&il)) {
          any = true;
          if (!t::ForMe(*node_, il)) continue;
          const std::vector<double> tr(il.trace_height_m().begin(), il.trace_height_m().end());
          const std::vector<double> re(il.retrace_height_m().begin(), il.retrace_height_m().end());
          const Status s = live_->OnImageLine(il.job_id(), il.line(), il.lines(), il.pixels(), tr, re, owner_);
          if (!s.ok()) std::fprintf(stderr, "afm web: an image line refused: %s\n", s.message().c_str());
        }
        while (ack_.Take(&ja)) {
          any = true;
          if (!t::ForMe(*node_, ja)) continue;
          std::lock_guard<std::mutex> lk(mu_);
          if (acks_.size() < 4096) acks_[ja.job_id() + "\n" + ja.client_id()] = ja;
        }
        while (res_.Take(&jr)) {
          any = true;
          if (!t::ForMe(*node_, jr)) continue;
          bool wanted;
          {
            std::lock_guard<std::mutex> lk(mu_);
            wanted = fetching_.count(jr.job_id()) > 0;
            if (wanted) fetched_[jr.job_id()] = jr;
          }
          if (wanted) cv_.notify_all();
          if (t::IsFinal(jr.state()) && !jr.files().empty()) live_->OnResult(FilesOf(jr));  // a job's final result: kept for the page
        }
        cv_.notify_all();
      }
      if (!any) afm::cli::SleepMs(20);
    }
  }

  std::unique_ptr<t::DdsNode> node_;
  std::string owner_;
  web::LiveState* live_ = nullptr;
  bool full_ = false;
  bool lists_ = true;
  std::atomic<bool> stop_{false};
  std::thread pump_;
  t::Reader<afm::msg::Heartbeat> hb_;
  t::Reader<afm::msg::JobStatus> st_;
  t::Writer<afm::msg::JobQuery> q_;
  t::Reader<afm::msg::JobList> list_;
  t::Writer<afm::msg::JobSubmit> sub_;
  t::Reader<afm::msg::JobAck> ack_;
  t::Writer<afm::msg::JobCancel> cancel_;
  t::Reader<afm::msg::ImageLine> lines_;
  t::Reader<afm::msg::JobResult> res_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, afm::msg::JobAck> acks_;
  std::map<std::string, bool> fetching_;
  std::map<std::string, afm::msg::JobResult> fetched_;
};

// The DDS configuration of an identity folder (a web user's, secure): the environment's domain,
// interfaces and instrument, with that folder's identity (identity.json: name and role).
Result<t::DdsConfig> ConfigWithIdentity(const std::string& dir) {
  auto cfg = t::DdsConfig::FromEnv();
  if (!cfg.ok()) return cfg.status();
  std::error_code ec;
  const std::string abs = std::filesystem::absolute(dir, ec).lexically_normal().string();
  auto id = afm::ReadJsonFile(abs + "/identity.json", afm::JsonLimits{65536, 4});
  if (!id.ok()) return Status::InvalidArgument("identity " + dir + ": " + id.message());
  if (!id->is_object() || !(*id)["name"].is_string() || !(*id)["role"].is_string())
    return Status::InvalidArgument("identity " + dir + "/identity.json: name and role expected");
  cfg->identity_dir = abs;
  cfg->identity_name = (*id)["name"].get<std::string>();
  cfg->identity_role = (*id)["role"].get<std::string>();
  return *cfg;
}

class DdsBackend : public web::Backend {
 public:
  DdsBackend(Link* own, bool secure, web::LiveState* live) : own_(own), secure_(secure), live_(live) {}
  Result<web::SubmitReply> Submit(const web::Caller& who, const std::string& id, const std::string& job) override {
    auto l = LinkOf(who);
    if (!l.ok()) return l.status();
    return (*l)->Submit(id, job);
  }
  Result<std::string> Cancel(const web::Caller& who, const std::string& id) override {
    if (!live_->Job(id).ok()) return Status::NotFound("job '" + id + "' unknown to this view");
    auto l = LinkOf(who);
    if (!l.ok()) return l.status();
    return (*l)->Cancel(id);
  }
  Result<web::JobFiles> Fetch(const web::Caller& who, const std::string& id) override {
    if (secure_ && who.identity.empty()) return Status::FailedPrecondition("log in to fetch a job's files on a secure instrument");
    auto l = LinkOf(who);
    if (!l.ok()) return l.status();
    return (*l)->Fetch(id);
  }

 private:
  Result<Link*> LinkOf(const web::Caller& who) {
    if (!secure_) return own_;
    if (who.identity.empty()) return Status::FailedPrecondition("user '" + who.user + "' has no DDS identity in the users file");
    std::lock_guard<std::mutex> lk(mu_);
    if (auto it = links_.find(who.identity); it != links_.end()) return it->second.get();
    auto cfg = ConfigWithIdentity(who.identity);
    if (!cfg.ok()) return cfg.status();
    auto l = Link::Make(*cfg, "afm-web-" + who.user, cfg->identity_name, true, live_, false);
    if (!l.ok()) return l.status();
    // A new secure participant authenticates with afm-scan first (about 1.2 s; up to 20 s).
    for (const double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 20;) {
      if ((*l)->node().PeerReady("afm-scan@" + (*l)->node().instrument())) break;
      afm::cli::SleepMs(50);
    }
    Link* raw = l->get();
    links_[who.identity] = std::move(*l);
    return raw;
  }
  Link* own_;
  bool secure_;
  web::LiveState* live_;
  std::mutex mu_;
  std::map<std::string, std::unique_ptr<Link>> links_;
};

web::Request Convert(const httplib::Request& q) {
  web::Request r;
  r.method = q.method;
  r.path = q.path;
  for (const auto& [k, v] : q.params) r.query[k] = v;
  for (const auto& [k, v] : q.headers) {
    std::string lk = k;
    for (char& c : lk) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    r.headers[lk] = v;
  }
  r.body = q.body;
  return r;
}

void Apply(const web::Response& in, httplib::Response& out) {
  out.status = in.status;
  for (const auto& [k, v] : in.headers) out.set_header(k, v);
  out.set_content(in.body, in.content_type);
}

int Passwd(const std::vector<std::string>& argv) {
  afm::cli::Args a("web passwd", "USERS_FILE NAME [--user-identity DIR]   (password: first line of stdin)");
  a.opt("user-identity", "", "the user's DDS identity folder (DIR/identities/NAME; needed with `afm web --secure`)")
      .opt("iterations", "200000", "PBKDF2-HMAC-SHA256 iterations, [1000, 1e7]");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() != 2) {
    std::cerr << "afm web passwd: expected USERS_FILE NAME (see --help)\n";
    return 2;
  }
  double iterations = 200000;
  if (!a.number_ok("iterations", iterations, 1000, 1e7)) return 2;
  const std::string path = a.positional()[0], name = a.positional()[1];
  web::UsersFile f;
  if (std::filesystem::exists(path)) {
    auto l = web::UsersFile::Load(path);
    if (!l.ok()) {
      std::cerr << "afm web passwd: " << l.message() << "\n";
      return 2;
    }
    f = *l;
  }
  std::string identity = a.get("user-identity");
  if (!identity.empty()) {
    std::error_code ec;
    identity = std::filesystem::absolute(identity, ec).lexically_normal().string();
    if (!std::filesystem::is_regular_file(identity + "/identity.json")) {
      std::cerr << "afm web passwd: --user-identity " << a.get("user-identity") << " has no identity.json (made by `afm security init`)\n";
      return 2;
    }
  }
  std::string password;
  std::getline(std::cin, password);
  auto u = web::MakeUser(name, password, identity, static_cast<int>(iterations));
  if (!u.ok()) {
    std::cerr << "afm web passwd: " << u.message() << "\n";
    return 2;
  }
  f.users.erase(std::remove_if(f.users.begin(), f.users.end(), [&](const web::WebUser& x) { return x.name == name; }), f.users.end());
  f.users.push_back(*u);
  if (Status s = f.Save(path); !s.ok()) {
    std::cerr << "afm web passwd: " << s.message() << "\n";
    return 1;
  }
  std::printf("afm web passwd: user %s in %s%s%s\n", name.c_str(), path.c_str(), identity.empty() ? "" : " with identity ",
              identity.c_str());
  return 0;
}

int Web(const std::vector<std::string>& argv) {
  if (!argv.empty() && argv[0] == "passwd") return Passwd(std::vector<std::string>(argv.begin() + 1, argv.end()));
  afm::cli::Args a(
      "web",
      "[--port N] [--bind ADDR] [--users FILE [--secure --identity DIR]]   |   afm web passwd USERS_FILE NAME [--user-identity DIR]");
  a.opt("port", "8080", "TCP port, [0, 65535] (0: any free port, printed)")
      .opt("bind", "127.0.0.1", "address to listen on (another than loopback exposes the view to the network: see docs/web.md)")
      .opt("users", "", "users file (afm-web-users/1, `afm web passwd`): logged-in users may submit and cancel; without it read-only")
      .flag("secure",
            "the instrument is secure: each user acts with the DDS identity of the users file; the view's own participant "
            "uses afm's --identity DIR (= AFM_DDS_IDENTITY; a reader is enough)")
      .opt("origin", "", "one more allowed Origin (scheme://host:port, e.g. the URL of a reverse proxy)")
      .opt("max-body", "2097152", "largest request body in bytes, [1024, 16777216]")
      .opt("threads", "24", "HTTP worker threads, [4, 256] (each open event stream holds one; at most half of them streams)");
  if (!a.parse(argv)) return a.exit_code();
  double port_d = 8080, max_body = 2097152, threads = 24;
  if (!a.number_ok("port", port_d, 0, 65535) || !a.number_ok("max-body", max_body, 1024, 16777216) ||
      !a.number_ok("threads", threads, 4, 256))
    return 2;
  const bool secure = a.has("secure");
  if (secure && a.get("users").empty()) {
    std::cerr << "afm web: --secure needs --users FILE (the DDS identity of each web user)\n";
    return 2;
  }
  web::UsersFile users;
  if (!a.get("users").empty()) {
    auto u = web::UsersFile::Load(a.get("users"));
    if (!u.ok()) {
      std::cerr << "afm web: " << u.message() << "\n";
      return 2;
    }
    users = *u;
    if (secure)
      for (const auto& x : users.users)
        if (x.identity.empty()) {
          std::cerr << "afm web: --secure: user " << x.name << " has no \"identity\" in " << a.get("users") << "\n";
          return 2;
        }
  }
  // The view's own participant.
  Result<t::DdsConfig> cfg = t::DdsConfig::FromEnv();  // afm's --identity DIR: main.cpp sets AFM_DDS_IDENTITY
  if (!cfg.ok()) {
    std::cerr << "afm web: " << cfg.message() << "\n";
    return 2;
  }
  if (secure && cfg->identity_dir.empty()) {
    std::cerr << "afm web: --secure needs the view's own identity (--identity DIR or AFM_DDS_IDENTITY)\n";
    return 2;
  }
  if (!secure && !cfg->identity_dir.empty()) {
    std::cerr << "afm web: an identity is set (AFM_DDS_IDENTITY or --identity): add --secure and a users file with each user's identity\n";
    return 2;
  }
  web::EventHub hub;
  web::LiveState live(&hub);
  live.SetSecure(secure);
  auto own = Link::Make(*cfg, "afm-web", cfg->identity_name, !secure, &live);
  if (!own.ok()) {
    std::cerr << "afm web: " << own.message() << "\n";
    return 1;
  }
  DdsBackend backend(own->get(), secure, &live);
  web::Sessions sessions;

  httplib::Server srv;
  srv.new_task_queue = [n = static_cast<size_t>(threads)] { return new httplib::ThreadPool(n); };
  srv.set_payload_max_length(static_cast<size_t>(max_body));
  srv.set_read_timeout(10, 0);
  srv.set_write_timeout(10, 0);
  const std::string bind = a.get("bind");
  const int port =
      port_d == 0 ? srv.bind_to_any_port(bind) : (srv.bind_to_port(bind, static_cast<int>(port_d)) ? static_cast<int>(port_d) : -1);
  if (port < 0) {
    std::cerr << "afm web: cannot listen on " << bind << ":" << a.get("port") << " (in use, or not an address of this machine)\n";
    return 1;
  }
  const bool loopback = bind == "127.0.0.1" || bind == "localhost" || bind == "::1";
  if (!loopback && a.get("origin").empty()) {
    std::cerr << "afm web: --bind " << bind << " needs --origin http://NAME:PORT, the URL the browsers use (Host and Origin are "
              << "checked against it); and see docs/web.md: the view is then reachable from the network, in plain HTTP\n";
    return 2;
  }
  web::AppOptions o;
  o.instrument = cfg->instrument;
  // host:port as browsers write it in Host and Origin (an IPv6 address in brackets).
  const std::string hp = (bind.find(':') != std::string::npos ? "[" + bind + "]" : bind) + ":" + std::to_string(port);
  o.hosts = {hp};
  o.origins = {"http://" + hp};
  if (bind == "127.0.0.1" || bind == "::1") {
    o.hosts.push_back("localhost:" + std::to_string(port));
    o.origins.push_back("http://localhost:" + std::to_string(port));
  }
  if (!a.get("origin").empty()) {
    const std::string extra = a.get("origin");
    const size_t s = extra.find("://");
    if (s == std::string::npos || extra.back() == '/') {
      std::cerr << "afm web: --origin '" << extra << "': scheme://host:port expected (no path)\n";
      return 2;
    }
    o.origins.push_back(extra);
    o.hosts.push_back(extra.substr(s + 3));
  }
  o.write = !a.get("users").empty();
  o.secure = secure;
  // Secure: a web user is the DDS identity of the same name (ownership of jobs, in afm-scan's
  // list and here, is by that name); operators see every job.
  if (secure)
    for (const auto& u : users.users) {
      auto c = ConfigWithIdentity(u.identity);
      if (!c.ok()) {
        std::cerr << "afm web: user " << u.name << ": " << c.message() << "\n";
        return 2;
      }
      if (c->identity_name != u.name) {
        std::cerr << "afm web: --secure: user " << u.name << " has the identity of '" << c->identity_name
                  << "' (a web user must have the DDS identity of the same name)\n";
        return 2;
      }
      if (c->identity_role == "operator") o.operators.push_back(u.name);
    }
  o.max_body_bytes = static_cast<size_t>(max_body);
  o.validate_job = [](const Json& j) { return afm::scan::Job::FromJson(j, "job").status(); };
  web::App app(o, &live, &backend, &sessions, &users);

  std::atomic<int> streams{0};
  // Each stream holds a worker thread; half of them stay for the API (a connection kept alive
  // holds its thread too, for up to 2 s after its last request).
  const int max_streams = std::max(1, static_cast<int>(threads) / 2);
  srv.set_keep_alive_timeout(2);
  srv.Get("/api/events", [&](const httplib::Request& q, httplib::Response& res) {
    const web::Request r = Convert(q);
    web::Response refusal;
    auto v = app.EventsViewer(r, &refusal);
    if (!v.ok()) return Apply(refusal, res);
    if (streams.fetch_add(1) >= max_streams) {
      streams.fetch_sub(1);
      res.set_header("Connection", "close");
      return Apply(web::ErrorResponse(503, "too_many_streams", "at most " + std::to_string(max_streams) + " event streams at once"), res);
    }
    uint64_t after = hub.last_id();
    res.set_header("Cache-Control", "no-store");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_chunked_content_provider(
        "text/event-stream",
        [&hub, viewer = *v, after, first = true, quiet_since = afm::cli::Now()](size_t, httplib::DataSink& sink) mutable {
          std::string out;
          if (first) out = "retry: 2000\n\n", first = false;
          bool lost = false;
          for (const web::Event& e : hub.Since(after, std::chrono::milliseconds(1000), &lost)) {
            after = e.id;
            if (web::App::Visible(viewer, e.owner)) out += web::EncodeSse(e);
          }
          if (hub.closed() || g_stop) {
            sink.done();
            return true;
          }
          if (lost) out += web::EncodeSse(web::Event{after, "reset", "{}", ""});
          if (out.empty() && afm::cli::Now() - quiet_since > 15) out = web::SseKeepAlive();
          if (!out.empty()) {
            quiet_since = afm::cli::Now();
            if (!sink.write(out.data(), out.size())) return false;
          }
          return sink.is_writable();
        },
        [&streams](bool) { streams.fetch_sub(1); });
  });
  auto handler = [&](const httplib::Request& q, httplib::Response& res) { Apply(app.Handle(Convert(q)), res); };
  srv.Get(".*", handler);
  srv.Post(".*", handler);
  srv.Delete(".*", handler);
  srv.Put(".*", handler);
  srv.Patch(".*", handler);
  srv.Options(".*", handler);
  srv.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    const web::Response e = res.status == 413 ? web::ErrorResponse(413, "body_too_large", "request body above the server's limit")
                                              : web::ErrorResponse(res.status, "http_error", "HTTP error " + std::to_string(res.status));
    res.set_content(e.body, e.content_type);
  });

  g_server = &srv;
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  signal(SIGPIPE, SIG_IGN);
  std::printf("afm web: http://%s/ (instrument '%s', DDS domain %d, %s)\n", hp.c_str(), cfg->instrument.c_str(), cfg->domain_id,
              !o.write ? "read-only"
              : secure ? "secure: users act with their DDS identities"
                       : "write: logged-in users submit and cancel");
  std::fflush(stdout);
  const bool ok = srv.listen_after_bind();
  hub.Close();
  g_server = nullptr;
  return ok || g_stop ? 0 : 1;
}

}  // namespace

AFM_COMMAND("web", "a live view of the instrument in a browser, with a JSON/HTTP API (docs/web.md)", Web);
