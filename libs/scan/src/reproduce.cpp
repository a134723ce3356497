// Reproduction of the thesis's control and scanning results (see reproduce.hpp for the contract).
#include "afm/scan/reproduce.hpp"

#include "reproduce_parts.hpp"

namespace afm::scan {

const ReproRow* Reproduction::Find(const std::string& id) const {
  for (const auto& r : rows)
    if (r.id == id) return &r;
  return nullptr;
}

// ---------------------------------------------------------------------------------------------
Result<Reproduction> Reproduce(const ReproduceOptions& o) {
  const double t_start = repro::Now();
  Reproduction rep;
  rep.quick = o.quick;
  auto prof = physics::LoadProfile("thesis-rig");
  if (!prof.ok()) return prof.status();
  repro::ReproContext c{o, rep, *prof, o.verbose, {}, {}};
  AFM_RETURN_IF_ERROR(c.Identify());
  if (repro::Wanted(o, "raoc")) AFM_RETURN_IF_ERROR(c.Raoc());
  if (repro::Wanted(o, "creep")) AFM_RETURN_IF_ERROR(c.Creep());
  if (repro::Wanted(o, "pid")) AFM_RETURN_IF_ERROR(c.Pid());
  if (repro::Wanted(o, "ff")) AFM_RETURN_IF_ERROR(c.Feedforward());
  if (repro::Wanted(o, "vs")) AFM_RETURN_IF_ERROR(c.VariableSpeed());
  if (repro::Wanted(o, "tune")) AFM_RETURN_IF_ERROR(c.TuningExample());
  if (repro::Wanted(o, "tune")) AFM_RETURN_IF_ERROR(c.AutoTune());
  if (repro::Wanted(o, "tune")) AFM_RETURN_IF_ERROR(c.AutoTunePhysical());
  if (repro::Wanted(o, "tune")) AFM_RETURN_IF_ERROR(c.Air());
  if (repro::Wanted(o, "zcal")) AFM_RETURN_IF_ERROR(c.ZCal());
  rep.seconds = repro::Now() - t_start;
  return rep;
}

}  // namespace afm::scan
