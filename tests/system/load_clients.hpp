// Clients of a running instrument for the load tests (tests/system/load_test.cpp) and the load
// benchmark (bench/load_bench.cpp): each LoadClient is its own DDS participant - as a client on
// another machine would be - speaking afm-scan's contract (docs/services.md, the job topics)
// directly, without a process per request, so that a test can keep hundreds of requests in
// flight and time each reply. No gtest here.
#pragma once
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "afm/transport/dds.hpp"

namespace afm_load {

namespace tr = afm::transport;
namespace msg = afm::msg;

inline double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// The p-quantile (0..1) of v by rank (v sorted in place); 0 when empty.
inline double Quantile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
  return v[i];
}

class LoadClient {
 public:
  // A participant of the environment's instrument (AFM_DDS_DOMAIN, AFM_INSTRUMENT, ...) whose
  // endpoints have matched afm-scan's within timeout_s; null with *why otherwise. Without
  // with_results it reads no JobResult (a client that only asks for the job list).
  static std::unique_ptr<LoadClient> Connect(const std::string& name, bool with_results, double timeout_s, std::string* why) {
    auto cfg = tr::DdsConfig::FromEnv();
    if (!cfg.ok()) return *why = cfg.message(), nullptr;
    auto node = tr::DdsNode::Create(*cfg, name);
    if (!node.ok()) return *why = node.message(), nullptr;
    std::unique_ptr<LoadClient> c(new LoadClient());
    c->node_ = std::move(*node);
    c->client_id_ = tr::NewId(name);
    tr::DdsNode& n = *c->node_;
    auto sub = n.MakeWriter(tr::topics::kJobSubmit);
    auto ack = n.MakeReader(tr::topics::kJobAck);
    auto q = n.MakeWriter(tr::topics::kJobQuery);
    auto list = n.MakeReader(tr::topics::kJobList);
    if (!sub.ok() || !ack.ok() || !q.ok() || !list.ok()) return *why = "cannot create the DDS endpoints", nullptr;
    c->sub_ = *sub, c->ack_ = *ack, c->query_ = *q, c->list_ = *list;
    if (with_results) {
      auto res = n.MakeReader(tr::topics::kJobResult);
      if (!res.ok()) return *why = res.message(), nullptr;
      c->result_ = *res;
    }
    for (const double t0 = Now(); Now() - t0 < timeout_s;) {
      if (c->sub_.matched() > 0 && c->ack_.matched() > 0 && c->query_.matched() > 0 && c->list_.matched() > 0 &&
          (!with_results || c->result_.matched() > 0)) {
        // afm-scan's writers match our readers when our announcement reaches it, which may come
        // a little after we see its endpoints: a reply written before that would not reach us.
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        return c;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    *why = "afm-scan of instrument '" + n.instrument() + "' not found on DDS domain " + std::to_string(n.config().domain_id);
    return nullptr;
  }

  // Sends one JobSubmit; false when the middleware refused it (a full request history: the
  // caller may send it again, submission is idempotent).
  bool Submit(const std::string& id, const std::string& job_json) {
    auto m = tr::NewMessage<msg::JobSubmit>(*node_);
    m.job_id(id);
    m.client_id(client_id_);
    m.job_json(job_json);
    submitted_.insert(id);
    return sub_.Write(m);
  }

  // Takes what arrived (waiting up to wait for the first): the JobAcks of this client's
  // submissions, the JobResults of its jobs (in arrival order) - the run order, as afm-scan runs
  // one job at a time and one writer's samples arrive in order.
  void Poll(std::chrono::milliseconds wait) {
    ack_.Wait(wait);
    msg::JobAck a;
    while (ack_.Take(&a))
      if (tr::ForMe(*node_, a) && a.client_id() == client_id_) acks_.push_back(a);
    if (!result_.valid()) return;
    msg::JobResult r;
    while (result_.Take(&r))
      if (tr::ForMe(*node_, r) && submitted_.count(r.job_id())) results_.push_back({r.job_id(), r.state(), r.reason()});
  }

  // One status query: a JobQuery for every job, and the time to its JobList in s (< 0: no
  // answer within timeout_s); *jobs: the answer's job list (JSON text).
  double QueryRoundTrip(double timeout_s, std::string* jobs = nullptr) {
    auto q = tr::NewMessage<msg::JobQuery>(*node_);
    q.request_id(tr::NewId("load-status"));
    q.what(msg::QUERY_STATUS);
    const double t0 = Now();
    if (!query_.Write(q)) return -1;
    msg::JobList l;
    while (Now() - t0 < timeout_s) {
      list_.Wait(std::chrono::milliseconds(5));
      while (list_.Take(&l))
        if (tr::ForMe(*node_, l) && l.request_id() == q.request_id()) {
          if (jobs) *jobs = l.jobs_json();
          return Now() - t0;
        }
    }
    return -1;
  }

  struct Result {
    std::string job_id;
    msg::JobState state;
    std::string reason;
  };
  const std::vector<msg::JobAck>& acks() const { return acks_; }
  const std::vector<Result>& results() const { return results_; }
  const std::string& client_id() const { return client_id_; }

 private:
  LoadClient() = default;
  std::unique_ptr<tr::DdsNode> node_;
  std::string client_id_;
  tr::Writer<msg::JobSubmit> sub_;
  tr::Reader<msg::JobAck> ack_;
  tr::Writer<msg::JobQuery> query_;
  tr::Reader<msg::JobList> list_;
  tr::Reader<msg::JobResult> result_;
  std::set<std::string> submitted_;
  std::vector<msg::JobAck> acks_;
  std::vector<Result> results_;
};

// The resident memory of a process in KiB (/proc/<pid>/status VmRSS), -1 when unreadable.
inline long RssKiB(int pid) {
  FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/status").c_str(), "r");
  if (!f) return -1;
  char line[256];
  long kib = -1;
  while (std::fgets(line, sizeof(line), f))
    if (std::sscanf(line, "VmRSS: %ld kB", &kib) == 1) break;
  std::fclose(f);
  return kib;
}

}  // namespace afm_load
