// afm-scan's answers to clients' requests (JobSubmit, JobCancel, JobQuery), with the sender each
// came from (transport::Requester: on a --secure instrument the authenticated identity, else
// anonymous) checked against the job's owner (jobs/access.hpp), audited and rate limited.
//   submit  the owner is the sender (its client_id is kept for correlation only); a job id of
//           another identity is refused (duplicate_id); at most kSubmitsPerWindow per
//           kSubmitWindow_s per identity (refused: limit)
//   cancel  by the owner or an operator; others' cancels are refused (logged, audited)
//   query   the list: others' jobs without their data for users and readers; a result: the
//           owner's or an operator's, else JOB_UNKNOWN "not permitted"
#pragma once
#include <string>

#include "afm/jobs/access.hpp"
#include "afm/jobs/queue.hpp"
#include "endpoints.hpp"

namespace afm::services {

class ScanRequests {
 public:
  static constexpr int kSubmitsPerWindow = 200;
  static constexpr double kSubmitWindow_s = 10.0;

  ScanRequests(transport::DdsNode* n, jobs::Queue* q, jobs::Store* store, ScanEndpoints* io, const std::string& audit_path)
      : n_(*n), queue_(*q), store_(store), io_(*io), replies_(n, io), rate_(kSubmitsPerWindow, kSubmitWindow_s), audit_(audit_path) {}

  ReplyWriters& replies() { return replies_; }

  void SendStatus(const jobs::JobRecord& e) { io_.status.Write(StatusOf(n_, e)); }
  // A job's result to its owner (the shared writer on a plain instrument).
  void SendResult(const jobs::JobRecord& e) { SendResultTo(e.client, e); }

  void OnSubmit(const msg::JobSubmit& s, const jobs::Requester& who) {
    const auto to = replies_.Get(who.name);
    if (!transport::SchemaOk(s)) return (void)to.ack.Write(AckOf(n_, s, jobs::Refusal::kSchema, SchemaRefusal(s), 0));
    const std::string owner = who.anonymous() ? s.client_id() : who.name;
    if (!who.anonymous()) {
      std::string why;
      jobs::Refusal r = jobs::Refusal::kNone;
      if (const auto e = queue_.Find(s.job_id()); e && e->client != owner) {
        r = jobs::Refusal::kDuplicateId;
        why = "job_id: '" + s.job_id() + "' belongs to another identity on this instrument (choose another id)";
      } else if (!rate_.Admit(who, NowS())) {
        r = jobs::Refusal::kLimit;
        why = "submits: over the rate limit of " + rate_.Describe() + " (submit again later)";
      }
      if (r != jobs::Refusal::kNone) {
        to.ack.Write(AckOf(n_, s, r, why, 0));
        audit_.Record(who, "submit", s.job_id(), "refused: " + why);
        AFM_LOG("afm-scan", "refused %s from %s: %s", s.job_id().c_str(), who.Describe().c_str(), why.c_str());
        return;
      }
    }
    const auto a = queue_.Submit(s.job_id(), owner, s.job_json());
    to.ack.Write(AckOf(n_, s, a.refusal, a.reason, a.position));
    AFM_LOG("afm-scan", "%s", a.Describe(s.job_id(), owner).c_str());
    if (!who.anonymous()) audit_.Record(who, "submit", s.job_id(), a.accepted ? "accepted" : "refused: " + a.reason);
    if (!a.accepted) return;
    SendStatus(a.record);  // a duplicate: its current state (and result): the answer of the first time
    if (a.ResendsResult()) SendResultTo(who.name, a.record);
  }

  void OnCancel(const msg::JobCancel& c, const jobs::Requester& who) {
    if (const auto e = queue_.Find(c.job_id()); e && !jobs::MayActOn(who, *e)) {
      audit_.Record(who, "cancel", c.job_id(), "refused: the job belongs to " + e->client);
      AFM_LOG("afm-scan", "refused to cancel %s for %s: not its owner nor an operator", c.job_id().c_str(), who.Describe().c_str());
      return;
    }
    const auto a = queue_.Cancel(c.job_id());
    if (!who.anonymous())
      audit_.Record(who, "cancel", c.job_id(), a.action == jobs::Queue::CancelAction::kNone ? "nothing to cancel" : "accepted");
    if (a.action == jobs::Queue::CancelAction::kCancelledQueued) {
      SendStatus(a.record);
      AFM_LOG("afm-scan", "cancelled queued %s", c.job_id().c_str());
    } else if (a.action == jobs::Queue::CancelAction::kStopRunning) {
      io_.plant_cancel.Write(PlantCancelOf(n_, a.run_id));
      AFM_LOG("afm-scan", "cancelling running %s", c.job_id().c_str());
    }
  }

  void OnQuery(const msg::JobQuery& q, const jobs::Requester& who) {
    const auto to = replies_.Get(who.name);
    if (q.what() != msg::QUERY_RESULT) return (void)to.list.Write(ListOf(n_, q, jobs::ListFor(who, queue_.List(q.job_id()))));
    jobs::JobRecord r = queue_.ResultAnswer(q.job_id());  // a job not finished yet: its state, no files
    if (r.state != jobs::JobState::kUnknown && !jobs::MayActOn(who, r)) {
      audit_.Record(who, "fetch", q.job_id(), "refused: the job belongs to " + r.client);
      jobs::JobRecord denied;
      denied.id = r.id;
      denied.state = jobs::JobState::kUnknown;
      denied.reason = "not permitted: job " + r.id + " belongs to another identity (its owner or an operator may read it)";
      r = denied;
    } else if (!who.anonymous()) {
      audit_.Record(who, "fetch", q.job_id(), "answered");
    }
    SendResultTo(who.name, r);
  }

 private:
  void SendResultTo(const std::string& name, const jobs::JobRecord& e) {
    const auto to = replies_.Get(name);
    ReplyWriters::AwaitMatch(to);
    to.result.Write(ResultOf(n_, e, store_));
  }

  transport::DdsNode& n_;
  jobs::Queue& queue_;
  jobs::Store* store_;
  ScanEndpoints& io_;
  ReplyWriters replies_;
  jobs::SubmitRateLimit rate_;
  jobs::AuditLog audit_;
};

}  // namespace afm::services
