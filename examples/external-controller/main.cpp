// An external Z controller for the networked instrument: a plain integral controller
// (integral.hpp) written against the public contract only (docs/services.md "Plugging in another
// controller"), with Fast DDS for the arm handshake (examples/cyclone-client/controller.cpp: the
// same with Cyclone DDS):
//  * DDS (types from idl/afm.idl): answer afm/controller/arm with afm/controller/arm_ack for the
//    instrument named by AFM_INSTRUMENT on domain AFM_DDS_DOMAIN (UDPv4 on AFM_DDS_INTERFACES,
//    default 127.0.0.1); accepted specs: {"name": "i", "params": {"ki": K}} with K in [0, 1e8] 1/s;
//  * iceoryx (payloads of include/afm/frames.hpp): take {"AFM", instrument, "SensorFrame"}, publish
//    one {"AFM", instrument, "ActuatorFrame"} per frame with the same seq, before the next sample;
//  * a frame flagged kSensorRunStart starts the run bumplessly: x = vz_applied_V;
//  * messages carry `schema` 4 (idl/afm.idl); arms of another version are dropped.
// Silence (no answer within the plant's budget) makes afm-plant hold Vz, then retract and fail
// the run. Stop with SIGINT.
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <string>

#include "afmPubSubTypes.h"
#include "integral.hpp"

namespace fdds = eprosima::fastdds::dds;

static std::atomic<bool> g_stop{false};
using afm_example::kSchema;

int main() {
  std::signal(SIGINT, [](int) { g_stop = true; });
  std::signal(SIGTERM, [](int) { g_stop = true; });
  const char* inst_env = std::getenv("AFM_INSTRUMENT");
  const std::string instrument = inst_env && *inst_env ? inst_env : "afm1";
  const int domain = std::getenv("AFM_DDS_DOMAIN") ? std::atoi(std::getenv("AFM_DDS_DOMAIN")) : 0;
  const char* ifs = std::getenv("AFM_DDS_INTERFACES");
  const std::string iface = ifs && *ifs ? ifs : "127.0.0.1";

  // DDS: the arm handshake.
  fdds::DomainParticipantQos pq;
  pq.name("afm-external-controller");
  pq.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  if (iface != "any") udp->interfaceWhiteList.push_back(iface);
  pq.transport().user_transports.push_back(udp);
  fdds::DomainParticipant* p = fdds::DomainParticipantFactory::get_instance()->create_participant(domain, pq);
  if (!p) {
    std::fprintf(stderr, "external controller: no DDS participant\n");
    return 1;
  }
  fdds::TypeSupport arm_t(new afm::msg::ControllerArmPubSubType());
  fdds::TypeSupport ack_t(new afm::msg::ControllerArmAckPubSubType());
  arm_t.register_type(p);
  ack_t.register_type(p);
  fdds::Topic* arm_topic = p->create_topic("afm/controller/arm", arm_t.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  fdds::Topic* ack_topic = p->create_topic("afm/controller/arm_ack", ack_t.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
  fdds::DataReaderQos rq = fdds::DATAREADER_QOS_DEFAULT;
  rq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  rq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  rq.history().depth = 64;
  fdds::DataWriterQos wq = fdds::DATAWRITER_QOS_DEFAULT;
  wq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
  wq.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
  wq.history().depth = 64;
  fdds::DataReader* arm_r = p->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT)->create_datareader(arm_topic, rq);
  fdds::DataWriter* ack_w = p->create_publisher(fdds::PUBLISHER_QOS_DEFAULT)->create_datawriter(ack_topic, wq);

  // iceoryx: the sample plane.
  iox::runtime::PoshRuntime::initRuntime(
      iox::RuntimeName_t(iox::cxx::TruncateToCapacity, ("afm-external-controller-" + instrument).c_str()));
  afm_example::FramePlane plane(instrument);
  std::printf("external controller: ready (instrument %s, domain %d)\n", instrument.c_str(), domain);
  std::fflush(stdout);

  afm_example::IntegralController ctl;
  unsigned long long answered = 0, foreign_schema = 0;
  afm::msg::ControllerArm arm;
  fdds::SampleInfo info;
  while (!g_stop) {
    while (arm_r->take_next_sample(&arm, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data || arm.instrument() != instrument) continue;
      if (arm.schema() != kSchema) {  // another version of idl/afm.idl: dropped, counted
        std::printf("external controller: dropped ControllerArm of schema %u (supported: %u; %llu so far)\n",
                    static_cast<unsigned>(arm.schema()), static_cast<unsigned>(kSchema), ++foreign_schema);
        std::fflush(stdout);
        continue;
      }
      afm::msg::ControllerArmAck ack;
      ack.schema(kSchema);
      ack.instrument(instrument);
      ack.run_id(arm.run_id());
      std::string controller_json;
      const std::string why = ctl.Arm(arm.spec_json(), arm.sample_period_s(), &controller_json);
      ack.controller_json(controller_json);
      ack.ok(why.empty());
      ack.reason(why);
      ack_w->write(&ack);
      std::printf("external controller: arm %s: %s\n", arm.run_id().c_str(), why.empty() ? "ok" : why.c_str());
      std::fflush(stdout);
    }
    plane.Serve(&ctl, &answered);
  }
  std::printf("external controller: stopped after %llu answers\n", answered);
  p->delete_contained_entities();
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
  return 0;
}
