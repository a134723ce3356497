// afm-plant's DDS and shared-memory endpoints.
#pragma once
#include <memory>
#include <string>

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
  return {r.job_id(), static_cast<uint32_t>(r.kind()), static_cast<uint32_t>(r.mode()), r.job_json()};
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

// The refusal of a PlantRun of another kind.
inline std::string KindRefusal(msg::PlantRunKind k) {
  return "kind: " + std::to_string(static_cast<unsigned>(k)) + " (allowed: PLANT_RUN_JOB, PLANT_RUN_EXPERIMENT)";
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
