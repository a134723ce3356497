// The web view's pure part (libs/web): routing, modes, login and sessions, the Origin / CSRF /
// Host checks on every request that changes something, SSE encoding, image-line assembly, and
// hostile input (huge or malformed bodies, absurd fields, path traversal, unknown ids): each is
// refused with a JSON {"error", "code"} and a 4xx status, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "afm/web/app.hpp"
#include "afm/web/assets.hpp"

namespace {

using afm::Json;
using afm::Result;
using afm::Status;
namespace web = afm::web;

constexpr const char* kOrigin = "http://127.0.0.1:8080";
constexpr const char* kHost = "127.0.0.1:8080";

class FakeBackend : public web::Backend {
 public:
  Result<web::SubmitReply> Submit(const web::Caller& who, const std::string& id, const std::string& job) override {
    submits.push_back({who.user, id});
    last_job = job;
    last_identity = who.identity;
    web::SubmitReply r;
    r.accepted = refuse.empty();
    r.refusal = refuse;
    r.reason = refuse.empty() ? "" : "job.scan.lines: 0 outside [1, 4096]";
    r.queue_position = 1;
    return r;
  }
  Result<std::string> Cancel(const web::Caller& who, const std::string& id) override {
    cancels.push_back(id);
    if (id == "nosuch") return Status::NotFound("job 'nosuch' unknown");
    return std::string("cancelled");
  }
  Result<web::JobFiles> Fetch(const web::Caller& who, const std::string& id) override {
    if (id == "running") return Status::FailedPrecondition("not finished: scanning, line 3 of 16");
    if (id != "done1") return Status::NotFound("job unknown");
    web::JobFiles f;
    f.job_id = id;
    f.state = "done";
    f.ok = true;
    f.summary_json = R"({"lines": 2})";
    f.files = {{"trace_height.png", "\x89PNG..."}, {"summary.json", R"({"lines": 2})"}};
    return f;
  }
  std::vector<std::pair<std::string, std::string>> submits;
  std::vector<std::string> cancels;
  std::string last_job, last_identity, refuse;
};

struct Fixture : ::testing::Test {
  web::EventHub hub;
  web::LiveState live{&hub};
  FakeBackend backend;
  web::Sessions sessions;
  web::UsersFile users;
  double now = 1000;
  std::unique_ptr<web::App> app;

  void Make(bool write, bool secure = false) {
    users.users.clear();
    if (write) {
      users.users.push_back(*web::MakeUser("alice", "correct horse", "/lab/identities/alice", 1000));
      users.users.push_back(*web::MakeUser("olga", "operator pass", "/lab/identities/olga", 1000));
    }
    web::AppOptions o;
    o.instrument = "afm1";
    o.origins = {kOrigin};
    o.hosts = {kHost};
    o.write = write;
    o.secure = secure;
    o.operators = {"olga"};
    o.max_body_bytes = 64 * 1024;
    o.validate_job = [](const Json& j) {
      return j.value("schema", "") == "afm-job/1" ? Status::Ok() : Status::InvalidArgument("job.schema: \"afm-job/1\" expected");
    };
    o.now = [this] { return now; };
    app = std::make_unique<web::App>(o, &live, &backend, &sessions, &users);
  }
  web::Request Req(const std::string& method, const std::string& path, const std::string& body = "") {
    web::Request r;
    r.method = method;
    r.path = path;
    r.body = body;
    r.headers["host"] = kHost;
    if (method != "GET") r.headers["origin"] = kOrigin;
    return r;
  }
  // Logs in; the request headers a logged-in page sends afterwards.
  std::pair<std::string, std::string> Login(const std::string& user, const std::string& password) {
    const web::Response res = app->Handle(Req("POST", "/api/login", Json{{"user", user}, {"password", password}}.dump()));
    EXPECT_EQ(res.status, 200) << res.body;
    std::string cookie;
    for (const auto& [k, v] : res.headers)
      if (k == "Set-Cookie") cookie = v;
    EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
    EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos);
    const std::string token = cookie.substr(std::string("afm_session=").size(), cookie.find(';') - std::string("afm_session=").size());
    return {"afm_session=" + token, Json::parse(res.body)["csrf"].get<std::string>()};
  }
  web::Request Authed(const std::string& method, const std::string& path, const std::pair<std::string, std::string>& s,
                      const std::string& body = "") {
    web::Request r = Req(method, path, body);
    r.headers["cookie"] = s.first;
    r.headers["x-csrf-token"] = s.second;
    return r;
  }
  static std::string Code(const web::Response& r) {
    const Json j = Json::parse(r.body, nullptr, false);
    return j.is_object() && j.contains("code") ? j["code"].get<std::string>() : "(no JSON error: " + r.body.substr(0, 80) + ")";
  }
  const std::string kJob = R"({"job": {"schema": "afm-job/1", "scan": {"lines": 4}}})";
};

TEST_F(Fixture, ThePageAndItsAssetsAreServedByTheBinaryAndTraversalIsRefused) {
  Make(false);
  web::Response r = app->Handle(Req("GET", "/"));
  EXPECT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("<canvas id=\"image\""), std::string::npos);
  EXPECT_EQ(r.content_type, "text/html; charset=utf-8");
  // No other origin: the page names only /assets/ files.
  EXPECT_EQ(r.body.find("http://"), std::string::npos);
  EXPECT_EQ(r.body.find("https://"), std::string::npos);
  r = app->Handle(Req("GET", "/assets/app.js"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "text/javascript; charset=utf-8");
  EXPECT_NE(r.body.find("planeLevel"), std::string::npos);
  for (const char* p : {"/assets/../CMakeLists.txt", "/assets/..", "/assets/%2e%2e", "/assets/nothing.js", "/assets/a/b", "/etc/passwd"}) {
    r = app->Handle(Req("GET", p));
    EXPECT_EQ(r.status, 404) << p;
    EXPECT_EQ(Code(r), "not_found") << p;
  }
  EXPECT_EQ(web::FindAsset("../index.html"), nullptr);
  EXPECT_NE(web::FindAsset("style.css"), nullptr);
  bool csp = false;
  for (const auto& [k, v] : r.headers) csp = csp || (k == "Content-Security-Policy" && v.find("default-src 'self'") != std::string::npos);
  EXPECT_TRUE(csp);
}

TEST_F(Fixture, ReadOnlyModeServesEveryGetAndRefusesEveryChange) {
  Make(false);
  EXPECT_EQ(app->Handle(Req("GET", "/api/state")).status, 200);
  EXPECT_EQ(Json::parse(app->Handle(Req("GET", "/api/state")).body)["mode"], "read-only");
  for (const auto& [m, p] : std::vector<std::pair<std::string, std::string>>{{"POST", "/api/jobs"},
                                                                             {"POST", "/api/login"},
                                                                             {"DELETE", "/api/jobs/j1"},
                                                                             {"POST", "/api/jobs/j1/cancel"},
                                                                             {"POST", "/api/logout"}}) {
    const web::Response r = app->Handle(Req(m, p, kJob));
    EXPECT_EQ(r.status, 403) << m << " " << p;
    EXPECT_EQ(Code(r), "read_only") << m << " " << p;
  }
  EXPECT_TRUE(backend.submits.empty());
  EXPECT_TRUE(backend.cancels.empty());
}

TEST_F(Fixture, AnUnauthenticatedPostIsRefused) {
  Make(true);
  web::Response r = app->Handle(Req("POST", "/api/jobs", kJob));
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(Code(r), "not_authenticated");
  EXPECT_NE(Json::parse(r.body)["error"].get<std::string>().find("log in"), std::string::npos);
  // A forged cookie is no session either.
  web::Request forged = Req("POST", "/api/jobs", kJob);
  forged.headers["cookie"] = "afm_session=" + std::string(64, 'a');
  forged.headers["x-csrf-token"] = std::string(64, 'b');
  EXPECT_EQ(app->Handle(forged).status, 401);
  r = app->Handle(Req("DELETE", "/api/jobs/j1"));
  EXPECT_EQ(r.status, 401);
  EXPECT_TRUE(backend.submits.empty());
  EXPECT_TRUE(backend.cancels.empty());
}

TEST_F(Fixture, OriginAndCsrfAreCheckedOnEveryChangingRequest) {
  Make(true);
  const auto s = Login("alice", "correct horse");
  // Accepted with all three.
  web::Response r = app->Handle(Authed("POST", "/api/jobs", s, kJob));
  ASSERT_EQ(r.status, 202) << r.body;
  EXPECT_EQ(backend.submits.size(), 1u);
  // Missing or foreign Origin.
  web::Request q = Authed("POST", "/api/jobs", s, kJob);
  q.headers.erase("origin");
  EXPECT_EQ(Code(app->Handle(q)), "bad_origin");
  q.headers["origin"] = "http://evil.example";
  EXPECT_EQ(app->Handle(q).status, 403);
  EXPECT_EQ(Code(app->Handle(q)), "bad_origin");
  q.headers["origin"] = "null";
  EXPECT_EQ(Code(app->Handle(q)), "bad_origin");
  // Missing or wrong CSRF token (a cross-site form cannot set the header).
  q = Authed("POST", "/api/jobs", s, kJob);
  q.headers.erase("x-csrf-token");
  EXPECT_EQ(Code(app->Handle(q)), "csrf");
  q.headers["x-csrf-token"] = s.second.substr(1) + "0";
  EXPECT_EQ(app->Handle(q).status, 403);
  // Cancel the same way.
  q = Authed("DELETE", "/api/jobs/j1", s);
  q.headers["origin"] = "http://127.0.0.1:8081";
  EXPECT_EQ(Code(app->Handle(q)), "bad_origin");
  EXPECT_TRUE(backend.cancels.empty());
  EXPECT_EQ(backend.submits.size(), 1u);
  // A login from another origin is refused too (login CSRF).
  q = Req("POST", "/api/login", Json{{"user", "alice"}, {"password", "correct horse"}}.dump());
  q.headers["origin"] = "http://evil.example";
  EXPECT_EQ(Code(app->Handle(q)), "bad_origin");
}

TEST_F(Fixture, AForeignHostHeaderIsRefusedOnEveryRequest) {
  Make(false);
  web::Request r = Req("GET", "/api/state");
  r.headers["host"] = "rebound.example:8080";  // DNS rebinding
  EXPECT_EQ(app->Handle(r).status, 403);
  EXPECT_EQ(Code(app->Handle(r)), "bad_host");
  r.headers.erase("host");
  EXPECT_EQ(Code(app->Handle(r)), "bad_host");
  web::Response refusal;
  EXPECT_FALSE(app->EventsViewer(r, &refusal).ok());
  EXPECT_EQ(refusal.status, 403);
}

TEST_F(Fixture, LoginLogoutSessionsAndThrottle) {
  Make(true);
  web::Response r = app->Handle(Req("POST", "/api/login", Json{{"user", "alice"}, {"password", "wrong"}}.dump()));
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(Code(r), "bad_credentials");
  r = app->Handle(Req("POST", "/api/login", Json{{"user", "nobody"}, {"password", "correct horse"}}.dump()));
  EXPECT_EQ(Code(r), "bad_credentials");
  const auto s = Login("alice", "correct horse");
  r = app->Handle(Authed("GET", "/api/session", s));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(Json::parse(r.body)["user"], "alice");
  EXPECT_EQ(Json::parse(app->Handle(Authed("GET", "/api/state", s)).body)["user"], "alice");
  r = app->Handle(Authed("POST", "/api/logout", s, "{}"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(app->Handle(Authed("POST", "/api/jobs", s, kJob)).status, 401);
  // Five failures in a minute: the sixth attempt, even with the right password, waits.
  for (int i = 0; i < 5; ++i)
    app->Handle(Req("POST", "/api/login", Json{{"user", "olga"}, {"password", "guess" + std::to_string(i)}}.dump()));
  r = app->Handle(Req("POST", "/api/login", Json{{"user", "olga"}, {"password", "operator pass"}}.dump()));
  EXPECT_EQ(r.status, 429);
  EXPECT_EQ(Code(r), "too_many_attempts");
  now += 61;
  EXPECT_EQ(app->Handle(Req("POST", "/api/login", Json{{"user", "olga"}, {"password", "operator pass"}}.dump())).status, 200);
  // Idle sessions end.
  const auto s2 = Login("alice", "correct horse");
  now += 9 * 3600;
  EXPECT_EQ(app->Handle(Authed("POST", "/api/jobs", s2, kJob)).status, 401);
}

TEST_F(Fixture, HostileBodiesAndFieldsAreRefusedWithJsonErrors) {
  Make(true);
  const auto s = Login("alice", "correct horse");
  struct Case {
    std::string body;
    int status;
    std::string code;
  };
  const std::vector<Case> cases = {
      {"", 400, "bad_json"},
      {"{", 400, "bad_json"},
      {"not json at all", 400, "bad_json"},
      {std::string(70000, '['), 413, "body_too_large"},
      {std::string(20000, '[') + std::string(20000, ']'), 400, "bad_json"},  // nesting over the limit, never walked
      {"[]", 400, "bad_request"},
      {R"({"job": "text"})", 400, "bad_request"},
      {R"({"job": {"schema": "afm-job/1"}, "extra": 1})", 400, "bad_request"},
      {R"({"job": {"schema": "afm-job/1"}, "id": "../../etc/passwd"})", 400, "bad_job_id"},
      {R"({"job": {"schema": "afm-job/1"}, "id": 7})", 400, "bad_job_id"},
      {R"({"job": {"schema": "afm-job/1"}, "id": ""})", 400, "bad_job_id"},
      {R"({"job": {"schema": "not-a-job"}})", 422, "invalid_job"},
  };
  for (const Case& c : cases) {
    const web::Response r = app->Handle(Authed("POST", "/api/jobs", s, c.body));
    EXPECT_EQ(r.status, c.status) << c.body.substr(0, 60) << " -> " << r.body;
    EXPECT_EQ(Code(r), c.code) << c.body.substr(0, 60);
    EXPECT_FALSE(Json::parse(r.body)["error"].get<std::string>().empty());
  }
  EXPECT_TRUE(backend.submits.empty());
  // afm-scan's own refusal (absurd field it checks) comes back with its reason and refusal name.
  backend.refuse = "invalid_job";
  const web::Response r = app->Handle(Authed("POST", "/api/jobs", s, kJob));
  EXPECT_EQ(r.status, 422);
  EXPECT_EQ(Code(r), "invalid_job");
  EXPECT_NE(r.body.find("job.scan.lines"), std::string::npos);
  // Bad ids and names in paths, unknown jobs, unknown endpoints, wrong methods.
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/.hidden"))), "bad_job_id");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/" + std::string(100, 'x')))), "bad_job_id");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/nosuch"))), "unknown_job");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/nosuch/lines"))), "unknown_job");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/nosuch/result"))), "unknown_job");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/running/result"))), "not_finished");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/done1/files/..secret"))), "bad_file_name");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/done1/files/no_such.png"))), "no_such_file");
  web::Request q = Req("GET", "/api/jobs/done1/lines");
  q.query["from"] = "-1";
  EXPECT_EQ(Code(app->Handle(q)), "bad_query");
  q.query["from"] = "99999999999999999999";
  EXPECT_EQ(Code(app->Handle(q)), "bad_query");
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/nothing"))), "not_found");
  EXPECT_EQ(Code(app->Handle(Req("PUT", "/api/jobs", kJob))), "method_not_allowed");
  EXPECT_EQ(Code(app->Handle(Authed("DELETE", "/api/jobs/nosuch", s))), "unknown_job");
  // Login bodies too.
  for (const char* b : {"", "{}", R"({"user": 1, "password": 2})", "[[[[[[[[[[]]]]]]]]]]"})
    EXPECT_EQ(app->Handle(Req("POST", "/api/login", b)).status, 400) << b;
}

TEST_F(Fixture, SubmitCancelAndFetchGoThroughTheBackend) {
  Make(true);
  const auto s = Login("alice", "correct horse");
  web::Response r = app->Handle(Authed("POST", "/api/jobs", s, R"({"job": {"schema": "afm-job/1"}, "id": "mine-1"})"));
  ASSERT_EQ(r.status, 202);
  EXPECT_EQ(Json::parse(r.body)["job_id"], "mine-1");
  EXPECT_EQ(backend.submits.back().first, "alice");
  EXPECT_EQ(backend.last_identity, "/lab/identities/alice");
  EXPECT_EQ(Json::parse(backend.last_job)["schema"], "afm-job/1");
  r = app->Handle(Authed("DELETE", "/api/jobs/mine-1", s));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(Json::parse(r.body)["state"], "cancelled");
  r = app->Handle(Authed("POST", "/api/jobs/mine-1/cancel", s, "{}"));
  EXPECT_EQ(r.status, 200);
  r = app->Handle(Req("GET", "/api/jobs/done1/result"));
  ASSERT_EQ(r.status, 200) << r.body;
  const Json j = Json::parse(r.body);
  EXPECT_EQ(j["summary"]["lines"], 2);
  EXPECT_EQ(j["files"][0]["url"], "/api/jobs/done1/files/trace_height.png");
  r = app->Handle(Req("GET", "/api/jobs/done1/files/trace_height.png"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "image/png");
}

TEST_F(Fixture, ImageLinesAssembleIntoTheJobsImageAndAreServedAsJsonAndEvents) {
  Make(false);
  live.OnJobStatus(web::JobView{"j1", "scanning", "", "", "", 1, 3, 0.3, 4.0});
  ASSERT_TRUE(live.OnImageLine("j1", 1, 3, 2, {1e-9, 2e-9}, {3e-9, NAN}).ok());
  ASSERT_TRUE(live.OnImageLine("j1", 0, 3, 2, {5e-9, 6e-9}, {7e-9, 8e-9}).ok());
  auto im = live.Image("j1");
  ASSERT_TRUE(im.ok());
  EXPECT_EQ(im->received, 2);
  EXPECT_EQ(im->trace[2], 1e-9);
  EXPECT_TRUE(std::isnan(im->trace[4]));
  EXPECT_FALSE(im->have[2]);
  web::Response r = app->Handle(Req("GET", "/api/jobs/j1/lines"));
  ASSERT_EQ(r.status, 200);
  Json j = Json::parse(r.body);
  EXPECT_EQ(j["received"], 2);
  ASSERT_EQ(j["rows"].size(), 2u);
  EXPECT_EQ(j["rows"][0]["line"], 0);
  EXPECT_EQ(j["rows"][1]["trace"][1].get<double>(), 2e-9);  // exact doubles: the page levels what the PNG levels
  EXPECT_TRUE(j["rows"][1]["retrace"][1].is_null());
  web::Request q = Req("GET", "/api/jobs/j1/lines");
  q.query["from"] = "1";
  EXPECT_EQ(Json::parse(app->Handle(q).body)["rows"].size(), 1u);
  // Inconsistent or absurd lines are refused, naming the field.
  EXPECT_EQ(live.OnImageLine("j1", 0, 4, 2, {1, 2}, {1, 2}).code(), afm::StatusCode::kInvalidArgument);
  EXPECT_NE(live.OnImageLine("j1", 3, 3, 2, {1, 2}, {1, 2}).message().find("ImageLine.line"), std::string::npos);
  EXPECT_NE(live.OnImageLine("j2", 0, 1, 100000, {}, {}).message().find("ImageLine.pixels"), std::string::npos);
  EXPECT_NE(live.OnImageLine("j2", 0, 100000, 1, {1}, {1}).message().find("ImageLine.lines"), std::string::npos);
  EXPECT_FALSE(live.OnImageLine("j2", 0, 2, 2, {1}, {1, 2}).ok());
  EXPECT_FALSE(live.OnImageLine("j2", 0, 4096, 4096, std::vector<double>(4096), std::vector<double>(4096)).ok());
  // The events: status, then the lines.
  bool lost = true;
  const auto ev = hub.Since(0, std::chrono::milliseconds(0), &lost);
  EXPECT_FALSE(lost);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].name, "status");
  EXPECT_EQ(ev[1].name, "line");
  EXPECT_EQ(Json::parse(ev[1].data)["line"], 1);
  EXPECT_EQ(Json::parse(app->Handle(Req("GET", "/api/jobs/j1")).body)["lines_received"], 2);
  // afm-scan's job list every 2 s: only a change is an event; hostile entries are skipped.
  const uint64_t before = hub.last_id();
  live.OnJobList(Json::parse(R"([{"job_id": "j1", "state": "scanning", "line": 1, "lines": 3}, 7, {"job_id": 3}, {"state": "done"}])"));
  EXPECT_EQ(hub.last_id(), before);
  live.OnJobList(Json::parse(R"([{"job_id": "j1", "state": "scanning", "line": 2, "lines": 3, "client_id": "client-x"}])"));
  EXPECT_EQ(hub.last_id(), before + 1);
  EXPECT_EQ(live.Job("j1")->owner, "");  // plain instrument: client_id names no owner
}

TEST_F(Fixture, SecureModeShowsAJobsImageOnlyToItsOwnerAndOperators) {
  Make(true, true);
  const auto alice = Login("alice", "correct horse");
  ASSERT_EQ(app->Handle(Authed("POST", "/api/jobs", alice, R"({"job": {"schema": "afm-job/1"}, "id": "a1"})")).status, 202);
  ASSERT_TRUE(live.OnImageLine("a1", 0, 2, 2, {1, 2}, {1, 2}, "alice").ok());
  EXPECT_EQ(app->Handle(Authed("GET", "/api/jobs/a1/lines", alice)).status, 200);
  EXPECT_EQ(Code(app->Handle(Req("GET", "/api/jobs/a1/lines"))), "not_owner");  // not logged in
  const auto olga = Login("olga", "operator pass");
  EXPECT_EQ(app->Handle(Authed("GET", "/api/jobs/a1/lines", olga)).status, 200);
  // Events: the line event reaches alice's and olga's streams only.
  web::Response refusal;
  auto anon = app->EventsViewer(Req("GET", "/api/events"), &refusal);
  ASSERT_TRUE(anon.ok());
  EXPECT_FALSE(web::App::Visible(*anon, "alice"));
  EXPECT_TRUE(web::App::Visible(*anon, ""));
  auto a = app->EventsViewer(Authed("GET", "/api/events", alice), &refusal);
  EXPECT_TRUE(web::App::Visible(*a, "alice"));
  auto o = app->EventsViewer(Authed("GET", "/api/events", olga), &refusal);
  EXPECT_TRUE(web::App::Visible(*o, "alice"));
  EXPECT_EQ(Json::parse(app->Handle(Req("GET", "/api/state")).body)["mode"], "secure");
  for (const char* path : {"/api/state", "/api/jobs"}) {
    const Json jobs = Json::parse(app->Handle(Req("GET", path)).body)["jobs"];
    ASSERT_EQ(jobs.size(), 1u) << path;
    EXPECT_EQ(jobs[0].size(), 3u) << path << ": " << jobs.dump();  // job_id, state, owner
    EXPECT_EQ(Json::parse(app->Handle(Authed("GET", path, alice)).body)["jobs"][0].count("lines_received"), 1u) << path;
  }
  // Another user may not cancel it; the operator may.
  users.users.push_back(*web::MakeUser("bob", "bob password", "/lab/identities/bob", 1000));
  const auto bob = Login("bob", "bob password");
  EXPECT_EQ(Code(app->Handle(Authed("DELETE", "/api/jobs/a1", bob))), "not_owner");
  EXPECT_TRUE(backend.cancels.empty());
  EXPECT_EQ(app->Handle(Authed("DELETE", "/api/jobs/a1", olga)).status, 200);
  EXPECT_EQ(backend.cancels.size(), 1u);
}

TEST(Sse, EncodingCannotBeBrokenByThePayload) {
  EXPECT_EQ(web::EncodeSse(web::Event{7, "line", R"({"a":1})", ""}), "id: 7\nevent: line\ndata: {\"a\":1}\n\n");
  // A newline in the data starts a new data line: no blank line, no forged "event:" field.
  EXPECT_EQ(web::EncodeSse(web::Event{1, "status", "x\n\nevent: evil\r\ny", ""}),
            "id: 1\nevent: status\ndata: x\ndata: \ndata: event: evil\ndata: y\n\n");
  EXPECT_EQ(web::EncodeSse(web::Event{2, "bad\nname: x", "{}", ""}), "id: 2\nevent: badnamex\ndata: {}\n\n");
  EXPECT_EQ(web::SseKeepAlive(), ": keep-alive\n\n");
}

TEST(Sse, HubKeepsTheLastEventsAndTellsASlowReaderItLostSome) {
  web::EventHub hub(3);
  for (int i = 0; i < 5; ++i) hub.Publish("status", std::to_string(i));
  bool lost = false;
  auto ev = hub.Since(0, std::chrono::milliseconds(0), &lost);
  EXPECT_TRUE(lost);
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].id, 3u);
  ev = hub.Since(4, std::chrono::milliseconds(0), &lost);
  EXPECT_FALSE(lost);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].data, "4");
  EXPECT_TRUE(hub.Since(5, std::chrono::milliseconds(10), &lost).empty());
  hub.Close();
  EXPECT_TRUE(hub.Since(0, std::chrono::milliseconds(1000), &lost).empty());
}

TEST(Auth, PasswordHashesUsersFileAndItsRefusals) {
  auto u = web::MakeUser("alice", "correct horse", "", 1000);
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->hash_hex.size(), 64u);
  EXPECT_TRUE(web::VerifyPassword(*u, "correct horse"));
  EXPECT_FALSE(web::VerifyPassword(*u, "correct hors"));
  auto u2 = web::MakeUser("alice", "correct horse", "", 1000);
  EXPECT_NE(u->salt_hex, u2->salt_hex);  // salted: the same password, another hash
  EXPECT_NE(u->hash_hex, u2->hash_hex);
  // PBKDF2-HMAC-SHA256 itself (the value of Python's hashlib.pbkdf2_hmac for the same inputs).
  auto h = web::HashPassword("password", "73616c74616c7473", 4096);  // salt "saltalts"
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(*h, "7818205c858c4eea20196bb67580c127a4484713d39b34ae07ac3215d40b7a8f");
  EXPECT_FALSE(web::MakeUser("Alice!", "correct horse", "").ok());
  EXPECT_FALSE(web::MakeUser("bob", "short", "").ok());
  web::UsersFile f;
  f.users.push_back(*u);
  auto back = web::UsersFile::FromJson(f.ToJson(), "users");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_TRUE(web::VerifyPassword(back->users[0], "correct horse"));
  Json bad = f.ToJson();
  bad["users"][0]["iterations"] = 10;
  EXPECT_NE(web::UsersFile::FromJson(bad, "users").message().find("users.users[0].iterations"), std::string::npos);
  bad = f.ToJson();
  bad["users"][0]["admin"] = true;
  EXPECT_NE(web::UsersFile::FromJson(bad, "users").message().find("unknown field"), std::string::npos);
  bad = f.ToJson();
  bad["users"].push_back(bad["users"][0]);
  EXPECT_NE(web::UsersFile::FromJson(bad, "users").message().find("twice"), std::string::npos);
  EXPECT_FALSE(web::UsersFile::FromJson(Json::array(), "users").ok());
}

TEST(Request, CookiesAreFoundByExactName) {
  web::Request r;
  r.headers["cookie"] = "x_afm_session=evil; afm_session=good; other=1";
  EXPECT_EQ(r.Cookie("afm_session"), "good");
  r.headers["cookie"] = "afm_session_x=evil";
  EXPECT_EQ(r.Cookie("afm_session"), "");
}

}  // namespace
