// The web view's HTTP API and page (docs/web.md lists every endpoint, its JSON and its errors):
// routing, the read-only / write modes, login, and the checks on every request that changes
// something. The instrument is behind Backend (the adapter speaks DDS; tests use a fake).
//
// Modes: read-only (no users file): every GET works, every POST/DELETE is refused 403 read_only.
// Write (a users file): a login gives a session cookie (HttpOnly, SameSite=Strict) and a CSRF
// token; a POST/DELETE must carry an Origin equal to one of AppOptions::origins, the session
// cookie and the header X-CSRF-Token equal to the session's token, else 403 bad_origin /
// 401 not_authenticated / 403 csrf. Every request's Host must be one of AppOptions::hosts
// (403 bad_host: a DNS-rebinding page cannot read the API). Secure (AppOptions::secure): as
// write, and each user acts with the DDS identity of the users file; the image lines, results
// and files of a job are shown only to its owner and to operators.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/web/auth.hpp"
#include "afm/web/http.hpp"
#include "afm/web/live.hpp"

namespace afm::web {

// Who asks the instrument: the logged-in web user and the DDS identity folder it maps to.
struct Caller {
  std::string user;
  std::string identity;  // empty: the adapter's own participant (plain instrument)
};

struct SubmitReply {
  bool accepted = false;
  std::string refusal;  // afm-scan's JobRefusal name ("invalid_job", "queue_full", ...)
  std::string reason;
  unsigned queue_position = 0;
};

class Backend {
 public:
  virtual ~Backend() = default;
  // Unavailable when afm-scan cannot be reached or does not answer in time.
  virtual Result<SubmitReply> Submit(const Caller& who, const std::string& job_id, const std::string& job_json) = 0;
  // The job's state after the cancel ("cancelled", or the final state it had reached).
  virtual Result<std::string> Cancel(const Caller& who, const std::string& job_id) = 0;
  // The finished job's files; FailedPrecondition "not finished: ..." while it runs, NotFound for
  // a job afm-scan does not know.
  virtual Result<JobFiles> Fetch(const Caller& who, const std::string& job_id) = 0;
};

struct AppOptions {
  std::string instrument;              // the DDS instrument name (shown, and in /api/state)
  std::vector<std::string> origins;    // allowed Origin values ("http://127.0.0.1:8080")
  std::vector<std::string> hosts;      // allowed Host values ("127.0.0.1:8080")
  bool write = false;                  // a users file was given: login and writing possible
  bool secure = false;                 // the instrument is secure: users act with their identity
  std::vector<std::string> operators;  // secure: users whose identity has the operator role (see every job)
  size_t max_body_bytes = 2u << 20;    // larger bodies: 413 body_too_large
  // Checks a job document before it is sent (the adapter: scan::Job::FromJson); empty: none.
  std::function<Status(const Json& job)> validate_job;
  std::function<double()> now;  // seconds; default steady clock
};

// Job ids: 1 to 63 of A-Z a-z 0-9 - _ . (afm submit's rule), not starting with '.'.
bool ValidJobId(const std::string& id);
// Result file names served: 1 to 128 of A-Z a-z 0-9 - _ ., not starting with '.'.
bool ValidFileName(const std::string& name);

class App {
 public:
  App(AppOptions o, LiveState* live, Backend* backend, Sessions* sessions, const UsersFile* users);
  Response Handle(const Request& r);
  // /api/events: checks the request as Handle would (Host; in secure mode nothing is refused, the
  // viewer just sees the public events). Ok: the viewer's user name ("" when not logged in) and
  // whether it sees every job's events (operators, and everyone on a plain instrument).
  struct Viewer {
    std::string user;
    bool sees_all = true;
  };
  Result<Viewer> EventsViewer(const Request& r, Response* refusal);
  // Whether a viewer gets an event of that owner.
  static bool Visible(const Viewer& v, const std::string& owner) { return v.sees_all || owner.empty() || owner == v.user; }

 private:
  Response Route(const Request& r);
  Response Login(const Request& r);
  Response Logout(const Request& r);
  Response SubmitJob(const Request& r, const Session& s);
  Response CancelJob(const std::string& id, const Session& s);
  Response JobResult(const Request& r, const std::string& id);
  Response JobFile(const Request& r, const std::string& id, const std::string& name);
  // nullptr and *refusal set when the request may not change anything (mode, Origin, session, CSRF).
  bool CheckWrite(const Request& r, Session* s, Response* refusal);
  bool HostOk(const Request& r) const;
  // The viewer of a request (a session's user, or ""), and whether it may see job `id`'s data.
  Viewer ViewerOf(const Request& r);
  bool MaySee(const Viewer& v, const std::string& id) const;
  // The job list as v may see it (secure: others' jobs reduced to id, state and owner).
  Json JobsFor(const Viewer& v, Json jobs) const;
  Caller CallerOf(const Session& s) const;
  double Now() const;

  AppOptions o_;
  LiveState* live_;
  Backend* backend_;
  Sessions* sessions_;
  const UsersFile* users_;
  LoginThrottle throttle_;
};

}  // namespace afm::web
