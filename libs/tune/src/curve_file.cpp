// Force-curve file formats; contracts in curve_file.hpp.
#include "afm/tune/curve_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

namespace afm::tune {
namespace {

constexpr size_t kMaxBytes = 64u << 20;
constexpr size_t kMaxRows = 2'000'000;

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cell);
      cell.clear();
    } else if (c != '\r') {
      cell.push_back(c);
    }
  }
  out.push_back(cell);
  return out;
}

bool Number(const std::string& s, double* v) {
  const char* b = s.c_str();
  while (*b == ' ' || *b == '\t') ++b;
  if (*b == '\0') return false;
  char* e = nullptr;
  errno = 0;
  const double x = std::strtod(b, &e);
  while (*e == ' ' || *e == '\t') ++e;
  if (*e != '\0' || errno == ERANGE || !std::isfinite(x)) return false;
  *v = x;
  return true;
}

Status Bad(const std::string& name, size_t line, const std::string& why) {
  return Status::InvalidArgument(name + ":" + std::to_string(line) + ": " + why);
}

Result<ForceCurveData> ParseAfmWorkshop(std::istringstream& in, const std::string& name) {
  std::string line;
  size_t ln = 0;
  std::vector<std::string> head;
  while (std::getline(in, line)) {
    ++ln;
    if (line.rfind("Extend Z-Sense", 0) == 0) {
      head = SplitCsv(line);
      break;
    }
  }
  if (head.size() != 4) return Bad(name, ln, "no 'Extend Z-Sense(nm),...' header of four columns (AFM Workshop format)");
  ForceCurveData d;
  d.source = name;
  d.z_kind = ZKind::kLength;
  double yscale = 1.0;
  if (head[1].find("(V)") != std::string::npos && head[3].find("(V)") != std::string::npos) {
    d.y_kind = YKind::kDeflection;
  } else if (head[1].find("(nN)") != std::string::npos && head[3].find("(nN)") != std::string::npos) {
    d.y_kind = YKind::kForce;
    yscale = 1e-9;
  } else {
    return Bad(name, ln, "deflection columns must both be in (V) or both in (nN)");
  }
  if (head[0].find("(nm)") == std::string::npos || head[2].find("(nm)") == std::string::npos)
    return Bad(name, ln, "Z-Sense columns must be in (nm)");
  size_t rows = 0;
  while (std::getline(in, line)) {
    ++ln;
    if (line.empty() || line == "\r") continue;
    if (++rows > kMaxRows) return Bad(name, ln, "more than 2000000 rows");
    const auto c = SplitCsv(line);
    if (c.size() != 4) return Bad(name, ln, "expected 4 columns, got " + std::to_string(c.size()));
    double v[4];
    bool have[4];
    for (int k = 0; k < 4; ++k) {
      have[k] = Number(c[k], &v[k]);
      if (!have[k] && !c[k].empty()) return Bad(name, ln, "column " + std::to_string(k + 1) + " is not a finite number");
    }
    // The shorter branch ends with empty cells.
    if (have[0] != have[1] || have[2] != have[3]) return Bad(name, ln, "a z without its deflection (or the reverse)");
    if (have[0]) {
      d.approach_z.push_back(v[0] * 1e-9);
      d.approach_y.push_back(v[1] * yscale);
    }
    if (have[2]) {
      d.retract_z.push_back(v[2] * 1e-9);
      d.retract_y.push_back(v[3] * yscale);
    }
  }
  return d;
}

Result<ForceCurveData> ParseSpectroscopy(std::istringstream& in, const std::string& name) {
  std::string line;
  std::getline(in, line);
  // afm spectroscopy names the column "phase(0=approach,1=retract)", with a comma in the name.
  if (const size_t at = line.find("phase(0=approach,1=retract)"); at != std::string::npos)
    line.replace(at, std::string("phase(0=approach,1=retract)").size(), "phase");
  const auto head = SplitCsv(line);
  int ip = -1, iph = -1, ivz = -1, ipsd = -1;
  for (int k = 0; k < static_cast<int>(head.size()); ++k) {
    if (head[k] == "point") ip = k;
    if (head[k].rfind("phase", 0) == 0) iph = k;
    if (head[k] == "vz_V") ivz = k;
    if (head[k] == "psd_V") ipsd = k;
  }
  if (ip < 0 || iph < 0 || ivz < 0 || ipsd < 0) return Bad(name, 1, "expected the columns point, phase, vz_V, psd_V (afm spectroscopy)");
  ForceCurveData d;
  d.source = name;
  d.z_kind = ZKind::kControl;
  d.y_kind = YKind::kDeflection;
  size_t ln = 1, rows = 0;
  while (std::getline(in, line)) {
    ++ln;
    if (line.empty() || line == "\r") continue;
    if (++rows > kMaxRows) return Bad(name, ln, "more than 2000000 rows");
    const auto c = SplitCsv(line);
    if (c.size() != head.size()) return Bad(name, ln, "expected " + std::to_string(head.size()) + " columns");
    double p, ph, vz, psd;
    if (!Number(c[ip], &p) || !Number(c[iph], &ph) || !Number(c[ivz], &vz) || !Number(c[ipsd], &psd))
      return Bad(name, ln, "a cell is not a finite number");
    if (p != 0) continue;  // the first point only
    if (ph == 0) {
      d.approach_z.push_back(vz);
      d.approach_y.push_back(psd);
    } else if (ph == 1) {
      d.retract_z.push_back(vz);
      d.retract_y.push_back(psd);
    } else {
      return Bad(name, ln, "phase must be 0 (approach) or 1 (retract)");
    }
  }
  return d;
}

}  // namespace

Result<ForceCurveData> ParseForceCurveText(const std::string& text, const std::string& name) {
  if (text.size() > kMaxBytes) return Status::InvalidArgument(name + ": larger than 64 MiB");
  std::istringstream in(text);
  Result<ForceCurveData> d = Status::InvalidArgument(name + ": not a known force-curve format (AFM Workshop export, afm spectroscopy CSV)");
  if (text.rfind("Force-Distance Curve", 0) == 0)
    d = ParseAfmWorkshop(in, name);
  else if (text.rfind("point,", 0) == 0)
    d = ParseSpectroscopy(in, name);
  if (!d.ok()) return d;
  AFM_RETURN_IF_ERROR(d->Validate().WithPrefix(name));
  return d;
}

Result<ForceCurveData> ReadForceCurveFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::NotFound(path + ": cannot open");
  f.seekg(0, std::ios::end);
  const auto size = f.tellg();
  if (size < 0) return Status::Io(path + ": cannot read");
  if (static_cast<size_t>(size) > kMaxBytes) return Status::InvalidArgument(path + ": larger than 64 MiB");
  f.seekg(0);
  std::string text(static_cast<size_t>(size), '\0');
  if (!f.read(text.data(), size)) return Status::Io(path + ": cannot read");
  return ParseForceCurveText(text, path);
}

}  // namespace afm::tune
