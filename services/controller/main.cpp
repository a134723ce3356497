// afm-controller: the Z feedback loop of the networked instrument. Takes SensorFrames from shared
// memory, answers each with an ActuatorFrame (same seq) computed by a controller of the registry
// (libs/control), configured per run by ControllerArm over DDS (or the one chosen with
// ControllerSelect). It answers exactly as loop::InProcessLink does in one process, so a lockstep
// run is bit-identical to `afm sim`. While armed it busy-polls (a wait-set wake-up costs more
// than a 60 kHz sample period); idle, it sleeps on a wait set.
#include <sched.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "../common/service.hpp"
#include "afm/core/realtime.hpp"
#include "afm/core/rt_log.hpp"
#include "afm/loop/loop.hpp"
#include "afm/scan/controller_commands.hpp"
#include "afm/transport/shm.hpp"

namespace {

constexpr const char* kSvc = "afm-controller";

int Main(int argc, char** argv) {
  using namespace afm;
  ArgParser args(kSvc, "[--controller SPEC_JSON] [--rt SPEC]");
  args.opt("controller", R"({"name": "i", "params": {"ki": 700}})", "registry spec used when a run names none")
      .opt("rt", "off", "real-time options of the loop thread: fifo=P (SCHED_FIFO, [1, 98]), cpu=C, mlock, comma-separated; or off")
      .epilog(services::kServiceEnvironment);
  services::Service svc;
  if (int rc = services::Start(kSvc, argc, argv, &args, true, &svc); rc >= 0) return rc;
  const std::string default_spec = args.get("controller");
  auto rt = RealtimeOptions::Parse(args.get("rt"), "--rt");
  if (!rt.ok()) return services::Refuse(kSvc, rt.message(), 2);
  transport::DdsNode& n = *svc.node;
  auto arm_r = n.MakeReader<msg::ControllerArm>(transport::topics::kControllerArm);
  auto arm_ack_w = n.MakeWriter<msg::ControllerArmAck>(transport::topics::kControllerArmAck);
  auto sel_r = n.MakeReader<msg::ControllerSelect>(transport::topics::kControllerSelect);
  auto sel_ack_w = n.MakeWriter<msg::ControllerSelectAck>(transport::topics::kControllerSelectAck);
  // The plant's verdict on the runs this controller accepted (see the self-check below).
  auto plant_status_r = n.MakeReader<msg::PlantRunStatus>(transport::topics::kPlantRunStatus);
  if (!arm_r.ok() || !arm_ack_w.ok() || !sel_r.ok() || !sel_ack_w.ok() || !plant_status_r.ok())
    return services::Refuse(kSvc, "cannot create the DDS endpoints");
  auto port = transport::ShmControllerPort::Create(svc.cfg.instrument);
  if (!port.ok()) return services::Refuse(kSvc, port.message());
  services::Heartbeat hb(&n, kSvc);

  std::unique_ptr<control::Controller> active;
  loop::InProcessLink link(nullptr);
  std::string run_id, selected = default_spec;
  uint64_t answered = 0, run_answered = 0;
  double last_frame_s = 0;
  // The loop runs on this thread: its real-time options now, before the first frame.
  for (const std::string& w : ApplyRealtime(*rt)) AFM_LOG(kSvc, "warning: --rt %s: %s", rt->ToString().c_str(), w.c_str());
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, real-time options %s)", svc.cfg.instrument.c_str(), svc.cfg.domain_id,
          rt->ToString().c_str());

  // This thread runs the loop (SCHED_FIFO with --rt): its log lines go through a ring that a
  // normal thread writes out (afm/core/rt_log.hpp), never a blocking write between samples.
  RtLog rtlog(kSvc);
  rtlog.Start();
  msg::ControllerArm arm;
  msg::ControllerSelect sel;
  msg::PlantRunStatus ps;
  std::string accepted_run;  // the last run this controller acknowledged
  frames::SensorFrame f;
  frames::ActuatorFrame a;
  while (!services::g_stop.load()) {
    // Commands (between samples; a DDS take costs a few microseconds).
    while (arm_r->Take(&arm)) {
      if (!transport::ForMe(n, arm)) continue;
      auto ack = transport::NewMessage<msg::ControllerArmAck>(n);
      ack.run_id(arm.run_id());
      auto d = scan::ArmController({arm.run_id(), arm.spec_json(), arm.sample_period_s(), arm.max_samples_per_pass()}, selected);
      const std::string why = d.reason;
      if (d.ok()) {
        active = std::move(d.controller);
        link.set_controller(active.get());
        run_id = arm.run_id();
        run_answered = 0;
        // Answers of the previous run still queued are useless now.
        while (port->get()->TakeFrame(&f)) {}
        ack.controller_json(d.controller_json);
      }
      ack.ok(why.empty());
      ack.reason(why);
      arm_ack_w->Write(ack);
      if (why.empty()) accepted_run = arm.run_id();
      rtlog.Log("arm %s: %s", arm.run_id().c_str(), why.empty() ? "ok" : why.c_str());
    }
    // Self-check: if afm-plant cannot see this process's subscription for a run it accepted, its
    // shared-memory ports are gone (RouDi releases the ports of a process it took for dead, e.g.
    // one frozen for more than its monitoring timeout). Exit, so that the supervisor (afm up,
    // systemd) starts a fresh controller.
    while (plant_status_r->Take(&ps)) {
      if (!transport::ForMe(n, ps) || ps.job_id() != accepted_run || ps.state() != msg::PLANT_FAILED) continue;
      if (ps.fault() == msg::FAULT_CONTROLLER_UNSUBSCRIBED) {
        rtlog.Log("afm-plant does not see this controller's shared-memory subscription (run %s): exiting to be restarted",
                  ps.job_id().c_str());
        rtlog.Stop();
        std::fflush(stdout);
        std::_Exit(3);
      }
    }
    while (sel_r->Take(&sel)) {
      if (!transport::ForMe(n, sel)) continue;
      auto ack = transport::NewMessage<msg::ControllerSelectAck>(n);
      ack.request_id(sel.request_id());
      const auto d = scan::SelectController({sel.request_id(), sel.spec_json()}, services::NowS() - last_frame_s);
      const std::string why = d.reason;
      if (d.ok()) {
        selected = sel.spec_json();
        ack.controller_json(d.controller_json);
      }
      ack.ok(why.empty());
      ack.reason(why);
      sel_ack_w->Write(ack);
      rtlog.Log("select: %s", why.empty() ? selected.c_str() : why.c_str());
    }
    const bool busy = services::NowS() - last_frame_s < 2.0;
    hb.Tick(busy ? msg::SERVICE_BUSY : msg::SERVICE_IDLE,
            "run " + run_id + ", answered " + std::to_string(answered) + ", selected " + selected);
    if (!busy) {
      port->get()->WaitFrame(20);
    }
    // Real-time part: answer frames as they come, for about a millisecond of polling.
    uint32_t got = 0;
    for (int spin = 0; spin < 20000; ++spin) {
      if (!port->get()->TakeFrame(&f)) {
        // Oversubscribed machine: let the plant run; a SCHED_FIFO loop yields at once (the
        // plant's loop may share its CPU: afm/core/realtime.hpp).
        if (InRealtimeThread() || (spin > 2048 && (spin & 63) == 0)) sched_yield();
        continue;
      }
      spin = 0;
      ++got;
      if (active) {
        link.Send(f);
        link.Receive(&a);
      } else {
        a.seq = f.seq;
        a.vz_V = f.vz_applied_V;
        a.vz_height_V = a.vz_V;
        a.flags = frames::kActFault;
        a.reserved = 0;
      }
      port->get()->Answer(a);
      ++answered;
      ++run_answered;
      if (got >= 4096) break;  // keep serving commands and heartbeats
    }
    if (got) last_frame_s = services::NowS();
  }
  rtlog.Stop();
  AFM_LOG(kSvc, "stopping (answered %llu frames)", static_cast<unsigned long long>(answered));
  return services::ExitCode();
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
