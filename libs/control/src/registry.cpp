#include "afm/control/registry.hpp"

#include <sstream>

namespace afm::control {

// Factories, one per controller source file.
std::unique_ptr<Controller> NewIntegralController();
std::unique_ptr<Controller> NewPiController();
std::unique_ptr<Controller> NewPidController();
std::unique_ptr<Controller> NewCreepCompController();
std::unique_ptr<Controller> NewFeedforwardController();
std::unique_ptr<Controller> NewRaocController();

ControllerRegistry::ControllerRegistry() {
  // The built-in controllers: one line each.
  Register("i", "integral ki/s (thesis 6.5)", NewIntegralController);
  Register("pi", "proportional-integral kp + ki/s", NewPiController);
  Register("pid", "proper PID of thesis eq. 6.20 with roll-off pole (6.4)", NewPidController);
  Register("creep_comp", "inverse identified creep model + 10 kHz pole, in series with an inner controller (Ch. 5)",
           NewCreepCompController);
  Register("feedforward", "trace command replayed mirrored on the retrace + inner controller (6.6)", NewFeedforwardController);
  Register("raoc", "robust adaptive output controller (6.8-6.9)", NewRaocController);
}

ControllerRegistry& ControllerRegistry::Instance() {
  static ControllerRegistry r;
  return r;
}

void ControllerRegistry::Register(const std::string& name, const std::string& summary, ControllerFactory make) {
  entries_[name] = Entry{summary, std::move(make)};
}

std::vector<std::string> ControllerRegistry::Names() const {
  std::vector<std::string> v;
  for (const auto& [n, e] : entries_) v.push_back(n);
  return v;
}

Result<std::unique_ptr<Controller>> ControllerRegistry::Create(const std::string& name, const Json& params, const ControllerContext& ctx) {
  const auto& reg = Instance();
  auto it = reg.entries_.find(name);
  if (it == reg.entries_.end()) {
    std::ostringstream os;
    os << ctx.path << ".name: unknown controller \"" << name << "\" (known:";
    for (const auto& [n, e] : reg.entries_) os << " " << n;
    os << ")";
    return Status::NotFound(os.str());
  }
  std::unique_ptr<Controller> c = it->second.make();
  Status s = c->Configure(params, ctx);
  if (!s.ok()) return s;
  return c;
}

Result<std::unique_ptr<Controller>> ControllerRegistry::CreateFromSpec(const Json& spec, const ControllerContext& ctx) {
  JsonReader r(spec, ctx.path);
  const std::string name = r.string("name");
  const Json* p = r.object("params", false);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (Instance().entries_.count(name) == 0) return Create(name, Json::object(), ctx);  // names the known ones
  ControllerContext pc = ctx;
  pc.path = ctx.path + ".params";
  Json params = p ? *p : Json::object();
  auto c = Create(name, params, pc);
  if (!c.ok()) return c.status();
  return c;
}

}  // namespace afm::control
