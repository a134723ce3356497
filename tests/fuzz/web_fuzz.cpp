// Fuzz target: the web view's pure part (libs/web) as `afm web` runs it, write mode with users.
// Input: an HTTP request as lines - the method, the path (with "?k=v&..." query), "name: value"
// headers up to an empty line, then the body. In the input "@S@" becomes a live session's cookie
// value and "@C@" its CSRF token, so the fuzzer reaches the handlers behind the checks too; a
// line "!line L N P" before the method first feeds an ImageLine (job "j1", line L of N, P pixels
// of the values that follow on that line). Checks: every response is 1xx-5xx, every non-2xx one
// a JSON {"error", "code"}; every SSE encoding of the body ends the event exactly once.
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <string_view>

#include "afm/web/app.hpp"
#include "afm/web/sse.hpp"

namespace {

namespace web = afm::web;

class NullBackend : public web::Backend {
 public:
  afm::Result<web::SubmitReply> Submit(const web::Caller&, const std::string& id, const std::string&) override {
    web::SubmitReply r;
    r.accepted = id.size() % 2 == 0;
    r.refusal = r.accepted ? "" : "invalid_job";
    return r;
  }
  afm::Result<std::string> Cancel(const web::Caller&, const std::string& id) override {
    if (id.size() % 3 == 0) return afm::Status::NotFound("no");
    return std::string("cancelled");
  }
  afm::Result<web::JobFiles> Fetch(const web::Caller&, const std::string& id) override {
    if (id != "done") return afm::Status::FailedPrecondition("not finished");
    web::JobFiles f;
    f.job_id = id;
    f.state = "done";
    f.summary_json = "{\"a\": [1, 2]}";
    f.files = {{"trace_height.png", "png"}};
    return f;
  }
};

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "web_fuzz: %s\n", what);
    std::abort();
  }
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static web::UsersFile users = [] {
    web::UsersFile u;
    u.users.push_back(*web::MakeUser("alice", "correct horse", "/id/alice", 1000));
    return u;
  }();
  web::EventHub hub(64);
  web::LiveState live(&hub);
  NullBackend backend;
  web::Sessions sessions;
  web::AppOptions o;
  o.instrument = "afm1";
  o.origins = {"http://127.0.0.1:8080"};
  o.hosts = {"127.0.0.1:8080"};
  o.write = true;
  o.secure = size % 2 == 1;
  o.max_body_bytes = 4096;
  double now = 100;
  o.now = [&now] { return now; };
  web::App app(o, &live, &backend, &sessions, &users);
  const web::Session s = sessions.Create("alice", now);

  std::string text(reinterpret_cast<const char*>(data), size);
  text = Replace(Replace(text, "@S@", s.token), "@C@", s.csrf);
  std::istringstream in(text);
  std::string line;
  web::Request r;
  while (std::getline(in, line) && line.rfind("!line ", 0) == 0) {
    std::istringstream l(line.substr(6));
    long long ln = 0, n = 0, p = 0;
    l >> ln >> n >> p;
    std::vector<double> tr, re;
    double v;
    while (tr.size() < 64 && l >> v) tr.push_back(v);
    re = tr;
    (void)live.OnImageLine("j1", ln, n, p, tr, re, "alice");
  }
  r.method = line;
  if (std::getline(in, line)) {
    const size_t q = line.find('?');
    r.path = line.substr(0, q);
    if (q != std::string::npos) {
      std::istringstream qs(line.substr(q + 1));
      for (std::string kv; std::getline(qs, kv, '&');) {
        const size_t eq = kv.find('=');
        r.query[kv.substr(0, eq)] = eq == std::string::npos ? "" : kv.substr(eq + 1);
      }
    }
  }
  while (std::getline(in, line) && !line.empty()) {
    const size_t c = line.find(": ");
    if (c != std::string::npos) r.headers[line.substr(0, c)] = line.substr(c + 2);
  }
  std::ostringstream body;
  body << in.rdbuf();
  r.body = body.str();

  const web::Response res = app.Handle(r);
  Check(res.status >= 100 && res.status < 600, "status out of range");
  if (res.status >= 300) {
    const auto j = afm::Json::parse(res.body, nullptr, false);
    Check(j.is_object() && j.contains("error") && j.contains("code") && j["code"].is_string(), "an error that is not {error, code} JSON");
  }
  web::Response refusal;
  (void)app.EventsViewer(r, &refusal);
  (void)live.StateJson(now).dump();
  (void)live.LinesJson("j1", 0);
  // SSE: one event, whatever the data and name.
  const std::string ev = web::EncodeSse(web::Event{1, r.method, r.body, ""});
  Check(ev.size() >= 2 && ev.compare(ev.size() - 2, 2, "\n\n") == 0, "an event not ended by a blank line");
  Check(ev.find("\n\n") == ev.size() - 2, "a blank line inside an event");
  Check(ev.find('\r') == std::string::npos, "a CR inside an event");
  return 0;
}
