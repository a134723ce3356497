// DDS endpoints of the networked instrument (Fast DDS 2.9, types generated from idl/afm.idl).
// One DdsNode per process: a participant on the configured domain, bound to the configured
// interfaces (UDPv4 only; default loopback), with typed writers and readers per topic.
//
// Configuration (environment, so every process of an instrument agrees):
//   AFM_DDS_DOMAIN      domain id, [0, 232]                         default 0
//   AFM_DDS_INTERFACES  comma-separated IPv4 addresses to bind,      default 127.0.0.1
//                       or "any" (all interfaces)
//   AFM_DDS_PEERS       comma-separated IPv4 addresses to send discovery to (unicast), optional
//   AFM_INSTRUMENT      instrument name carried by every message,    default "afm1"
//                       [A-Za-z0-9_-]{1,32}
//   AFM_DDS_IDENTITY    DDS Security: a folder made by `afm security init` (DIR/identities/NAME:
//                       key.pem, cert.pem, ca.pem, governance.p7s, permissions.p7s, crl.pem;
//                       permissions_ca.pem when the permissions CA is not the identity CA);
//                       unset: no security. With it the participant authenticates (PKI-DH),
//                       is checked against its signed permissions and encrypts (AES-GCM-GMAC).
// Topic names use only letters, digits, '_' and '/' (afm/job/submit): names every DDS
// implementation accepts (Cyclone DDS refuses '.' and '-').
// Topic QoS (Qos below): commands reliable + volatile; requests to afm-scan and their replies
// reliable + transient local, keep last 2048 / 1024 (a burst of 1000 kept whole; a request
// written before discovery matched, or a reply written before the requester's reader was
// matched, is delivered on match); state reliable + transient-local (a late joiner sees the
// latest state of every writer); large results reliable + asynchronous publishing.
#pragma once
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "afm/core/status.hpp"
#include "afmPubSubTypes.h"

namespace eprosima::fastdds::dds {
class DomainParticipant;
class Publisher;
class Subscriber;
class DataWriter;
class DataReader;
class Topic;
}  // namespace eprosima::fastdds::dds

namespace afm::transport {

// The version of idl/afm.idl every message carries in `schema`; receivers refuse other versions.
inline constexpr uint16_t kSchemaVersion = 4;

struct DdsConfig {
  int domain_id = 0;
  std::vector<std::string> interfaces = {"127.0.0.1"};  // empty: all interfaces
  std::vector<std::string> peers;
  std::string instrument = "afm1";
  std::string identity_dir;   // absolute; empty: no DDS Security
  std::string identity_name;  // its identity.json: the certificate's CN ("alice", "afm-scan")
  std::string identity_role;  // service, operator, user or reader
  // Reads the AFM_DDS_* / AFM_INSTRUMENT variables; refuses malformed values naming the variable.
  static Result<DdsConfig> FromEnv();
};

enum class Qos {
  kCommand,  // reliable, volatile, keep last 64 (writer) / 256 (reader)
  // Reliable, transient local, keep last kRequestDepth in writer and reader, asynchronous
  // publishing (samples over 64 KiB fragmented), heartbeats every 50 ms (a lost fragment is sent
  // again soon): a burst of up to kRequestDepth requests is kept whole while its one reader
  // (afm-scan's command loop, which takes every sample as it comes) catches up. Transient local:
  // a client may write its request at once after start; afm-scan's reader gets it when discovery
  // matches the two (the reader is transient local, so a requester's writer must be too - the
  // contract of docs/services.md). A restarted afm-scan receives each live client's kept requests
  // again: submission is idempotent by job_id, queries are answered again. Beyond that depth of untaken
  // samples the oldest is overwritten; its sender gets no answer and may send it again (submission
  // is idempotent). (KEEP_ALL is not used: Fast DDS 2.9's volatile KEEP_ALL writer, once full,
  // blocked each write for its max_blocking_time and still lost samples - tests/transport/
  // dds_history_test.cpp is the check.)
  kRequest,
  // Reliable, transient local, keep last kReplyDepth in writer and reader, asynchronous
  // publishing: a burst of replies (one JobAck per submit) is kept whole up to that depth; a
  // reader that falls further behind loses its oldest, and a stalled reader never blocks the
  // writer (a service). A reply written before the service's writer matched the requester's
  // reader (discovery of a client that just started) is delivered on match to a transient-local
  // reader; readers tell their replies by the correlation fields (job_id + client_id, request_id).
  kReply,
  // As kReply, keep last kListReplyDepth: replies that can be large (JobList: every job), so a
  // reader that joins late is sent at most that many of the latest.
  kListReply,
  kState,  // reliable, transient local, keep last 16
  kLarge,  // reliable, volatile, keep last 16, asynchronous publishing (fragmented samples)
};
inline constexpr int kRequestDepth = 2048;
inline constexpr int kReplyDepth = 1024;
inline constexpr int kListReplyDepth = 8;

// A topic: its name, its QoS and its message type T. Readers and writers are made from a
// Topic<T> of their own type, so a reader of the wrong type on a topic does not compile.
template <class T>
struct Topic {
  using Message = T;
  const char* name;
  Qos qos;
};
// The topics: the table of docs/services.md.
namespace topics {
inline constexpr Topic<msg::Heartbeat> kHeartbeat{"afm/heartbeat", Qos::kState};
inline constexpr Topic<msg::JobSubmit> kJobSubmit{"afm/job/submit", Qos::kRequest};
inline constexpr Topic<msg::JobAck> kJobAck{"afm/job/ack", Qos::kReply};
inline constexpr Topic<msg::JobCancel> kJobCancel{"afm/job/cancel", Qos::kRequest};
inline constexpr Topic<msg::JobStatus> kJobStatus{"afm/job/status", Qos::kState};
inline constexpr Topic<msg::ImageLine> kImageLine{"afm/job/image_line", Qos::kLarge};
inline constexpr Topic<msg::JobResult> kJobResult{"afm/job/result", Qos::kLarge};
inline constexpr Topic<msg::JobQuery> kJobQuery{"afm/job/query", Qos::kRequest};
inline constexpr Topic<msg::JobList> kJobList{"afm/job/list", Qos::kListReply};
inline constexpr Topic<msg::PlantRun> kPlantRun{"afm/plant/run", Qos::kCommand};
inline constexpr Topic<msg::PlantCancel> kPlantCancel{"afm/plant/cancel", Qos::kCommand};
inline constexpr Topic<msg::PlantRunStatus> kPlantRunStatus{"afm/plant/status", Qos::kCommand};
inline constexpr Topic<msg::ControllerArm> kControllerArm{"afm/controller/arm", Qos::kCommand};
inline constexpr Topic<msg::ControllerArmAck> kControllerArmAck{"afm/controller/arm_ack", Qos::kCommand};
inline constexpr Topic<msg::ControllerSelect> kControllerSelect{"afm/controller/select", Qos::kCommand};
inline constexpr Topic<msg::ControllerSelectAck> kControllerSelectAck{"afm/controller/select_ack", Qos::kCommand};
inline constexpr Topic<msg::TuneRequest> kTuneRequest{"afm/tuner/request", Qos::kCommand};
inline constexpr Topic<msg::TuneResult> kTuneResult{"afm/tuner/result", Qos::kLarge};
}  // namespace topics

// Partitions (DDS Security only; docs/services.md "Security", "Job ownership"). Without an
// identity every endpoint is in the default partition. With one, a client's requests (JobSubmit,
// JobCancel, JobQuery) are written in the partition "<role>/<name>" (user/alice, operator/olga,
// reader/rita) and its replies (JobAck, JobList, JobResult, ImageLine) read in "to/<name>"; the
// permissions allow each identity exactly these, so the partition a request came in names its
// authenticated sender. afm-scan reads requests in user/*, operator/*, reader/* and writes each
// reply in to/<requester> or to/<owner> (DdsNode::MakeWriterTo). Other topics: the default one.
bool IsRequestTopic(const std::string& name);
bool IsOwnedReplyTopic(const std::string& name);
inline constexpr const char* kReplyPartitionPrefix = "to/";

// Who sent a sample: the partition of its writer ("user/alice"; empty: the default partition or
// a writer not discovered), split into role and name by Requester.
struct Requester {
  std::string role;  // "user", "operator", "reader"; empty: no identity (plain instrument)
  std::string name;
  static Requester FromPartition(const std::string& partition);
  bool operator_role() const { return role == "operator"; }
};

// The generated PubSubType of a generated message type.
template <class T>
struct PubSubOf;
#define AFM_DDS_TYPE(T)                      \
  template <>                                \
  struct PubSubOf<afm::msg::T> {             \
    using type = afm::msg::T##PubSubType;    \
    static constexpr const char* kName = #T; \
  };
AFM_DDS_TYPE(Heartbeat)
AFM_DDS_TYPE(JobSubmit)
AFM_DDS_TYPE(JobAck)
AFM_DDS_TYPE(JobCancel)
AFM_DDS_TYPE(JobStatus)
AFM_DDS_TYPE(ImageLine)
AFM_DDS_TYPE(JobResult)
AFM_DDS_TYPE(JobQuery)
AFM_DDS_TYPE(JobList)
AFM_DDS_TYPE(PlantRun)
AFM_DDS_TYPE(PlantCancel)
AFM_DDS_TYPE(PlantRunStatus)
AFM_DDS_TYPE(ControllerArm)
AFM_DDS_TYPE(ControllerArmAck)
AFM_DDS_TYPE(ControllerSelect)
AFM_DDS_TYPE(ControllerSelectAck)
AFM_DDS_TYPE(TuneRequest)
AFM_DDS_TYPE(TuneResult)
#undef AFM_DDS_TYPE

namespace detail {
bool WriteRaw(eprosima::fastdds::dds::DataWriter* w, void* data);
// Takes the next valid sample into data; false when none is available.
bool TakeRaw(eprosima::fastdds::dds::DataReader* r, void* data);
// As TakeRaw; *writer_guid: the sample's writer (16 bytes as text).
bool TakeRawFrom(eprosima::fastdds::dds::DataReader* r, void* data, std::string* writer_guid);
int WriterMatched(eprosima::fastdds::dds::DataWriter* w);
bool WaitAcked(eprosima::fastdds::dds::DataWriter* w, std::chrono::milliseconds timeout);
int ReaderMatched(eprosima::fastdds::dds::DataReader* r);
bool WaitReaderData(eprosima::fastdds::dds::DataReader* r, std::chrono::milliseconds timeout);
}  // namespace detail

template <class T>
class Writer {
 public:
  Writer() = default;
  explicit Writer(eprosima::fastdds::dds::DataWriter* w) : w_(w) {}
  // Sends one sample; false when the middleware refused it.
  bool Write(const T& v) const { return w_ != nullptr && detail::WriteRaw(w_, const_cast<T*>(&v)); }
  int matched() const { return w_ ? detail::WriterMatched(w_) : 0; }
  bool valid() const { return w_ != nullptr; }
  // Reliable writer: waits until every matched reader acknowledged what was written (a client
  // about to exit: its request has reached the service). False at timeout.
  bool WaitAcked(std::chrono::milliseconds timeout) const { return w_ != nullptr && detail::WaitAcked(w_, timeout); }

 private:
  eprosima::fastdds::dds::DataWriter* w_ = nullptr;
};

class DdsNode;

template <class T>
class Reader {
 public:
  Reader() = default;
  explicit Reader(eprosima::fastdds::dds::DataReader* r, const DdsNode* n = nullptr) : r_(r), n_(n) {}
  bool Take(T* v) const { return r_ != nullptr && detail::TakeRaw(r_, v); }
  // As Take; *from: the partition its writer was discovered in (see "Partitions").
  bool Take(T* v, Requester* from) const;
  // Waits up to timeout for data to arrive (does not take it).
  bool Wait(std::chrono::milliseconds timeout) const { return r_ != nullptr && detail::WaitReaderData(r_, timeout); }
  int matched() const { return r_ ? detail::ReaderMatched(r_) : 0; }
  bool valid() const { return r_ != nullptr; }

 private:
  eprosima::fastdds::dds::DataReader* r_ = nullptr;
  const DdsNode* n_ = nullptr;
};

class DdsNode {
 public:
  // Creates the participant (name: the process's role, e.g. "afm-scan").
  static Result<std::unique_ptr<DdsNode>> Create(const DdsConfig& cfg, const std::string& name);
  ~DdsNode();
  DdsNode(const DdsNode&) = delete;
  DdsNode& operator=(const DdsNode&) = delete;

  // A writer or reader in the partition "Partitions" above gives this node for the topic.
  template <class T>
  Result<Writer<T>> MakeWriter(const Topic<T>& t) {
    return MakeWriterIn(t, WriterPartitions(t.name));
  }
  // afm-scan's reply to one identity: a writer in "to/<name>" (secure), else MakeWriter.
  template <class T>
  Result<Writer<T>> MakeWriterTo(const Topic<T>& t, const std::string& name) {
    if (!secure()) return MakeWriter(t);
    return MakeWriterIn(t, {kReplyPartitionPrefix + name});
  }
  template <class T>
  Result<Reader<T>> MakeReader(const Topic<T>& t) {
    std::lock_guard<std::mutex> l(make_mu_);
    auto* topic = GetTopic<T>(t.name);
    if (topic == nullptr) return Status::Internal(std::string("dds: cannot create topic ") + t.name + Denied());
    auto* r = CreateReader(topic, t.qos, ReaderPartitions(t.name));
    if (r == nullptr) return Status::Internal(std::string("dds: cannot create a reader on ") + t.name + Denied());
    return Reader<T>(r, this);
  }
  // The partition of a discovered remote writer (by its GUID as TakeRawFrom gives it); empty
  // when it is in the default partition or not known.
  std::string PartitionOfWriter(const std::string& guid) const;
  // DDS Security: the names (e.g. "afm-scan@lab") of remote secure participants discovered at
  // least older_than_s ago whose authentication handshake has neither completed nor failed.
  // Fast DDS 2.9.1 can lose a handshake's state for good (its resend timer races the processing
  // of the handshake: SecurityManager::resend_handshake_message_token puts back an empty state
  // it took while another thread held the real one), and only a new participant (a new GUID)
  // authenticates again: clients make a new node (cli Client::Renew), services restart
  // (services/common/service.hpp). Empty on a plain node.
  std::vector<std::string> StuckHandshakes(double older_than_s) const;
  // Whether a participant of that name is discovered and (on a secure node) authenticated.
  bool PeerReady(const std::string& participant_name) const;
  const DdsConfig& config() const { return cfg_; }
  bool secure() const { return !cfg_.identity_dir.empty(); }
  const std::string& instrument() const { return cfg_.instrument; }

  // A message of another schema version for this node's instrument: counted, and the first one
  // of each (type, version) logged to stderr. Returns the count of such messages so far.
  uint64_t NoteForeignSchema(const char* type, unsigned version) const;
  uint64_t foreign_schema_dropped() const;

 private:
  DdsNode() = default;
  template <class T>
  Result<Writer<T>> MakeWriterIn(const Topic<T>& t, const std::vector<std::string>& partitions) {
    std::lock_guard<std::mutex> l(make_mu_);
    auto* topic = GetTopic<T>(t.name);
    if (topic == nullptr) return Status::Internal(std::string("dds: cannot create topic ") + t.name + Denied());
    auto* w = CreateWriter(topic, t.qos, partitions);
    if (w == nullptr) return Status::Internal(std::string("dds: cannot create a writer on ") + t.name + Denied());
    return Writer<T>(w);
  }
  std::vector<std::string> WriterPartitions(const std::string& topic) const;
  std::vector<std::string> ReaderPartitions(const std::string& topic) const;
  std::string Denied() const { return secure() ? " (not permitted by the permissions of " + cfg_.identity_dir + "?)" : ""; }
  template <class T>
  eprosima::fastdds::dds::Topic* GetTopic(const char* name) {
    using P = typename PubSubOf<T>::type;
    return GetTopicRaw(name, PubSubOf<T>::kName, [] { return static_cast<void*>(new P()); });
  }
  eprosima::fastdds::dds::Topic* GetTopicRaw(const char* name, const char* type, void* (*make_type)());
  eprosima::fastdds::dds::DataWriter* CreateWriter(eprosima::fastdds::dds::Topic* t, Qos q, const std::vector<std::string>& partitions);
  eprosima::fastdds::dds::DataReader* CreateReader(eprosima::fastdds::dds::Topic* t, Qos q, const std::vector<std::string>& partitions);
  eprosima::fastdds::dds::Publisher* PublisherIn(const std::vector<std::string>& partitions);
  eprosima::fastdds::dds::Subscriber* SubscriberIn(const std::vector<std::string>& partitions);
  class Discovery;  // the participant's listener: remote writers' partitions

  DdsConfig cfg_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::vector<std::pair<std::string, eprosima::fastdds::dds::Topic*>> topics_;
  std::vector<std::pair<std::string, eprosima::fastdds::dds::Publisher*>> publishers_;    // by partitions
  std::vector<std::pair<std::string, eprosima::fastdds::dds::Subscriber*>> subscribers_;  // by partitions
  std::unique_ptr<Discovery> discovery_;
  mutable std::mutex make_mu_;                              // entity creation (the command loop and a worker may create writers)
  std::vector<std::pair<std::string, std::string>> types_;  // short name -> registered name
  mutable std::mutex foreign_mu_;
  mutable uint64_t foreign_schema_ = 0;
  mutable std::vector<std::pair<std::string, unsigned>> foreign_seen_;  // (type, version) logged
};

template <class T>
bool Reader<T>::Take(T* v, Requester* from) const {
  std::string guid;
  if (r_ == nullptr || !detail::TakeRawFrom(r_, v, &guid)) return false;
  *from = Requester::FromPartition(n_ != nullptr ? n_->PartitionOfWriter(guid) : std::string());
  return true;
}

// A message is for this node's instrument and of the schema it understands. One for this
// instrument of another schema is dropped and counted (DdsNode::NoteForeignSchema); a receiver
// that must answer a refusal (afm-scan for JobSubmit) checks SchemaOk first.
template <class T>
bool SchemaOk(const T& m) {
  return m.schema() == kSchemaVersion;
}
template <class T>
bool ForMe(const DdsNode& n, const T& m) {
  if (m.instrument() != n.instrument()) return false;
  if (SchemaOk(m)) return true;
  n.NoteForeignSchema(PubSubOf<T>::kName, m.schema());
  return false;
}

// A message of type T with its header filled for this node: schema (kSchemaVersion) and
// instrument. Every message sent by the services and the CLI starts here.
template <class T>
T NewMessage(const std::string& instrument) {
  T m;
  m.schema(kSchemaVersion);
  m.instrument(instrument);
  return m;
}
template <class T>
T NewMessage(const DdsNode& n) {
  return NewMessage<T>(n.instrument());
}

// True once every endpoint (Reader or Writer) has a matched peer, polling every poll_s for at
// most timeout_s; false when time runs out or stop() returns true first.
template <class Stop, class... E>
bool WaitMatched(double timeout_s, double poll_s, Stop stop, const E&... e) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto limit = std::chrono::duration<double>(timeout_s);
  for (;;) {
    if (((e.matched() > 0) && ...)) return true;
    if (stop() || std::chrono::steady_clock::now() - t0 >= limit) return false;
    std::this_thread::sleep_for(std::chrono::duration<double>(poll_s));
  }
}

// A fresh id: prefix-<host hash>-<pid>-<microseconds>-<counter> (file-name safe, < 64 chars).
std::string NewId(const std::string& prefix);

}  // namespace afm::transport
