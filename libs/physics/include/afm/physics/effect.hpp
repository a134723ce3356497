// One effect model (issue 10): every piece of physics the plants can add to the nominal
// instrument, and the doctor can look for in a recording, is one module made of
//   - its parameters, described by ONE field table (name, unit, range, default, doc) that drives
//     Validate, the JSON parser and their messages, so the two cannot disagree;
//   - a real-time form, Effect::Step (noexcept, no allocation), used by the plants;
//   - a batch form, Effect::Simulate over a whole record, used for fitting (the doctor);
//   - a description of what it explains (EffectKind::explains, the doctor's report).
// Effects register by name (EffectRegistry, effect_registry.cpp holds one line per effect). A
// plant profile names an effect by an optional section of that name ({"bending_psd": {..}});
// absent means off, so existing profiles give the same results.
//
// Sites (where an effect enters the plant's signal path, modal_plant.hpp / physical_plant.hpp):
//   kVoltage: a map of an electrode / control voltage v -> v' (hysteresis, sensitivity, creep);
//   kSensor:  a signal added to the vertical PSD (volts), driven by the control volts and the
//             contact state (e.g. the scanner's bending seen by the PSD out of contact).
#pragma once
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/core/validate.hpp"

namespace afm::physics {

// ---- Field tables ------------------------------------------------------------------------------
// A scalar parameter: JSON key `name` (value in `unit`), stored in SI as json value * si_scale.
// Allowed: lo <= json value <= hi. The default is the value in a default-constructed P.
template <class P>
struct ScalarField {
  const char* name;
  const char* unit;
  double lo, hi;  // allowed range, JSON units, inclusive
  double P::*member;
  const char* doc;
  double si_scale = 1.0;
};

// A list parameter: every entry in [lo, hi] (JSON units = SI units), min_n..max_n entries.
// `alias`: an older JSON spelling still accepted (nullptr: none).
template <class P>
struct ListField {
  const char* name;
  const char* alias;
  const char* unit;
  double lo, hi;
  int min_n, max_n;
  std::vector<double> P::*member;
  const char* doc;
};

// An integer parameter: lo <= value <= hi (JSON units = SI units).
template <class P>
struct IntField {
  const char* name;
  const char* unit;
  int lo, hi;
  int P::*member;
  const char* doc;
};

template <class P>
struct FieldTable {
  const char* who;  // message prefix, e.g. "bending_psd"
  std::vector<ScalarField<P>> scalars;
  std::vector<ListField<P>> lists;
  std::vector<IntField<P>> ints = {};  // not part of the fitted value vector (EffectKind::values)
  const char* path = "";               // put before a field's name in messages, e.g. "dahl."
};

std::string FieldRange(double lo, double hi);  // "[lo, hi]"

// Every field of p within its table range; the message names the field, value, range and unit.
template <class P>
Status ValidateFields(const FieldTable<P>& t, const P& p) {
  for (const auto& f : t.scalars) {
    const double v = p.*(f.member) / f.si_scale;
    if (!(v >= f.lo && v <= f.hi))
      return Status::InvalidArgument(std::string(t.who) + ": " + t.path + f.name + " = " + FormatNumber(v) + " out of range " +
                                     FieldRange(f.lo, f.hi) + " " + f.unit);
  }
  for (const auto& f : t.lists) {
    const auto& v = p.*(f.member);
    const int n = static_cast<int>(v.size());
    if (n < f.min_n || n > f.max_n)
      return Status::InvalidArgument(std::string(t.who) + ": " + t.path + f.name + " must have " + std::to_string(f.min_n) + ".." +
                                     std::to_string(f.max_n) + " entries (got " + std::to_string(n) + ")");
    for (int i = 0; i < n; ++i)
      if (!(v[i] >= f.lo && v[i] <= f.hi))
        return Status::InvalidArgument(std::string(t.who) + ": " + t.path + f.name + "[" + std::to_string(i) + "] = " + FormatNumber(v[i]) +
                                       " out of range " + FieldRange(f.lo, f.hi) + " " + f.unit);
  }
  for (const auto& f : t.ints) {
    const int v = p.*(f.member);
    if (v < f.lo || v > f.hi)
      return Status::InvalidArgument(std::string(t.who) + ": " + t.path + f.name + " = " + std::to_string(v) + " out of range " +
                                     FieldRange(f.lo, f.hi) + " " + f.unit);
  }
  return Status::Ok();
}

// Reads the table's fields from r into p (absent fields keep p's values); the reader records
// the first error, naming the JSON path, the value and the table's range.
template <class P>
void ReadFields(const FieldTable<P>& t, JsonReader& r, P& p) {
  for (const auto& f : t.scalars) p.*(f.member) = r.number_or(f.name, p.*(f.member) / f.si_scale, f.lo, f.hi) * f.si_scale;
  for (const auto& f : t.lists) {
    // The alias is read only when the name is absent (both given: the alias is refused as unknown).
    const char* key = (!r.has(f.name) && f.alias != nullptr && r.has(f.alias)) ? f.alias : f.name;
    if (r.has(key)) p.*(f.member) = r.numbers_or(key, f.lo, f.hi);
  }
  for (const auto& f : t.ints) p.*(f.member) = r.integer_or(f.name, p.*(f.member), f.lo, f.hi);
}

template <class P>
Json FieldsToJson(const FieldTable<P>& t, const P& p) {
  Json j = Json::object();
  for (const auto& f : t.scalars) j[f.name] = p.*(f.member) / f.si_scale;
  for (const auto& f : t.lists) j[f.name] = p.*(f.member);
  for (const auto& f : t.ints) j[f.name] = p.*(f.member);
  return j;
}

// The table as documentation: [{"name", "unit", "min", "max", "default", "doc"}].
template <class P>
Json FieldsDoc(const FieldTable<P>& t) {
  static const P def;
  Json a = Json::array();
  for (const auto& f : t.scalars)
    a.push_back(
        {{"name", f.name}, {"unit", f.unit}, {"min", f.lo}, {"max", f.hi}, {"default", def.*(f.member) / f.si_scale}, {"doc", f.doc}});
  for (const auto& f : t.lists)
    a.push_back({{"name", f.name}, {"unit", f.unit}, {"min", f.lo}, {"max", f.hi}, {"default", def.*(f.member)}, {"doc", f.doc}});
  for (const auto& f : t.ints)
    a.push_back({{"name", f.name}, {"unit", f.unit}, {"min", f.lo}, {"max", f.hi}, {"default", def.*(f.member)}, {"doc", f.doc}});
  return a;
}

// ---- Effects -----------------------------------------------------------------------------------
enum class EffectSite { kVoltage, kSensor };

// What an effect sees each sample (the plant's inputs and state at the end of the hold).
struct EffectSignals {
  double v = 0.0;           // kVoltage: the voltage it maps; kSensor: the vertical control volts
  bool in_contact = false;  // the tip's contact state after this sample
};

// A configured effect instance (made by its kind from a parsed configuration, at one sample
// period). Timing as the plants' (plant.hpp): Step(s[k]) holds the input over [kT, (k+1)T) and
// returns the effect's output at t_{k+1}: kVoltage the mapped voltage, kSensor the PSD volts added.
class Effect {
 public:
  virtual ~Effect() = default;
  virtual void Reset() noexcept = 0;                   // at rest at zero input
  virtual void SetSteadyState(double v) noexcept = 0;  // settled at constant input v
  virtual double Step(const EffectSignals& s) noexcept = 0;
  // Batch form for fitting: Reset, then settled at v[0], then out[k] = Step({v[k], contact}),
  // contact = in_contact ? in_contact[k] > 0.5 : false (a 0/1 column; null: out of contact).
  virtual void Simulate(const double* v, size_t n, const double* in_contact, double* out);
};

// The parameters of one configured effect, as parsed from its profile section: its kind's name
// and its parameters as the kind's field-table struct (type-erased).
struct EffectConfig {
  std::string name;
  std::shared_ptr<const void> params;  // the kind's parameter struct
  Json json;                           // the parameters as JSON (FieldsToJson)
};

// One registered effect kind.
struct EffectKind {
  std::string name;  // registry name = profile JSON section name
  EffectSite site = EffectSite::kSensor;
  std::string explains;  // what physics it stands for, in words (doctor's report), thesis section
  Json fields;           // FieldsDoc of its table
  // Parse (and validate) a section; errors name the path, field and range.
  std::function<Result<EffectConfig>(const Json& j, const std::string& path)> parse;
  // Configure an instance at sample period dt_s (allocates; may fail).
  std::function<Result<std::unique_ptr<Effect>>(const EffectConfig& c, double dt_s)> create;
  // Fitting (doctor): the parameters as a vector in table order (JSON units), and back.
  std::function<std::vector<double>(const EffectConfig& c)> values;
  std::function<Result<EffectConfig>(const std::vector<double>& v)> with_values;
  // Index (in values) of the parameter the output is proportional to (kSensor effects fitted by
  // linear least squares), -1 if none.
  int linear_index = -1;
  // Fitting (doctor): indices (in values) of the nonlinear parameters searched, and start points
  // for them (full value vectors) given the residual's coherent peaks (Hz) and the Nyquist
  // frequency of the recording.
  std::vector<int> fitted;
  std::function<std::vector<std::vector<double>>(const std::vector<double>& peaks_hz, double nyquist_hz)> starts;
  // LTI effects the plants fold into their exact linear blocks (creep): a plant reads their
  // section with the kind's own parser into a typed member, so ReadEffectSections skips them.
  bool lti = false;
};

class EffectRegistry {
 public:
  static EffectRegistry& Get();  // holds every kind listed in effect_registry.cpp
  void Add(EffectKind k);
  const EffectKind* Find(const std::string& name) const;
  const std::vector<EffectKind>& kinds() const { return kinds_; }

 private:
  std::vector<EffectKind> kinds_;
};

// Helper for a kind whose parameters P have a field table, Validate() and FromJson; Make(c, dt)
// builds the instance.
template <class P>
EffectKind MakeEffectKind(std::string name, EffectSite site, std::string explains, const FieldTable<P>& table,
                          std::function<Result<std::unique_ptr<Effect>>(const P&, double)> make, int linear_index = -1) {
  EffectKind k;
  k.name = name;
  k.site = site;
  k.explains = std::move(explains);
  k.fields = FieldsDoc(table);
  k.linear_index = linear_index;
  auto pack = [name, &table](const P& p) -> Result<EffectConfig> {
    AFM_RETURN_IF_ERROR(p.Validate());
    EffectConfig c;
    c.name = name;
    c.params = std::make_shared<P>(p);
    c.json = FieldsToJson(table, p);
    return c;
  };
  k.parse = [pack](const Json& j, const std::string& path) -> Result<EffectConfig> {
    auto p = P::FromJson(j, path);
    if (!p.ok()) return p.status();
    return pack(*p);
  };
  k.create = [make](const EffectConfig& c, double dt) { return make(*static_cast<const P*>(c.params.get()), dt); };
  k.values = [&table](const EffectConfig& c) {
    const P& p = *static_cast<const P*>(c.params.get());
    std::vector<double> v;
    for (const auto& f : table.scalars) v.push_back(p.*(f.member) / f.si_scale);
    return v;
  };
  k.with_values = [pack, &table](const std::vector<double>& v) -> Result<EffectConfig> {
    P p;
    for (size_t i = 0; i < table.scalars.size() && i < v.size(); ++i) p.*(table.scalars[i].member) = v[i] * table.scalars[i].si_scale;
    return pack(p);
  };
  return k;
}

// Registers every built-in effect (called once by EffectRegistry::Get; effect_registry.cpp).
void RegisterBuiltinEffects(EffectRegistry& r);

// The effect sections of a plant profile: every registered kind of `site` present in r's object
// is parsed (errors recorded in r); the result lists them in registry order.
std::vector<EffectConfig> ReadEffectSections(JsonReader& r, EffectSite site);

// Configured instances of a list of configurations at sample period dt_s.
Result<std::vector<std::unique_ptr<Effect>>> CreateEffects(const std::vector<EffectConfig>& cs, double dt_s);

}  // namespace afm::physics
