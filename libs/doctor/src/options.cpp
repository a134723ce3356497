// The doctor's options (doctor.hpp) and the names of the candidates they may list: read and
// validated without building a candidate (afm-tuner's request check, doctor/request.hpp).
#include <algorithm>

#include "afm/doctor/candidates.hpp"
#include "afm/doctor/doctor.hpp"

namespace afm::doctor {

bool IsSensorCandidate(const physics::EffectKind& k) { return k.site == physics::EffectSite::kSensor && k.linear_index >= 0 && k.starts; }

std::vector<std::string> CandidateNames() {
  // MakeCandidates' order (candidates.hpp; tests/doctor checks that both agree).
  std::vector<std::string> n = {"creep",        "hysteresis",        "sensitivity_nonlinearity", "drift",           "unmodeled_mode",
                                "actuator_lag", "contact_stiffness", "restoring_hysteresis",     "cubic_stiffness", "lateral_coupling"};
  for (const auto& k : physics::EffectRegistry::Get().kinds())
    if (IsSensorCandidate(k)) n.push_back(k.name);
  return n;
}

// The numeric options' one table (physics/effect.hpp): ranges, defaults and messages of
// Validate and FromJson.
const physics::FieldTable<Options>& Options::Fields() {
  static const physics::FieldTable<Options> t{
      "doctor options",
      {{"held_out_fraction", "1", 0.25, 0.5, &Options::held_out_fraction, "contiguous held-out share of the record"},
       {"min_mse_reduction", "1", 0, 0.5, &Options::min_mse_reduction, "(a) least held-out MSE reduction"},
       {"min_z", "1", 1, 100, &Options::min_z, "(b) least projection statistic z"}},
      {},
      {{"max_effects", "1", 1, 3, &Options::max_effects, "effects combined in the best model"},
       {"play_operators", "1", 2, 24, &Options::play_operators, "hysteresis play operators"}}};
  return t;
}

Status Options::Validate() const {
  if (held_out != "end" && held_out != "start") return Status::InvalidArgument("doctor options: held_out must be \"end\" or \"start\"");
  const auto names = CandidateNames();
  for (const auto& c : candidates)
    if (std::find(names.begin(), names.end(), c) == names.end())
      return Status::InvalidArgument("doctor options: candidates: unknown effect \"" + c + "\"");
  return physics::ValidateFields(Fields(), *this);
}

Result<Options> Options::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  Options o;
  o.held_out = r.choice_or("held_out", o.held_out, {"end", "start"});
  if (const Json* a = r.array("candidates", false)) {
    for (size_t i = 0; i < a->size(); ++i) {
      if (!(*a)[i].is_string()) {
        r.fail("candidates[" + std::to_string(i) + "]", "must be a string");
        break;
      }
      o.candidates.push_back((*a)[i].get<std::string>());
    }
  }
  physics::ReadFields(Fields(), r, o);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(o.Validate());
  return o;
}

}  // namespace afm::doctor
