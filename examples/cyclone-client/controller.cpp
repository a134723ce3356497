// The external integral Z controller (examples/external-controller/integral.hpp) with Cyclone DDS
// for the arm handshake instead of Fast DDS: it shows a controller of another DDS vendor plugged
// into the instrument. Contract (docs/services.md "Plugging in another controller", "Clients of
// another DDS"):
//  * DDS (types from idl/afm.idl by Cyclone's idlc; XCDR1): answer afm/controller/arm with
//    afm/controller/arm_ack (reliable, volatile, keep last 64) for the instrument AFM_INSTRUMENT
//    on domain AFM_DDS_DOMAIN (network: cyclone_domain.h);
//  * iceoryx: SensorFrame in, one ActuatorFrame out per frame with the same seq;
//  * messages carry `schema` 4; arms of another version are dropped.
// Stop with SIGINT.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "afm.h"
#include "cyclone_domain.h"
#include "integral.hpp"

static std::atomic<bool> g_stop{false};

int main() {
  std::signal(SIGINT, [](int) { g_stop = true; });
  std::signal(SIGTERM, [](int) { g_stop = true; });
  const char* inst_env = std::getenv("AFM_INSTRUMENT");
  const std::string instrument = inst_env && *inst_env ? inst_env : "afm1";
  const dds_domainid_t domain = afm_cyclone_domain_id();
  if (afm_cyclone_domain(domain) != DDS_RETCODE_OK) {
    std::fprintf(stderr, "cyclone controller: cannot create DDS domain %d\n", static_cast<int>(domain));
    return 1;
  }
  const dds_entity_t p = dds_create_participant(domain, nullptr, nullptr);
  if (p < 0) {
    std::fprintf(stderr, "cyclone controller: no DDS participant: %s\n", dds_strretcode(p));
    return 1;
  }
  const dds_entity_t arm_t = dds_create_topic(p, &afm_msg_ControllerArm_desc, "afm/controller/arm", nullptr, nullptr);
  const dds_entity_t ack_t = dds_create_topic(p, &afm_msg_ControllerArmAck_desc, "afm/controller/arm_ack", nullptr, nullptr);
  dds_qos_t* q = afm_cyclone_qos(0, 64);
  const dds_entity_t arm_r = arm_t < 0 ? arm_t : dds_create_reader(p, arm_t, q, nullptr);
  const dds_entity_t ack_w = ack_t < 0 ? ack_t : dds_create_writer(p, ack_t, q, nullptr);
  dds_delete_qos(q);
  if (arm_r < 0 || ack_w < 0) {
    std::fprintf(stderr, "cyclone controller: cannot create the arm endpoints\n");
    return 1;
  }

  iox::runtime::PoshRuntime::initRuntime(
      iox::RuntimeName_t(iox::cxx::TruncateToCapacity, ("afm-cyclone-controller-" + instrument).c_str()));
  afm_example::FramePlane plane(instrument);
  std::printf("cyclone controller: ready (instrument %s, domain %d)\n", instrument.c_str(), static_cast<int>(domain));
  std::fflush(stdout);

  afm_example::IntegralController ctl;
  unsigned long long answered = 0, foreign_schema = 0;
  void* buf[1] = {nullptr};
  dds_sample_info_t info;
  while (!g_stop) {
    while (dds_take(arm_r, buf, &info, 1, 1) == 1) {
      const auto* arm = static_cast<const afm_msg_ControllerArm*>(buf[0]);
      if (info.valid_data && instrument == arm->instrument) {
        if (arm->schema != afm_example::kSchema) {  // another version of idl/afm.idl: dropped, counted
          std::printf("cyclone controller: dropped ControllerArm of schema %u (supported: %u; %llu so far)\n",
                      static_cast<unsigned>(arm->schema), static_cast<unsigned>(afm_example::kSchema), ++foreign_schema);
        } else {
          std::string controller_json;
          const std::string why = ctl.Arm(arm->spec_json, arm->sample_period_s, &controller_json);
          std::string run_id = arm->run_id;
          afm_msg_ControllerArmAck ack{};
          ack.schema = afm_example::kSchema;
          ack.instrument = const_cast<char*>(instrument.c_str());
          ack.run_id = const_cast<char*>(run_id.c_str());
          ack.ok = why.empty();
          ack.reason = const_cast<char*>(why.c_str());
          ack.controller_json = const_cast<char*>(controller_json.c_str());
          const dds_return_t rc = dds_write(ack_w, &ack);
          std::printf("cyclone controller: arm %s: %s%s\n", run_id.c_str(), why.empty() ? "ok" : why.c_str(),
                      rc == DDS_RETCODE_OK ? "" : " (ack not written)");
        }
        std::fflush(stdout);
      }
      dds_return_loan(arm_r, buf, 1);
    }
    plane.Serve(&ctl, &answered);
  }
  std::printf("cyclone controller: stopped after %llu answers\n", answered);
  dds_delete(p);
  return 0;
}
