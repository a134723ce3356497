// `afm fetch JOB_ID [--out DIR]`: asks afm-scan for a finished job's result again (also a job of
// an earlier session, from its data directory) and writes its files into DIR. A job not finished
// yet: prints "not finished: <state>" and exits 3 (the job goes on).
#include <cstdio>
#include <iostream>

#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace {

namespace t = afm::transport;

int Fetch(const std::vector<std::string>& argv) {
  afm::cli::Args a("fetch", "JOB_ID [--out DIR]");
  a.opt("out", "", "where to write the files (default out/jobs/<job_id>)");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() != 1) {
    std::cerr << "afm fetch: expected one JOB_ID (see --help)\n";
    return 2;
  }
  const std::string id = a.positional()[0];
  auto c = afm::cli::Client::Connect("afm-fetch", {"afm-scan"}, 20);
  if (!c.ok()) {
    std::cerr << "afm fetch: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto q_w = n.MakeWriter<afm::msg::JobQuery>(t::topics::kJobQuery);
  auto r_r = n.MakeReader<afm::msg::JobResult>(t::topics::kJobResult);
  if (!q_w.ok() || !r_r.ok()) return 1;
  // The result is volatile: on a plain instrument wait for afm-scan's result writer as well; on a
  // --secure one afm-scan makes the writer to our partition at our first query (so it cannot be
  // matched yet), and the query is sent again every 2 s until the answer comes.
  if (n.secure() ? !afm::cli::Client::WaitMatched(c->Remaining(20), *q_w) : !afm::cli::Client::WaitMatched(c->Remaining(20), *q_w, *r_r)) {
    std::cerr << "afm fetch: afm-scan of instrument '" << n.instrument() << "' not found on DDS\n";
    return 1;
  }
  auto q = t::NewMessage<afm::msg::JobQuery>(n);
  q.request_id(t::NewId("fetch"));
  q.job_id(id);
  q.what(afm::msg::QUERY_RESULT);
  q_w->Write(q);
  afm::msg::JobResult r;
  for (double t0 = afm::cli::Now(), sent = t0; afm::cli::Now() - t0 < 30;) {
    if (afm::cli::Now() - sent > 2) {
      q_w->Write(q);
      sent = afm::cli::Now();
    }
    r_r->Wait(std::chrono::milliseconds(50));
    while (r_r->Take(&r)) {
      if (!t::ForMe(n, r) || r.job_id() != id) continue;
      if (!t::IsFinal(r.state()) && r.state() != afm::msg::JOB_UNKNOWN) {
        std::printf("afm fetch: %s: %s\n", id.c_str(), r.reason().c_str());  // "not finished: scanning, line 3 of 16"
        return 3;
      }
      if (r.files().empty()) {
        std::printf("afm fetch: %s: %s%s%s (no files)\n", id.c_str(), t::ToString(r.state()), r.reason().empty() ? "" : ": ",
                    r.reason().c_str());
        return 1;
      }
      const std::string out = a.get("out").empty() ? "out/jobs/" + id : a.get("out");
      auto files = afm::cli::WriteResultFiles(r, out);
      if (!files.ok()) {
        std::cerr << "afm fetch: " << files.message() << "\n";
        return 1;
      }
      std::printf("afm fetch: %s (%s): %zu files in %s\n", id.c_str(), t::ToString(r.state()), files->size(), out.c_str());
      return r.ok() ? 0 : 1;
    }
  }
  std::cerr << "afm fetch: no answer for " << id << " within 30 s\n";
  return 1;
}

}  // namespace

AFM_COMMAND("fetch", "write a finished job's files (from the instrument, over DDS)", Fetch);
