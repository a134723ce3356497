// `afm status [JOB_ID]`: the instrument's services (latest heartbeats over DDS) and its jobs
// (afm-scan's list: state, line i of N, reason, results folder), and on the machine that runs it
// the supervisor's restarts of each process.
#include <cstdio>
#include <iostream>
#include <map>

#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"
#include "supervisor.hpp"

namespace {

using afm::Json;
namespace t = afm::transport;

// A field of a job in afm-scan's reply (from the network: any type may come); "" or -1 otherwise.
std::string Str(const Json& j, const char* k) {
  const auto it = j.find(k);
  return it != j.end() && it->is_string() ? it->get<std::string>().substr(0, 1024) : std::string();
}
double Num(const Json& j, const char* k) {
  const auto it = j.find(k);
  return it != j.end() && it->is_number() ? it->get<double>() : -1.0;
}

int Status(const std::vector<std::string>& argv) {
  afm::cli::Args a("status", "[JOB_ID] [--json]");
  a.flag("json", "print the job list as JSON").opt("connect-timeout", "5", "seconds to find afm-scan, [0.1, 600]");
  if (!a.parse(argv)) return a.exit_code();
  double ct = 5;
  if (!a.number_ok("connect-timeout", ct, 0.1, 600)) return 2;
  const std::string job = a.positional().empty() ? "" : a.positional()[0];
  auto c = afm::cli::Client::Connect("afm-status", {"afm-scan"}, ct);
  if (!c.ok()) {
    std::cerr << "afm status: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto hb_r = n.MakeReader<afm::msg::Heartbeat>(t::topics::kHeartbeat);
  auto q_w = n.MakeWriter<afm::msg::JobQuery>(t::topics::kJobQuery);
  auto l_r = n.MakeReader<afm::msg::JobList>(t::topics::kJobList);
  if (!hb_r.ok() || !q_w.ok() || !l_r.ok()) return 1;
  const bool found = afm::cli::Client::WaitMatched(c->Remaining(ct), *q_w);
  std::map<std::string, afm::msg::Heartbeat> hbs;
  afm::msg::Heartbeat h;
  // Heartbeats for up to 1.2 s (services tick once a second), less once all four are heard.
  for (double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 1.2 && hbs.size() < 4;) {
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
  // The supervisor of an instrument started here by `afm up`: restarts of each process.
  if (Json st; afm::cli::ReadState(afm::cli::StateDir(n.instrument()) + "/instrument.json", &st) && st.contains("supervisor_pid"))
    std::printf("%s", afm::cli::DescribeSupervision(st).c_str());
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
      auto parsed = afm::ParseJsonText(l.jobs_json(), afm::kReplyJsonLimits, "JobList.jobs_json");
      if (!parsed.ok() || !parsed->is_array()) {
        std::cerr << "afm status: afm-scan's reply is unusable: " << (parsed.ok() ? "not an array" : parsed.message()) << "\n";
        return 1;
      }
      const Json& jobs = *parsed;
      if (a.has("json")) {
        std::printf("%s\n", jobs.dump(1).c_str());
        return 0;
      }
      if (jobs.empty()) std::printf(job.empty() ? "  no jobs\n" : "  no such job\n");
      for (const auto& j : jobs) {
        if (!j.is_object()) continue;
        const std::string state = Str(j, "state"), reason = Str(j, "reason"), out_dir = Str(j, "out_dir");
        std::printf("  %-44s %-10s", Str(j, "job_id").c_str(), state.c_str());
        if (state == "scanning") std::printf(" line %.0f of %.0f, ETA %.0f s", Num(j, "line"), Num(j, "lines"), Num(j, "eta_s"));
        if (!reason.empty()) std::printf(" %s", reason.c_str());
        if (!out_dir.empty()) std::printf(" -> %s", out_dir.c_str());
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
