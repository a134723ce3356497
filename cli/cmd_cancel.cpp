// `afm cancel JOB_ID`: cancels a queued job, or stops a running one (the raster ends, Z retracts,
// the partial images are kept); waits for the job's cancelled (or final) state.
#include <cstdio>
#include <iostream>

#include "afm/transport/messages.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace {

namespace t = afm::transport;

int Cancel(const std::vector<std::string>& argv) {
  afm::cli::Args a("cancel", "JOB_ID");
  a.opt("timeout", "30", "seconds to wait for the job to stop, [0.1, 3600]");
  if (!a.parse(argv)) return a.exit_code();
  double timeout = 30;
  if (!a.number_ok("timeout", timeout, 0.1, 3600)) return 2;
  if (a.positional().size() != 1) {
    std::cerr << "afm cancel: expected one JOB_ID (see --help)\n";
    return 2;
  }
  const std::string id = a.positional()[0];
  auto c = afm::cli::Client::Connect("afm-cancel", {"afm-scan"}, 20);
  if (!c.ok()) {
    std::cerr << "afm cancel: " << c.message() << "\n";
    return 1;
  }
  t::DdsNode& n = *c->node;
  auto w = n.MakeWriter<afm::msg::JobCancel>(t::topics::kJobCancel);
  auto st_r = n.MakeReader<afm::msg::JobStatus>(t::topics::kJobStatus);
  if (!w.ok() || !st_r.ok()) return 1;
  if (!afm::cli::Client::WaitMatched(c->Remaining(20), *w, *st_r)) {
    std::cerr << "afm cancel: afm-scan of instrument '" << n.instrument() << "' not found on DDS\n";
    return 1;
  }
  auto m = t::NewMessage<afm::msg::JobCancel>(n);
  m.job_id(id);
  m.client_id(t::NewId("client"));
  w->Write(m);
  // A status of the job may answer at once (its last state, kept for late joiners) and end this
  // process: the cancel must have reached afm-scan first (its decision is audited there).
  if (!w->WaitAcked(std::chrono::seconds(10))) std::cerr << "afm cancel: afm-scan did not acknowledge the cancel within 10 s\n";
  afm::msg::JobStatus s;
  afm::msg::JobState state = afm::msg::JOB_UNKNOWN;
  for (double t0 = afm::cli::Now(); afm::cli::Now() - t0 < timeout;) {
    st_r->Wait(std::chrono::milliseconds(50));
    while (st_r->Take(&s)) {
      if (!t::ForMe(n, s) || s.job_id() != id) continue;
      state = s.state();
      if (state == afm::msg::JOB_CANCELLED || state == afm::msg::JOB_DONE || state == afm::msg::JOB_FAILED) {
        std::printf("afm cancel: %s is %s%s%s\n", id.c_str(), t::ToString(state), s.reason().empty() ? "" : ": ", s.reason().c_str());
        return state == afm::msg::JOB_CANCELLED ? 0 : 1;
      }
    }
  }
  std::cerr << "afm cancel: " << id << " still " << t::ToString(state) << " after " << timeout << " s\n";
  return 1;
}

}  // namespace

AFM_COMMAND("cancel", "cancel a queued or running job of the instrument", Cancel);
