// Instrument profiles: named JSON documents describing a whole instrument (plant kind and
// parameters, tip, sample defaults). Built-in profiles (profiles/*.json in the source tree) are
// compiled in; a path to a .json file loads a user profile. See README "Instrument profiles".
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/physical_plant.hpp"

namespace afm::physics {

const std::map<std::string, std::string>& EmbeddedProfiles();
std::vector<std::string> BuiltinProfileNames();

struct Profile {
  std::string name;
  std::string kind;              // "modal" | "physical"
  Json doc;                      // the whole document (validated for its kind)
  ModalPlantParams modal;        // kind == "modal"
  PhysicalPlantParams physical;  // kind == "physical"
  double tip_radius_m = 20e-9;
  double tip_half_angle_rad = 20.0 * 3.14159265358979323846 / 180.0;
};

// name: a built-in profile name, or a path to a JSON file. Refuses malformed documents with a
// message naming the field; nothing half-loaded is returned.
Result<Profile> LoadProfile(const std::string& name_or_path);
// The same for a name from a request: a path is read only when files allows it (PathPolicy:
// inside a read folder, a regular file, size-capped); the refusal lists the built-in names.
Result<Profile> LoadProfile(const std::string& name_or_path, const PathPolicy* files);
Result<Profile> ParseProfile(const Json& doc, const std::string& origin);

// The plant a profile describes (modal or physical), at rest; topo may be null (flat sample).
Result<std::unique_ptr<Plant>> CreatePlant(const Profile& p, const Topography* topo = nullptr);

}  // namespace afm::physics
