// Fuzz target: afm-controller's command handlers as decisions (scan::ArmController,
// scan::SelectController) and the armed controller's real-time answers. Input lines
// (fuzz_support.hpp):
//   arm <run id> <sample_period_s> <max_samples_per_pass> <spec JSON>   ControllerArm
//   select <seconds since the last frame> <spec JSON>                   ControllerSelect
//   frame <psd_V> <setpoint_V> <phase 0-3> <x_frac>                     one SensorFrame answered
// Checked: an accepted arm has a controller and a controller_json that parses; an accepted select
// becomes the spec of runs that name none; every answer is finite and inside the controller's
// output limits (NaN, inf, 1e308 measurements included): nothing non-finite reaches the DAC.
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>

#include "afm/core/json_limits.hpp"
#include "afm/scan/controller_commands.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string selected = R"({"name": "i", "params": {"ki": 700}})";  // afm-controller's default
  std::unique_ptr<afm::control::Controller> active;
  for (const std::string_view line : afm::fuzz::Lines(data, size)) {
    const std::string verb = afm::fuzz::Verb(line);
    const auto f = afm::fuzz::Split(line, verb == "select" ? 3 : 5);
    if (verb == "arm") {
      const afm::scan::ControllerArmFields a{f[1], f[4], afm::fuzz::Number(f[2]), static_cast<uint32_t>(afm::fuzz::Count(f[3]))};
      auto d = afm::scan::ArmController(a, selected);
      if (!d.ok()) continue;
      AFM_FUZZ_CHECK(d.controller != nullptr, "an accepted arm without a controller");
      AFM_FUZZ_CHECK(afm::ParseJsonText(d.controller_json, afm::JsonLimits{}, "controller_json").ok(), d.controller_json);
      active = std::move(d.controller);
    } else if (verb == "select") {
      const auto d = afm::scan::SelectController({"fuzz", f[2]}, afm::fuzz::Number(f[1]));
      if (d.ok()) selected = f[2];
    } else if (verb == "frame" && active) {
      afm::control::Measurement m;
      m.psd_V = afm::fuzz::Number(f[1]);
      m.setpoint_V = afm::fuzz::Number(f[2]);
      m.phase = static_cast<afm::control::ScanPhase>(afm::fuzz::Count(f[3]) % 4);
      m.x_frac = afm::fuzz::Number(f[4]);
      const double u = active->Update(m);
      AFM_FUZZ_CHECK(std::isfinite(u), "a non-finite answer");
      AFM_FUZZ_CHECK(u >= active->output_min() && u <= active->output_max(), "an answer outside the output limits: " + std::to_string(u));
    }
  }
  return 0;
}
