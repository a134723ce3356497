// Closed-loop contract: frame bookkeeping, timing, determinism, missing answers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "afm/control/registry.hpp"
#include "afm/frames.hpp"
#include "afm/loop/loop.hpp"
#include "afm/physics/profile.hpp"

using namespace afm;

namespace {

// Fixed position, fixed set-point, n samples.
class Hold final : public loop::Trajectory {
 public:
  Hold(uint64_t n, double sp) : n_(n), sp_(sp) {}
  bool Next(loop::PlanSample* p) noexcept override {
    if (k_++ >= n_) return false;
    p->setpoint_V = sp_;
    return true;
  }

 private:
  uint64_t n_, k_ = 0;
  double sp_;
};

class Record final : public loop::SampleSink {
 public:
  std::vector<frames::SensorFrame> f;
  std::vector<frames::ActuatorFrame> a;
  void OnSample(const frames::SensorFrame& s, const frames::ActuatorFrame& x, const physics::PlantOutput&) noexcept override {
    f.push_back(s);
    a.push_back(x);
  }
};

std::unique_ptr<physics::Plant> ThesisRig(double gap0_m) {
  auto prof = physics::LoadProfile("thesis-rig");
  EXPECT_TRUE(prof.ok()) << prof.message();
  prof->modal.gap0_m = gap0_m;
  auto p = physics::CreatePlant(*prof);
  EXPECT_TRUE(p.ok()) << p.message();
  return std::move(*p);
}

Record RunI(uint64_t seed, uint64_t n) {
  auto plant = ThesisRig(-20e-9);  // pressed 20 nm into the sample at Vz = 0
  plant->Reset(seed);
  control::ControllerContext ctx;
  ctx.sample_period_s = plant->sample_period_s();
  auto c = control::ControllerRegistry::Create("i", Json{{"ki", 700.0}}, ctx);
  EXPECT_TRUE(c.ok()) << c.message();
  loop::InProcessLink link(c->get());
  Hold h(n, 0.1);
  loop::LoopState st;
  Record rec;
  rec.f.reserve(n);
  rec.a.reserve(n);
  loop::RunLoop(*plant, link, h, &st, &rec);
  return rec;
}

}  // namespace

TEST(Frames, PlainSharedMemoryLayout) {
  static_assert(std::is_trivially_copyable_v<frames::SensorFrame>);
  static_assert(std::is_trivially_copyable_v<frames::ActuatorFrame>);
  EXPECT_EQ(sizeof(frames::SensorFrame), 104u);
  EXPECT_EQ(sizeof(frames::ActuatorFrame), 32u);
  EXPECT_EQ(offsetof(frames::SensorFrame, seq), 0u);
  EXPECT_EQ(offsetof(frames::ActuatorFrame, seq), 0u);
}

TEST(Loop, SequenceTimingAndHeldCommand) {
  const Record r = RunI(3, 3000);
  ASSERT_EQ(r.f.size(), 3000u);
  const double T = 1.0 / 60000.0;
  for (size_t k = 0; k < r.f.size(); ++k) {
    ASSERT_EQ(r.f[k].seq, k);
    ASSERT_EQ(r.a[k].seq, k);  // every frame answered by its own sequence number
    ASSERT_NEAR(r.f[k].time_s, (k + 1) * T, 1e-12);
    // The command applied over sample k is the answer to frame k - 1.
    if (k > 0) {
      ASSERT_EQ(r.f[k].vz_applied_V, r.a[k - 1].vz_V);
      // So is its height command (an I controller has no pre-filter: the command itself).
      ASSERT_EQ(r.f[k].vz_height_V, r.a[k - 1].vz_height_V);
      ASSERT_EQ(r.a[k - 1].vz_height_V, r.a[k - 1].vz_V);
    }
  }
  EXPECT_EQ(r.f[0].vz_applied_V, 0.0);
}

TEST(Loop, ClosedLoopReachesSetpoint) {
  // Pressed 20 nm (psd 0.3 V/V x 20 nm / 131 nm/V = 0.046 V... at Vz = 0 the deflection is
  // 2.29e6 V/m x 20 nm = 0.0458 V); the I loop must bring the PSD to 0.1 V.
  const Record r = RunI(3, 60000);
  double m = 0;
  for (size_t k = r.f.size() - 6000; k < r.f.size(); ++k) m += r.f[k].psd_V;
  m /= 6000;
  EXPECT_NEAR(m, 0.1, 1e-3);
  // Vz must have risen: +Vz presses harder, DC gain +0.3 V/V: (0.1 - 0.0458) / 0.3 = 0.18 V.
  EXPECT_NEAR(r.a.back().vz_V, (0.1 - 2.29e6 * 20e-9) / 0.3, 0.01);
}

TEST(Loop, DeterministicForSeed) {
  const Record a = RunI(7, 20000), b = RunI(7, 20000), c = RunI(8, 20000);
  bool same = true, differ = false;
  for (size_t k = 0; k < a.f.size(); ++k) {
    same = same && a.f[k].psd_V == b.f[k].psd_V && a.a[k].vz_V == b.a[k].vz_V;
    differ = differ || a.f[k].psd_V != c.f[k].psd_V;
  }
  EXPECT_TRUE(same);
  EXPECT_TRUE(differ);  // the noise realisation depends on the seed
}

namespace {
class DeafLink final : public loop::SampleLink {
 public:
  bool Send(const frames::SensorFrame&) noexcept override { return true; }
  bool Receive(frames::ActuatorFrame*) noexcept override { return false; }
};
}  // namespace

TEST(Loop, MissingAnswerHoldsLastCommand) {
  auto plant = ThesisRig(-20e-9);
  DeafLink link;
  Hold h(100, 0.1);
  loop::LoopState st;
  st.vz_V = 0.7;
  Record rec;
  const loop::RunStats s = loop::RunLoop(*plant, link, h, &st, &rec);
  EXPECT_EQ(s.no_answer, 100u);
  for (const auto& a : rec.a) {
    EXPECT_EQ(a.vz_V, 0.7);
    EXPECT_TRUE(a.flags & frames::kActNoAnswer);
  }
  EXPECT_EQ(st.seq, 100u);
}

namespace {
// A controller gone wrong: answers NaN, +inf, -inf, values beyond the DAC rails, stale sequence
// numbers, and every sixth sample a good command.
class HostileLink final : public loop::SampleLink {
 public:
  static constexpr double kGood_V = 0.25;
  bool Send(const frames::SensorFrame& f) noexcept override {
    seq_ = f.seq;
    return true;
  }
  bool Receive(frames::ActuatorFrame* a) noexcept override {
    const double bad[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                          -std::numeric_limits<double>::infinity(), 1e30, frames::kDacMax_V + 1e-9};
    const uint64_t k = n_++ % 6;
    a->seq = k == 5 && (n_ / 6) % 2 == 1 ? seq_ - 1 : seq_;  // every other good slot: a stale answer
    a->vz_V = k < 5 ? bad[k] : kGood_V;
    a->vz_height_V = a->vz_V;
    a->flags = 0;
    return true;
  }

 private:
  uint64_t seq_ = 0, n_ = 0;
};
}  // namespace

// The frames.hpp contract: what reaches the plant is finite and within the DAC range, whatever the
// controller sends; a refused answer is flagged and the last good command is held.
TEST(Loop, NonFiniteOrOutOfRangeAnswersNeverReachThePlant) {
  auto plant = ThesisRig(-20e-9);
  HostileLink link;
  Hold h(1200, 0.1);
  loop::LoopState st;
  st.vz_V = -0.5;
  Record rec;
  const loop::RunStats s = loop::RunLoop(*plant, link, h, &st, &rec);
  ASSERT_EQ(rec.f.size(), 1200u);
  uint64_t refused = 0, stale = 0, applied_good = 0;
  for (size_t k = 0; k < rec.f.size(); ++k) {
    const auto& f = rec.f[k];
    ASSERT_TRUE(std::isfinite(f.vz_applied_V) && f.vz_applied_V >= frames::kDacMin_V && f.vz_applied_V <= frames::kDacMax_V) << k;
    ASSERT_TRUE(std::isfinite(f.psd_V) && std::isfinite(f.z_m)) << k;
    const auto& a = rec.a[k];
    EXPECT_TRUE(std::isfinite(a.vz_V));
    if (a.flags & frames::kActRefusedAnswer) ++refused;
    if ((a.flags & frames::kActNoAnswer) && !(a.flags & frames::kActRefusedAnswer)) ++stale;
    if (!(a.flags & frames::kActNoAnswer)) {
      EXPECT_EQ(a.vz_V, HostileLink::kGood_V);
      ++applied_good;
    }
    // Held answers repeat the command that was applied over this sample.
    if (a.flags & frames::kActNoAnswer) {
      EXPECT_EQ(a.vz_V, f.vz_applied_V) << k;
    }
  }
  EXPECT_EQ(refused, 1000u);  // five of every six answers
  EXPECT_EQ(stale, 100u);     // half of the good slots carry an old seq
  EXPECT_EQ(applied_good, 100u);
  EXPECT_EQ(s.no_answer, refused + stale);
  EXPECT_EQ(st.vz_V, HostileLink::kGood_V);  // the last answer (the 1200th) is a good one
}
