#include "afm/transport/shm.hpp"

#include "afm/core/realtime.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <optional>

#include "iceoryx_posh/popo/publisher.hpp"
#include "iceoryx_posh/popo/subscriber.hpp"
#include "iceoryx_posh/popo/wait_set.hpp"
#include "iceoryx_posh/runtime/posh_runtime.hpp"

namespace afm::transport {

namespace {

iox::capro::ServiceDescription Service(const std::string& instrument, const char* event) {
  return iox::capro::ServiceDescription{iox::capro::IdString_t(iox::cxx::TruncateToCapacity, "AFM"),
                                        iox::capro::IdString_t(iox::cxx::TruncateToCapacity, instrument.c_str()),
                                        iox::capro::IdString_t(iox::cxx::TruncateToCapacity, event)};
}

int64_t NowNs() noexcept {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

bool g_shm_initialised = false;

}  // namespace

bool RoudiRunning() {
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof(addr.sun_path), "/tmp/%s", iox::roudi::IPC_CHANNEL_ROUDI_NAME);
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  return ok;
}

Status InitShm(const std::string& app_name) {
  if (g_shm_initialised) return Status::Ok();
  if (!RoudiRunning())
    return Status::Unavailable(
        "shared memory: RouDi is not running (start the instrument with `afm up`, or "
        "`iox-roudi -c deploy/roudi.toml`)");
  iox::runtime::PoshRuntime::initRuntime(iox::RuntimeName_t(iox::cxx::TruncateToCapacity, app_name.c_str()));
  g_shm_initialised = true;
  return Status::Ok();
}

Result<ClockMode> ParseClockMode(const std::string& s) {
  if (s == "lockstep") return ClockMode::kLockstep;
  if (s == "realtime") return ClockMode::kRealtime;
  return Status::InvalidArgument("mode: '" + s + "' (allowed: lockstep, realtime)");
}

// ---------------------------------------------------------------------------------------------
struct ShmPlantLink::Impl {
  iox::popo::Publisher<frames::SensorFrame> pub;
  iox::popo::Subscriber<frames::ActuatorFrame> sub;
  Impl(const std::string& inst, const iox::popo::PublisherOptions& po, const iox::popo::SubscriberOptions& so)
      : pub(Service(inst, "SensorFrame"), po), sub(Service(inst, "ActuatorFrame"), so) {}
};

Result<std::unique_ptr<ShmPlantLink>> ShmPlantLink::Create(const std::string& instrument, const PlantLinkOptions& o) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmPlantLink> l(new ShmPlantLink());
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 256;
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  l->impl_ = std::make_unique<Impl>(instrument, po, so);
  l->Rearm(o);
  return l;
}

ShmPlantLink::~ShmPlantLink() = default;

void ShmPlantLink::Rearm(const PlantLinkOptions& o) {
  o_ = o;
  lost_ = false;
  overruns_ = stale_ = consecutive_missing_ = miss_debt_ = sent_ = answered_at_ = 0;
  answered_ns_ = lost_ns_ = 0;
  progress_.store(0, std::memory_order_relaxed);
  // Drop answers of an earlier run.
  while (!impl_->sub.take().has_error()) {}
}

bool ShmPlantLink::controller_present() const { return impl_->pub.hasSubscribers(); }

std::string ShmPlantLink::lost_reason() const {
  if (!lost_) return {};
  if (o_.mode == ClockMode::kLockstep)
    return "controller silent: no answer within " + std::to_string(o_.lockstep_timeout_s) + " s (lockstep); Z retracted";
  if (consecutive_missing_ >= o_.silence_samples)
    return "controller silent: " + std::to_string(o_.silence_samples) + " consecutive samples without an answer (real time); Z retracted";
  return "controller intermittent: fewer than 80 % of the samples answered, the miss debt reached " +
         std::to_string(4ull * o_.silence_samples) + " (real time); Z retracted";
}

bool ShmPlantLink::Send(const frames::SensorFrame& f) noexcept {
  if (lost_) return false;
  // Real time: the plant's steps are paced (services/plant), so a frame leaves as its sample ends.
  expected_seq_ = f.seq;
  send_ns_ = NowNs();
  ++sent_;
  progress_.store(sent_, std::memory_order_relaxed);
  return !impl_->pub.publishCopyOf(f).has_error();
}

bool ShmPlantLink::Receive(frames::ActuatorFrame* a) noexcept {
  if (lost_) return false;
  const int64_t budget_ns = o_.mode == ClockMode::kRealtime ? static_cast<int64_t>(o_.answer_budget * o_.sample_period_s * 1e9)
                                                            : static_cast<int64_t>(o_.lockstep_timeout_s * 1e9);
  uint32_t spins = 0;
  for (;;) {
    auto r = impl_->sub.take();
    if (!r.has_error()) {
      const frames::ActuatorFrame& got = *r.value().get();
      if (got.seq == expected_seq_) {
        *a = got;
        consecutive_missing_ = 0;
        if (miss_debt_ > 0) --miss_debt_;
        answered_at_ = sent_;
        answered_ns_ = NowNs();
        return true;
      }
      ++stale_;  // a late answer to an earlier frame
      continue;
    }
    // Busy-poll (a wait-set wake-up costs more than a sample period); after a while yield the
    // core, so that an oversubscribed machine still makes progress. A SCHED_FIFO loop thread
    // yields at once (afm/core/realtime.hpp: the controller may share its CPU).
    if (InRealtimeThread()) {
      sched_yield();
      if (NowNs() - send_ns_ > budget_ns) break;
      continue;
    }
    if ((++spins & 63u) == 0) {
      if (NowNs() - send_ns_ > budget_ns) break;
      if (spins > 2048) sched_yield();
    }
  }
  if (o_.mode == ClockMode::kRealtime) {
    ++overruns_;
    ++consecutive_missing_;
    miss_debt_ += 4;
    if (miss_debt_ >= 4ull * o_.silence_samples) lost_ = true;
  } else {
    lost_ = true;
  }
  if (lost_) lost_ns_ = NowNs();
  return false;
}

// ---------------------------------------------------------------------------------------------
struct ShmControllerPort::Impl {
  iox::popo::Subscriber<frames::SensorFrame> sub;
  iox::popo::Publisher<frames::ActuatorFrame> pub;
  iox::popo::WaitSet<> ws;
  Impl(const std::string& inst, const iox::popo::SubscriberOptions& so, const iox::popo::PublisherOptions& po)
      : sub(Service(inst, "SensorFrame"), so), pub(Service(inst, "ActuatorFrame"), po) {}
};

Result<std::unique_ptr<ShmControllerPort>> ShmControllerPort::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmControllerPort> p(new ShmControllerPort());
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 256;
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  iox::popo::PublisherOptions po;
  p->impl_ = std::make_unique<Impl>(instrument, so, po);
  if (p->impl_->ws.attachState(p->impl_->sub, iox::popo::SubscriberState::HAS_DATA).has_error())
    return Status::Internal("shared memory: cannot attach the frame subscriber to a wait set");
  return p;
}

ShmControllerPort::~ShmControllerPort() = default;

bool ShmControllerPort::TakeFrame(frames::SensorFrame* f) noexcept {
  auto r = impl_->sub.take();
  if (r.has_error()) return false;
  *f = *r.value().get();
  return true;
}

bool ShmControllerPort::Answer(const frames::ActuatorFrame& a) noexcept { return !impl_->pub.publishCopyOf(a).has_error(); }

void ShmControllerPort::WaitFrame(int timeout_ms) { (void)impl_->ws.timedWait(iox::units::Duration::fromMilliseconds(timeout_ms)); }

// ---------------------------------------------------------------------------------------------
struct ShmRecordPublisher::Impl {
  iox::popo::Publisher<frames::RecordBlock> pub;
  iox::popo::Subscriber<frames::RecordCredit> credit;
  iox::popo::WaitSet<> ws;  // lockstep: sleeps on credit
  std::optional<iox::popo::Sample<frames::RecordBlock>> sample;
  Impl(const std::string& inst, const iox::popo::PublisherOptions& po, const iox::popo::SubscriberOptions& so)
      : pub(Service(inst, "RecordBlock"), po), credit(Service(inst, "RecordCredit"), so) {}
};

Result<std::unique_ptr<ShmRecordPublisher>> ShmRecordPublisher::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmRecordPublisher> p(new ShmRecordPublisher());
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;  // never blocks: credit bounds the lag
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 16;  // credits are cumulative: the newest is enough
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  p->impl_ = std::make_unique<Impl>(instrument, po, so);
  if (p->impl_->ws.attachState(p->impl_->credit, iox::popo::SubscriberState::HAS_DATA).has_error())
    return Status::Internal("shared memory: cannot attach the record credit subscriber to a wait set");
  return p;
}

ShmRecordPublisher::~ShmRecordPublisher() = default;

bool ShmRecordPublisher::recorder_present() const { return impl_->pub.hasSubscribers(); }

void ShmRecordPublisher::SetRun(const std::string& run_id, ClockMode mode, double record_timeout_s, std::atomic<bool>* stop) {
  std::memset(run_id_, 0, sizeof(run_id_));
  std::strncpy(run_id_, run_id.c_str(), sizeof(run_id_) - 1);
  block_seq_ = 0;
  first_ = true;
  mode_ = mode;
  record_timeout_ns_ = static_cast<int64_t>(std::max(record_timeout_s, 1e-3) * 1e9);
  stop_ = stop;
  stalled_ = cut_ = false;
  stalled_samples_ = stalled_blocks_ = 0;
  taken_ = published_samples_ = 0;
  std::memset(cum_, 0, sizeof(cum_));
}

std::string ShmRecordPublisher::stall_reason() const {
  if (!stalled_) return {};
  return "record consumer stalled: " + std::to_string(stalled_samples_) + " samples in " + std::to_string(stalled_blocks_) +
         " blocks not taken (limit " + std::to_string(frames::kRecordLagSamples) + " samples" +
         (mode_ == ClockMode::kLockstep ? ", after waiting " + std::to_string(record_timeout_ns_ / 1000000) + " ms for credit"
                                        : std::string()) +
         "); Z retracted";
}

void ShmRecordPublisher::TakeCredits() noexcept {
  for (;;) {
    auto c = impl_->credit.take();
    if (c.has_error()) return;
    if (std::strncmp(c.value()->run_id, run_id_, sizeof(run_id_)) == 0 && c.value()->taken > taken_ && c.value()->taken <= block_seq_)
      taken_ = c.value()->taken;
  }
}

bool ShmRecordPublisher::CreditAllows(uint32_t count) noexcept {
  if (stalled_) return false;
  if (!impl_->pub.hasSubscribers()) return true;
  int64_t t0 = 0;
  for (;;) {
    TakeCredits();
    const uint64_t blocks = block_seq_ - taken_;  // published, not taken
    const uint64_t waiting = published_samples_ - (taken_ > 0 ? cum_[(taken_ - 1) % 64] : 0) + count;
    if (blocks < frames::kRecordLagBlocks && waiting <= frames::kRecordLagSamples) return true;
    if (mode_ == ClockMode::kLockstep) {
      const int64_t now = NowNs();
      if (t0 == 0) t0 = now;
      if (now - t0 < record_timeout_ns_) {
        (void)impl_->ws.timedWait(iox::units::Duration::fromMilliseconds(1));
        continue;
      }
    }
    stalled_ = true;
    stalled_samples_ = waiting;
    stalled_blocks_ = blocks + 1;
    if (stop_ != nullptr) stop_->store(true);
    return false;
  }
}

loop::SampleSink* ShmRecordPublisher::BeginRaster(const loop::RasterStart& rs) {
  rs_ = rs;
  block_seq_ = 0;
  first_ = true;
  taken_ = published_samples_ = 0;
  block_ = nullptr;
  impl_->sample.reset();
  // The first block goes out now (0 samples): its header carries the calibration a planner needs.
  if (StartBlock()) Flush(false);
  return this;
}

void ShmRecordPublisher::FlushPartial() noexcept {
  if (block_ != nullptr && block_->count > 0) Flush(false);
}

bool ShmRecordPublisher::StartBlock() noexcept {
  auto r = impl_->pub.loan();
  if (r.has_error()) {
    ++loan_failures_;
    return false;
  }
  impl_->sample.emplace(std::move(r.value()));
  block_ = impl_->sample->get();
  block_->block_seq = block_seq_;
  std::memcpy(block_->run_id, run_id_, sizeof(run_id_));
  block_->flags = first_ ? frames::kBlockFirst : 0u;
  block_->count = 0;
  block_->vz_ref_V = rs_.vz_ref_V;
  block_->z_ref_m = rs_.z_ref_m;
  block_->k_zp_m_per_V = rs_.k_zp_m_per_V;
  block_->sample_period_s = rs_.sample_period_s;
  block_->k_xy_m_per_V = rs_.cal.k_xy_m_per_V;
  block_->setpoint_V = rs_.cal.setpoint_V;
  block_->e_rms0_V = rs_.cal.e_rms0_V;
  block_->n_epp_V = rs_.cal.n_epp_V;
  block_->dc_gain_V_per_V = rs_.cal.dc_gain_V_per_V;
  return true;
}

void ShmRecordPublisher::OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a, const physics::PlantOutput& o) noexcept {
  if (block_ == nullptr && !StartBlock()) return;
  frames::RecordSample& s = block_->samples[block_->count++];
  s.sensor = f;
  s.actuator = a;
  s.force_N = o.force_N;
  s.height_m = o.height_m;
  s.deflection_m = o.deflection_m;
  s.in_contact = o.in_contact ? 1u : 0u;
  s.plan_seq = plans_ != nullptr ? plans_->current_seq() : frames::kNoPlan;
  if (block_->count == frames::kRecordBlockSamples) Flush(false);
}

void ShmRecordPublisher::Flush(bool last) noexcept {
  if (block_ == nullptr && (!last || !StartBlock())) return;
  if (last) block_->flags |= frames::kBlockLast | (cut_ || stalled_ ? frames::kBlockCut : 0u);
  // A stalled recorder: the block still goes out (publishing never blocks), the run is stopped.
  (void)CreditAllows(block_->count);
  published_samples_ += block_->count;
  cum_[block_seq_ % 64] = published_samples_;
  impl_->sample->publish();
  impl_->sample.reset();
  block_ = nullptr;
  first_ = false;
  ++block_seq_;
}

void ShmRecordPublisher::EndRaster(bool complete) {
  cut_ = !complete;
  Flush(true);
}

// ---------------------------------------------------------------------------------------------
struct ShmRecordSubscriber::Impl {
  iox::popo::Subscriber<frames::RecordBlock> sub;
  iox::popo::Publisher<frames::RecordCredit> credit;
  iox::popo::WaitSet<> ws;
  Impl(const std::string& inst, const iox::popo::SubscriberOptions& so, const iox::popo::PublisherOptions& po)
      : sub(Service(inst, "RecordBlock"), so), credit(Service(inst, "RecordCredit"), po) {}
};

Result<std::unique_ptr<ShmRecordSubscriber>> ShmRecordSubscriber::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmRecordSubscriber> s(new ShmRecordSubscriber());
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 64;  // > kRecordLagBlocks: the plant's credit window keeps the run's blocks from overflowing
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;
  s->impl_ = std::make_unique<Impl>(instrument, so, po);
  if (s->impl_->ws.attachState(s->impl_->sub, iox::popo::SubscriberState::HAS_DATA).has_error())
    return Status::Internal("shared memory: cannot attach the record subscriber to a wait set");
  return s;
}

ShmRecordSubscriber::~ShmRecordSubscriber() = default;

bool ShmRecordSubscriber::Take(frames::RecordBlock* out, int timeout_ms) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    auto r = impl_->sub.take();
    if (!r.has_error()) {
      std::memcpy(out, r.value().get(), sizeof(frames::RecordBlock));
      frames::RecordCredit c{};
      c.taken = out->block_seq + 1;
      std::memcpy(c.run_id, out->run_id, sizeof(c.run_id));
      c.run_id[sizeof(c.run_id) - 1] = '\0';
      (void)impl_->credit.publishCopyOf(c);
      return true;
    }
    if (attempt == 0) (void)impl_->ws.timedWait(iox::units::Duration::fromMilliseconds(timeout_ms));
  }
  return false;
}

// ---------------------------------------------------------------------------------------------
struct ShmPlanPublisher::Impl {
  iox::popo::Publisher<frames::LinePlan> pub;
  explicit Impl(const std::string& inst, const iox::popo::PublisherOptions& po) : pub(Service(inst, "LinePlan"), po) {}
};

Result<std::unique_ptr<ShmPlanPublisher>> ShmPlanPublisher::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmPlanPublisher> p(new ShmPlanPublisher());
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;
  p->impl_ = std::make_unique<Impl>(instrument, po);
  return p;
}

ShmPlanPublisher::~ShmPlanPublisher() = default;

bool ShmPlanPublisher::Publish(const frames::LinePlan& p) noexcept { return !impl_->pub.publishCopyOf(p).has_error(); }

bool ShmPlanPublisher::plant_present() const { return impl_->pub.hasSubscribers(); }

struct ShmPlanSubscriber::Impl {
  iox::popo::Subscriber<frames::LinePlan> sub;
  explicit Impl(const std::string& inst, const iox::popo::SubscriberOptions& so) : sub(Service(inst, "LinePlan"), so) {}
};

Result<std::unique_ptr<ShmPlanSubscriber>> ShmPlanSubscriber::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmPlanSubscriber> s(new ShmPlanSubscriber());
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 256;  // > kPlanWindow: the sender's window keeps the queue from overflowing
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  s->impl_ = std::make_unique<Impl>(instrument, so);
  return s;
}

ShmPlanSubscriber::~ShmPlanSubscriber() = default;

void ShmPlanSubscriber::Rearm(const std::string& run_id, ClockMode mode, double lockstep_timeout_s, uint64_t silence_samples,
                              ShmRecordPublisher* flush) {
  std::memset(run_id_, 0, sizeof(run_id_));
  std::strncpy(run_id_, run_id.c_str(), sizeof(run_id_) - 1);
  mode_ = mode;
  timeout_ns_ = static_cast<int64_t>(lockstep_timeout_s * 1e9);
  silence_ = silence_samples;
  none_ = expected_ = 0;
  current_ = frames::kNoPlan;
  flush_ = flush;
  loss_ = LossInfo{};
}

loop::PlanSource::Poll ShmPlanSubscriber::Take(frames::LinePlan* plan) noexcept {
  int64_t t0 = 0;
  uint32_t spins = 0;
  for (;;) {
    auto r = impl_->sub.take();
    if (!r.has_error()) {
      const frames::LinePlan& p = *r.value().get();
      if (std::strncmp(p.run_id, run_id_, sizeof(run_id_)) != 0) continue;  // another run's plans
      if (p.sequence != expected_) {
        loss_.kind = LossKind::kGap;
        loss_.expected = expected_;
        loss_.got = p.sequence;
        return Poll::kLost;
      }
      *plan = p;
      ++expected_;
      none_ = 0;
      current_ = static_cast<uint32_t>(p.sequence);
      return Poll::kPlan;
    }
    if (spins == 0 && none_ == 0 && flush_ != nullptr) flush_->FlushPartial();
    if (mode_ == ClockMode::kRealtime) {
      if (++none_ > silence_) {
        loss_.kind = LossKind::kSilence;
        loss_.samples = silence_;
        return Poll::kLost;
      }
      return Poll::kNone;
    }
    if (t0 == 0) t0 = NowNs();
    if ((++spins & 63u) == 0) {
      if (NowNs() - t0 > timeout_ns_) {
        loss_.kind = LossKind::kTimeout;
        loss_.timeout_ms = timeout_ns_ / 1000000;
        return Poll::kLost;
      }
      if (spins > 2048) sched_yield();
    }
  }
}

// ---------------------------------------------------------------------------------------------
struct ShmInjectionPublisher::Impl {
  iox::popo::Publisher<frames::InjectionBlock> pub;
  iox::popo::Subscriber<frames::InjectionCredit> credit;
  Impl(const std::string& inst, const iox::popo::PublisherOptions& po, const iox::popo::SubscriberOptions& so)
      : pub(Service(inst, "InjectionBlock"), po), credit(Service(inst, "InjectionCredit"), so) {}
};

Result<std::unique_ptr<ShmInjectionPublisher>> ShmInjectionPublisher::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmInjectionPublisher> p(new ShmInjectionPublisher());
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 64;
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  p->impl_ = std::make_unique<Impl>(instrument, po, so);
  return p;
}

ShmInjectionPublisher::~ShmInjectionPublisher() = default;

bool ShmInjectionPublisher::Stream(const std::string& run_id, const std::vector<double>& r, const std::atomic<bool>* stop,
                                   double stall_timeout_s) {
  const uint64_t n_blocks = (r.size() + frames::kInjectionBlockSamples - 1) / frames::kInjectionBlockSamples;
  uint64_t sent = 0, consumed = 0;
  int64_t t_progress = NowNs();
  while (sent < std::max<uint64_t>(n_blocks, 1)) {
    if (stop != nullptr && stop->load()) return false;
    for (;;) {  // credits of this run
      auto c = impl_->credit.take();
      if (c.has_error()) break;
      if (std::strncmp(c.value()->run_id, run_id.c_str(), sizeof(c.value()->run_id)) == 0 && c.value()->consumed > consumed) {
        consumed = c.value()->consumed;
        t_progress = NowNs();
      }
    }
    if (sent >= consumed + kInjectionWindow) {
      if (NowNs() - t_progress > static_cast<int64_t>(stall_timeout_s * 1e9)) return false;
      usleep(200);
      continue;
    }
    frames::InjectionBlock b{};
    b.sequence = sent;
    std::strncpy(b.run_id, run_id.c_str(), sizeof(b.run_id) - 1);
    const size_t i0 = static_cast<size_t>(sent) * frames::kInjectionBlockSamples;
    b.count = static_cast<uint32_t>(std::min<size_t>(frames::kInjectionBlockSamples, r.size() > i0 ? r.size() - i0 : 0));
    for (uint32_t k = 0; k < b.count; ++k) b.r_V[k] = r[i0 + k];
    b.flags = sent + 1 >= n_blocks ? frames::kInjectionLast : 0u;
    if (impl_->pub.publishCopyOf(b).has_error()) return false;
    ++sent;
  }
  return true;
}

struct ShmInjectionSubscriber::Impl {
  iox::popo::Subscriber<frames::InjectionBlock> sub;
  iox::popo::Publisher<frames::InjectionCredit> credit;
  Impl(const std::string& inst, const iox::popo::SubscriberOptions& so, const iox::popo::PublisherOptions& po)
      : sub(Service(inst, "InjectionBlock"), so), credit(Service(inst, "InjectionCredit"), po) {}
};

Result<std::unique_ptr<ShmInjectionSubscriber>> ShmInjectionSubscriber::Create(const std::string& instrument) {
  if (!g_shm_initialised) return Status::FailedPrecondition("shared memory: InitShm first");
  std::unique_ptr<ShmInjectionSubscriber> s(new ShmInjectionSubscriber());
  iox::popo::SubscriberOptions so;
  so.queueCapacity = 32;  // > kInjectionWindow: the sender's window keeps it from overflowing
  so.queueFullPolicy = iox::popo::QueueFullPolicy::DISCARD_OLDEST_DATA;
  iox::popo::PublisherOptions po;
  po.subscriberTooSlowPolicy = iox::popo::ConsumerTooSlowPolicy::DISCARD_OLDEST_DATA;
  s->impl_ = std::make_unique<Impl>(instrument, so, po);
  return s;
}

ShmInjectionSubscriber::~ShmInjectionSubscriber() = default;

void ShmInjectionSubscriber::Rearm(const std::string& run_id, ClockMode mode, double lockstep_timeout_s, uint64_t silence_samples) {
  std::memset(run_id_, 0, sizeof(run_id_));
  std::strncpy(run_id_, run_id.c_str(), sizeof(run_id_) - 1);
  mode_ = mode;
  timeout_ns_ = static_cast<int64_t>(lockstep_timeout_s * 1e9);
  silence_ = silence_samples;
  missing_ = late_ = expected_ = 0;
  idx_ = 0;
  have_ = ended_ = false;
  loss_ = LossInfo{};
}

bool ShmInjectionSubscriber::TakeBlock() noexcept {
  for (;;) {
    auto r = impl_->sub.take();
    if (r.has_error()) return false;
    const frames::InjectionBlock& b = *r.value().get();
    if (std::strncmp(b.run_id, run_id_, sizeof(run_id_)) != 0) continue;  // another run's blocks
    if (b.sequence != expected_) {
      loss_.kind = LossKind::kGap;
      loss_.expected = expected_;
      loss_.got = b.sequence;
      ended_ = true;
      return false;
    }
    std::memcpy(&block_, &b, sizeof(block_));
    ++expected_;
    idx_ = 0;
    have_ = true;
    frames::InjectionCredit c{};
    c.consumed = expected_;
    std::memcpy(c.run_id, run_id_, sizeof(run_id_));
    (void)impl_->credit.publishCopyOf(c);
    return true;
  }
}

bool ShmInjectionSubscriber::Next(double* r_V) noexcept {
  *r_V = 0.0;
  if (loss_.lost()) return false;
  if (have_ && idx_ < block_.count) {
    *r_V = block_.r_V[idx_++];
    return true;
  }
  if (have_ && (block_.flags & frames::kInjectionLast)) return true;  // the waveform is over: r = 0
  int64_t t0 = 0;
  uint32_t spins = 0;
  for (;;) {
    if (TakeBlock()) {
      missing_ = 0;
      if (idx_ < block_.count) *r_V = block_.r_V[idx_++];
      return true;
    }
    if (loss_.lost()) return false;
    if (mode_ == ClockMode::kRealtime) {
      ++late_;
      if (++missing_ > silence_) {
        loss_.kind = LossKind::kSilence;
        loss_.samples = silence_;
        return false;
      }
      return true;  // r = 0 for this sample
    }
    if (t0 == 0) t0 = NowNs();
    if ((++spins & 63u) == 0) {
      if (NowNs() - t0 > timeout_ns_) {
        loss_.kind = LossKind::kTimeout;
        loss_.timeout_ms = timeout_ns_ / 1000000;
        return false;
      }
      if (spins > 2048) sched_yield();
    }
  }
}

namespace {
// The text of a loss: item ("line plan"), sender ("afm-scan"), tail appended to every case.
std::string DescribeLoss(const LossInfo& l, const char* item, const char* from, const char* tail) {
  switch (l.kind) {
    case LossKind::kNone:
      return {};
    case LossKind::kGap:
      return std::string(item) + " " + std::to_string(l.expected) + " lost (got " + std::to_string(l.got) + ")" + tail;
    case LossKind::kSilence:
      return std::string("no ") + item + " from " + from + " for " + std::to_string(l.samples) + " samples" + tail;
    case LossKind::kTimeout:
      return std::string("no ") + item + " from " + from + " within " + std::to_string(l.timeout_ms) + " ms" + tail;
  }
  return {};
}
}  // namespace

std::string DescribePlanLoss(const LossInfo& l) { return DescribeLoss(l, "line plan", "afm-scan", "; Z retracted"); }
std::string DescribeInjectionLoss(const LossInfo& l) { return DescribeLoss(l, "injection block", "afm-tuner", ""); }

}  // namespace afm::transport
