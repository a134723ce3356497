#include "afm/scan/controller_commands.hpp"

#include "afm/core/json_limits.hpp"
#include "afm/scan/job.hpp"

namespace afm::scan {

ControllerDecision ConfigureController(const std::string& spec_json, double sample_period_s, uint32_t max_pass) {
  ControllerDecision d;
  auto spec = ParseJsonText(spec_json, kJobJsonLimits, "controller spec");
  if (!spec.ok()) {
    d.reason = spec.message();
    return d;
  }
  auto c = CreateJobController(*spec, sample_period_s, static_cast<int>(max_pass));
  if (!c.ok()) {
    d.reason = c.message();
    return d;
  }
  d.controller = std::move(*c);
  d.controller_json = Json({{"name", d.controller->name()}, {"params", d.controller->params()}}).dump();
  return d;
}

ControllerDecision ArmController(const ControllerArmFields& a, const std::string& selected_spec) {
  const double T = a.sample_period_s;
  if (!(T > 0 && T < 1)) {
    ControllerDecision d;
    d.reason = "sample_period_s out of range (allowed (0, 1) s)";
    return d;
  }
  return ConfigureController(a.spec_json.empty() ? selected_spec : a.spec_json, T, a.max_samples_per_pass);
}

ControllerDecision SelectController(const ControllerSelectFields& s, double seconds_since_last_frame) {
  if (seconds_since_last_frame < 0.5) {
    ControllerDecision d;
    d.reason = "refused: a run is in progress (select a controller between jobs)";
    return d;
  }
  return ConfigureController(s.spec_json, 1.0 / 60000.0, 1 << 20);
}

}  // namespace afm::scan
