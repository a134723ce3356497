// Real-time pacing of a simulated plant (afm-plant --mode realtime): Step k returns no earlier
// than t0 + (k + 1) T of the wall clock (CLOCK_MONOTONIC), t0 = the first Step after Reset, so the
// sample stream leaves the plant at the instrument rate as from a real ADC. A step that ends
// after its deadline is counted (late_samples). The physics is the wrapped plant's.
#pragma once
#include <sched.h>
#include <time.h>

#include <cstdint>
#include <memory>

#include "afm/core/realtime.hpp"
#include "afm/physics/plant.hpp"

namespace afm::scan {

class PacedPlant final : public physics::Plant {
 public:
  explicit PacedPlant(physics::Plant* inner) : inner_(inner), period_ns_(static_cast<int64_t>(inner->sample_period_s() * 1e9)) {}
  // The same, owning the plant.
  explicit PacedPlant(std::unique_ptr<physics::Plant> owned) : PacedPlant(owned.get()) { owned_ = std::move(owned); }
  double sample_period_s() const override { return inner_->sample_period_s(); }
  void Reset(uint64_t seed) override {
    inner_->Reset(seed);
    k_ = 0;
    late_ = 0;
  }
  void Step(const physics::PlantInput& in, physics::PlantOutput* out) noexcept override {
    inner_->Step(in, out);
    if (k_ == 0) t0_ns_ = Now();
    const int64_t due = t0_ns_ + static_cast<int64_t>(k_ + 1) * period_ns_;
    int64_t now = Now();
    if (now > due + period_ns_) ++late_;
    // Wait for the deadline; far from it, give the core to the other threads of the machine
    // (DDS, recorders) so that they do not preempt the loop later.
    // A SCHED_FIFO thread yields at once: the controller's loop may share its CPU.
    const bool rt = InRealtimeThread();
    while (now < due) {
      if (rt || due - now > 4000) sched_yield();
      now = Now();
    }
    ++k_;
  }
  double k_zp_m_per_V() const override { return inner_->k_zp_m_per_V(); }
  double psd_V_per_m() const override { return inner_->psd_V_per_m(); }
  physics::PlantCalibration calibration() const override { return inner_->calibration(); }
  Status Preset(double vz0_V, bool in_contact) override { return inner_->Preset(vz0_V, in_contact); }
  uint64_t late_samples() const { return late_; }
  uint64_t samples() const { return k_; }

 private:
  static int64_t Now() noexcept {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
  }
  physics::Plant* inner_;
  std::unique_ptr<physics::Plant> owned_;
  int64_t period_ns_, t0_ns_ = 0;
  uint64_t k_ = 0, late_ = 0;
};

}  // namespace afm::scan
