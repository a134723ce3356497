#include "afm/web/app.hpp"

#include <algorithm>
#include <chrono>

#include "afm/core/json_limits.hpp"
#include "afm/web/assets.hpp"

namespace afm::web {
namespace {

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> out;
  size_t i = 1;
  while (i <= path.size()) {
    size_t j = path.find('/', i);
    if (j == std::string::npos) j = path.size();
    out.push_back(path.substr(i, j - i));
    i = j + 1;
  }
  return out;
}

bool Allowed(const std::vector<std::string>& list, const std::string& v) { return std::find(list.begin(), list.end(), v) != list.end(); }

std::string SessionCookie(const std::string& token, bool clear) {
  return "afm_session=" + (clear ? std::string() : token) + "; Path=/; HttpOnly; SameSite=Strict" + (clear ? "; Max-Age=0" : "");
}

Response MethodNotAllowed(const std::string& m, const std::string& allowed) {
  return ErrorResponse(405, "method_not_allowed", "method " + m.substr(0, 16) + " not allowed here (allowed: " + allowed + ")");
}

}  // namespace

bool ValidJobId(const std::string& id) {
  if (id.empty() || id.size() > 63 || id[0] == '.') return false;
  for (char c : id)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.')) return false;
  return true;
}

bool ValidFileName(const std::string& name) {
  if (name.empty() || name.size() > 128 || name[0] == '.') return false;
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.')) return false;
  return true;
}

App::App(AppOptions o, LiveState* live, Backend* backend, Sessions* sessions, const UsersFile* users)
    : o_(std::move(o)), live_(live), backend_(backend), sessions_(sessions), users_(users) {}

double App::Now() const {
  if (o_.now) return o_.now();
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool App::HostOk(const Request& r) const { return Allowed(o_.hosts, r.Header("host")); }

App::Viewer App::ViewerOf(const Request& r) {
  Viewer v;
  if (!o_.write) return v;  // read-only: nobody logs in, everyone sees what DDS shows
  if (auto s = sessions_->Find(r.Cookie("afm_session"), Now()); s.ok()) v.user = s->user;
  v.sees_all = !o_.secure || Allowed(o_.operators, v.user);
  return v;
}

bool App::MaySee(const Viewer& v, const std::string& id) const { return Visible(v, live_->OwnerOf(id)); }

Json App::JobsFor(const Viewer& v, Json jobs) const {
  if (v.sees_all) return jobs;
  for (Json& job : jobs)  // secure: others' jobs by id, state and owner only
    if (!Visible(v, job.value("owner", ""))) job = Json{{"job_id", job["job_id"]}, {"state", job["state"]}, {"owner", job["owner"]}};
  return jobs;
}

Caller App::CallerOf(const Session& s) const {
  Caller c{s.user, ""};
  if (users_ != nullptr)
    if (const WebUser* u = users_->Find(s.user)) c.identity = u->identity;
  return c;
}

Result<App::Viewer> App::EventsViewer(const Request& r, Response* refusal) {
  if (!HostOk(r)) {
    *refusal = ErrorResponse(403, "bad_host", "Host '" + r.Header("host").substr(0, 128) + "' is not this server's");
    return Status::FailedPrecondition("bad host");
  }
  return ViewerOf(r);
}

bool App::CheckWrite(const Request& r, Session* s, Response* refusal) {
  if (!o_.write) {
    *refusal = ErrorResponse(403, "read_only",
                             "this web view is read-only (start `afm web --users FILE` to allow logged-in users to submit and cancel)");
    return false;
  }
  const std::string origin = r.Header("origin");
  if (origin.empty()) {
    *refusal = ErrorResponse(403, "bad_origin", "a request that changes something must carry an Origin header (this server's origin)");
    return false;
  }
  if (!Allowed(o_.origins, origin)) {
    *refusal = ErrorResponse(403, "bad_origin", "Origin '" + origin.substr(0, 128) + "' is not this server's origin");
    return false;
  }
  auto found = sessions_->Find(r.Cookie("afm_session"), Now());
  if (!found.ok()) {
    *refusal = ErrorResponse(401, "not_authenticated", "log in first (POST /api/login): " + found.message());
    return false;
  }
  const std::string csrf = r.Header("x-csrf-token");
  if (csrf.empty() || csrf.size() != found->csrf.size() || csrf != found->csrf) {
    *refusal = ErrorResponse(403, "csrf", "the X-CSRF-Token header is missing or not this session's token");
    return false;
  }
  *s = *found;
  return true;
}

Response App::Handle(const Request& r) {
  Response out;
  if (!HostOk(r)) {
    out = ErrorResponse(403, "bad_host", "Host '" + r.Header("host").substr(0, 128) + "' is not this server's");
  } else if (r.body.size() > o_.max_body_bytes) {
    out =
        ErrorResponse(413, "body_too_large",
                      "request body of " + std::to_string(r.body.size()) + " bytes exceeds the limit " + std::to_string(o_.max_body_bytes));
  } else {
    out = Route(r);
  }
  out.headers.emplace_back("X-Content-Type-Options", "nosniff");
  out.headers.emplace_back("X-Frame-Options", "DENY");
  out.headers.emplace_back("Referrer-Policy", "no-referrer");
  out.headers.emplace_back("Content-Security-Policy",
                           "default-src 'self'; img-src 'self' data: blob:; style-src 'self'; script-src 'self'; frame-ancestors 'none'");
  out.headers.emplace_back("Cache-Control", "no-store");
  return out;
}

Response App::Route(const Request& r) {
  const std::string& m = r.method;
  if (r.path == "/" || r.path == "/index.html") {
    if (m != "GET" && m != "HEAD") return MethodNotAllowed(m, "GET");
    const Asset* a = FindAsset("index.html");
    Response res;
    res.content_type = ContentTypeOf("index.html");
    res.body = a ? std::string(a->data) : std::string();
    return res;
  }
  const std::vector<std::string> p = Split(r.path);
  if (p.size() == 2 && p[0] == "assets") {
    if (m != "GET" && m != "HEAD") return MethodNotAllowed(m, "GET");
    const Asset* a = FindAsset(p[1]);
    if (a == nullptr) return ErrorResponse(404, "not_found", "no asset '" + p[1].substr(0, 128) + "'");
    Response res;
    res.content_type = ContentTypeOf(p[1]);
    res.body = std::string(a->data);
    return res;
  }
  if (p.empty() || p[0] != "api") return ErrorResponse(404, "not_found", "no page '" + r.path.substr(0, 128) + "'");
  const Viewer v = ViewerOf(r);
  if (p.size() == 2 && p[1] == "state") {
    if (m != "GET") return MethodNotAllowed(m, "GET");
    Json j = live_->StateJson(Now());
    j["instrument"] = o_.instrument;
    j["mode"] = !o_.write ? "read-only" : o_.secure ? "secure" : "write";
    j["user"] = v.user.empty() ? Json(nullptr) : Json(v.user);
    j["jobs"] = JobsFor(v, j["jobs"]);
    return JsonResponse(200, j);
  }
  if (p.size() == 2 && p[1] == "session") {
    if (m != "GET") return MethodNotAllowed(m, "GET");
    if (!o_.write) return ErrorResponse(403, "read_only", "this web view is read-only: no login");
    auto s = sessions_->Find(r.Cookie("afm_session"), Now());
    if (!s.ok()) return ErrorResponse(401, "not_authenticated", "not logged in");
    return JsonResponse(200, Json{{"user", s->user}, {"csrf", s->csrf}});
  }
  if (p.size() == 2 && p[1] == "login") {
    if (m != "POST") return MethodNotAllowed(m, "POST");
    return Login(r);
  }
  if (p.size() == 2 && p[1] == "logout") {
    if (m != "POST") return MethodNotAllowed(m, "POST");
    return Logout(r);
  }
  if (p.size() >= 2 && p[1] == "jobs") {
    if (p.size() == 2) {
      if (m == "GET") return JsonResponse(200, Json{{"jobs", JobsFor(v, live_->StateJson(Now())["jobs"])}});
      if (m != "POST") return MethodNotAllowed(m, "GET, POST");
      Session s;
      Response refusal;
      if (!CheckWrite(r, &s, &refusal)) return refusal;
      return SubmitJob(r, s);
    }
    const std::string& id = p[2];
    if (!ValidJobId(id))
      return ErrorResponse(400, "bad_job_id", "job id '" + id.substr(0, 80) + "': 1 to 63 of A-Z a-z 0-9 - _ . expected");
    if (p.size() == 3) {
      if (m == "DELETE") {
        Session s;
        Response refusal;
        if (!CheckWrite(r, &s, &refusal)) return refusal;
        return CancelJob(id, s);
      }
      if (m != "GET") return MethodNotAllowed(m, "GET, DELETE");
      auto j = live_->Job(id);
      if (!j.ok()) return ErrorResponse(404, "unknown_job", j.message());
      Json out = live_->JobJson(*j);
      if (!MaySee(v, id)) out = Json{{"job_id", id}, {"state", j->state}, {"owner", j->owner}};
      return JsonResponse(200, out);
    }
    if (p.size() == 4 && p[3] == "cancel") {
      if (m != "POST") return MethodNotAllowed(m, "POST");
      Session s;
      Response refusal;
      if (!CheckWrite(r, &s, &refusal)) return refusal;
      return CancelJob(id, s);
    }
    if (p.size() == 4 && p[3] == "lines") {
      if (m != "GET") return MethodNotAllowed(m, "GET");
      if (!MaySee(v, id)) return ErrorResponse(403, "not_owner", "job '" + id + "' is another identity's: its image is not shown");
      int64_t from = 0;
      if (auto it = r.query.find("from"); it != r.query.end()) {
        const std::string& f = it->second;
        if (f.empty() || f.size() > 6 || f.find_first_not_of("0123456789") != std::string::npos)
          return ErrorResponse(400, "bad_query", "from: an integer in [0, 999999] expected");
        from = std::stoll(f);
      }
      auto lines = live_->LinesJson(id, from);
      if (!lines.ok()) {
        if (live_->Job(id).ok())
          return JsonResponse(200, Json{{"job_id", id}, {"lines", 0}, {"pixels", 0}, {"received", 0}, {"rows", Json::array()}});
        return ErrorResponse(404, "unknown_job", "job '" + id + "' unknown");
      }
      return JsonResponse(200, *lines);
    }
    if (p.size() == 4 && p[3] == "result") {
      if (m != "GET") return MethodNotAllowed(m, "GET");
      if (!MaySee(v, id)) return ErrorResponse(403, "not_owner", "job '" + id + "' is another identity's: its result is not shown");
      return JobResult(r, id);
    }
    if (p.size() == 5 && p[3] == "files") {
      if (m != "GET") return MethodNotAllowed(m, "GET");
      if (!ValidFileName(p[4]))
        return ErrorResponse(400, "bad_file_name", "file name '" + p[4].substr(0, 80) + "': 1 to 128 of A-Z a-z 0-9 - _ . expected");
      if (!MaySee(v, id)) return ErrorResponse(403, "not_owner", "job '" + id + "' is another identity's: its files are not shown");
      return JobFile(r, id, p[4]);
    }
  }
  return ErrorResponse(404, "not_found", "no endpoint " + m.substr(0, 16) + " " + r.path.substr(0, 128) + " (docs/web.md lists them)");
}

Response App::Login(const Request& r) {
  if (!o_.write) return ErrorResponse(403, "read_only", "this web view is read-only: no login");
  const std::string origin = r.Header("origin");
  if (origin.empty() || !Allowed(o_.origins, origin))
    return ErrorResponse(403, "bad_origin", "Origin '" + origin.substr(0, 128) + "' is not this server's origin");
  auto body = ParseJsonText(r.body, JsonLimits{4096, 2}, "login");
  if (!body.ok()) return ErrorResponse(400, "bad_json", body.message());
  if (!body->is_object() || !(*body)["user"].is_string() || !(*body)["password"].is_string())
    return ErrorResponse(400, "bad_request", "login: {\"user\": string, \"password\": string} expected");
  const std::string user = (*body)["user"].get<std::string>(), password = (*body)["password"].get<std::string>();
  if (!throttle_.Allowed(user, Now()))
    return ErrorResponse(429, "too_many_attempts", "too many failed logins for this user: wait a minute");
  const WebUser* u = users_ != nullptr ? users_->Find(user) : nullptr;
  if (u == nullptr || !VerifyPassword(*u, password)) {
    throttle_.Failed(user, Now());
    return ErrorResponse(401, "bad_credentials", "unknown user or wrong password");
  }
  throttle_.Succeeded(user);
  const Session s = sessions_->Create(user, Now());
  Response res = JsonResponse(200, Json{{"user", s.user}, {"csrf", s.csrf}});
  res.headers.emplace_back("Set-Cookie", SessionCookie(s.token, false));
  return res;
}

Response App::Logout(const Request& r) {
  Session s;
  Response refusal;
  if (!CheckWrite(r, &s, &refusal)) return refusal;
  sessions_->Remove(s.token);
  Response res = JsonResponse(200, Json{{"user", nullptr}});
  res.headers.emplace_back("Set-Cookie", SessionCookie("", true));
  return res;
}

Response App::SubmitJob(const Request& r, const Session& s) {
  auto body = ParseJsonText(r.body, JsonLimits{kJobJsonLimits.max_bytes + 1024, kJobJsonLimits.max_depth + 1}, "body");
  if (!body.ok()) return ErrorResponse(400, "bad_json", body.message());
  if (!body->is_object() || !body->contains("job") || !(*body)["job"].is_object())
    return ErrorResponse(400, "bad_request", "body: {\"job\": {afm-job/1 document}, \"id\": optional job id} expected");
  for (auto it = body->begin(); it != body->end(); ++it)
    if (it.key() != "job" && it.key() != "id")
      return ErrorResponse(400, "bad_request", "body." + it.key().substr(0, 64) + ": unknown field (allowed job, id)");
  std::string id;
  if (body->contains("id")) {
    if (!(*body)["id"].is_string() || !ValidJobId((*body)["id"].get<std::string>()))
      return ErrorResponse(400, "bad_job_id", "id: 1 to 63 of A-Z a-z 0-9 - _ . expected");
    id = (*body)["id"].get<std::string>();
  } else {
    id = "web-" + RandomHex(8);
  }
  const Json& job = (*body)["job"];
  const std::string text = job.dump();
  if (text.size() > kJobJsonLimits.max_bytes)
    return ErrorResponse(413, "body_too_large",
                         "job: " + std::to_string(text.size()) + " bytes exceeds " + std::to_string(kJobJsonLimits.max_bytes));
  if (o_.validate_job) {
    const Status st = o_.validate_job(job);
    if (!st.ok()) return ErrorResponse(422, "invalid_job", st.message());
  }
  auto reply = backend_->Submit(CallerOf(s), id, text);
  if (!reply.ok()) return ErrorResponse(503, "unavailable", reply.message());
  if (!reply->accepted)
    return ErrorResponse(reply->refusal == "queue_full" || reply->refusal == "limit" ? 429
                         : reply->refusal == "duplicate_id"                          ? 409
                                                                                     : 422,
                         reply->refusal.empty() ? "refused" : reply->refusal, "afm-scan refused the job: " + reply->reason);
  live_->SetOwner(id, o_.secure ? s.user : "");
  return JsonResponse(202, Json{{"job_id", id}, {"accepted", true}, {"queue_position", reply->queue_position}, {"reason", reply->reason}});
}

Response App::CancelJob(const std::string& id, const Session& s) {
  // Secure: another identity's job is refused here already (afm-scan would refuse and audit it).
  if (o_.secure && !Allowed(o_.operators, s.user))
    if (const std::string owner = live_->OwnerOf(id); !owner.empty() && owner != s.user)
      return ErrorResponse(403, "not_owner", "job '" + id + "' belongs to " + owner + ": only its owner or an operator may cancel it");
  auto st = backend_->Cancel(CallerOf(s), id);
  if (!st.ok()) {
    if (st.code() == StatusCode::kNotFound) return ErrorResponse(404, "unknown_job", st.message());
    if (st.code() == StatusCode::kDeadlineExceeded) return ErrorResponse(504, "timeout", st.message());
    return ErrorResponse(503, "unavailable", st.message());
  }
  return JsonResponse(200, Json{{"job_id", id}, {"state", *st}});
}

Response App::JobResult(const Request& r, const std::string& id) {
  auto held = live_->Files(id);
  if (!held.ok()) {
    // Secure: the viewer's own identity asks (afm-scan answers only the owner and operators).
    Caller who;
    if (o_.secure) {
      auto s = sessions_->Find(r.Cookie("afm_session"), Now());
      if (!s.ok()) return ErrorResponse(401, "not_authenticated", "log in to fetch a job's result from a secure instrument");
      who = CallerOf(*s);
    }
    auto f = backend_->Fetch(who, id);
    if (!f.ok()) {
      if (f.code() == StatusCode::kFailedPrecondition) return ErrorResponse(409, "not_finished", f.message());
      if (f.code() == StatusCode::kNotFound) return ErrorResponse(404, "unknown_job", f.message());
      return ErrorResponse(503, "unavailable", f.message());
    }
    live_->OnResult(*f);
    held = *f;
  }
  Json files = Json::array();
  for (const auto& [n, b] : held->files)
    files.push_back(Json{{"name", n}, {"bytes", b.size()}, {"url", "/api/jobs/" + id + "/files/" + n}});
  Json summary = nullptr;
  if (auto s = ParseJsonText(held->summary_json, kReplyJsonLimits, "summary"); s.ok()) summary = *s;
  return JsonResponse(
      200,
      Json{{"job_id", id}, {"state", held->state}, {"ok", held->ok}, {"reason", held->reason}, {"summary", summary}, {"files", files}});
}

Response App::JobFile(const Request& r, const std::string& id, const std::string& name) {
  auto held = live_->Files(id);
  if (!held.ok()) {
    const Response res = JobResult(r, id);
    if (res.status != 200) return res;
    held = live_->Files(id);
    if (!held.ok()) return ErrorResponse(503, "unavailable", held.message());
  }
  for (const auto& [n, b] : held->files)
    if (n == name) {
      Response res;
      res.content_type = ContentTypeOf(n);
      res.body = b;
      return res;
    }
  return ErrorResponse(404, "no_such_file", "job '" + id + "' has no file '" + name + "'");
}

}  // namespace afm::web
