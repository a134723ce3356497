// Sweep planning (afm/scan/sweep.hpp).
#include "afm/scan/sweep.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "afm/core/json_limits.hpp"
#include "afm/scan/job.hpp"

namespace afm::scan {
namespace {

Status Bad(const std::string& path, const std::string& what) { return Status::InvalidArgument(path + ": " + what); }

Result<Json::json_pointer> Pointer(const std::string& s, const std::string& path) {
  if (s.empty() || s[0] != '/') return Bad(path, "a JSON pointer starting with '/' (e.g. \"/controller/params/ki\")");
  if (s.size() > 256) return Bad(path, "longer than 256 characters");
  try {
    Json::json_pointer p(s);
    if (p.empty()) return Bad(path, "empty pointer");
    if (s == "/schema") return Bad(path, "\"/schema\" cannot be swept");
    return p;
  } catch (const std::exception& e) {
    return Bad(path, std::string("not a JSON pointer (") + e.what() + ")");
  }
}

Result<SweepAxis> AxisFromJson(const Json& a, const std::string& path, std::mt19937_64* rng) {
  if (!a.is_object()) return Bad(path, "expected {\"field\", and \"values\" | \"range\" | \"random\"}");
  SweepAxis ax;
  JsonReader r(a, path);
  ax.field = r.string("field");
  if (!r.ok()) return r.status();
  auto p = Pointer(ax.field, path + ".field");
  if (!p.ok()) return p.status();
  const int kinds = a.contains("values") + a.contains("range") + a.contains("random");
  if (kinds != 1) return Bad(path, "give exactly one of \"values\", \"range\", \"random\"");
  if (const Json* v = r.array("values", false)) {
    if (v->empty() || v->size() > kMaxSweepPoints) return Bad(path + ".values", "1 to " + std::to_string(kMaxSweepPoints) + " values");
    for (const auto& x : *v) ax.values.push_back(x);
  }
  if (const Json* g = r.object("range", false)) {
    JsonReader rr(*g, path + ".range");
    const double from = rr.number("from", -1e300, 1e300), to = rr.number("to", -1e300, 1e300);
    const int n = rr.integer("count", 2, static_cast<int>(kMaxSweepPoints));
    const bool lg = rr.boolean_or("log", false);
    rr.reject_unknown();
    if (!rr.ok()) return rr.status();
    if (lg && !(from > 0 && to > 0)) return Bad(path + ".range", "log needs from > 0 and to > 0");
    for (int k = 0; k < n; ++k) {
      const double u = static_cast<double>(k) / (n - 1);
      const double v = lg ? std::pow(10.0, std::log10(from) + u * (std::log10(to) - std::log10(from))) : from + u * (to - from);
      ax.values.push_back(k == 0 ? from : k == n - 1 ? to : v);  // the ends exactly as given
    }
  }
  if (const Json* g = r.object("random", false)) {
    JsonReader rr(*g, path + ".random");
    const double lo = rr.number("min", -1e300, 1e300), hi = rr.number("max", -1e300, 1e300);
    const int n = rr.integer("count", 1, static_cast<int>(kMaxSweepPoints));
    const bool lg = rr.boolean_or("log", false), integer = rr.boolean_or("integer", false);
    rr.reject_unknown();
    if (!rr.ok()) return rr.status();
    if (!(hi >= lo)) return Bad(path + ".random", "needs max >= min");
    if (lg && !(lo > 0)) return Bad(path + ".random", "log needs min > 0");
    for (int k = 0; k < n; ++k) {
      const double u = static_cast<double>((*rng)() >> 11) * 0x1.0p-53;  // [0, 1), the same on every platform
      double x = lg ? std::pow(10.0, std::log10(lo) + u * (std::log10(hi) - std::log10(lo))) : lo + u * (hi - lo);
      if (integer) {
        x = std::round(x);
        ax.values.push_back(static_cast<int64_t>(x));
      } else {
        ax.values.push_back(x);
      }
    }
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return ax;
}

}  // namespace

Result<Sweep> Sweep::FromJson(const Json& doc, const std::string& dir) {
  if (!doc.is_object()) return Bad("sweep", "expected an object (schema afm-sweep/1)");
  Sweep s;
  Json rest = doc;  // "base" (a path or an object) is read by hand below
  rest.erase("base");
  JsonReader r(rest, "sweep");
  const std::string schema = r.string("schema");
  if (r.ok() && schema != kSweepSchema) r.fail("schema", "'" + schema.substr(0, 64) + "' unknown (allowed " + kSweepSchema + ")");
  s.combine = r.choice_or("combine", "cross", {"cross", "zip"});
  const double seed = r.number_or("seed", 1, 0, 9007199254740992.0);
  if (!r.ok()) return r.status();
  s.seed = static_cast<uint64_t>(seed);
  if (!doc.contains("base")) return Bad("sweep.base", "missing (a job object or the path of a job file)");
  const Json& b = doc["base"];
  if (b.is_string()) {
    const std::string p = b.get<std::string>();
    const std::string full = std::filesystem::path(p).is_absolute() ? p : (std::filesystem::path(dir) / p).string();
    auto j = ReadJsonFile(full, kJobJsonLimits);
    if (!j.ok()) return j.status().WithPrefix("sweep.base");
    s.base = *j;
  } else if (b.is_object()) {
    s.base = b;
  } else {
    return Bad("sweep.base", "expected a job object or the path of a job file");
  }
  const Json* axes = r.array("axes", true);
  if (!r.ok()) return r.status();
  if (axes->empty() || axes->size() > 8) return Bad("sweep.axes", "1 to 8 axes");
  std::mt19937_64 rng(s.seed);
  for (size_t i = 0; i < axes->size(); ++i) {
    auto a = AxisFromJson((*axes)[i], "sweep.axes[" + std::to_string(i) + "]", &rng);
    if (!a.ok()) return a.status();
    for (const auto& other : s.axes)
      if (other.field == a->field) return Bad("sweep.axes[" + std::to_string(i) + "].field", "'" + a->field + "' is swept twice");
    s.axes.push_back(std::move(*a));
  }
  if (const Json* f = r.array("figures", false)) {
    s.figures.clear();
    if (f->empty() || f->size() > 64) return Bad("sweep.figures", "1 to 64 JSON pointers into summary.json");
    for (size_t i = 0; i < f->size(); ++i) {
      const std::string path = "sweep.figures[" + std::to_string(i) + "]";
      if (!(*f)[i].is_string()) return Bad(path, "expected a JSON pointer string");
      auto p = Pointer((*f)[i].get<std::string>(), path);
      if (!p.ok()) return p.status();
      s.figures.push_back((*f)[i].get<std::string>());
    }
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (s.combine == "zip")
    for (const auto& a : s.axes)
      if (a.values.size() != s.axes[0].values.size())
        return Bad("sweep.axes", "\"zip\" needs every axis of the same length (" + a.field + " has " + std::to_string(a.values.size()) +
                                     ", " + s.axes[0].field + " " + std::to_string(s.axes[0].values.size()) + ")");
  if (s.PointCount() > kMaxSweepPoints)
    return Bad("sweep.axes", std::to_string(s.PointCount()) + " points, more than " + std::to_string(kMaxSweepPoints));
  return s;
}

Result<Sweep> Sweep::Load(const std::string& file) {
  auto j = ReadJsonFile(file, kJobJsonLimits);
  if (!j.ok()) return j.status();
  return FromJson(*j,
                  std::filesystem::path(file).parent_path().string().empty() ? "." : std::filesystem::path(file).parent_path().string());
}

size_t Sweep::PointCount() const {
  if (axes.empty()) return 0;
  if (combine == "zip") return axes[0].values.size();
  size_t n = 1;
  for (const auto& a : axes) {
    if (a.values.size() > kMaxSweepPoints / std::max<size_t>(1, n)) return kMaxSweepPoints + 1;
    n *= a.values.size();
  }
  return n;
}

Result<std::vector<SweepPoint>> Sweep::Points() const {
  const size_t n = PointCount();
  if (n == 0 || n > kMaxSweepPoints) return Bad("sweep.axes", "no points or too many");
  std::vector<SweepPoint> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    SweepPoint p;
    p.index = i;
    p.job = base;
    size_t rest = i;
    std::vector<size_t> idx(axes.size());
    for (size_t k = axes.size(); k-- > 0;) {
      idx[k] = combine == "zip" ? i : rest % axes[k].values.size();
      if (combine != "zip") rest /= axes[k].values.size();
    }
    for (size_t k = 0; k < axes.size(); ++k) {
      const Json& v = axes[k].values[idx[k]];
      p.params.push_back(v);
      try {
        p.job[Json::json_pointer(axes[k].field)] = v;
      } catch (const std::exception& e) {
        return Bad("sweep point " + std::to_string(i) + " (" + axes[k].field + ")", std::string("cannot set the field: ") + e.what());
      }
    }
    auto job = Job::FromJson(p.job, "sweep point " + std::to_string(i));
    if (!job.ok()) return job.status();
    out.push_back(std::move(p));
  }
  return out;
}

double SweepFigure(const Json& summary, const std::string& pointer) {
  try {
    const Json::json_pointer p(pointer);
    if (!summary.contains(p)) return NAN;
    const Json& v = summary.at(p);
    if (v.is_number()) return v.get<double>();
    if (v.is_boolean()) return v.get<bool>() ? 1.0 : 0.0;
  } catch (const std::exception&) {}
  return NAN;
}

std::string SweepCell(const Json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) {
    char b[40];
    const double d = v.get<double>();
    for (int prec = 6; prec <= 17; ++prec) {  // the shortest form that reads back to the same double
      std::snprintf(b, sizeof b, "%.*g", prec, d);
      if (std::strtod(b, nullptr) == d) break;
    }
    return b;
  }
  return v.dump();
}

}  // namespace afm::scan
