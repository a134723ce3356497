#include "afm/physics/sample.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <sstream>

#include "afm/core/path_policy.hpp"
#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"

namespace afm::physics {
namespace {

double Deg(double d) { return d * kPi / 180.0; }

// Metres per unit for a length unit string (GSF XYUnits / ZUnits). Negative if unknown.
double UnitToMetres(std::string u) {
  u.erase(std::remove_if(u.begin(), u.end(), [](unsigned char c) { return std::isspace(c); }), u.end());
  if (u.empty() || u == "m") return 1.0;
  if (u == "mm") return 1e-3;
  if (u == "um" || u == "\xC2\xB5m" || u == "\xCE\xBCm") return 1e-6;
  if (u == "nm") return 1e-9;
  if (u == "pm") return 1e-12;
  if (u == "A" || u == "\xC3\x85" || u == "\xE2\x84\xAB") return 1e-10;
  return -1.0;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
Status Material::Validate() const {
  const std::string w = "material " + name;
  if (!(youngs_modulus_pa > 1e3 && youngs_modulus_pa < 1e13))
    return RangeError(w, "youngs_modulus_pa", youngs_modulus_pa, "(1e3, 1e13) Pa");
  if (!(poisson >= 0 && poisson <= 0.5)) return RangeError(w, "poisson", poisson, "[0, 0.5]");
  if (!(work_of_adhesion_j_m2 >= 0 && work_of_adhesion_j_m2 <= 10))
    return RangeError(w, "work_of_adhesion_j_m2", work_of_adhesion_j_m2, "[0, 10] J/m^2");
  if (!(hamaker_j >= 0 && hamaker_j <= 1e-17)) return RangeError(w, "hamaker_j", hamaker_j, "[0, 1e-17] J");
  if (!(friction_g_pa >= 0 && friction_g_pa <= 1e11)) return RangeError(w, "friction_g_pa", friction_g_pa, "[0, 1e11] Pa");
  return Status::Ok();
}

std::vector<std::string> BuiltInMaterialNames() { return {"silicon", "fig_4_1_sample", "glass", "pdms"}; }

Result<Material> BuiltInMaterial(const std::string& name) {
  Material m;
  m.name = name;
  if (name == "silicon") return m;
  if (name == "fig_4_1_sample") {
    m.youngs_modulus_pa = 6e9;
    m.poisson = 0.27;
    return m;
  }
  if (name == "glass") {
    m.youngs_modulus_pa = 60e6;
    m.poisson = 0.2;
    return m;
  }
  if (name == "pdms") {
    m.youngs_modulus_pa = 2.5e6;
    m.poisson = 0.49;
    return m;
  }
  std::string all;
  for (const auto& n : BuiltInMaterialNames()) all += (all.empty() ? "" : ", ") + n;
  return Status::InvalidArgument("material: unknown built-in \"" + name + "\" (one of " + all + ")");
}

Result<Material> Material::FromJson(const Json& j, const std::string& path) {
  if (j.is_string()) {
    auto m = BuiltInMaterial(j.get<std::string>());
    if (!m.ok()) return m.status().WithPrefix(path);
    return m;
  }
  JsonReader r(j, path);
  Material m;
  if (r.has("builtin")) {
    auto b = BuiltInMaterial(r.string("builtin"));
    if (!b.ok()) {
      r.fail("builtin", b.message());
      return r.status();
    }
    m = *b;
  }
  m.name = r.string_or("name", m.name);
  m.youngs_modulus_pa = r.number_or("youngs_modulus_pa", m.youngs_modulus_pa, 1e3, 1e13);
  m.poisson = r.number_or("poisson", m.poisson, 0, 0.5);
  m.work_of_adhesion_j_m2 = r.number_or("work_of_adhesion_j_m2", m.work_of_adhesion_j_m2, 0, 10);
  m.hamaker_j = r.number_or("hamaker_j", m.hamaker_j, 0, 1e-17);
  m.friction_g_pa = r.number_or("friction_g_pa", m.friction_g_pa, 0, 1e11);
  return FinishFromJson(r, std::move(m), path);
}

namespace {
// Optional field "material" of the object j read by r: a built-in name or a Material object.
// *out is left as it is when the field is absent or wrong (the error goes to r).
void ReadMaterial(JsonReader& r, const Json& j, Material* out) {
  if (!r.has("material")) return;
  const Json& mj = j.at("material");
  if (mj.is_string())
    r.string("material");
  else
    r.object("material", true);
  auto m = Material::FromJson(mj, r.path_of("material"));
  if (!m.ok())
    r.merge(m.status());
  else
    *out = *m;
}
}  // namespace

// ---------------------------------------------------------------------------------------------
Status TipParams::Validate() const {
  if (!(radius_m > 0 && radius_m <= 10e-6)) return RangeError("tip", "radius_m", radius_m, "(0, 1e-5] m");
  if (!(half_angle_deg >= 1 && half_angle_deg <= 89)) return RangeError("tip", "half_angle_deg", half_angle_deg, "[1, 89] deg");
  return material.Validate();
}

Result<TipParams> TipParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  TipParams t;
  t.radius_m = r.number_or("radius_nm", t.radius_m * 1e9, 1e-3, 1e4) * 1e-9;
  t.half_angle_deg = r.number_or("half_angle_deg", t.half_angle_deg, 1, 89);
  ReadMaterial(r, j, &t.material);
  return FinishFromJson(r, std::move(t), path);
}

double TipParams::half_angle_rad() const { return Deg(half_angle_deg); }

double TipParams::Shape(double r) const noexcept {
  r = std::fabs(r);
  const double a = half_angle_rad(), R = radius_m;
  const double rt = R * std::cos(a);
  if (r <= rt) return R - std::sqrt(R * R - r * r);
  return R * (1.0 - std::sin(a)) + (r - rt) / std::tan(a);
}

double TipParams::InverseShape(double dz) const {
  if (dz <= 0) return 0.0;
  const double a = half_angle_rad(), R = radius_m;
  const double zt = R * (1.0 - std::sin(a));
  if (dz <= zt) return std::sqrt(std::max(0.0, 2.0 * R * dz - dz * dz));
  return R * std::cos(a) + (dz - zt) * std::tan(a);
}

// ---------------------------------------------------------------------------------------------
double HeightMap::Interpolate(double x, double y, bool wrap) const noexcept {
  if (nx <= 0 || ny <= 0) return 0.0;
  double u = (x - x0) / dx - 0.5, v = (y - y0) / dy - 0.5;
  auto index = [wrap](double w, int n, int& i0, int& i1, double& f) {
    if (wrap) {
      w = w - n * std::floor(w / n);
      i0 = static_cast<int>(std::floor(w));
      f = w - i0;
      if (i0 >= n) i0 = n - 1;
      i1 = (i0 + 1) % n;
      return;
    }
    if (w <= 0) {
      i0 = i1 = 0;
      f = 0;
      return;
    }
    if (w >= n - 1) {
      i0 = i1 = n - 1;
      f = 0;
      return;
    }
    i0 = static_cast<int>(std::floor(w));
    i1 = i0 + 1;
    f = w - i0;
  };
  int i0, i1, j0, j1;
  double fx, fy;
  index(u, nx, i0, i1, fx);
  index(v, ny, j0, j1, fy);
  const double a = At(i0, j0) + fx * (At(i1, j0) - At(i0, j0));
  const double b = At(i0, j1) + fx * (At(i1, j1) - At(i0, j1));
  return a + fy * (b - a);
}

Result<HeightMap> ReadHeightMapCsv(const std::string& path, double x_size, double y_size, double x_offset, double y_offset,
                                   double z_scale) {
  // A regular file of at most kMaxHeightMapBytes, read without blocking (no FIFO or device).
  auto text = ReadRegularFile(path, kMaxHeightMapBytes, "");
  if (!text.ok()) return text.status().WithPrefix("height map");
  std::istringstream in(*text);
  HeightMap m;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t' || c == '\r') c = ' ';
    std::istringstream is(line);
    std::vector<double> row;
    std::string tok;
    while (is >> tok) {
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0' || !std::isfinite(v))
        return Status::DataLoss("height map " + path + ":" + std::to_string(lineno) + ": \"" + tok + "\" is not a number");
      row.push_back(v * z_scale);
    }
    if (m.nx == 0) m.nx = static_cast<int>(row.size());
    if (static_cast<int>(row.size()) != m.nx)
      return Status::DataLoss("height map " + path + ":" + std::to_string(lineno) + ": " + std::to_string(row.size()) +
                              " values, expected " + std::to_string(m.nx));
    m.z.insert(m.z.end(), row.begin(), row.end());
    ++m.ny;
  }
  if (m.nx == 0 || m.ny == 0) return Status::DataLoss("height map " + path + ": no data");
  if (!(x_size > 0 && y_size > 0)) return Status::InvalidArgument("height map " + path + ": x_size/y_size must be > 0");
  m.dx = x_size / m.nx;
  m.dy = y_size / m.ny;
  m.x0 = x_offset;
  m.y0 = y_offset;
  return m;
}

Result<HeightMap> ReadGsf(const std::string& path) {
  auto text = ReadRegularFile(path, kMaxHeightMapBytes, "");
  if (!text.ok()) return text.status().WithPrefix("gsf");
  const std::string& data = *text;
  const std::string magic = "Gwyddion Simple Field 1.0\n";
  if (data.compare(0, magic.size(), magic) != 0) return Status::DataLoss("gsf " + path + ": missing \"Gwyddion Simple Field 1.0\" header");
  const size_t nul = data.find('\0');
  if (nul == std::string::npos) return Status::DataLoss("gsf " + path + ": header not NUL-terminated");
  std::map<std::string, std::string> kv;
  std::istringstream hs(data.substr(magic.size(), nul - magic.size()));
  std::string line;
  auto trim = [](std::string s) {
    const size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
    return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
  };
  while (std::getline(hs, line)) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    kv[trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
  }
  auto num = [&](const std::string& k, double def, bool required, double& out) -> Status {
    auto it = kv.find(k);
    if (it == kv.end()) {
      if (required) return Status::DataLoss("gsf " + path + ": " + k + " missing");
      out = def;
      return Status::Ok();
    }
    char* end = nullptr;
    out = std::strtod(it->second.c_str(), &end);
    if (end == it->second.c_str() || !std::isfinite(out))
      return Status::DataLoss("gsf " + path + ": " + k + " = \"" + it->second + "\" is not a number");
    return Status::Ok();
  };
  double xres, yres, xreal, yreal, xoff, yoff;
  AFM_RETURN_IF_ERROR(num("XRes", 0, true, xres));
  AFM_RETURN_IF_ERROR(num("YRes", 0, true, yres));
  AFM_RETURN_IF_ERROR(num("XReal", 1.0, false, xreal));
  AFM_RETURN_IF_ERROR(num("YReal", 1.0, false, yreal));
  AFM_RETURN_IF_ERROR(num("XOffset", 0.0, false, xoff));
  AFM_RETURN_IF_ERROR(num("YOffset", 0.0, false, yoff));
  if (!(xres >= 1 && xres <= 1e6 && xres == std::floor(xres)))
    return Status::DataLoss("gsf " + path + ": XRes = " + FormatNumber(xres) + " out of range [1, 1e6]");
  if (!(yres >= 1 && yres <= 1e6 && yres == std::floor(yres)))
    return Status::DataLoss("gsf " + path + ": YRes = " + FormatNumber(yres) + " out of range [1, 1e6]");
  if (!(xreal > 0 && yreal > 0)) return Status::DataLoss("gsf " + path + ": XReal/YReal must be > 0");
  const double xyu = UnitToMetres(kv.count("XYUnits") ? kv["XYUnits"] : "m");
  const double zu = UnitToMetres(kv.count("ZUnits") ? kv["ZUnits"] : "m");
  if (xyu < 0) return Status::DataLoss("gsf " + path + ": XYUnits = \"" + kv["XYUnits"] + "\" is not a length unit");
  if (zu < 0) return Status::DataLoss("gsf " + path + ": ZUnits = \"" + kv["ZUnits"] + "\" is not a length unit");
  HeightMap m;
  m.nx = static_cast<int>(xres);
  m.ny = static_cast<int>(yres);
  m.dx = xreal * xyu / m.nx;
  m.dy = yreal * xyu / m.ny;
  m.x0 = xoff * xyu;
  m.y0 = yoff * xyu;
  const size_t offset = (nul / 4 + 1) * 4;
  const size_t count = static_cast<size_t>(m.nx) * m.ny;
  if (data.size() < offset + 4 * count)
    return Status::DataLoss("gsf " + path + ": data truncated (" + std::to_string(data.size() - std::min(data.size(), offset)) +
                            " bytes, expected " + std::to_string(4 * count) + ")");
  m.z.resize(count);
  for (size_t k = 0; k < count; ++k) {
    uint32_t u;
    std::memcpy(&u, data.data() + offset + 4 * k, 4);
    if constexpr (std::endian::native == std::endian::big) u = __builtin_bswap32(u);
    float f;
    std::memcpy(&f, &u, 4);
    m.z[k] = static_cast<double>(f) * zu;
  }
  return m;
}

Status WriteGsf(const std::string& path, const HeightMap& m, const std::string& title) {
  std::ofstream out(path, std::ios::binary);
  if (!out) return Status::Io("gsf " + path + ": cannot write");
  char buf[512];
  std::string h = "Gwyddion Simple Field 1.0\n";
  std::snprintf(buf, sizeof buf, "XRes = %d\nYRes = %d\nXReal = %.17g\nYReal = %.17g\nXOffset = %.17g\nYOffset = %.17g\n", m.nx, m.ny,
                m.nx * m.dx, m.ny * m.dy, m.x0, m.y0);
  h += buf;
  h += "XYUnits = m\nZUnits = m\n";
  if (!title.empty()) h += "Title = " + title + "\n";
  h.append(4 - h.size() % 4, '\0');
  out.write(h.data(), static_cast<std::streamsize>(h.size()));
  for (double z : m.z) {
    float f = static_cast<float>(z);
    uint32_t u;
    std::memcpy(&u, &f, 4);
    if constexpr (std::endian::native == std::endian::big) u = __builtin_bswap32(u);
    out.write(reinterpret_cast<const char*>(&u), 4);
  }
  if (!out) return Status::Io("gsf " + path + ": write failed");
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------------
Status SampleParams::Validate() const {
  const std::string w = "sample " + name;
  if (!(std::fabs(offset_m) <= 1e-3)) return RangeError(w, "offset_m", offset_m, "[-1e-3, 1e-3] m");
  if (!(std::fabs(slope_x) < 1)) return RangeError(w, "slope_x", slope_x, "(-1, 1)");
  if (!(std::fabs(slope_y) < 1)) return RangeError(w, "slope_y", slope_y, "(-1, 1)");
  if (!(std::fabs(angle_deg) <= 360)) return RangeError(w, "angle_deg", angle_deg, "[-360, 360] deg");
  if (!(std::fabs(phase_m) <= 1e-2)) return RangeError(w, "phase_m", phase_m, "[-1e-2, 1e-2] m");
  const bool pattern = kind == SampleKind::kSteps || kind == SampleKind::kGrating || kind == SampleKind::kTiltedStep;
  if (pattern && !(height_m >= 0 && height_m <= 1e-4)) return RangeError(w, "height_m", height_m, "[0, 1e-4] m");
  if ((kind == SampleKind::kSteps || kind == SampleKind::kGrating) && !(pitch_m > 1e-9 && pitch_m < 1e-2))
    return RangeError(w, "pitch_m", pitch_m, "(1e-9, 1e-2) m");
  if (kind == SampleKind::kSteps && !(duty > 0 && duty < 1)) return RangeError(w, "duty", duty, "(0, 1)");
  if ((kind == SampleKind::kSteps || kind == SampleKind::kTiltedStep) && !(sidewall_deg > 0 && sidewall_deg <= 90))
    return RangeError(w, "sidewall_deg", sidewall_deg, "(0, 90] deg");
  if (kind == SampleKind::kSteps && sidewall_deg < 90) {
    const double run = height_m / std::tan(Deg(sidewall_deg));
    const double room = std::min(duty, 1.0 - duty) * pitch_m;
    if (!(run <= room))
      return Status::InvalidArgument(w + ": sidewall_deg = " + FormatNumber(sidewall_deg) + " too shallow: a sidewall run of " +
                                     FormatNumber(run) + " m does not fit the top/bottom width " + FormatNumber(room) + " m");
  }
  if (kind == SampleKind::kHeightMap) {
    if (path.empty()) return Status::InvalidArgument(w + ": path must name a .csv or .gsf file");
    if (format != "auto" && format != "csv" && format != "gsf")
      return Status::InvalidArgument(w + ": format = \"" + format + "\" is not one of \"auto\", \"csv\", \"gsf\"");
    if (!(x_size_m > 0 && x_size_m < 1)) return RangeError(w, "x_size_m", x_size_m, "(0, 1) m");
    if (!(y_size_m > 0 && y_size_m < 1)) return RangeError(w, "y_size_m", y_size_m, "(0, 1) m");
    if (!(std::fabs(x_offset_m) < 1)) return RangeError(w, "x_offset_m", x_offset_m, "(-1, 1) m");
    if (!(std::fabs(y_offset_m) < 1)) return RangeError(w, "y_offset_m", y_offset_m, "(-1, 1) m");
    if (!(z_scale > 0 && z_scale <= 1)) return RangeError(w, "z_scale", z_scale, "(0, 1] m per unit");
  }
  return material.Validate();
}

std::vector<std::string> BuiltInSampleNames() {
  return {"si_steps_530", "si_steps_1046", "si_steps_1590", "grating_sin", "grating_square", "tilted_step", "flat"};
}

Result<SampleParams> BuiltInSample(const std::string& name) {
  SampleParams p;
  p.name = name;
  if (name == "si_steps_530") return p;
  if (name == "si_steps_1046") {
    p.height_m = 1046e-9;
    return p;
  }
  if (name == "si_steps_1590") {
    p.height_m = 1590e-9;
    return p;
  }
  if (name == "grating_sin" || name == "grating_square") {
    p.kind = SampleKind::kGrating;
    const bool sq = name == "grating_square";
    p.profile = sq ? GratingProfile::kSquare : GratingProfile::kSinusoidal;
    p.pitch_m = sq ? 3e-6 : 2e-6;
    p.height_m = sq ? 200e-9 : 100e-9;
    return p;
  }
  if (name == "tilted_step") {
    p.kind = SampleKind::kTiltedStep;
    p.slope_x = 0.01;
    return p;
  }
  if (name == "flat") {
    p.kind = SampleKind::kFlat;
    p.height_m = 0.0;
    return p;
  }
  std::string all;
  for (const auto& n : BuiltInSampleNames()) all += (all.empty() ? "" : ", ") + n;
  return Status::InvalidArgument("sample: unknown built-in \"" + name + "\" (one of " + all + ")");
}

Result<SampleParams> SampleParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  SampleParams p;
  if (r.has("builtin")) {
    auto b = BuiltInSample(r.string("builtin"));
    if (!b.ok()) {
      r.fail("builtin", b.message());
      return r.status();
    }
    p = *b;
  } else {
    const std::string t = r.choice("type", {"flat", "steps", "grating", "tilted_step", "height_map"});
    if (!r.ok()) return r.status();
    p.kind = t == "flat"          ? SampleKind::kFlat
             : t == "steps"       ? SampleKind::kSteps
             : t == "grating"     ? SampleKind::kGrating
             : t == "tilted_step" ? SampleKind::kTiltedStep
                                  : SampleKind::kHeightMap;
    p.name = t;
    if (p.kind == SampleKind::kGrating) {
      p.pitch_m = 2e-6;
      p.height_m = 100e-9;
    }
    if (p.kind == SampleKind::kFlat || p.kind == SampleKind::kHeightMap) p.height_m = 0.0;
  }
  p.name = r.string_or("name", p.name);
  p.offset_m = r.number_or("offset_nm", p.offset_m * 1e9, -1e6, 1e6) * 1e-9;
  p.slope_x = r.number_or("slope_x", p.slope_x, -0.999, 0.999);
  p.slope_y = r.number_or("slope_y", p.slope_y, -0.999, 0.999);
  const bool pattern = p.kind == SampleKind::kSteps || p.kind == SampleKind::kGrating || p.kind == SampleKind::kTiltedStep;
  if (pattern) {
    p.height_m = r.number_or("height_nm", p.height_m * 1e9, 0, 1e5) * 1e-9;
    p.phase_m = r.number_or("phase_um", p.phase_m * 1e6, -1e4, 1e4) * 1e-6;
    p.angle_deg = r.number_or("angle_deg", p.angle_deg, -360, 360);
  }
  if (p.kind == SampleKind::kSteps || p.kind == SampleKind::kGrating)
    p.pitch_m = r.number_or("pitch_um", p.pitch_m * 1e6, 1e-3, 1e4) * 1e-6;
  if (p.kind == SampleKind::kSteps) p.duty = r.number_or("duty", p.duty, 1e-6, 1 - 1e-6);
  if (p.kind == SampleKind::kSteps || p.kind == SampleKind::kTiltedStep)
    p.sidewall_deg = r.number_or("sidewall_deg", p.sidewall_deg, 1e-3, 90);
  if (p.kind == SampleKind::kGrating) {
    const std::string pr = r.choice_or("profile", p.profile == GratingProfile::kSquare ? "square" : "sinusoidal", {"sinusoidal", "square"});
    p.profile = pr == "square" ? GratingProfile::kSquare : GratingProfile::kSinusoidal;
  }
  if (p.kind == SampleKind::kHeightMap) {
    p.path = r.string("path");
    p.format = r.choice_or("format", p.format, {"auto", "csv", "gsf"});
    p.x_size_m = r.number_or("x_size_um", p.x_size_m * 1e6, 1e-6, 1e6) * 1e-6;
    p.y_size_m = r.number_or("y_size_um", p.y_size_m * 1e6, 1e-6, 1e6) * 1e-6;
    p.x_offset_m = r.number_or("x_offset_um", p.x_offset_m * 1e6, -1e6, 1e6) * 1e-6;
    p.y_offset_m = r.number_or("y_offset_um", p.y_offset_m * 1e6, -1e6, 1e6) * 1e-6;
    p.z_scale = r.number_or("z_scale_m", p.z_scale, 1e-15, 1);
    p.wrap = r.boolean_or("wrap", p.wrap);
  }
  ReadMaterial(r, j, &p.material);
  return FinishFromJson(r, std::move(p), path);
}

// ---------------------------------------------------------------------------------------------
Result<Sample> Sample::Create(const SampleParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  Sample s;
  s.p_ = p;
  s.cos_ = std::cos(Deg(p.angle_deg));
  s.sin_ = std::sin(Deg(p.angle_deg));
  switch (p.kind) {
    case SampleKind::kFlat:
      s.pmin_ = s.pmax_ = 0.0;
      break;
    case SampleKind::kSteps:
    case SampleKind::kGrating:
    case SampleKind::kTiltedStep:
      s.pmin_ = 0.0;
      s.pmax_ = p.height_m;
      break;
    case SampleKind::kHeightMap: {
      std::string fmt = p.format;
      if (fmt == "auto") {
        auto ends = [&](const std::string& e) {
          return p.path.size() >= e.size() &&
                 std::equal(e.rbegin(), e.rend(), p.path.rbegin(), [](char a, char b) { return std::tolower(a) == std::tolower(b); });
        };
        fmt = ends(".gsf") ? "gsf" : ends(".csv") || ends(".txt") ? "csv" : "";
        if (fmt.empty())
          return Status::InvalidArgument("sample " + p.name + ": path \"" + p.path +
                                         "\": cannot tell the format from the extension (set format to csv or gsf)");
      }
      Result<HeightMap> m =
          fmt == "gsf" ? ReadGsf(p.path) : ReadHeightMapCsv(p.path, p.x_size_m, p.y_size_m, p.x_offset_m, p.y_offset_m, p.z_scale);
      if (!m.ok()) return m.status().WithPrefix("sample " + p.name);
      s.pmin_ = *std::min_element(m->z.begin(), m->z.end());
      s.pmax_ = *std::max_element(m->z.begin(), m->z.end());
      s.map_ = std::make_shared<const HeightMap>(std::move(*m));
      break;
    }
  }
  return s;
}

double Sample::plane_slope() const { return std::hypot(p_.slope_x, p_.slope_y); }

double Sample::Pattern(double x, double y) const noexcept {
  const SampleParams& p = p_;
  const double u = x * cos_ + y * sin_ - p.phase_m;
  auto ramp = [](double s) { return std::clamp(s, 0.0, 1.0); };
  switch (p.kind) {
    case SampleKind::kFlat:
      return 0.0;
    case SampleKind::kHeightMap:
      return map_->Interpolate(x, y, p.wrap);
    case SampleKind::kGrating:
      if (p.profile == GratingProfile::kSinusoidal) return 0.5 * p.height_m * (1.0 - std::cos(2.0 * kPi * u / p.pitch_m));
      [[fallthrough]];
    case SampleKind::kSteps: {
      const double duty = p.kind == SampleKind::kGrating ? 0.5 : p.duty;
      const double hw = 0.5 * duty * p.pitch_m;
      double v = u - hw;
      v -= p.pitch_m * std::floor(v / p.pitch_m + 0.5);
      const double d = std::fabs(v);
      if (p.kind == SampleKind::kGrating || p.sidewall_deg >= 90.0) return d <= hw ? p.height_m : 0.0;
      const double run = p.height_m / std::tan(Deg(p.sidewall_deg));
      return p.height_m * ramp((hw - d) / run + 0.5);
    }
    case SampleKind::kTiltedStep: {
      if (p.sidewall_deg >= 90.0) return u >= 0 ? p.height_m : 0.0;
      const double run = p.height_m / std::tan(Deg(p.sidewall_deg));
      return p.height_m * ramp(u / run + 0.5);
    }
  }
  return 0.0;
}

double Sample::Height(double x, double y) const noexcept { return p_.offset_m + p_.slope_x * x + p_.slope_y * y + Pattern(x, y); }

// ---------------------------------------------------------------------------------------------
Status DilationGrid::Validate() const {
  if (!(dx_m > 0 && dx_m <= 1e-3)) return RangeError("dilation grid", "dx_m", dx_m, "(0, 1e-3] m");
  if (!(x_max_m > x_min_m)) return RangeError("dilation grid", "x_max_m", x_max_m, "(x_min_m, inf)");
  if (!((x_max_m - x_min_m) / dx_m <= 1e7)) return RangeError("dilation grid", "dx_m", dx_m, "at most 1e7 points per line");
  if (y_m.empty()) return Status::InvalidArgument("dilation grid: y_m needs at least one scan line");
  for (size_t j = 1; j < y_m.size(); ++j)
    if (!(y_m[j] > y_m[j - 1]))
      return Status::InvalidArgument("dilation grid: y_m[" + std::to_string(j) + "] must exceed y_m[" + std::to_string(j - 1) + "]");
  if (!(footprint_dy_m >= 0 && footprint_dy_m <= 1e-3)) return RangeError("dilation grid", "footprint_dy_m", footprint_dy_m, "[0, 1e-3] m");
  return Status::Ok();
}

Result<std::vector<double>> DilateLine(const Sample& s, const TipParams& tip, double y, double x_min, double x_max, double dx,
                                       FootprintMode mode, double footprint_dy) {
  AFM_RETURN_IF_ERROR(tip.Validate());
  DilationGrid g;
  g.x_min_m = x_min;
  g.x_max_m = x_max;
  g.dx_m = dx;
  g.y_m = {y};
  g.footprint_dy_m = footprint_dy;
  AFM_RETURN_IF_ERROR(g.Validate());
  const double dy = footprint_dy > 0 ? footprint_dy : dx;
  const double slope = s.plane_slope();
  const double cone = 1.0 / std::tan(tip.half_angle_rad());
  if (!(slope < 0.999 * cone))
    return Status::InvalidArgument("dilation: sample plane slope " + FormatNumber(slope) + " is as steep as the tip cone (" +
                                   FormatNumber(cone) + " for half-angle " + FormatNumber(tip.half_angle_deg) + " deg)");
  // Search radius: beyond r_max no point can rise above the one under the apex:
  // t(r) >= (pattern range) + slope r.
  const double range = s.pattern_max() - s.pattern_min();
  auto g_of = [&](double r) { return tip.Shape(r) - slope * r - range; };
  double rmax = 0.0;
  if (range > 0 || slope > 0) {
    double hi = std::max(tip.radius_m, dx);
    while (g_of(hi) <= 0) hi *= 2.0;
    double lo = 0.0;
    for (int it = 0; it < 100; ++it) {
      const double mid = 0.5 * (lo + hi);
      (g_of(mid) > 0 ? hi : lo) = mid;
    }
    rmax = hi + dx;
  }
  const int n = static_cast<int>(std::llround((x_max - x_min) / dx)) + 1;
  const int K = mode == FootprintMode::kFull2d ? static_cast<int>(std::floor(rmax / dy)) : 0;
  const int M = static_cast<int>(std::ceil(rmax / dx));
  const int W = n + 2 * M;
  const int rows = 2 * K + 1;
  std::vector<double> h(static_cast<size_t>(rows) * W);
  for (int k = -K; k <= K; ++k)
    for (int i = 0; i < W; ++i) h[static_cast<size_t>(k + K) * W + i] = s.Height(x_min + (i - M) * dx, y + k * dy);

  struct Off {
    int k, m;
    double t;
  };
  std::vector<Off> offs;
  std::vector<int> mk(rows, 0);
  for (int k = -K; k <= K; ++k) {
    const double yk = k * dy;
    const double rem = rmax * rmax - yk * yk;
    const int mm = rem > 0 ? std::min(M, static_cast<int>(std::floor(std::sqrt(rem) / dx))) : 0;
    mk[k + K] = mm;
    for (int m = -mm; m <= mm; ++m) {
      if (k == 0 && m == 0) continue;
      offs.push_back({k, m, tip.Shape(std::hypot(yk, m * dx))});
    }
  }
  std::sort(offs.begin(), offs.end(), [](const Off& a, const Off& b) { return a.t < b.t; });

  // Local upper bound: max of raw heights over each row's window (sliding maximum).
  std::vector<double> bound(n, -1e300);
  std::deque<int> dq;
  for (int k = 0; k < rows; ++k) {
    const double* row = h.data() + static_cast<size_t>(k) * W;
    const int mm = mk[k];
    dq.clear();
    int next = 0;  // next ext index to push
    for (int i = 0; i < n; ++i) {
      const int lo = i + M - mm, hi = i + M + mm;
      while (next <= hi) {
        while (!dq.empty() && row[dq.back()] <= row[next]) dq.pop_back();
        dq.push_back(next++);
      }
      while (dq.front() < lo) dq.pop_front();
      bound[i] = std::max(bound[i], row[dq.front()]);
    }
  }
  std::vector<double> out(n);
  const double* row0 = h.data() + static_cast<size_t>(K) * W;
  for (int i = 0; i < n; ++i) {
    double best = row0[i + M];
    const double ub = bound[i];
    for (const Off& o : offs) {
      if (o.t >= ub - best) break;
      const double v = h[static_cast<size_t>(o.k + K) * W + (i + M + o.m)] - o.t;
      if (v > best) best = v;
    }
    out[i] = best;
  }
  return out;
}

Result<DilatedSurface> DilatedSurface::Compute(const Sample& s, const TipParams& tip, const DilationGrid& g) {
  AFM_RETURN_IF_ERROR(g.Validate());
  DilatedSurface d;
  d.x0_ = g.x_min_m;
  d.dx_ = g.dx_m;
  d.y_ = g.y_m;
  for (double y : g.y_m) {
    auto line = DilateLine(s, tip, y, g.x_min_m, g.x_max_m, g.dx_m, g.mode, g.footprint_dy_m);
    if (!line.ok()) return line.status();
    d.n_ = static_cast<int>(line->size());
    d.z_.insert(d.z_.end(), line->begin(), line->end());
  }
  return d;
}

double DilatedSurface::LineAt(int j, double x) const noexcept {
  const double* z = line(j);
  double u = (x - x0_) / dx_;
  if (!(u > 0)) return z[0];
  if (u >= n_ - 1) return z[n_ - 1];
  const int i = static_cast<int>(u);
  const double f = u - i;
  return z[i] + f * (z[i + 1] - z[i]);
}

double DilatedSurface::Height(double x, double y) const noexcept {
  const int L = lines();
  if (L == 0 || n_ == 0) return 0.0;
  if (L == 1 || !(y > y_[0])) return LineAt(0, x);
  if (y >= y_[L - 1]) return LineAt(L - 1, x);
  const int j = static_cast<int>(std::upper_bound(y_.begin(), y_.end(), y) - y_.begin()) - 1;
  const double f = (y - y_[j]) / (y_[j + 1] - y_[j]);
  const double a = LineAt(j, x), b = LineAt(j + 1, x);
  return a + f * (b - a);
}

}  // namespace afm::physics
