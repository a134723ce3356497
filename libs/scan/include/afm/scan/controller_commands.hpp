// afm-controller's command handling as decisions (no messages, no shared memory): ControllerArm
// and ControllerSelect as plain fields in, the configured controller or the refusal out. The
// controller is built exactly as a job's (CreateJobController), so a spec afm sim accepts is
// accepted here. afm-controller (services/controller) copies each message into these fields,
// installs the controller of an accepted arm and answers with ok = reason.empty().
#pragma once
#include <cstdint>
#include <memory>
#include <string>

#include "afm/control/controller.hpp"

namespace afm::scan {

struct ControllerArmFields {
  std::string run_id;
  std::string spec_json;       // {"name", "params"}; empty: the selected spec
  double sample_period_s = 0;  // the run's loop period, s, (0, 1)
  uint32_t max_samples_per_pass = 0;
};

struct ControllerSelectFields {
  std::string request_id;
  std::string spec_json;  // {"name", "params"}
};

struct ControllerDecision {
  std::unique_ptr<control::Controller> controller;  // configured (accepted only)
  std::string reason;                               // why refused; empty: accepted
  std::string controller_json;                      // accepted: {"name", "params"} as configured
  bool ok() const { return reason.empty(); }
};

// A spec from the network, bounded (1 MiB, depth 64) before it is parsed, configured for period
// T and passes of at most max_pass samples.
ControllerDecision ConfigureController(const std::string& spec_json, double sample_period_s, uint32_t max_pass);
// The run's controller: sample_period_s outside (0, 1) is refused, else the arm's spec (or
// selected_spec when it names none) configured for the run.
ControllerDecision ArmController(const ControllerArmFields& a, const std::string& selected_spec);
// The spec runs that name none will use, checked at 60 kHz with passes up to 2^20 samples;
// refused while a run is in progress (a frame answered less than 0.5 s ago).
ControllerDecision SelectController(const ControllerSelectFields& s, double seconds_since_last_frame);

}  // namespace afm::scan
