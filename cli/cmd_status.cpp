// `afm status [JOB_ID]`: the instrument's services (latest heartbeats over DDS) and its jobs
// (afm-scan's list: state, line i of N, reason, results folder).
#include <cstdio>
#include <iostream>
#include <map>

#include "afm/core/json.hpp"
#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace {

using afm::Json;
namespace t = afm::transport;

int Status(const std::vector<std::string>& argv) {
  afm::cli::Args a("status", "[JOB_ID] [--json]");
  a.flag("json", "print the job list as JSON").opt("connect-timeout", "5", "seconds to find afm-scan, [0.1, 600]");
  if (!a.parse(argv)) return a.exit_code();
  double ct = 5;
  if (!a.number_ok("connect-timeout", ct, 0.1, 600)) return 2;
  const std::string job = a.positional().empty() ? "" : a.positional()[0];
  auto c = afm::cli::Client::Connect("afm-status");
  if (!c.ok()) {
    std::cerr << "afm status: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto hb_r = n.MakeReader<afm::msg::Heartbeat>(t::topics::kHeartbeat);
  auto q_w = n.MakeWriter<afm::msg::JobQuery>(t::topics::kJobQuery);
  auto l_r = n.MakeReader<afm::msg::JobList>(t::topics::kJobList);
  if (!hb_r.ok() || !q_w.ok() || !l_r.ok()) return 1;
  const bool found = afm::cli::Client::WaitMatched(ct, *q_w, *l_r);
  std::map<std::string, afm::msg::Heartbeat> hbs;
  afm::msg::Heartbeat h;
  for (double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 1.2;) {
    hb_r->Wait(std::chrono::milliseconds(100));
    while (hb_r->Take(&h))
      if (t::ForMe(n, h)) hbs[h.service()] = h;
  }
  std::printf("instrument '%s' (DDS domain %d)\n", n.instrument().c_str(), n.config().domain_id);
  for (const char* s : {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"}) {
    auto it = hbs.find(s);
    if (it == hbs.end())
      std::printf("  %-15s no heartbeat\n", s);
    else
      std::printf("  %-15s %-5s pid %d, up %.0f s, %s\n", s, t::ToString(it->second.state()), it->second.pid(), it->second.uptime_s(),
                  it->second.detail().c_str());
  }
  if (!found) {
    std::printf("  (afm-scan not reachable: no job list)\n");
    return 1;
  }
  auto q = t::NewMessage<afm::msg::JobQuery>(n);
  q.request_id(t::NewId("status"));
  q.job_id(job);
  q.what(afm::msg::QUERY_STATUS);
  q_w->Write(q);
  afm::msg::JobList l;
  for (double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 5;) {
    l_r->Wait(std::chrono::milliseconds(50));
    while (l_r->Take(&l)) {
      if (!t::ForMe(n, l) || l.request_id() != q.request_id()) continue;
      Json jobs = Json::parse(l.jobs_json());
      if (a.has("json")) {
        std::printf("%s\n", jobs.dump(1).c_str());
        return 0;
      }
      if (jobs.empty()) std::printf(job.empty() ? "  no jobs\n" : "  no such job\n");
      for (const auto& j : jobs) {
        std::printf("  %-44s %-10s", j.value("job_id", std::string()).c_str(), j.value("state", std::string()).c_str());
        if (j.value("state", std::string()) == "scanning")
          std::printf(" line %d of %d, ETA %.0f s", j.value("line", 0), j.value("lines", 0), j.value("eta_s", -1.0));
        if (!j.value("reason", std::string()).empty()) std::printf(" %s", j.value("reason", std::string()).c_str());
        if (!j.value("out_dir", std::string()).empty()) std::printf(" -> %s", j.value("out_dir", std::string()).c_str());
        std::printf("\n");
      }
      return (job.empty() || !jobs.empty()) ? 0 : 1;
    }
  }
  std::cerr << "afm status: afm-scan did not answer within 5 s\n";
  return 1;
}

}  // namespace

AFM_COMMAND("status", "the running instrument's services and jobs", Status);
