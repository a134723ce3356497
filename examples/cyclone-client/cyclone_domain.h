/* The network set-up of a Cyclone DDS participant that talks to the instrument: UDPv4 on one
 * IPv4 interface, discovery by unicast to that address (participant indices up to 64 probed:
 * every service and client of a host), no multicast. AFM_DDS_INTERFACES names the address
 * (default 127.0.0.1; "any": 127.0.0.1 too). CYCLONEDDS_URI, when set, replaces this set-up.
 * Also the QoS every endpoint of the contract uses (docs/services.md "Clients of another DDS"). */
#ifndef AFM_CYCLONE_DOMAIN_H
#define AFM_CYCLONE_DOMAIN_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dds/dds.h"

/* Creates the domain with the configuration above, unless CYCLONEDDS_URI is set. */
static inline dds_return_t afm_cyclone_domain(dds_domainid_t domain) {
  if (getenv("CYCLONEDDS_URI")) return DDS_RETCODE_OK;
  const char* if_env = getenv("AFM_DDS_INTERFACES");
  const char* addr = if_env && *if_env && strcmp(if_env, "any") != 0 && !strchr(if_env, ',') ? if_env : "127.0.0.1";
  char cfg[1024];
  snprintf(cfg, sizeof cfg,
           "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface address=\"%s\"/></Interfaces>"
           "<AllowMulticast>false</AllowMulticast></General>"
           "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>64</MaxAutoParticipantIndex>"
           "<Peers><Peer address=\"%s\"/></Peers></Discovery></Domain></CycloneDDS>",
           addr, addr);
  const dds_entity_t d = dds_create_domain(domain, cfg);
  return d < 0 ? d : DDS_RETCODE_OK;
}

/* Reliable; transient local or volatile; keep last depth; XCDR1, the data representation of the
 * services (Fast DDS 2.9, Fast CDR 1.0). */
static inline dds_qos_t* afm_cyclone_qos(int transient_local, int depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(q, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
  dds_qset_data_representation(q, 1, &xcdr1);
  return q;
}

static inline dds_domainid_t afm_cyclone_domain_id(void) {
  const char* d = getenv("AFM_DDS_DOMAIN");
  return d && *d ? (dds_domainid_t)atoi(d) : 0;
}
#endif
