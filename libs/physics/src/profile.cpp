#include "afm/physics/profile.hpp"

#include <filesystem>

#include "afm/core/units.hpp"

namespace afm::physics {

std::vector<std::string> BuiltinProfileNames() {
  std::vector<std::string> v;
  for (const auto& [k, _] : EmbeddedProfiles()) v.push_back(k);
  return v;
}

Result<Profile> ParseProfile(const Json& doc, const std::string& origin) {
  JsonReader r(doc, origin);
  Profile p;
  p.doc = doc;
  p.name = r.string("name");
  p.kind = r.choice("kind", {"modal", "physical"});
  if (!r.ok()) return r.status();
  if (p.kind == "modal") {
    const Json* m = r.object("modal", true);
    if (!m) return r.status();
    auto mp = ModalPlantParams::FromJson(*m, origin + ".modal");
    if (!mp.ok()) return mp.status();
    p.modal = *mp;
  } else {
    const Json* ph = r.object("physical", true);
    if (!ph) return r.status();
    auto pp = PhysicalPlantParams::FromJson(*ph, origin + ".physical");
    if (!pp.ok()) return pp.status();
    p.physical = *pp;
  }
  if (const Json* t = r.object("tip", false)) {
    JsonReader tr(*t, r.path_of("tip"));
    p.tip_radius_m = tr.number_or("radius_nm", 20.0, 0.1, 1e5) * 1e-9;
    p.tip_half_angle_rad = tr.number_or("half_angle_deg", 20.0, 1.0, 89.0) * kPi / 180.0;
    tr.reject_unknown();
    r.merge(tr.status());
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return p;
}

Result<std::unique_ptr<Plant>> CreatePlant(const Profile& p, const Topography* topo) {
  if (p.kind == "modal") {
    auto m = ModalPlant::Create(p.modal, topo);
    if (!m.ok()) return m.status();
    return std::unique_ptr<Plant>(std::move(*m));
  }
  auto ph = PhysicalPlant::Create(p.physical, topo);
  if (!ph.ok()) return ph.status();
  return std::unique_ptr<Plant>(std::move(*ph));
}

Result<Profile> LoadProfile(const std::string& name_or_path) { return LoadProfile(name_or_path, nullptr); }

Result<Profile> LoadProfile(const std::string& name_or_path, const PathPolicy* files) {
  const auto& emb = EmbeddedProfiles();
  if (auto it = emb.find(name_or_path); it != emb.end()) {
    Json j;
    try {
      j = Json::parse(it->second, nullptr, true, true);
    } catch (const std::exception& e) {
      return Status::Internal("built-in profile " + name_or_path + ": " + e.what());
    }
    return ParseProfile(j, "profile " + name_or_path);
  }
  std::string names;
  for (const auto& [k, _] : emb) names += (names.empty() ? "" : ", ") + k;
  const std::string shown =
      name_or_path.size() > 80 ? name_or_path.substr(0, 80) + "... (" + std::to_string(name_or_path.size()) + " characters)" : name_or_path;
  std::string path = name_or_path;
  if (files != nullptr) {
    auto p = files->ResolveFile(name_or_path, "path");
    if (!p.ok())
      return Status::NotFound("profile \"" + shown + "\": neither a built-in profile (" + names + ") nor a file the instrument allows (" +
                              p.message() + ")");
    path = *p;
  } else {
    // No exceptions: a name too long for the file system is "not an existing file" too.
    std::error_code ec;
    if (!std::filesystem::is_regular_file(name_or_path, ec))
      return Status::NotFound("profile \"" + shown + "\": neither a built-in profile (" + names + ") nor an existing file");
  }
  auto j = ReadJsonFile(path);
  if (!j.ok()) return j.status();
  return ParseProfile(*j, name_or_path);
}

}  // namespace afm::physics
