// Fuzz target: the profile parser. The first line of the input is a profile name or path as a job
// names it (physics::LoadProfile through the PathPolicy of the scratch folder: built-in names,
// files, FIFOs, devices, folders, '..', 300-character names); the rest is a profile document read
// as a profile file is (ReadJsonFile's limits: comments allowed) and parsed by
// physics::ParseProfile.
#include <cstdint>
#include <string>
#include <string_view>

#include "afm/core/json_limits.hpp"
#include "afm/physics/profile.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const afm::PathPolicy& files = afm::fuzz::Files();
  std::string_view all(reinterpret_cast<const char*>(data), size);
  const size_t nl = all.find('\n');
  const std::string name(all.substr(0, nl));
  const std::string_view text = nl == std::string_view::npos ? std::string_view() : all.substr(nl + 1);
  (void)afm::physics::LoadProfile(name, &files);
  auto doc = afm::ParseJsonText(text, afm::kFileJsonLimits, "profile", /*comments=*/true);
  if (!doc.ok()) return 0;
  (void)afm::physics::ParseProfile(*doc, "profile fuzz");
  return 0;
}
