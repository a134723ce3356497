// `afm submit JOB.json [--wait] [--out DIR]`: submits a scan job (afm-job/1, the schema of
// `afm sim`) to the instrument's afm-scan over DDS, prints the acknowledgement, and with --wait
// shows the progress (line i of N, ETA) and writes the returned files into DIR.
#include <cstdio>
#include <iostream>

#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace {

using afm::Json;
namespace t = afm::transport;

int Submit(const std::vector<std::string>& argv) {
  afm::cli::Args a("submit", "JOB.json [--wait] [--out DIR] [--id JOB_ID]");
  a.flag("wait", "wait for the job, show its progress and write the returned files")
      .opt("out", "", "where --wait writes the result files (default out/jobs/<job_id>)")
      .opt("id", "", "job id to use (default: a fresh one), 1 to 63 of A-Z a-z 0-9 - _ .")
      .opt("timeout", "3600", "give up waiting after this many seconds, [1, 1e6]")
      .opt("connect-timeout", "20", "seconds to find afm-scan on DDS, [0.1, 600]")
      .flag("quiet", "no progress lines")
      .flag("raw", "send the file's bytes as they are, unchecked here (the instrument's own intake answers)");
  if (!a.parse(argv)) return a.exit_code();
  if (a.positional().size() != 1) {
    std::cerr << "afm submit: expected one job file (see --help)\n";
    return 2;
  }
  double timeout = 3600, ctimeout = 20;
  if (!a.number_ok("timeout", timeout, 1, 1e6) || !a.number_ok("connect-timeout", ctimeout, 0.1, 600)) return 2;
  // A regular file within the limits of afm-scan's intake (1 MiB, depth 64: checked before it is
  // parsed, so a deeply nested file is refused here, never walked).
  auto doc = a.has("raw") ? afm::Result<afm::Json>(afm::Json()) : afm::ReadJsonFile(a.positional()[0], afm::kJobJsonLimits);
  auto raw = a.has("raw") ? afm::ReadRegularFile(a.positional()[0], 64u << 20, "") : afm::Result<std::string>(std::string());
  if (!raw.ok()) doc = raw.status();
  if (!doc.ok()) {
    std::cerr << "afm submit: " << doc.message() << "\n";
    return 2;
  }
  auto c = afm::cli::Client::Connect("afm-submit", {"afm-scan"}, ctimeout);
  if (!c.ok()) {
    std::cerr << "afm submit: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto sub_w = n.MakeWriter<afm::msg::JobSubmit>(t::topics::kJobSubmit);
  auto ack_r = n.MakeReader<afm::msg::JobAck>(t::topics::kJobAck);
  auto st_r = n.MakeReader<afm::msg::JobStatus>(t::topics::kJobStatus);
  auto res_r = n.MakeReader<afm::msg::JobResult>(t::topics::kJobResult);
  for (const afm::Status& e : {sub_w.status(), ack_r.status(), st_r.status(), res_r.status()})
    if (!e.ok()) {
      std::cerr << "afm submit: " << e.message() << "\n";
      return 1;
    }
  const double t_connect = afm::cli::Now();
  if (!afm::cli::Client::WaitMatched(c->Remaining(ctimeout), *sub_w, *st_r)) {
    std::cerr << "afm submit: no afm-scan of instrument '" << n.instrument() << "' found on DDS domain " << n.config().domain_id
              << " within " << ctimeout << " s (is the instrument up? `afm up`)\n";
    return 1;
  }
  // No settling wait: JobSubmit and JobAck are transient local (transport/dds.hpp, Qos::kRequest
  // and kReply), so an ack written before afm-scan's writer matched our reader is delivered on match.
  const std::string id = a.get("id").empty() ? t::NewId("job") : a.get("id");
  auto s = t::NewMessage<afm::msg::JobSubmit>(n);
  s.job_id(id);
  s.client_id(t::NewId("client"));
  s.job_json(a.has("raw") ? *raw : doc->dump());
  const double t_submit = afm::cli::Now();
  sub_w->Write(s);
  afm::msg::JobAck ack;
  bool got = false;
  while (!got && afm::cli::Now() - t_submit < 10) {
    ack_r->Wait(std::chrono::milliseconds(50));
    while (ack_r->Take(&ack))
      if (t::ForMe(n, ack) && ack.job_id() == id && ack.client_id() == s.client_id()) {
        got = true;
        break;
      }
  }
  if (!got) {
    std::cerr << "afm submit: no acknowledgement for " << id << " within 10 s\n";
    return 1;
  }
  if (!ack.accepted()) {
    std::cerr << "afm submit: refused (" << t::ToString(ack.refusal()) << "): " << ack.reason() << "\n";
    return 1;
  }
  std::printf("afm submit: accepted %s (queue position %u; ack after %.1f ms, connect %.0f ms)%s%s\n", id.c_str(), ack.queue_position(),
              (afm::cli::Now() - t_submit) * 1e3, (t_submit - t_connect) * 1e3, ack.reason().empty() ? "" : ": ", ack.reason().c_str());
  std::fflush(stdout);
  if (!a.has("wait")) return 0;
  const bool quiet = a.has("quiet");
  afm::msg::JobStatus js;
  afm::msg::JobResult jr;
  afm::msg::JobState last_state = afm::msg::JOB_UNKNOWN;
  bool any_state = false;
  // JobResult is volatile: a final result written before afm-scan's result writer matched res_r
  // is not delivered. Once the status is final and no result came within 2 s, ask for it
  // (JobQuery QUERY_RESULT, answered on the same topic) every 2 s; without a final status (the
  // status reader, too, may have matched late) every 10 s - a job not finished yet is answered
  // with its state and no files, which the wait ignores.
  auto q_w = n.MakeWriter<afm::msg::JobQuery>(t::topics::kJobQuery);
  if (!q_w.ok()) {
    std::cerr << "afm submit: " << q_w.message() << "\n";
    return 1;
  }
  auto query = t::NewMessage<afm::msg::JobQuery>(n);
  query.request_id(s.client_id() + "-result");
  query.job_id(id);
  query.what(afm::msg::QUERY_RESULT);
  double final_at = -1, asked_at = afm::cli::Now();
  int last_line = -2;
  double last_print = 0;
  while (afm::cli::Now() - t_submit < timeout) {
    st_r->Wait(std::chrono::milliseconds(50));
    while (st_r->Take(&js)) {
      if (!t::ForMe(n, js) || js.job_id() != id) continue;
      const bool changed = !any_state || js.state() != last_state || (js.line() != last_line && afm::cli::Now() - last_print > 1.0);
      if (changed && !quiet) {
        if (js.state() == afm::msg::JOB_SCANNING && js.lines() > 0)
          std::printf("  %-10s line %d of %d  (%.0f %%, ETA %s)\n", t::ToString(js.state()), js.line(), js.lines(), js.progress() * 100,
                      js.eta_s() >= 0 ? (std::to_string(static_cast<int>(js.eta_s() + 0.5)) + " s").c_str() : "?");
        else
          std::printf("  %-10s%s%s\n", t::ToString(js.state()), js.reason().empty() ? "" : "  ", js.reason().c_str());
        std::fflush(stdout);
        last_print = afm::cli::Now();
        last_line = js.line();
      }
      last_state = js.state();
      any_state = true;
      if (final_at < 0 && t::IsFinal(js.state())) final_at = afm::cli::Now();
    }
    if (final_at >= 0 ? afm::cli::Now() - final_at > 2 && afm::cli::Now() - asked_at > 2 : afm::cli::Now() - asked_at > 10) {
      q_w->Write(query);
      asked_at = afm::cli::Now();
    }
    while (res_r->Take(&jr)) {
      if (!t::ForMe(n, jr) || jr.job_id() != id) continue;
      // A result of a job not finished yet answers someone's query (`afm fetch` while it runs):
      // the job goes on; only a final state ends the wait.
      if (!t::IsFinal(jr.state())) continue;
      const std::string out = a.get("out").empty() ? "out/jobs/" + id : a.get("out");
      auto files = afm::cli::WriteResultFiles(jr, out);
      if (!files.ok()) {
        std::cerr << "afm submit: " << files.message() << "\n";
        return 1;
      }
      std::printf("afm submit: %s %s%s%s after %.1f s; %zu files in %s\n", id.c_str(), t::ToString(jr.state()),
                  jr.reason().empty() ? "" : ": ", jr.reason().c_str(), afm::cli::Now() - t_submit, files->size(), out.c_str());
      if (!jr.files().empty()) {
        std::printf("  image    %s/trace_height.png (.gsf: Gwyddion)\n  summary  %s/summary.json\n", out.c_str(), out.c_str());
      }
      return jr.ok() ? 0 : 1;
    }
  }
  std::cerr << "afm submit: gave up waiting for " << id << " after " << timeout << " s (it keeps running; `afm fetch " << id
            << "` later)\n";
  return 1;
}

}  // namespace

AFM_COMMAND("submit", "submit a scan job to the running instrument over DDS (--wait: progress and files)", Submit);
