#include "afm/transport/dds.hpp"

#include "afm/security/policy.hpp"

#include <unistd.h>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

namespace afm::transport {

namespace dds = eprosima::fastdds::dds;

namespace {

std::vector<std::string> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    while (!item.empty() && item.front() == ' ') item.erase(item.begin());
    while (!item.empty() && item.back() == ' ') item.pop_back();
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

bool IsIpv4(const std::string& s) {
  int parts = 0;
  std::stringstream ss(s);
  std::string p;
  while (std::getline(ss, p, '.')) {
    if (p.empty() || p.size() > 3) return false;
    for (char c : p)
      if (c < '0' || c > '9') return false;
    if (std::stoi(p) > 255) return false;
    ++parts;
  }
  return parts == 4 && s.back() != '.';
}

void ApplyQos(Qos q, dds::ReliabilityQosPolicy* rel, dds::DurabilityQosPolicy* dur, dds::HistoryQosPolicy* hist) {
  rel->kind = dds::RELIABLE_RELIABILITY_QOS;
  hist->kind = dds::KEEP_LAST_HISTORY_QOS;
  dur->kind = dds::VOLATILE_DURABILITY_QOS;
  switch (q) {
    case Qos::kCommand:
      hist->depth = 64;
      break;
    case Qos::kRequest:
      dur->kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      hist->depth = kRequestDepth;
      break;
    case Qos::kReply:
      dur->kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      hist->depth = kReplyDepth;
      break;
    case Qos::kListReply:
      dur->kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      hist->depth = kListReplyDepth;
      break;
    case Qos::kState:
      dur->kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      hist->depth = 16;
      break;
    case Qos::kLarge:
      hist->depth = 16;
      break;
  }
}

// What a participant of an identity folder needs (afm security init).
const char* const kIdentityFiles[] = {"key.pem", "cert.pem", "ca.pem", "governance.p7s", "permissions.p7s", "crl.pem"};

// The DDS Security properties of the builtin plugins (Fast DDS 2.9 takes file:// URIs with an
// absolute path).
void AddSecurity(const std::string& dir, dds::DomainParticipantQos* pq) {
  auto& props = pq->properties().properties();
  const std::string f = "file://" + dir + "/";
  props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", f + "ca.pem");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", f + "cert.pem");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_crl", f + "crl.pem");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", f + "key.pem");
  props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  // A separate permissions CA when the folder has one (permissions_ca.pem), else the identity CA.
  std::error_code ec;
  const bool own_permissions_ca = std::filesystem::is_regular_file(dir + "/permissions_ca.pem", ec);
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca",
                     f + (own_permissions_ca ? "permissions_ca.pem" : "ca.pem"));
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", f + "governance.p7s");
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", f + "permissions.p7s");
  props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

bool Asynchronous(Qos q) { return q == Qos::kLarge || q == Qos::kRequest || q == Qos::kReply || q == Qos::kListReply; }

}  // namespace

Result<DdsConfig> DdsConfig::FromEnv() {
  DdsConfig c;
  if (const char* d = std::getenv("AFM_DDS_DOMAIN"); d && *d) {
    char* end = nullptr;
    const long v = std::strtol(d, &end, 10);
    if (end == d || *end != '\0' || v < 0 || v > 232)
      return Status::InvalidArgument(std::string("AFM_DDS_DOMAIN: '") + d + "' is not a domain id (allowed 0 .. 232)");
    c.domain_id = static_cast<int>(v);
  }
  if (const char* i = std::getenv("AFM_DDS_INTERFACES"); i && *i) {
    if (std::string(i) == "any") {
      c.interfaces.clear();
    } else {
      c.interfaces = SplitList(i);
      for (const auto& a : c.interfaces)
        if (!IsIpv4(a)) return Status::InvalidArgument("AFM_DDS_INTERFACES: '" + a + "' is not an IPv4 address (or use 'any')");
    }
  }
  if (const char* p = std::getenv("AFM_DDS_PEERS"); p && *p) {
    c.peers = SplitList(p);
    for (const auto& a : c.peers)
      if (!IsIpv4(a)) return Status::InvalidArgument("AFM_DDS_PEERS: '" + a + "' is not an IPv4 address");
  }
  if (const char* n = std::getenv("AFM_INSTRUMENT"); n && *n) {
    std::string s(n);
    bool ok = !s.empty() && s.size() <= 32;
    for (char ch : s)
      ok = ok && ((ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-');
    if (!ok) return Status::InvalidArgument("AFM_INSTRUMENT: '" + s + "' (allowed: 1 to 32 of A-Z a-z 0-9 _ -)");
    c.instrument = s;
  }
  if (const char* d = std::getenv("AFM_DDS_IDENTITY"); d && *d) {
    std::error_code ec;
    const std::string dir = std::filesystem::absolute(d, ec).lexically_normal().string();
    for (const char* f : kIdentityFiles)
      if (!std::filesystem::is_regular_file(dir + "/" + f, ec))
        return Status::InvalidArgument(std::string("AFM_DDS_IDENTITY: ") + d + " has no " + f +
                                       " (a folder DIR/identities/NAME made by `afm security init DIR`)");
    c.identity_dir = dir;
    // identity.json (afm security init): the name and role the partitions use.
    std::ifstream f(dir + "/identity.json");
    const auto j = nlohmann::json::parse(f, nullptr, false);
    const std::string name = j.is_object() && j.contains("name") && j["name"].is_string() ? j["name"].get<std::string>() : "";
    const std::string role = j.is_object() && j.contains("role") && j["role"].is_string() ? j["role"].get<std::string>() : "";
    bool name_ok = !name.empty() && name.size() <= 32;
    for (char ch : name) name_ok = name_ok && ((ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_' || ch == '-');
    if (!name_ok || (role != "service" && role != "operator" && role != "user" && role != "reader"))
      return Status::InvalidArgument(std::string("AFM_DDS_IDENTITY: ") + d +
                                     "/identity.json must name the identity (1 to 32 of a-z 0-9 _ -) and its role (service, operator, "
                                     "user or reader)");
    c.identity_name = name;
    c.identity_role = role;
  }
  return c;
}

bool IsRequestTopic(const std::string& name) { return security::IsRequestTopic(name); }
bool IsOwnedReplyTopic(const std::string& name) { return security::IsOwnedReplyTopic(name); }

Requester Requester::FromPartition(const std::string& partition) {
  Requester r;
  const size_t slash = partition.find('/');
  if (slash == std::string::npos) return r;
  const std::string role = partition.substr(0, slash), name = partition.substr(slash + 1);
  if ((role == "user" || role == "operator" || role == "reader") && !name.empty() && name.find_first_of("/*?[") == std::string::npos) {
    r.role = role;
    r.name = name;
  }
  return r;
}

// Remembers the partition of every remote writer discovered (the first name of its partition
// list), forgets it when the writer goes.
class DdsNode::Discovery : public dds::DomainParticipantListener {
 public:
  explicit Discovery(std::string name) : name_(std::move(name)), trace_(std::getenv("AFM_DDS_LOG") != nullptr) {}
  // AFM_DDS_LOG set: every remote participant's discovery and authentication on stderr.
  void on_participant_discovery(dds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using P = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;
    std::ostringstream g;
    g << info.info.m_guid;
    if (trace_)
      std::fprintf(stderr, "[dds %s] participant %s %s (status %d)\n", name_.c_str(), info.info.m_participantName.c_str(), g.str().c_str(),
                   static_cast<int>(info.status));
    std::lock_guard<std::mutex> l(mu_);
    if (info.status == P::REMOVED_PARTICIPANT || info.status == P::DROPPED_PARTICIPANT) {
      peers_.erase(g.str());
      return;
    }
    Peer& p = peers_[g.str()];
    p.name = info.info.m_participantName.to_string();
    if (p.discovered_s == 0) p.discovered_s = NowS();
#if HAVE_SECURITY
    p.secure = !info.info.identity_token_.class_id().empty();
#endif
  }
  void onParticipantAuthentication(dds::DomainParticipant*, eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override {
    const bool ok = info.status == eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT;
    std::ostringstream g;
    g << info.guid;
    if (trace_)
      std::fprintf(stderr, "[dds %s] participant %s %s\n", name_.c_str(), g.str().c_str(), ok ? "authenticated" : "NOT authenticated");
    std::lock_guard<std::mutex> l(mu_);
    Peer& p = peers_[g.str()];
    if (p.discovered_s == 0) p.discovered_s = NowS();
    p.secure = true;
    p.auth = ok ? 1 : 2;
  }
  std::vector<std::string> Stuck(double older_than_s) const {
    std::vector<std::string> out;
    const double now = NowS();
    std::lock_guard<std::mutex> l(mu_);
    for (const auto& [g, p] : peers_)
      if (p.secure && p.auth == 0 && now - p.discovered_s >= older_than_s) out.push_back(p.name);
    return out;
  }
  bool Ready(const std::string& name, bool secure) const {
    std::lock_guard<std::mutex> l(mu_);
    for (const auto& [g, p] : peers_)
      if (p.name == name && (!secure || p.auth == 1)) return true;
    return false;
  }
  void on_publisher_discovery(dds::DomainParticipant*, eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    using W = eprosima::fastrtps::rtps::WriterDiscoveryInfo;
    std::ostringstream g;
    g << info.info.guid();
    std::lock_guard<std::mutex> l(mu_);
    if (info.status == W::REMOVED_WRITER) {
      partitions_.erase(g.str());
      return;
    }
    const auto names = info.info.m_qos.m_partition.names();
    partitions_[g.str()] = names.empty() ? std::string() : names.front();
  }
  std::string PartitionOf(const std::string& guid) const {
    std::lock_guard<std::mutex> l(mu_);
    auto it = partitions_.find(guid);
    return it == partitions_.end() ? std::string() : it->second;
  }

 private:
  mutable std::mutex mu_;
  std::map<std::string, std::string> partitions_;
  struct Peer {
    std::string name;
    double discovered_s = 0;  // steady clock
    bool secure = false;      // announced an identity token (DDS Security)
    int auth = 0;             // 0 handshake pending, 1 authenticated, 2 refused
  };
  std::map<std::string, Peer> peers_;  // by GUID
  std::string name_;
  bool trace_;
  static double NowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
};

std::string DdsNode::PartitionOfWriter(const std::string& guid) const { return discovery_ ? discovery_->PartitionOf(guid) : ""; }
std::vector<std::string> DdsNode::StuckHandshakes(double older_than_s) const {
  return secure() && discovery_ ? discovery_->Stuck(older_than_s) : std::vector<std::string>{};
}
bool DdsNode::PeerReady(const std::string& participant_name) const { return discovery_ && discovery_->Ready(participant_name, secure()); }

// The partitions of libs/security (the same the permissions grant).
static security::Identity IdentityOf(const DdsConfig& c) {
  security::Identity id{c.identity_name, security::Role::kUser};
  if (c.identity_role == "service") id.role = security::Role::kService;
  if (c.identity_role == "operator") id.role = security::Role::kOperator;
  if (c.identity_role == "reader") id.role = security::Role::kReader;
  return id;
}
std::vector<std::string> DdsNode::WriterPartitions(const std::string& topic) const {
  if (!secure()) return {};
  auto p = security::PartitionsOf(IdentityOf(cfg_), topic, true);
  if (cfg_.identity_role == "service") return {};  // afm-scan's replies: MakeWriterTo
  return p;
}
std::vector<std::string> DdsNode::ReaderPartitions(const std::string& topic) const {
  return secure() ? security::PartitionsOf(IdentityOf(cfg_), topic, false) : std::vector<std::string>{};
}

Result<std::unique_ptr<DdsNode>> DdsNode::Create(const DdsConfig& cfg, const std::string& name) {
  std::unique_ptr<DdsNode> n(new DdsNode());
  n->cfg_ = cfg;
  // AFM_DDS_LOG=warning|info: Fast DDS's own log on stderr (default: its errors only).
  if (const char* lv = std::getenv("AFM_DDS_LOG")) {
    const std::string l = lv;
    if (l == "warning") dds::Log::SetVerbosity(dds::Log::Kind::Warning);
    if (l == "info") dds::Log::SetVerbosity(dds::Log::Kind::Info);
  }
  dds::DomainParticipantQos pq;
  pq.name(name + "@" + cfg.instrument);
  pq.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  for (const auto& a : cfg.interfaces) udp->interfaceWhiteList.push_back(a);
  udp->sendBufferSize = 1 << 20;
  udp->receiveBufferSize = 1 << 20;
  pq.transport().user_transports.push_back(udp);
  for (const auto& p : cfg.peers) {
    eprosima::fastrtps::rtps::Locator_t loc;
    eprosima::fastrtps::rtps::IPLocator::setIPv4(loc, p);
    loc.kind = LOCATOR_KIND_UDPv4;
    pq.wire_protocol().builtin.initialPeersList.push_back(loc);
  }
  // Discovery: announce often at start so a short-lived client finds the services fast.
  pq.wire_protocol().builtin.discovery_config.initial_announcements.count = 5;
  pq.wire_protocol().builtin.discovery_config.initial_announcements.period = {0, 50000000};
  pq.wire_protocol().builtin.discovery_config.leaseDuration = {10, 0};
  pq.wire_protocol().builtin.discovery_config.leaseDuration_announcementperiod = {1, 0};
  if (!cfg.identity_dir.empty()) AddSecurity(cfg.identity_dir, &pq);
  n->discovery_ = std::make_unique<Discovery>(name);
  n->participant_ =
      dds::DomainParticipantFactory::get_instance()->create_participant(cfg.domain_id, pq, n->discovery_.get(), dds::StatusMask::none());
  if (n->participant_ == nullptr && !cfg.identity_dir.empty())
    return Status::Unavailable("dds: cannot create a secure participant with identity " + cfg.identity_dir +
                               " (AFM_DDS_IDENTITY: is its certificate or permissions document expired, revoked or of another CA?)");
  if (n->participant_ == nullptr)
    return Status::Unavailable("dds: cannot create a participant on domain " + std::to_string(cfg.domain_id) +
                               " (interfaces: AFM_DDS_INTERFACES)");
  n->publisher_ = n->participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  n->subscriber_ = n->participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (n->publisher_ == nullptr || n->subscriber_ == nullptr) return Status::Internal("dds: cannot create publisher/subscriber");
  return n;
}

DdsNode::~DdsNode() {
  if (participant_ != nullptr) {
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
}

dds::Topic* DdsNode::GetTopicRaw(const char* name, const char* type, void* (*make_type)()) {
  for (auto& t : topics_)
    if (t.first == name) return t.second;
  std::string type_name;
  for (auto& r : types_)
    if (r.first == type) type_name = r.second;
  if (type_name.empty()) {
    dds::TypeSupport ts(static_cast<dds::TopicDataType*>(make_type()));
    type_name = ts.get_type_name();  // the generated, fully qualified name (afm::msg::T)
    if (ts.register_type(participant_) != ReturnCode_t::RETCODE_OK) return nullptr;
    types_.emplace_back(type, type_name);
  }
  dds::Topic* t = participant_->create_topic(name, type_name, dds::TOPIC_QOS_DEFAULT);
  if (t != nullptr) topics_.emplace_back(name, t);
  return t;
}

namespace {
std::string PartitionKey(const std::vector<std::string>& partitions) {
  std::string k;
  for (const auto& p : partitions) k += p + '\n';
  return k;
}
}  // namespace

dds::Publisher* DdsNode::PublisherIn(const std::vector<std::string>& partitions) {
  if (partitions.empty()) return publisher_;
  const std::string key = PartitionKey(partitions);
  for (auto& p : publishers_)
    if (p.first == key) return p.second;
  dds::PublisherQos q = dds::PUBLISHER_QOS_DEFAULT;
  for (const auto& name : partitions) q.partition().push_back(name.c_str());
  dds::Publisher* p = participant_->create_publisher(q);
  if (p != nullptr) publishers_.emplace_back(key, p);
  return p;
}

dds::Subscriber* DdsNode::SubscriberIn(const std::vector<std::string>& partitions) {
  if (partitions.empty()) return subscriber_;
  const std::string key = PartitionKey(partitions);
  for (auto& s : subscribers_)
    if (s.first == key) return s.second;
  dds::SubscriberQos q = dds::SUBSCRIBER_QOS_DEFAULT;
  for (const auto& name : partitions) q.partition().push_back(name.c_str());
  dds::Subscriber* s = participant_->create_subscriber(q);
  if (s != nullptr) subscribers_.emplace_back(key, s);
  return s;
}

dds::DataWriter* DdsNode::CreateWriter(dds::Topic* t, Qos q, const std::vector<std::string>& partitions) {
  dds::DataWriterQos wq = dds::DATAWRITER_QOS_DEFAULT;
  ApplyQos(q, &wq.reliability(), &wq.durability(), &wq.history());
  wq.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  wq.reliability().max_blocking_time = {1, 0};
  if (Asynchronous(q)) wq.publish_mode().kind = dds::ASYNCHRONOUS_PUBLISH_MODE;
  if (q == Qos::kRequest) wq.reliable_writer_qos().times.heartbeatPeriod = {0, 50000000};
  wq.resource_limits().max_samples = wq.history().depth;
  wq.resource_limits().max_instances = 1;
  wq.resource_limits().max_samples_per_instance = wq.history().depth;
  dds::Publisher* pub = PublisherIn(partitions);
  return pub == nullptr ? nullptr : pub->create_datawriter(t, wq);
}

dds::DataReader* DdsNode::CreateReader(dds::Topic* t, Qos q, const std::vector<std::string>& partitions) {
  dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
  ApplyQos(q, &rq.reliability(), &rq.durability(), &rq.history());
  // Readers keep more than one writer's history (several clients, several services).
  const int samples = std::max(rq.history().depth, 256);
  rq.history().depth = samples;
  rq.resource_limits().max_samples = samples;
  rq.resource_limits().max_instances = 1;
  rq.resource_limits().max_samples_per_instance = samples;
  rq.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  dds::Subscriber* sub = SubscriberIn(partitions);
  return sub == nullptr ? nullptr : sub->create_datareader(t, rq);
}

namespace detail {

bool WriteRaw(dds::DataWriter* w, void* data) { return w->write(data); }

bool TakeRaw(dds::DataReader* r, void* data) {
  dds::SampleInfo info;
  while (r->take_next_sample(data, &info) == ReturnCode_t::RETCODE_OK) {
    if (info.valid_data) return true;
  }
  return false;
}

bool TakeRawFrom(dds::DataReader* r, void* data, std::string* writer_guid) {
  dds::SampleInfo info;
  while (r->take_next_sample(data, &info) == ReturnCode_t::RETCODE_OK) {
    if (!info.valid_data) continue;
    std::ostringstream g;
    g << info.sample_identity.writer_guid();
    *writer_guid = g.str();
    return true;
  }
  return false;
}

int WriterMatched(dds::DataWriter* w) {
  dds::PublicationMatchedStatus s;
  w->get_publication_matched_status(s);
  return s.current_count;
}

int ReaderMatched(dds::DataReader* r) {
  dds::SubscriptionMatchedStatus s;
  r->get_subscription_matched_status(s);
  return s.current_count;
}

bool WaitAcked(dds::DataWriter* w, std::chrono::milliseconds timeout) {
  const auto secs = std::chrono::duration<double>(timeout).count();
  return w->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(secs)) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
}

bool WaitReaderData(dds::DataReader* r, std::chrono::milliseconds timeout) {
  const auto secs = std::chrono::duration<double>(timeout).count();
  return r->wait_for_unread_message(eprosima::fastrtps::Duration_t(secs));
}

}  // namespace detail

uint64_t DdsNode::NoteForeignSchema(const char* type, unsigned version) const {
  std::lock_guard<std::mutex> l(foreign_mu_);
  ++foreign_schema_;
  const std::pair<std::string, unsigned> key(type, version);
  bool seen = false;
  for (const auto& k : foreign_seen_) seen = seen || k == key;
  if (!seen) {
    foreign_seen_.push_back(key);
    std::fprintf(stderr, "[dds] dropping %s of schema %u for instrument %s (supported: %u; counted, logged once)\n", type, version,
                 cfg_.instrument.c_str(), static_cast<unsigned>(kSchemaVersion));
    std::fflush(stderr);
  }
  return foreign_schema_;
}

uint64_t DdsNode::foreign_schema_dropped() const {
  std::lock_guard<std::mutex> l(foreign_mu_);
  return foreign_schema_;
}

std::string NewId(const std::string& prefix) {
  static std::atomic<uint64_t> counter{0};
  char host[256] = {0};
  gethostname(host, sizeof(host) - 1);
  uint32_t h = 2166136261u;  // FNV-1a of the host name (keeps ids short and file-name safe)
  for (const char* c = host; *c; ++c) h = (h ^ static_cast<uint8_t>(*c)) * 16777619u;
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
  std::ostringstream os;
  os << prefix << "-" << std::hex << h << std::dec << "-" << getpid() << "-" << us << "-" << counter++;
  return os.str();
}

}  // namespace afm::transport
