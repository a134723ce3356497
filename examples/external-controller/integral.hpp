// The external integral Z controller's arithmetic and its shared-memory loop, written against the
// public contract only (include/afm/frames.hpp and iceoryx); the DDS arm handshake is the front
// end's (main.cpp: Fast DDS; examples/cyclone-client/controller.cpp: Cyclone DDS).
//   x[k+1] = clamp(x[k] + ki T (setpoint - psd), -10 V, +10 V),  Vz = x
// Accepted specs: {"name": "i", "params": {"ki": K}} with K in [0, 1e8] 1/s.
// A frame flagged kSensorRunStart starts the run bumplessly: x = vz_applied_V.
#pragma once
#include <sched.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <string>

#include "afm/frames.hpp"
#include "iceoryx_posh/popo/publisher.hpp"
#include "iceoryx_posh/popo/subscriber.hpp"
#include "iceoryx_posh/runtime/posh_runtime.hpp"

namespace afm_example {

// The version of idl/afm.idl this controller was built against (every message's `schema`).
inline constexpr unsigned short kSchema = 4;

struct IntegralController {
  double kiT = 0;  // ki * sample period, 1 (per sample)
  double x = 0;    // the integrator, control volts
  bool armed = false;

  // Configures the next run from ControllerArm's spec_json and sample_period_s (s). Returns the
  // refusal (empty: accepted); *controller_json: what runs, for ControllerArmAck.
  std::string Arm(const std::string& spec_json, double sample_period_s, std::string* controller_json) {
    try {
      const auto spec = nlohmann::json::parse(spec_json);
      const double ki = spec.at("params").at("ki").get<double>();
      if (spec.at("name") != "i") return "external controller: only {\"name\": \"i\"} is supported";
      if (!(ki >= 0 && ki <= 1e8)) return "job.controller.params.ki: out of range (allowed [0, 1e8] 1/s)";
      if (!(sample_period_s > 0 && sample_period_s < 1)) return "ControllerArm.sample_period_s: out of range (allowed (0, 1) s)";
      kiT = ki * sample_period_s;
      x = 0;
      armed = true;
      *controller_json = nlohmann::json({{"name", "i"}, {"params", {{"ki", ki}}}, {"by", "external"}}).dump();
      return "";
    } catch (const std::exception& e) {
      return std::string("external controller: spec: ") + e.what();
    }
  }

  afm::frames::ActuatorFrame Step(const afm::frames::SensorFrame& f) {
    afm::frames::ActuatorFrame a{};
    a.seq = f.seq;
    if (!armed) {
      a.vz_V = f.vz_applied_V;
      a.flags = afm::frames::kActFault;
    } else {
      if (f.flags & afm::frames::kSensorRunStart) x = Clamp(f.vz_applied_V);
      x = Clamp(x + kiT * (f.setpoint_V - f.psd_V));
      a.vz_V = x;
      a.flags = (x >= afm::frames::kDacMax_V ? afm::frames::kActSaturatedHigh : 0u) |
                (x <= afm::frames::kDacMin_V ? afm::frames::kActSaturatedLow : 0u);
    }
    a.vz_height_V = a.vz_V;  // no pre-filter: the height image is the command itself
    return a;
  }
  static double Clamp(double v) {
    return v < afm::frames::kDacMin_V ? afm::frames::kDacMin_V : (v > afm::frames::kDacMax_V ? afm::frames::kDacMax_V : v);
  }
};

// The sample plane: {"AFM", instrument, "SensorFrame"} in, one {"AFM", instrument, "ActuatorFrame"}
// out per frame with the same seq, before the next sample.
class FramePlane {
 public:
  explicit FramePlane(const std::string& instrument)
      : sub_(Describe(instrument, "SensorFrame"), Options()), pub_(Describe(instrument, "ActuatorFrame")) {}
  // Answers the frames that have come, spinning up to about 20000 empty polls (yielding after
  // 2048); returns after at most 4096 answers so the caller can serve its DDS side.
  void Serve(IntegralController* c, unsigned long long* answered) {
    for (int spin = 0; spin < 20000; ++spin) {
      auto r = sub_.take();
      if (r.has_error()) {
        if (spin > 2048 && (spin & 63) == 0) sched_yield();
        continue;
      }
      (void)pub_.publishCopyOf(c->Step(*r.value().get()));
      ++*answered;
      spin = 0;
      if ((*answered & 0xfff) == 0) break;
    }
  }

 private:
  static iox::capro::ServiceDescription Describe(const std::string& instrument, const char* event) {
    return {iox::capro::IdString_t(iox::cxx::TruncateToCapacity, "AFM"),
            iox::capro::IdString_t(iox::cxx::TruncateToCapacity, instrument.c_str()),
            iox::capro::IdString_t(iox::cxx::TruncateToCapacity, event)};
  }
  static iox::popo::SubscriberOptions Options() {
    iox::popo::SubscriberOptions so;
    so.queueCapacity = 256;
    return so;
  }
  iox::popo::Subscriber<afm::frames::SensorFrame> sub_;
  iox::popo::Publisher<afm::frames::ActuatorFrame> pub_;
};

}  // namespace afm_example
