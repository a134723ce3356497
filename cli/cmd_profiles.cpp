// `afm profiles`: lists the built-in instrument profiles, validates one, or prints its JSON.
#include <cstdio>
#include <iostream>

#include "afm/physics/profile.hpp"
#include "command.hpp"

namespace {

int Run(const std::vector<std::string>& argv) {
  afm::cli::Args a("profiles", "[--show NAME|FILE] [--check NAME|FILE]");
  a.opt("show", "", "print the JSON document of a profile")
      .opt("check", "", "validate a profile (built-in name or file); exit 1 with the error");
  if (!a.parse(argv)) return a.exit_code();
  if (a.has("show") || a.has("check")) {
    const std::string n = a.has("show") ? a.get("show") : a.get("check");
    auto p = afm::physics::LoadProfile(n);
    if (!p.ok()) {
      std::cerr << p.message() << "\n";
      return 1;
    }
    if (a.has("show"))
      std::cout << p->doc.dump(2) << "\n";
    else
      std::printf("%s: valid %s profile\n", n.c_str(), p->kind.c_str());
    return 0;
  }
  for (const auto& n : afm::physics::BuiltinProfileNames()) {
    auto p = afm::physics::LoadProfile(n);
    std::printf("  %-20s %s\n", n.c_str(),
                p.ok() ? (p->kind + (p->doc.contains("_doc") ? "" : "")).c_str() : ("INVALID: " + p.message()).c_str());
  }
  return 0;
}

}  // namespace

AFM_COMMAND("profiles", "list, show or check instrument profiles", Run);
