// afm-plant's DDS and shared-memory endpoints.
#pragma once
#include <memory>
#include <string>
#include <tuple>

#include "../common/service.hpp"
#include "afm/scan/plant_runs.hpp"

namespace afm::services {

struct PlantEndpoints {
  transport::Reader<msg::PlantRun> run;
  transport::Reader<msg::PlantCancel> cancel;
  transport::Writer<msg::PlantRunStatus> status;
  transport::Writer<msg::ControllerArm> arm;
  transport::Reader<msg::ControllerArmAck> arm_ack;
  std::unique_ptr<transport::ShmPlantLink> link;                 // sensor frames out, answers in
  std::unique_ptr<transport::ShmRecordPublisher> records;        // the raster as RecordBlocks
  std::unique_ptr<transport::ShmPlanSubscriber> plans;           // afm-scan's line plans
  std::unique_ptr<transport::ShmInjectionSubscriber> injection;  // afm-tuner's waveform

  Status Create(transport::DdsNode& n, const transport::PlantLinkOptions& lo) {
    using namespace transport;
    auto run_r = n.MakeReader<msg::PlantRun>(topics::kPlantRun);
    auto cancel_r = n.MakeReader<msg::PlantCancel>(topics::kPlantCancel);
    auto status_w = n.MakeWriter<msg::PlantRunStatus>(topics::kPlantRunStatus);
    auto arm_w = n.MakeWriter<msg::ControllerArm>(topics::kControllerArm);
    auto arm_ack_r = n.MakeReader<msg::ControllerArmAck>(topics::kControllerArmAck);
    if (!run_r.ok() || !cancel_r.ok() || !status_w.ok() || !arm_w.ok() || !arm_ack_r.ok())
      return Status::Internal("cannot create the DDS endpoints");
    run = *run_r, cancel = *cancel_r, status = *status_w, arm = *arm_w, arm_ack = *arm_ack_r;
    auto l = ShmPlantLink::Create(n.instrument(), lo);
    if (!l.ok()) return l.status();
    auto rec = ShmRecordPublisher::Create(n.instrument());
    if (!rec.ok()) return rec.status();
    auto pl = ShmPlanSubscriber::Create(n.instrument());
    if (!pl.ok()) return pl.status();
    auto inj = ShmInjectionSubscriber::Create(n.instrument());
    if (!inj.ok()) return inj.status();
    link = std::move(*l), records = std::move(*rec), plans = std::move(*pl), injection = std::move(*inj);
    records->SetPlanCursor(plans.get());
    return Status::Ok();
  }
};

// A PlantRun's fields as afm-plant's decisions take them (scan/plant_runs.hpp).
inline scan::PlantRunFields FieldsOf(const msg::PlantRun& r) {
  return {r.job_id(), static_cast<uint32_t>(r.kind()), static_cast<uint32_t>(r.mode()), r.job_json(), r.start_line()};
}

// The clock a PlantRun asks for: RUN_CLOCK_DEFAULT leaves *mode (afm-plant's default) as it is.
inline Status ApplyRunClock(msg::RunClock c, transport::ClockMode* mode) {
  if (c == msg::RUN_CLOCK_LOCKSTEP)
    *mode = transport::ClockMode::kLockstep;
  else if (c == msg::RUN_CLOCK_REALTIME)
    *mode = transport::ClockMode::kRealtime;
  else if (c != msg::RUN_CLOCK_DEFAULT)
    return Status::InvalidArgument("mode: " + std::to_string(static_cast<unsigned>(c)) +
                                   " (allowed: RUN_CLOCK_DEFAULT, RUN_CLOCK_LOCKSTEP, RUN_CLOCK_REALTIME)");
  return Status::Ok();
}

// The reason of a run ended because afm-plant was stopped (FAULT_PLANT_STOPPING): its sequence
// stopped as on a cancel, so Z was retracted before the run ended.
inline constexpr const char* kPlantStopping = "afm-plant was stopped (SIGTERM or SIGINT) during the run; Z retracted";

// How a job's run ended, read from the plant's links after the sequence: the fault (FAULT_NONE:
// done) and its reason, in order of cause - afm-plant stopping, the recorder stalled (it raised
// the stop flag, so the sequence only says "stop requested"), the controller lost, a plan lost.
// Adds to res what was measured: the samples the recorder had not taken, and the controller
// loss (samples, instrument ms and wall s after the last answer; docs/services.md, "Operations:
// faults").
struct RunEnd {
  msg::Fault fault = msg::FAULT_NONE;
  std::string reason;
};
inline RunEnd EndOfRun(const PlantEndpoints& io, const std::string& stop_reason, double sample_period_s, bool stopping, Json* res) {
  if (stopping) return {msg::FAULT_PLANT_STOPPING, kPlantStopping};
  if (io.records->stalled()) {
    (*res)["stop_reason"] = io.records->stall_reason();
    (*res)["record_stalled_samples"] = io.records->stalled_samples();
    return {msg::FAULT_RECORD_STALLED, io.records->stall_reason()};
  }
  if (io.link->lost()) {
    const uint64_t n = io.link->samples_after_last_answer();
    (*res)["controller_loss"] = Json{{"samples_after_last_answer", n},
                                     {"instrument_ms_after_last_answer", 1e3 * static_cast<double>(n) * sample_period_s},
                                     {"wall_s_after_last_answer", io.link->wall_after_last_answer_s()}};
    return {msg::FAULT_CONTROLLER_SILENT, stop_reason};
  }
  if (io.plans->loss().lost()) return {msg::FAULT_PLAN_LOST, stop_reason};
  return {};
}

// afm-plant's options of its links (transport::PlantLinkOptions), declared and read.
inline void DeclareLinkOptions(ArgParser* a) {
  a->opt("mode", "lockstep", "default sample clock of runs that do not name one")
      .opt("timeout-s", "2", "lockstep: controller lost after S s without an answer, [0.01, 60]")
      .opt("silence-samples", "600", "real time: controller lost after N missing answers, [1, 1e6]")
      .opt("record-timeout-s", "10",
           "lockstep: the run stops when the recorder (afm-scan), 5632 samples behind, takes no block for S s, [0.01, 600]");
}
// The error names the flag and its allowed range.
inline Status ReadLinkOptions(const ArgParser& a, transport::PlantLinkOptions* lo) {
  auto m = transport::ParseClockMode(a.get("mode"));
  if (!m.ok()) return Status::InvalidArgument("--" + m.message());
  lo->mode = *m;
  double silence = 0;
  for (auto [flag, v, lo_v, hi] : {std::tuple<const char*, double*, double, double>{"timeout-s", &lo->lockstep_timeout_s, 0.01, 60},
                                   {"silence-samples", &silence, 1, 1e6},
                                   {"record-timeout-s", &lo->record_timeout_s, 0.01, 600}})
    if (auto st = a.number_in(flag, lo_v, hi, false, v); !st.ok()) return st;
  lo->silence_samples = static_cast<uint32_t>(silence);
  return Status::Ok();
}

// The refusal of a PlantRun of another kind.
inline std::string KindRefusal(msg::PlantRunKind k) {
  return "kind: " + std::to_string(static_cast<unsigned>(k)) +
         " (allowed: PLANT_RUN_JOB, PLANT_RUN_EXPERIMENT, PLANT_RUN_APPROACH, PLANT_RUN_AIR)";
}

inline msg::PlantRunStatus PlantRunStatusOf(const transport::DdsNode& n, const std::string& run_id, msg::PlantRunState state,
                                            msg::Fault fault, const std::string& reason, const std::string& result_json,
                                            uint64_t overruns) {
  auto s = transport::NewMessage<msg::PlantRunStatus>(n);
  s.job_id(run_id);
  s.state(state);
  s.fault(fault);
  s.reason(reason);
  s.result_json(result_json);
  s.overruns(overruns);
  return s;
}

inline msg::ControllerArm ArmOf(const transport::DdsNode& n, const std::string& run_id, const Json& spec, double T,
                                uint32_t max_samples_per_pass) {
  auto a = transport::NewMessage<msg::ControllerArm>(n);
  a.run_id(run_id);
  a.spec_json(spec.dump());
  a.sample_period_s(T);
  a.max_samples_per_pass(max_samples_per_pass);
  return a;
}

}  // namespace afm::services
