// Controllers by name. ControllerRegistry::Create("i", params, ctx) returns a configured
// controller or an error naming the offending field. The built-in controllers are listed in
// registry.cpp (one line each: adding a controller is one source file plus one line there);
// Register() adds more at run time (plugins, tests).
//
// Composite controllers name their inner controller with the same shape:
//   {"name": "i", "params": {...}}
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "afm/control/controller.hpp"

namespace afm::control {

using ControllerFactory = std::function<std::unique_ptr<Controller>()>;

class ControllerRegistry {
 public:
  struct Entry {
    std::string summary;
    ControllerFactory make;
  };
  static ControllerRegistry& Instance();

  // Adds (or replaces) a controller type. Not real-time; not thread-safe against Create.
  void Register(const std::string& name, const std::string& summary, ControllerFactory make);
  std::vector<std::string> Names() const;
  const std::map<std::string, Entry>& entries() const { return entries_; }

  // Creates and configures a controller; unknown names list the known ones.
  static Result<std::unique_ptr<Controller>> Create(const std::string& name, const Json& params, const ControllerContext& ctx = {});
  // From {"name": ..., "params": {...}} (params optional); errors are prefixed with path.
  static Result<std::unique_ptr<Controller>> CreateFromSpec(const Json& spec, const ControllerContext& ctx);

 private:
  ControllerRegistry();
  std::map<std::string, Entry> entries_;
};

}  // namespace afm::control
