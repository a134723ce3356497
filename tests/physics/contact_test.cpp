// Probe-sample forces (thesis 2.2, Fig. 4-1, 4-2, 6-2, 6-3): Maugis-Dugdale limits and key
// points, the tabulated force law against the direct solution, the quasi-static force curve.
#include "afm/physics/contact.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <new>
#include <vector>

#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"

#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
// Allocation counter for the no-allocation contract of ContactLaw::Evaluate.
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace afm::physics {
namespace {

constexpr double kPiD = afm::kPi;

// Contact-law parameters of the Fig. 4-1 pair with sigma0 scaled to give `lambda`
// (lambda is proportional to sigma0; force and length scales stay those of Fig. 4-1).
ContactLawParams WithLambda(double lambda) {
  ContactLawParams p;
  const double l0 = p.material.Lambda();
  p.material.dugdale_stress_pa *= lambda / l0;
  return p;
}

// ---------------------------------------------------------------------------------------------
// Maugis-Dugdale, non-dimensional

TEST(MaugisDugdale, Fig41ParametersGiveLambdaNearOne) {
  MaugisDugdaleParams p;  // Fig. 4-1 values
  EXPECT_DOUBLE_EQ(p.ReducedRadius(), 20e-9);
  // E* = ((1-0.3^2)/169e9 + (1-0.27^2)/6e9)^-1 = 6.2539 GPa
  EXPECT_NEAR(p.ReducedModulus(), 6.2539e9, 0.0001e9);
  EXPECT_NEAR(p.Lambda(), 0.971, 0.001);
}

TEST(MaugisDugdale, JkrLimitPullOffIsMinusOnePointFive) {
  // lambda -> inf: JKR. Load-controlled pull-off -1.5 pi w R, fixed-grip pull-off -5/6 pi w R,
  // zero-deformation force -4/3 pi w R (ratio 8/9).
  for (double lam : {100.0, 1000.0}) {
    const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(lam);
    const double tol = lam >= 1000 ? 1e-6 : 1e-4;  // observed |P + 1.5|: 1.6e-5 (100), < 1e-6 (1000)
    EXPECT_NEAR(kp.pull_off_P, -1.5, tol) << "lambda " << lam;
    EXPECT_NEAR(kp.loss_P, -5.0 / 6.0, tol) << "lambda " << lam;
    EXPECT_NEAR(kp.zero_def_ratio, 8.0 / 9.0, tol) << "lambda " << lam;
    // JKR fixed-grip instability at A = 6^(-1/3), pull-off radius A = 1.5^(1/3).
    EXPECT_NEAR(kp.loss_A, std::cbrt(1.0 / 6.0), 1e-3);
    EXPECT_NEAR(kp.pull_off_A, std::cbrt(1.5), 1e-3);
  }
  // The whole curve: P = A^3 - sqrt(6) A^1.5, D = A^2 - (2/3) sqrt(6 A) within 1e-3.
  for (double A : {0.3, 0.8, 1.5, 3.0}) {
    const MdPoint q = MaugisDugdale::SolveNd(1000.0, A);
    EXPECT_NEAR(q.P, A * A * A - std::sqrt(6.0) * std::pow(A, 1.5), 1e-3) << A;
    EXPECT_NEAR(q.D, A * A - 2.0 / 3.0 * std::sqrt(6.0 * A), 1e-3) << A;
  }
}

TEST(MaugisDugdale, DmtLimitPullOffIsMinusTwo) {
  // lambda -> 0: DMT. Pull-off -2 pi w R (observed -1.99995 at lambda = 1e-3), P = A^3 - 2,
  // D = A^2 + D0 (observed deviation 3e-3 at A = 1), zero-deformation ratio -> 1. The point of
  // contact D0 tends to 0 only as sqrt(lambda) (D0 = -0.048 at lambda = 1e-3).
  const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(1e-3);
  EXPECT_NEAR(kp.pull_off_P, -2.0, 1e-4);
  EXPECT_GT(kp.zero_def_ratio, 0.99);
  EXPECT_EQ(kp.loss_A, 0.0);  // no fixed-grip instability: the branch ends at the point of contact
  for (double A : {0.5, 1.0, 2.0}) {
    const MdPoint q = MaugisDugdale::SolveNd(1e-3, A);
    EXPECT_NEAR(q.P, A * A * A - 2.0, 5e-3 * std::max(1.0, A * A * A)) << A;
    EXPECT_NEAR(q.D - kp.contact_D, A * A, 5e-3) << A;
  }
  EXPECT_NEAR(kp.contact_D, -8.0 / (9 * kPiD) * std::sqrt(9 * kPiD * 1e-3), 1e-4);
  // Pull-off moves monotonically from DMT to JKR.
  double prev = -2.0;
  for (double lam : {0.01, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0}) {
    const double P = MaugisDugdale::KeyPointsNd(lam).pull_off_P;
    EXPECT_GT(P, prev) << lam;
    EXPECT_LT(P, -1.5) << lam;
    prev = P;
  }
}

TEST(MaugisDugdale, ZeroDeformationToPullOffRatio) {
  // Thesis Fig. 6-2: about 0.89 except for very hard contacts (lambda < 0.1). Measured here:
  // 0.897 (0.1), 0.867 (0.3, the minimum), 0.878 (1), 0.887 (3), -> 8/9 = 0.889 (JKR); it
  // departs towards 1 (DMT) below 0.1: 0.926 (0.05), 0.973 (0.01), 0.995 (0.001).
  for (double lam : {0.1, 0.2, 0.3, 0.5, 0.971, 2.0, 5.0, 20.0, 100.0}) {
    const MdKeyPoints kp = MaugisDugdale::KeyPointsNd(lam);
    EXPECT_NEAR(kp.zero_def_ratio, 0.88, 0.02) << "lambda " << lam;
    EXPECT_LT(kp.zero_def_P, 0.0);  // zero deformation needs the cantilever pulling
  }
  EXPECT_GT(MaugisDugdale::KeyPointsNd(0.05).zero_def_ratio, 0.92);
  EXPECT_GT(MaugisDugdale::KeyPointsNd(0.01).zero_def_ratio, 0.97);
}

TEST(MaugisDugdale, PointOfContactMatchesThesisClosedFormAndSolverLimit) {
  for (double lam : {0.01, 0.1, 1.0, 10.0, 100.0}) {
    // Thesis eq. 2.10-2.11, evaluated as printed (restated in THESIS_NOTES section 2).
    const double S = std::sqrt(4.0 * std::pow(lam, 4) * (kPiD - 2) * (kPiD - 2) + 9 * kPiD * lam);
    const double P0 = -2.0 + 8.0 * lam * (kPiD - 2) / (9 * kPiD) * (S - 2 * lam * lam * (kPiD - 2));
    const double D0 = -8.0 / (9 * kPiD) * (S - 2 * lam * lam * (kPiD - 2));
    const MdPoint c = MaugisDugdale::PointOfContactNd(lam);
    EXPECT_NEAR(c.P, P0, 1e-9 * std::max(1.0, std::abs(P0))) << lam;
    EXPECT_NEAR(c.D, D0, 1e-9) << lam;
    // The iterative solution tends to it as A -> 0.
    const MdPoint q = MaugisDugdale::SolveNd(lam, 1e-6);
    EXPECT_NEAR(q.P, c.P, 1e-6) << lam;
    EXPECT_NEAR(q.D, c.D, 1e-5) << lam;
    EXPECT_GT(q.m, 1.0);
  }
}

TEST(MaugisDugdale, SolutionSatisfiesTheEquations) {
  // Residual of the m-equation and P, D re-evaluated with m in the thesis form (arcsec).
  for (double lam : {1e-3, 0.3, 0.971, 10.0, 1e4}) {
    for (double A : {1e-3, 0.1, 1.0, 5.0, 50.0}) {
      const MdPoint q = MaugisDugdale::SolveNd(lam, A);
      const double m = q.m, s = std::sqrt(m * m - 1), as = std::acos(1.0 / m);
      const double lhs = lam * A * A / 2 * (s + (m * m - 2) * as) + 4 * lam * lam * A / 3 * (s * as - m + 1);
      // m near 1 (large A, large lambda) loses digits in sqrt(m^2-1) computed from m.
      EXPECT_NEAR(lhs, 1.0, 1e-6) << lam << " " << A;
      EXPECT_NEAR(q.P, A * A * A - lam * A * A * (s + m * m * as), 1e-6 * std::max(1.0, A * A * A));
      EXPECT_NEAR(q.D, A * A - 4.0 / 3.0 * A * lam * s, 1e-6 * std::max(1.0, A * A));
    }
  }
}

// ---------------------------------------------------------------------------------------------
// ContactLaw

TEST(ContactLaw, ForceContinuousAtPointOfContact) {
  for (double lam : {0.3, 0.971, 5.0}) {
    auto law = ContactLaw::Create(WithLambda(lam));
    ASSERT_TRUE(law.ok()) << law.message();
    auto md = MaugisDugdale::Create(law->params().material);
    ASSERT_TRUE(md.ok());
    // The MD curve as a -> 0 (iterative solver, a = 1e-6 a_s) against the vdW branch at onset.
    const auto p = md->AtRadius(1e-6 * md->radius_scale_m());
    const double F_out = law->EvaluateBranch(law->onset_delta_m(), false).force_n;
    EXPECT_NEAR(F_out, p.force_n, 1e-6 * std::abs(p.force_n)) << lam;
    EXPECT_NEAR(law->onset_delta_m(), p.delta_m, 1e-5 * md->delta_scale_m()) << lam;
    // Approaching from the gap side.
    const double F_below = law->EvaluateBranch(law->onset_delta_m() - 1e-18, false).force_n;
    EXPECT_NEAR(F_below, F_out, 1e-6 * std::abs(F_out));
    // vdW form F = -HR/(6 (gap + s0)^2) with gap = -delta.
    const double H = law->params().material.hamaker_j, R = law->params().material.ReducedRadius();
    const double gap = 2e-9;
    EXPECT_NEAR(law->EvaluateBranch(-gap, false).force_n, -H * R / (6 * (gap + law->vdw_offset_m()) * (gap + law->vdw_offset_m())), 1e-20);
  }
}

TEST(ContactLaw, HysteresisThresholdsAndSnapIn) {
  // lambda = 5: fold-type branch end, loss < onset; the force jumps at both events.
  {
    auto law = ContactLaw::Create(WithLambda(5.0));
    ASSERT_TRUE(law.ok());
    const double on = law->onset_delta_m(), off = law->loss_delta_m();
    ASSERT_LT(off, on - 1e-11);
    ContactState st;
    const double mid = 0.5 * (on + off);
    law->Evaluate(mid, &st);
    EXPECT_FALSE(st.in_contact);  // approaching: not yet at the point of contact
    auto f = law->Evaluate(on, &st);
    EXPECT_TRUE(st.in_contact);
    EXPECT_TRUE(f.in_contact);
    EXPECT_LT(f.force_n, law->onset_force_out_n() - 1e-10);  // snap-in: more attractive
    EXPECT_GT(f.contact_radius_m, 0.0);
    law->Evaluate(mid, &st);
    EXPECT_TRUE(st.in_contact);  // retracting: still in contact between loss and onset
    law->Evaluate(off, &st);
    EXPECT_TRUE(st.in_contact);  // at the loss point itself
    // Frozen in contact below the loss point: values held, derivative 0.
    const auto held = law->EvaluateBranch(off - 1e-10, true);
    EXPECT_DOUBLE_EQ(held.force_n, law->loss_force_in_n());
    EXPECT_EQ(held.dforce_ddelta_n_per_m, 0.0);
    f = law->Evaluate(off - 1e-15, &st);
    EXPECT_FALSE(st.in_contact);
    EXPECT_EQ(f.contact_radius_m, 0.0);
    EXPECT_EQ(f.friction_n, 0.0);
  }
  // lambda = 0.5: the branch ends at the point of contact: no hysteresis, continuous force.
  {
    auto law = ContactLaw::Create(WithLambda(0.5));
    ASSERT_TRUE(law.ok());
    EXPECT_EQ(law->onset_delta_m(), law->loss_delta_m());
    EXPECT_NEAR(law->onset_force_in_n(), law->onset_force_out_n(), 1e-9 * std::abs(law->pull_off_force_n()));
  }
}

TEST(ContactLaw, TableMatchesDirectSolution) {
  // Random indentations over the whole tabulated branch (denser near the loss point), for
  // lambda from DMT to JKR including the branch-type transition near 0.937.
  Rng rng(42);
  for (double lam : {1e-3, 0.05, 0.5, 0.937, 0.971, 3.0, 50.0, 1000.0}) {
    auto law = ContactLaw::Create(WithLambda(lam));
    ASSERT_TRUE(law.ok()) << law.message();
    auto md = MaugisDugdale::Create(law->params().material);
    ASSERT_TRUE(md.ok());
    const double po = std::abs(law->pull_off_force_n());
    const double lo = law->loss_delta_m(), hi = law->table_max_delta_m();
    double ef = 0, ea = 0;
    for (int i = 0; i < 1500; ++i) {
      const double x = rng.Uniform();
      const double d = lo + (hi - lo) * x * x * x;
      const auto s = md->StableAtDelta(d);
      ASSERT_TRUE(s.ok);
      const ContactForce c = law->EvaluateBranch(d, true);
      ef = std::max(ef, std::abs(c.force_n - s.force_n));
      ea = std::max(ea, std::abs(c.contact_radius_m - s.radius_m));
    }
    EXPECT_LT(ef, 1e-4 * po) << "lambda " << lam;
    EXPECT_LT(ea, 1e-4 * md->radius_scale_m()) << "lambda " << lam;
    EXPECT_LT(law->table_max_force_error_n(), 1e-6 * po) << "lambda " << lam;
    std::printf("lambda %-7g table force error %.2e |F_po| (random), %.2e (midpoints)\n", lam, ef / po,
                law->table_max_force_error_n() / po);
  }
  // Fig. 4-1 defaults: far better than required.
  auto law = ContactLaw::Create(ContactLawParams{});
  ASSERT_TRUE(law.ok());
  EXPECT_LT(law->table_max_force_error_n(), 1e-8 * std::abs(law->pull_off_force_n()));
}

TEST(ContactLaw, ContinuationBeyondTableIsSmooth) {
  ContactLawParams p;
  p.table_max_force_n = 50e-9;
  auto law = ContactLaw::Create(p);
  ASSERT_TRUE(law.ok());
  auto md = MaugisDugdale::Create(p.material);
  const double de = law->table_max_delta_m();
  const auto a = law->EvaluateBranch(de * (1 - 1e-12), true);
  const auto b = law->EvaluateBranch(de * (1 + 1e-12), true);
  EXPECT_NEAR(a.force_n, b.force_n, 1e-6 * std::abs(a.force_n));
  EXPECT_NEAR(a.dforce_ddelta_n_per_m, b.dforce_ddelta_n_per_m, 1e-6 * a.dforce_ddelta_n_per_m);
  EXPECT_NEAR(a.contact_radius_m, b.contact_radius_m, 1e-6 * a.contact_radius_m);
  // Beyond: Hertz-form continuation against the direct MD solution at 2x the end indentation.
  const auto s = md->StableAtDelta(2 * de);
  const auto c = law->EvaluateBranch(2 * de, true);
  EXPECT_NEAR(c.force_n, s.force_n, 0.01 * s.force_n);
  EXPECT_NEAR(c.contact_radius_m, s.radius_m, 0.01 * s.radius_m);
}

TEST(ContactLaw, GradientConsistentWithFiniteDifferences) {
  for (double lam : {0.3, 0.971, 5.0}) {
    auto law = ContactLaw::Create(WithLambda(lam));
    ASSERT_TRUE(law.ok());
    auto md = MaugisDugdale::Create(law->params().material);
    const double ds = md->delta_scale_m();
    // Contact branch (away from the square-root end, where the gradient diverges).
    const double lo = law->loss_delta_m() + 0.02 * ds, hi = law->table_max_delta_m();
    for (int i = 0; i <= 50; ++i) {
      const double d = lo + (hi - lo) * std::pow(i / 50.0, 3);
      const double h = 1e-5 * ds;
      const double fd = (law->EvaluateBranch(d + h, true).force_n - law->EvaluateBranch(d - h, true).force_n) / (2 * h);
      const double k = law->EvaluateBranch(d, true).dforce_ddelta_n_per_m;
      EXPECT_NEAR(k, fd, 1e-5 * std::max(std::abs(fd), 1.0)) << lam << " " << d;
      const auto s = md->StableAtDelta(d);
      EXPECT_NEAR(k, s.dforce_ddelta, 1e-5 * std::max(std::abs(s.dforce_ddelta), 1.0));
    }
    // Out-of-contact branch.
    for (double gap : {0.05e-9, 0.5e-9, 3e-9, 30e-9}) {
      const double d = law->onset_delta_m() - gap, h = 1e-4 * gap;
      const double fd = (law->EvaluateBranch(d + h, false).force_n - law->EvaluateBranch(d - h, false).force_n) / (2 * h);
      EXPECT_NEAR(law->EvaluateBranch(d, false).dforce_ddelta_n_per_m, fd, 1e-6 * std::abs(fd));
    }
  }
}

TEST(ContactLaw, FrictionIsGTimesContactArea) {
  ContactLawParams p;
  p.friction_g_pa = 1e9;
  auto law = ContactLaw::Create(p);
  ASSERT_TRUE(law.ok());
  ContactState st;
  st.in_contact = true;
  const auto c = law->Evaluate(1e-9, &st);
  EXPECT_GT(c.contact_radius_m, 1e-9);
  EXPECT_NEAR(c.friction_n, 1e9 * c.contact_radius_m * c.contact_radius_m, 1e-6 * c.friction_n);
  // Contact radius grows with force (Fig. 6-3).
  double prev = 0;
  for (double d : {-0.2e-9, 0.0, 0.5e-9, 1e-9, 3e-9}) {
    const double a = law->EvaluateBranch(d, true).contact_radius_m;
    EXPECT_GT(a, prev);
    prev = a;
  }
  st.in_contact = false;
  const auto o = law->Evaluate(-2e-9, &st);
  EXPECT_EQ(o.friction_n, 0.0);
  EXPECT_EQ(o.contact_radius_m, 0.0);
}

TEST(ContactLaw, HertzAndDmtClosedForms) {
  ContactLawParams p;
  p.model = ContactModel::kHertz;
  auto hz = ContactLaw::Create(p);
  ASSERT_TRUE(hz.ok());
  const double R = p.material.ReducedRadius(), K = p.material.K(), d = 1e-9;
  EXPECT_NEAR(hz->EvaluateBranch(d, true).force_n, K * std::sqrt(R) * std::pow(d, 1.5), 1e-18);
  EXPECT_NEAR(hz->EvaluateBranch(d, true).contact_radius_m, std::sqrt(R * d), 1e-18);
  EXPECT_EQ(hz->EvaluateBranch(-d, false).force_n, 0.0);
  EXPECT_EQ(hz->onset_delta_m(), 0.0);

  p.model = ContactModel::kDmt;
  auto dmt = ContactLaw::Create(p);
  ASSERT_TRUE(dmt.ok());
  const double w = p.material.work_of_adhesion_j_per_m2;
  EXPECT_NEAR(dmt->pull_off_force_n(), -2 * kPiD * w * R, 1e-20);
  EXPECT_NEAR(dmt->EvaluateBranch(0.0, true).force_n, dmt->EvaluateBranch(0.0, false).force_n, 1e-20);
  EXPECT_NEAR(dmt->EvaluateBranch(d, true).force_n, K * std::sqrt(R) * std::pow(d, 1.5) - 2 * kPiD * w * R, 1e-18);
  // The DMT law agrees with the MD law in its lambda -> 0 limit (within 1 % of |pull-off|),
  // once the MD point of contact (delta0 -> 0 as sqrt(lambda)) is taken as the origin.
  auto md = ContactLaw::Create(WithLambda(1e-3));
  ASSERT_TRUE(md.ok());
  const double d0 = md->onset_delta_m();
  for (double x : {0.0, 0.5e-9, 1e-9, 2e-9})
    EXPECT_NEAR(md->EvaluateBranch(x + d0, true).force_n, dmt->EvaluateBranch(x, true).force_n, 0.01 * std::abs(dmt->pull_off_force_n()))
        << x;
}

TEST(ContactLaw, SoftSamplesOfThesis462AreJkrLike) {
  // Glass 60 MPa and PDMS 2.5 MPa as E2: large lambda, pull-off close to -1.5 pi w R.
  for (const auto& mat : {MaugisDugdaleParams::SoftGlass(), MaugisDugdaleParams::Pdms()}) {
    ContactLawParams p;
    p.material = mat;
    auto law = ContactLaw::Create(p);
    ASSERT_TRUE(law.ok()) << law.message();
    EXPECT_GT(law->lambda(), 20.0);
    const double fs = kPiD * mat.work_of_adhesion_j_per_m2 * mat.ReducedRadius();
    EXPECT_NEAR(law->pull_off_force_n() / fs, -1.5, 2e-3);
    EXPECT_LT(law->loss_delta_m(), law->onset_delta_m());
  }
  EXPECT_NEAR(MaugisDugdaleParams::SoftGlass().Lambda(), 20.45, 0.01);
  EXPECT_NEAR(MaugisDugdaleParams::Pdms().Lambda(), 170.1, 0.1);
}

double ThreadCpuNs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e9 + ts.tv_nsec;
}

TEST(ContactLaw, EvaluateDoesNotAllocateAndIsFast) {
  auto law = ContactLaw::Create(ContactLawParams{});
  ASSERT_TRUE(law.ok());
  Rng rng(7);
  std::vector<double> mixed(4096), in(4096);
  for (double& d : mixed) d = -3e-9 + 8e-9 * rng.Uniform();  // both branches, state changes
  for (double& d : in) d = law->loss_delta_m() + 5e-9 * rng.Uniform();
  const long before = g_allocations.load();
  auto run = [&](const std::vector<double>& ds) {
    ContactState st;
    double sink = 0;
    const int reps = 500;
    const double t0 = ThreadCpuNs();
    for (int r = 0; r < reps; ++r)
      for (double d : ds) {
        const ContactForce c = law->Evaluate(d, &st);
        sink += c.force_n + c.dforce_ddelta_n_per_m + c.contact_radius_m;
      }
    const double ns = (ThreadCpuNs() - t0) / (reps * double(ds.size()));
    EXPECT_TRUE(std::isfinite(sink));
    return ns;
  };
  const double ns_mixed = run(mixed), ns_in = run(in);
  EXPECT_EQ(g_allocations.load(), before);
  std::printf(
      "ContactLaw::Evaluate: %.1f ns per call mixed branches, %.1f ns in contact "
      "(thread CPU time, independent calls)\n",
      ns_mixed, ns_in);
  EXPECT_LT(ns_mixed, 50.0);
  EXPECT_LT(ns_in, 50.0);
}

// ---------------------------------------------------------------------------------------------
// Force curve

TEST(ForceCurve, JumpsWhereForceGradientEqualsKc) {
  auto law = ContactLaw::Create(ContactLawParams{});
  ASSERT_TRUE(law.ok());
  ForceCurveParams fp;  // kc = 0.038 N/m
  auto fc = ComputeForceCurve(*law, fp);
  ASSERT_TRUE(fc.ok()) << fc.message();
  const double kc = fp.kc_n_per_m;
  ASSERT_TRUE(fc->pull_in.instability);
  ASSERT_TRUE(fc->pull_off.instability);
  EXPECT_NEAR(law->EvaluateBranch(fc->pull_in.delta_before_m, false).dforce_ddelta_n_per_m, -kc, 1e-6 * kc);
  EXPECT_NEAR(law->EvaluateBranch(fc->pull_off.delta_before_m, true).dforce_ddelta_n_per_m, -kc, 1e-3 * kc);
  // vdW pull-in analytically: -HR/(3 q^3) = -kc at q = gap + s0.
  const double H = law->params().material.hamaker_j, R = law->params().material.ReducedRadius();
  EXPECT_NEAR(fc->pull_in.delta_before_m, law->vdw_offset_m() - std::cbrt(H * R / (3 * kc)), 1e-15);
  EXPECT_LT(fc->pull_off.z_m, fc->pull_in.z_m);
  // Loop work: against the trapezoid of the sampled curves, and (soft lever) against the
  // elastic energy F_po^2/(2 kc) the lever releases in the pull-off jump.
  double trap = 0;
  for (const ForceCurveBranch* b : {&fc->approach, &fc->retract})
    for (size_t i = 1; i < b->z_m.size(); ++i) trap += 0.5 * (b->force_n[i] + b->force_n[i - 1]) * (b->z_m[i] - b->z_m[i - 1]);
  EXPECT_NEAR(fc->hysteresis_energy_j, trap, 0.01 * trap);
  const double fpo = fc->pull_off_force_n;
  EXPECT_NEAR(fc->hysteresis_energy_j, fpo * fpo / (2 * kc), 0.01 * fpo * fpo / (2 * kc));
  // Every point is an equilibrium: z = delta + F/kc, deflection = F/kc, on the right branch.
  for (const ForceCurveBranch* b : {&fc->approach, &fc->retract}) {
    ASSERT_EQ(b->z_m.size(), static_cast<size_t>(fp.points + 2));
    for (size_t i = 0; i < b->z_m.size(); ++i) {
      EXPECT_NEAR(b->z_m[i], b->delta_m[i] + b->force_n[i] / kc, 1e-15);
      EXPECT_NEAR(b->force_n[i], law->EvaluateBranch(b->delta_m[i], b->in_contact[i]).force_n, 1e-20);
      EXPECT_DOUBLE_EQ(b->deflection_m[i], b->force_n[i] / kc);
    }
  }
  // The jump appears in the curve as two points at the same z.
  size_t j = 0;
  while (j + 1 < fc->approach.z_m.size() && !fc->approach.in_contact[j + 1]) ++j;
  EXPECT_DOUBLE_EQ(fc->approach.z_m[j], fc->approach.z_m[j + 1]);
  EXPECT_DOUBLE_EQ(fc->approach.z_m[j], fc->pull_in.z_m);
}

TEST(ForceCurve, SoftCantileverPullOffEqualsLoadControlledPullOff) {
  for (double lam : {0.3, 0.971, 5.0}) {
    auto law = ContactLaw::Create(WithLambda(lam));
    ASSERT_TRUE(law.ok());
    for (double kc : {0.038, 1e-3}) {
      ForceCurveParams fp;
      fp.kc_n_per_m = kc;
      fp.points = 200;
      auto fc = ComputeForceCurve(*law, fp);
      ASSERT_TRUE(fc.ok()) << fc.message();
      EXPECT_NEAR(fc->pull_off_force_n, law->pull_off_force_n(), 1e-4 * std::abs(law->pull_off_force_n())) << lam << " " << kc;
      // Load-controlled pull-off of the key points (independent of the table).
      auto md = MaugisDugdale::Create(law->params().material);
      EXPECT_NEAR(fc->pull_off_force_n, md->KeyPoints().pull_off_force_n, 1e-4 * std::abs(law->pull_off_force_n()));
    }
  }
}

TEST(ForceCurve, StiffCantileverMakesContactWithoutPullInAndLeavesBeforeMinimum) {
  // kc = 50 N/m exceeds the largest vdW gradient (HR/(3 d0^3) = 44 N/m for Fig. 4-1), so the
  // approach reaches the point of contact stably; on retract the fold comes before the force
  // minimum.
  auto law = ContactLaw::Create(ContactLawParams{});
  ASSERT_TRUE(law.ok());
  ForceCurveParams fp;
  fp.kc_n_per_m = 50;
  fp.max_force_n = 50e-9;
  fp.points = 400;
  auto fc = ComputeForceCurve(*law, fp);
  ASSERT_TRUE(fc.ok()) << fc.message();
  EXPECT_FALSE(fc->pull_in.instability);
  EXPECT_NEAR(fc->pull_in.delta_before_m, law->onset_delta_m(), 1e-18);
  EXPECT_GT(fc->pull_off_force_n, law->pull_off_force_n() + 1e-10);
}

TEST(ForceCurve, HertzHasNoHysteresisDmtLeavesAtMinusTwoPiWR) {
  ContactLawParams p;
  p.model = ContactModel::kHertz;
  auto hz = ContactLaw::Create(p);
  ASSERT_TRUE(hz.ok());
  auto fc = ComputeForceCurve(*hz, ForceCurveParams{});
  ASSERT_TRUE(fc.ok()) << fc.message();
  EXPECT_NEAR(fc->hysteresis_z_m, 0.0, 1e-15);
  EXPECT_NEAR(fc->hysteresis_energy_j, 0.0, 1e-24);
  EXPECT_NEAR(fc->pull_off_force_n, 0.0, 1e-15);

  p.model = ContactModel::kDmt;
  auto dmt = ContactLaw::Create(p);
  ASSERT_TRUE(dmt.ok());
  fc = ComputeForceCurve(*dmt, ForceCurveParams{});
  ASSERT_TRUE(fc.ok()) << fc.message();
  // DMT contact stays stable down to delta = 0 (F' >= 0): leaves by the state change.
  EXPECT_FALSE(fc->pull_off.instability);
  EXPECT_NEAR(fc->pull_off_force_n, dmt->pull_off_force_n(), 1e-15);
  EXPECT_TRUE(fc->pull_in.instability);
}

// ---------------------------------------------------------------------------------------------
// Parameters

TEST(Params, ValidateNamesTheField) {
  auto expect_field = [](const Status& s, const std::string& field) {
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find(field), std::string::npos) << s.message();
  };
  MaugisDugdaleParams m;
  EXPECT_TRUE(m.Validate().ok());
  m.tip_radius_m = -1;
  expect_field(m.Validate(), "tip_radius_m");
  m = {};
  m.sample_poisson = 0.7;
  expect_field(m.Validate(), "sample_poisson");
  m = {};
  m.sample_radius_m = 0;
  expect_field(m.Validate(), "sample_radius_m");
  m = {};
  m.hamaker_j = 0;
  expect_field(m.Validate(), "hamaker_j");
  m = {};
  m.dugdale_stress_pa = 1e3;  // lambda ~ 2e-6: outside the solved range
  expect_field(m.Validate(), "dugdale_stress_pa");
  m = {};
  m.tip_modulus_pa = m.sample_modulus_pa = std::numeric_limits<double>::infinity();
  expect_field(m.Validate(), "sample_modulus_pa");

  ContactLawParams c;
  c.table_intervals = 3;
  expect_field(c.Validate(), "table_intervals");
  c = {};
  c.friction_g_pa = -1;
  expect_field(c.Validate(), "friction_g_pa");
  c = {};
  c.model = ContactModel::kHertz;
  c.material.work_of_adhesion_j_per_m2 = 0;  // unused by Hertz
  EXPECT_TRUE(c.Validate().ok());
  c.model = ContactModel::kDmt;
  expect_field(c.Validate(), "work_of_adhesion_j_per_m2");
  EXPECT_FALSE(ContactLaw::Create(c).ok());

  ForceCurveParams f;
  f.kc_n_per_m = 0;
  expect_field(f.Validate(), "kc_n_per_m");
  f = {};
  f.points = 1;
  expect_field(f.Validate(), "points");
}

TEST(Params, FromJson) {
  auto ok = ContactLawParams::FromJson(Json::parse(R"({"model": "dmt", "tip_radius_m": 1e-8, "friction_g_pa": 5e8})"), "contact");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_EQ(ok->model, ContactModel::kDmt);
  EXPECT_EQ(ok->material.tip_radius_m, 1e-8);
  EXPECT_TRUE(std::isinf(ok->material.sample_radius_m));  // omitted: flat
  EXPECT_EQ(ok->friction_g_pa, 5e8);

  auto bad = ContactLawParams::FromJson(Json::parse(R"({"tip_radius": 1e-8})"), "contact");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("contact.tip_radius"), std::string::npos) << bad.message();

  auto range = MaugisDugdaleParams::FromJson(Json::parse(R"({"sample_poisson": 0.8})"), "md");
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.message().find("md.sample_poisson"), std::string::npos) << range.message();

  auto fc = ForceCurveParams::FromJson(Json::parse(R"({"kc_n_per_m": 0.2, "points": 50})"), "fc");
  ASSERT_TRUE(fc.ok()) << fc.message();
  EXPECT_EQ(fc->kc_n_per_m, 0.2);
  EXPECT_EQ(fc->points, 50);
}

}  // namespace
}  // namespace afm::physics
