// Sample topography, material constants, tip geometry and tip dilation (thesis 2.2, 4.6.2, 5.1,
// 6.5, 6.9.2, Fig. 6-34).
//
// Topography h(x, y) in metres, h > 0 towards the probe (plant.hpp). Built-in patterns:
//  steps       periodic grating of rectangular steps (the thesis's Si calibration steps, heights
//              530, 1046, 1590 nm): pitch p, top fraction `duty` (measured at mid-height),
//              optional sloped sidewalls at `sidewall_deg` from the horizontal (90 = vertical)
//  grating     sinusoidal h = H (1 - cos(2 pi u / p)) / 2, or square (steps with duty 0.5)
//  tilted_step a single step edge at u = phase (top for u > phase), usually on a tilted plane
//  flat        only the plane
//  height_map  a grid read from a file (CSV or Gwyddion .gsf), bilinear between pixel centres
// u = x cos(angle) + y sin(angle) - phase is the coordinate across the pattern's lines; every kind
// adds the plane offset + slope_x x + slope_y y.
// The thesis does not give the steps' pitch: 10 um with duty 0.5 is OUR ASSUMPTION (its step
// images are 10 x 10 um^2 scans, Fig. 6-23).
//
// Tip (thesis 6.5): a sphere of radius R_p at the apex continued by the tangent cone of half-angle
// a_p (the cone's surface makes a_p with the vertical). Its height above the apex at lateral
// distance r:  t(r) = R - sqrt(R^2 - r^2) for r <= R cos a,  R (1 - sin a) + (r - R cos a)/tan a
// beyond. (The probe's finite length, 15-20 um, is ignored: samples are far shallower.)
//
// Dilation (geometric tip convolution, Fig. 6-34): the surface the apex follows in contact is
//   z(x, y) = max over (x', y') of [ h(x', y') - t(|(x', y') - (x, y)|) ]  >= h(x, y),
// which rounds top corners (radius R), widens ridges, and limits sidewalls to the cone's slope
// 1/tan(a_p). DilatedSurface precomputes it on a grid, scan line by scan line, for real-time
// lookup (bilinear, no allocation).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/modal_plant.hpp"  // Topography

namespace afm::physics {

// Material constants for the contact model (thesis 2.2): E, v, Dupre work of adhesion w, Hamaker
// constant H, friction coefficient G of Ff = G a^2 (Eq. 2.8; G ~ pi x shear strength, Pa).
struct Material {
  std::string name = "silicon";
  double youngs_modulus_pa = 169e9;    // (1e3, 1e13)
  double poisson = 0.3;                // [0, 0.5]
  double work_of_adhesion_j_m2 = 0.1;  // [0, 10]   (thesis Fig. 4-1 value)
  double hamaker_j = 1e-19;            // [0, 1e-17] (thesis Fig. 4-1 value)
  double friction_g_pa = 1e9;          // [0, 1e11]; OUR ASSUMPTION (the thesis gives no value)
  Status Validate() const;
  // JSON: a built-in name ("silicon") or {"builtin", "name", "youngs_modulus_pa", "poisson",
  //  "work_of_adhesion_j_m2", "hamaker_j", "friction_g_pa"}.
  static Result<Material> FromJson(const Json& j, const std::string& path);
};
// "silicon" (169 GPa, v 0.3: the thesis's tip/cantilever values), "fig_4_1_sample" (6 GPa,
// v 0.27, w 0.1 J/m^2, H 1e-19 J), "glass" (60 MPa as printed in 4.6.2; v 0.2 assumed),
// "pdms" (2.5 MPa; v 0.49 assumed). Adhesion, Hamaker and friction of glass/PDMS: assumed as Si.
std::vector<std::string> BuiltInMaterialNames();
Result<Material> BuiltInMaterial(const std::string& name);

struct TipParams {
  double radius_m = 20e-9;       // R_p, (0, 10e-6] (thesis Fig. 4-1 R1 = 20 nm; spec < 15 nm)
  double half_angle_deg = 20.0;  // a_p, [1, 89] (thesis 6.5: about 20 deg if unknown)
  Material material;             // tip material (default silicon)
  Status Validate() const;
  // JSON: {"radius_nm", "half_angle_deg", "material"}
  static Result<TipParams> FromJson(const Json& j, const std::string& path);
  double half_angle_rad() const;
  double Shape(double r_m) const noexcept;  // t(r) >= 0, m
  double InverseShape(double dz_m) const;   // r >= 0 with t(r) = dz
};

// A height grid: pixel (i, j) at x = x0 + (i + 0.5) dx, y = y0 + (j + 0.5) dy (Gwyddion's
// convention), z row-major (j * nx + i), metres.
struct HeightMap {
  int nx = 0, ny = 0;
  double x0 = 0, y0 = 0, dx = 0, dy = 0;
  std::vector<double> z;
  double At(int i, int j) const { return z[static_cast<size_t>(j) * nx + i]; }
  // Bilinear between pixel centres; outside: clamped to the edge, or periodic (wrap, period
  // nx dx and ny dy).
  double Interpolate(double x, double y, bool wrap) const noexcept;
};
// Height-map files are regular files of at most this size (a FIFO or device is refused unread).
inline constexpr uint64_t kMaxHeightMapBytes = 256u << 20;
// CSV grid: one row per y, values separated by commas, semicolons, tabs or spaces; '#' lines and
// blank lines ignored. x_size/y_size: the field's full extent (m); z_scale: metres per file unit.
Result<HeightMap> ReadHeightMapCsv(const std::string& path, double x_size_m, double y_size_m, double x_offset_m, double y_offset_m,
                                   double z_scale);
// Gwyddion Simple Field (.gsf): "Gwyddion Simple Field 1.0" header of "Key = Value" lines
// (XRes, YRes required; XReal, YReal, XOffset, YOffset, XYUnits, ZUnits optional), NUL padding to
// a multiple of 4 bytes, then XRes * YRes little-endian float32, row by row.
Result<HeightMap> ReadGsf(const std::string& path);
Status WriteGsf(const std::string& path, const HeightMap& map, const std::string& title = "");

enum class SampleKind { kFlat, kSteps, kGrating, kTiltedStep, kHeightMap };
enum class GratingProfile { kSinusoidal, kSquare };

struct SampleParams {
  std::string name = "si_steps_530";
  SampleKind kind = SampleKind::kSteps;
  // Pattern (steps, grating, tilted_step).
  double height_m = 530e-9;    // step height / grating peak-to-peak, [0, 1e-4]
  double pitch_m = 10e-6;      // steps, grating: (1e-9, 1e-2)
  double duty = 0.5;           // steps: top fraction at mid-height, (0, 1)
  double sidewall_deg = 90.0;  // steps, tilted_step: sidewall from horizontal, (0, 90]
  double phase_m = 0.0;        // position of a rising edge (steps, tilted_step) along u
  double angle_deg = 0.0;      // direction of u from the x axis, [-360, 360]
  GratingProfile profile = GratingProfile::kSinusoidal;
  // Plane (every kind).
  double offset_m = 0.0;
  double slope_x = 0.0, slope_y = 0.0;  // dimensionless, |slope| < 1
  // Height map.
  std::string path;
  std::string format = "auto";                                                    // "auto" (by extension), "csv", "gsf"
  double x_size_m = 10e-6, y_size_m = 10e-6, x_offset_m = 0.0, y_offset_m = 0.0;  // CSV only
  double z_scale = 1e-9;                                                          // CSV: metres per file unit (default: values in nm)
  bool wrap = false;  // tile the map periodically instead of clamping to its edge
  Material material;

  Status Validate() const;
  // JSON: {"builtin": NAME} (optionally with overrides), or {"type": "flat"|"steps"|"grating"|
  //  "tilted_step"|"height_map", "name", "offset_nm", "slope_x", "slope_y", "material", and per
  //  type: steps {"height_nm", "pitch_um", "duty", "sidewall_deg", "phase_um", "angle_deg"},
  //  grating {"profile": "sinusoidal"|"square", "height_nm", "pitch_um", "phase_um", "angle_deg"},
  //  tilted_step {"height_nm", "sidewall_deg", "phase_um", "angle_deg"},
  //  height_map {"path", "format", "x_size_um", "y_size_um", "x_offset_um", "y_offset_um",
  //  "z_scale_m", "wrap"}}. Fields that do not belong to the type are refused.
  static Result<SampleParams> FromJson(const Json& j, const std::string& path);
};

// "si_steps_530", "si_steps_1046", "si_steps_1590" (10 um pitch, duty 0.5, vertical walls),
// "grating_sin" (2 um pitch, 100 nm), "grating_square" (3 um pitch, 200 nm), "tilted_step"
// (530 nm edge at x = 0 on a plane sloping 1 % in x), "flat".
std::vector<std::string> BuiltInSampleNames();
Result<SampleParams> BuiltInSample(const std::string& name);

class Sample final : public Topography {
 public:
  static Result<Sample> Create(const SampleParams& p);  // reads height-map files
  double Height(double x_m, double y_m) const noexcept override;
  const SampleParams& params() const { return p_; }
  // Bounds used by the dilation: h lies within [pattern_min, pattern_max] + plane(x, y).
  double pattern_min() const { return pmin_; }
  double pattern_max() const { return pmax_; }
  double plane_slope() const;  // |grad plane|
  const HeightMap* map() const { return map_.get(); }

 private:
  double Pattern(double x, double y) const noexcept;
  SampleParams p_;
  std::shared_ptr<const HeightMap> map_;
  double pmin_ = 0, pmax_ = 0, cos_ = 1, sin_ = 0;
};

enum class FootprintMode {
  kFull2d,   // max over the tip's whole disc footprint (x', y')
  kProfile,  // max along the scan line only (the sample's cross-section along y = const)
};

struct DilationGrid {
  double x_min_m = 0, x_max_m = 10e-6, dx_m = 5e-9;  // points along each line
  std::vector<double> y_m = {0.0};                   // scan lines, strictly increasing
  FootprintMode mode = FootprintMode::kFull2d;
  double footprint_dy_m = 0.0;  // sampling of the footprint across the line (0: dx_m)
  Status Validate() const;
};

// Dilated heights along y = y_m for x = x_min + i dx, i = 0..n-1 (n = round((x_max-x_min)/dx)+1).
// Fails if the plane is steeper than the tip's cone (the tip could not follow it).
Result<std::vector<double>> DilateLine(const Sample& s, const TipParams& tip, double y_m, double x_min_m, double x_max_m, double dx_m,
                                       FootprintMode mode, double footprint_dy_m = 0.0);

class DilatedSurface final : public Topography {
 public:
  static Result<DilatedSurface> Compute(const Sample& s, const TipParams& tip, const DilationGrid& g);
  // Linear along x within a line and between lines; clamped to the grid outside it.
  double Height(double x_m, double y_m) const noexcept override;
  int points() const { return n_; }
  int lines() const { return static_cast<int>(y_.size()); }
  double x(int i) const { return x0_ + i * dx_; }
  double y(int j) const { return y_[j]; }
  const double* line(int j) const { return z_.data() + static_cast<size_t>(j) * n_; }

 private:
  double LineAt(int j, double x) const noexcept;
  int n_ = 0;
  double x0_ = 0, dx_ = 1;
  std::vector<double> y_, z_;
};

}  // namespace afm::physics
