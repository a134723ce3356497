// Sample topography and tip dilation (thesis 6.5, 6.9.2, Fig. 6-34): a vertical step's dilated
// sidewall has the cone's slope 1/tan(a_p) and its flat top the true height; a spherical tip widens
// a narrow ridge by the geometric amount; sidewalls shallower than the cone are followed, steeper
// ones limited; a point spike images the tip shape in 2-D (read from a .gsf file); height maps
// from CSV/GSF interpolate bilinearly; Validate/FromJson errors name the field.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "afm/core/units.hpp"
#include "afm/physics/sample.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

Sample Make(const SampleParams& p) {
  auto s = Sample::Create(p);
  EXPECT_TRUE(s.ok()) << s.message();
  return *s;
}

std::vector<double> Line(const Sample& s, const TipParams& t, double x0, double x1, double dx,
                         FootprintMode mode = FootprintMode::kProfile) {
  auto r = DilateLine(s, t, 0.0, x0, x1, dx, mode);
  EXPECT_TRUE(r.ok()) << r.message();
  return *r;
}

// x where the profile first crosses level z going up (from the left) / last crossing going down.
double CrossUp(const std::vector<double>& z, double x0, double dx, double level) {
  for (size_t i = 1; i < z.size(); ++i)
    if (z[i - 1] < level && z[i] >= level) return x0 + dx * (i - 1 + (level - z[i - 1]) / (z[i] - z[i - 1]));
  return NAN;
}
double CrossDown(const std::vector<double>& z, double x0, double dx, double level) {
  for (size_t i = z.size() - 1; i > 0; --i)
    if (z[i] < level && z[i - 1] >= level) return x0 + dx * (i - 1 + (z[i - 1] - level) / (z[i - 1] - z[i]));
  return NAN;
}

std::string TempPath(const std::string& name) { return ::testing::TempDir() + "/" + name; }

}  // namespace

TEST(Sample, SiStepBuiltInsHaveTheThesisHeights) {
  const double heights[] = {530e-9, 1046e-9, 1590e-9};
  const char* names[] = {"si_steps_530", "si_steps_1046", "si_steps_1590"};
  for (int k = 0; k < 3; ++k) {
    const Sample s = Make(*BuiltInSample(names[k]));
    double lo = 1, hi = -1;
    for (double x = -10e-6; x < 10e-6; x += 10e-9) {
      lo = std::min(lo, s.Height(x, 0.3e-6));
      hi = std::max(hi, s.Height(x, 0.3e-6));
    }
    EXPECT_DOUBLE_EQ(hi - lo, heights[k]) << names[k];
    // Top from x = 0 to 5 um (duty 0.5 of the 10 um pitch), periodic.
    EXPECT_DOUBLE_EQ(s.Height(2.5e-6, 0), heights[k]);
    EXPECT_DOUBLE_EQ(s.Height(7.5e-6, 0), 0.0);
    EXPECT_DOUBLE_EQ(s.Height(12.5e-6, 0), heights[k]);
  }
  // Tilted step: the plane adds 1 % of x.
  const Sample t = Make(*BuiltInSample("tilted_step"));
  EXPECT_NEAR(t.Height(1e-6, 0) - t.Height(-1e-6, 0), 530e-9 + 0.02e-6, 1e-15);
  // Sinusoidal grating peak-to-peak and pitch.
  const Sample g = Make(*BuiltInSample("grating_sin"));
  EXPECT_NEAR(g.Height(1e-6, 0), 100e-9, 1e-18);
  EXPECT_NEAR(g.Height(2e-6, 0), 0.0, 1e-18);
}

TEST(Dilation, VerticalStepSidewallHasTheConeSlopeAndTopTheTrueHeight) {
  SampleParams p;
  p.kind = SampleKind::kTiltedStep;  // single vertical step at x = 0, no tilt
  p.height_m = 530e-9;
  const Sample s = Make(p);
  TipParams tip;  // R 20 nm, half-angle 20 deg
  const double x0 = -1e-6, dx = 0.5e-9;
  const std::vector<double> z = Line(s, tip, x0, 1e-6, dx);
  for (size_t i = 0; i < z.size(); ++i) EXPECT_GE(z[i], s.Height(x0 + i * dx, 0) - 1e-18);
  // Top: x >= 0 -> exactly the height; far bottom: exactly 0.
  for (double x : {0.0, 1e-9, 0.3e-6, 0.99e-6}) EXPECT_DOUBLE_EQ(z[std::lround((x - x0) / dx)], 530e-9) << x;
  EXPECT_DOUBLE_EQ(z[0], 0.0);
  // Sidewall slope between 20 % and 80 % of the height: 1 / tan(20 deg) = 2.747.
  const double xa = CrossUp(z, x0, dx, 0.2 * 530e-9), xb = CrossUp(z, x0, dx, 0.8 * 530e-9);
  const double slope = 0.6 * 530e-9 / (xb - xa);
  EXPECT_NEAR(slope, 1.0 / std::tan(20.0 * kPi / 180), 1e-3);
  // Apparent edge displaced by the tip: at the bottom by t^-1(H).
  EXPECT_NEAR(CrossUp(z, x0, dx, 1e-12), -tip.InverseShape(530e-9), dx);
  std::printf("vertical 530 nm step, R 20 nm, 20 deg: sidewall slope %.4f (cone 1/tan = %.4f), base widened by %.1f nm\n", slope,
              1.0 / std::tan(20.0 * kPi / 180), -1e9 * CrossUp(z, x0, dx, 1e-12));
  // The full 2-D footprint gives the same profile on a y-invariant sample.
  const std::vector<double> z2 = Line(s, tip, -0.3e-6, 0.1e-6, 2e-9, FootprintMode::kFull2d);
  const std::vector<double> z1 = Line(s, tip, -0.3e-6, 0.1e-6, 2e-9, FootprintMode::kProfile);
  for (size_t i = 0; i < z1.size(); ++i) EXPECT_NEAR(z2[i], z1[i], 1e-15);
}

TEST(Dilation, SphericalTipWidensANarrowRidgeGeometrically) {
  // 20 nm wide, 10 nm high ridge; R = 50 nm, a = 20 deg: only the sphere touches (10 nm <
  // R (1 - sin a) = 32.9 nm), so the image at depth d below the top is w + 2 sqrt(R^2 - (R - d)^2).
  SampleParams p;
  p.kind = SampleKind::kSteps;
  p.height_m = 10e-9;
  p.pitch_m = 2e-6;
  p.duty = 0.01;  // 20 nm
  p.phase_m = 0.0;
  const Sample s = Make(p);
  TipParams tip;
  tip.radius_m = 50e-9;
  const double x0 = -200e-9, dx = 0.05e-9;
  const std::vector<double> z = Line(s, tip, x0, 220e-9, dx);
  for (double d : {2e-9, 5e-9, 8e-9}) {
    const double level = 10e-9 - d;
    const double width = CrossDown(z, x0, dx, level) - CrossUp(z, x0, dx, level);
    const double expect = 20e-9 + 2 * std::sqrt(50e-9 * 50e-9 - (50e-9 - d) * (50e-9 - d));
    EXPECT_NEAR(width, expect, 2 * dx) << d;
  }
  // Base: w + 2 sqrt(2 R H - H^2) = 80 nm.
  const double base = CrossDown(z, x0, dx, 1e-13) - CrossUp(z, x0, dx, 1e-13);
  EXPECT_NEAR(base, 80e-9, 2 * dx);
  // Rounded top: flat only over the true 20 nm.
  EXPECT_DOUBLE_EQ(z[std::lround((10e-9 - x0) / dx)], 10e-9);
  EXPECT_LT(z[std::lround((25e-9 - x0) / dx)], 10e-9);
}

TEST(Dilation, SlopedSidewallsFollowedWhenShallowerThanTheCone) {
  TipParams tip;  // cone slope 2.747 (20 deg half-angle)
  for (double wall : {60.0, 80.0}) {
    SampleParams p;
    p.kind = SampleKind::kSteps;
    p.height_m = 1046e-9;
    p.sidewall_deg = wall;
    const Sample s = Make(p);
    const double x0 = -1.5e-6, dx = 0.5e-9;
    const std::vector<double> z = Line(s, tip, x0, 1e-6, dx);
    const double xa = CrossUp(z, x0, dx, 0.3 * 1046e-9), xb = CrossUp(z, x0, dx, 0.7 * 1046e-9);
    const double slope = 0.4 * 1046e-9 / (xb - xa);
    const double expect = std::min(std::tan(wall * kPi / 180), 1 / std::tan(20 * kPi / 180));
    EXPECT_NEAR(slope / expect, 1.0, 2e-3) << wall;
  }
}

TEST(Dilation, PointSpikeImagesTheTipIn2dFromAGsfFile) {
  // 101 x 101 map, 2 nm pixels, one 100 nm spike at the centre pixel: the dilated surface is the
  // inverted tip, 100 nm - t(r), in every direction (needs the 2-D footprint).
  HeightMap m;
  m.nx = m.ny = 101;
  m.dx = m.dy = 2e-9;
  m.x0 = m.y0 = -101e-9;  // pixel centres at -100 nm ... +100 nm
  m.z.assign(101 * 101, 0.0);
  m.z[50 * 101 + 50] = 100e-9;
  const std::string path = TempPath("spike.gsf");
  ASSERT_TRUE(WriteGsf(path, m, "spike").ok());
  auto back = ReadGsf(path);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->nx, 101);
  EXPECT_NEAR(back->dx, 2e-9, 1e-24);
  EXPECT_NEAR(back->x0, -101e-9, 1e-22);
  EXPECT_NEAR(back->At(50, 50), 100e-9, 1e-14);  // float32

  SampleParams p;
  p.kind = SampleKind::kHeightMap;
  p.path = path;
  const Sample s = Make(p);
  TipParams tip;
  tip.half_angle_deg = 30;
  DilationGrid g;
  g.x_min_m = -100e-9;
  g.x_max_m = 100e-9;
  g.dx_m = 2e-9;
  for (int j = -50; j <= 50; ++j) g.y_m.push_back(j * 2e-9);
  g.y_m.erase(g.y_m.begin());  // drop the default 0 line
  g.mode = FootprintMode::kFull2d;
  auto d = DilatedSurface::Compute(s, tip, g);
  ASSERT_TRUE(d.ok()) << d.message();
  const double peak = back->At(50, 50);
  for (int di : {0, 3, 7, 15, 30}) {
    for (int dj : {0, 5, 20}) {
      const double r = 2e-9 * std::hypot(di, dj);
      const double expect = std::max(0.0, peak - tip.Shape(r));
      EXPECT_NEAR(d->Height(di * 2e-9, dj * 2e-9), expect, 1e-14) << di << "," << dj;
      EXPECT_NEAR(d->Height(-di * 2e-9, -dj * 2e-9), expect, 1e-14) << di << "," << dj;
    }
  }
  // Real-time lookup interpolates between grid points and lines.
  const double a = d->Height(10e-9, 4e-9), b = d->Height(12e-9, 4e-9), c = d->Height(10e-9, 6e-9);
  EXPECT_NEAR(d->Height(11e-9, 4e-9), 0.5 * (a + b), 1e-20);
  EXPECT_NEAR(d->Height(10e-9, 5e-9), 0.5 * (a + c), 1e-20);
  std::remove(path.c_str());
}

TEST(HeightMaps, CsvBilinearAndGsfErrors) {
  const std::string path = TempPath("map.csv");
  {
    std::ofstream f(path);
    f << "# heights in nm\n0, 10, 20\n30; 40; 50\n";
  }
  SampleParams p;
  p.kind = SampleKind::kHeightMap;
  p.path = path;
  p.x_size_m = 3e-6;  // pixels 1 um, centres at 0.5, 1.5, 2.5 um
  p.y_size_m = 2e-6;
  const Sample s = Make(p);
  EXPECT_NEAR(s.Height(0.5e-6, 0.5e-6), 0.0, 1e-18);
  EXPECT_NEAR(s.Height(2.5e-6, 1.5e-6), 50e-9, 1e-18);
  EXPECT_NEAR(s.Height(1.0e-6, 1.0e-6), 20e-9, 1e-18);    // bilinear centre of 0, 10, 30, 40
  EXPECT_NEAR(s.Height(1.25e-6, 0.5e-6), 7.5e-9, 1e-18);  // 3/4 of the way from 0 to 10
  EXPECT_NEAR(s.Height(-5e-6, 0.0), 0.0, 1e-18);          // clamped outside
  p.wrap = true;
  const Sample w = Make(p);
  EXPECT_NEAR(w.Height(3.5e-6, 0.5e-6), 0.0, 1e-18);  // periodic
  {
    std::ofstream f(path);
    f << "0, 10, 20\n30, 40\n";
  }
  auto bad = Sample::Create(p);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find(":2:"), std::string::npos) << bad.message();
  {
    std::ofstream f(TempPath("bad.gsf"));
    f << "Gwyddion Simple Field 1.0\nXRes = 4\n";
    f.write("\0\0\0", 3);
  }
  auto g = ReadGsf(TempPath("bad.gsf"));
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.message().find("YRes"), std::string::npos) << g.message();
  std::remove(path.c_str());
  std::remove(TempPath("bad.gsf").c_str());
}

TEST(Sample, ValidateAndJsonNameTheField) {
  SampleParams p;
  p.pitch_m = -1;
  EXPECT_NE(p.Validate().message().find("pitch_m"), std::string::npos);
  p = SampleParams();
  p.sidewall_deg = 5;  // 530 nm at 5 deg needs a 6 um run: does not fit 5 um
  EXPECT_NE(p.Validate().message().find("sidewall_deg"), std::string::npos);
  auto r = SampleParams::FromJson(Json::parse(R"({"type": "steps", "profile": "square"})"), "sample");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("sample.profile"), std::string::npos) << r.message();
  r = SampleParams::FromJson(Json::parse(R"({"type": "grating", "pitch_um": -2})"), "sample");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("sample.pitch_um"), std::string::npos) << r.message();
  r = SampleParams::FromJson(Json::parse(R"({"builtin": "si_steps_1590", "material": {"poison": 0.3}})"), "s");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("s.material.poison"), std::string::npos) << r.message();
  r = SampleParams::FromJson(Json::parse(R"({"builtin": "si_steps_1046", "pitch_um": 5, "material": "pdms"})"), "s");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->height_m, 1046e-9, 1e-18);
  EXPECT_NEAR(r->pitch_m, 5e-6, 1e-18);
  EXPECT_NEAR(r->material.youngs_modulus_pa, 2.5e6, 1e-6);
  auto t = TipParams::FromJson(Json::parse(R"({"radius_nm": -5})"), "tip");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.message().find("tip.radius_nm"), std::string::npos) << t.message();
  // A plane steeper than the cone cannot be followed.
  SampleParams steep;
  steep.kind = SampleKind::kFlat;
  steep.slope_x = 0.9;
  TipParams blunt;
  blunt.half_angle_deg = 60;  // cone slope 0.577
  auto line = DilateLine(Make(steep), blunt, 0, 0, 1e-6, 1e-9, FootprintMode::kProfile);
  ASSERT_FALSE(line.ok());
  EXPECT_NE(line.message().find("slope"), std::string::npos);
}
