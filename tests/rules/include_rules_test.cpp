// The dependency rules of the source tree (README "Layout", ../shared/ARCHITECTURE.md "Never"):
// every #include line under the ruled directories is checked against the headers they must not
// include, and the link closure of the ruled targets (written by tests/CMakeLists.txt at
// configure time) against the libraries they must not link. A failure names each offending file
// and line (or target).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

// The path of an #include line ("afm/scan/sim.hpp", "iox/vector.hpp"), or empty when the line is
// not an include directive (comments and text mentioning a header do not count).
std::string IncludedPath(const std::string& line) {
  size_t i = line.find_first_not_of(" \t");
  if (i == std::string::npos || line[i] != '#') return {};
  i = line.find_first_not_of(" \t", i + 1);
  if (i == std::string::npos || line.compare(i, 7, "include") != 0) return {};
  i = line.find_first_not_of(" \t", i + 7);
  if (i == std::string::npos || (line[i] != '"' && line[i] != '<')) return {};
  const char close = line[i] == '"' ? '"' : '>';
  const size_t end = line.find(close, i + 1);
  if (end == std::string::npos) return {};
  return line.substr(i + 1, end - i - 1);
}

// A header is forbidden when its path starts with one of `prefixes` or its file name starts with
// one of `names` (generated files are included by bare name).
struct Forbidden {
  std::vector<std::string> prefixes;
  std::vector<std::string> names;
  bool Matches(const std::string& path) const {
    for (const auto& p : prefixes)
      if (path.rfind(p, 0) == 0) return true;
    const std::string name = fs::path(path).filename().string();
    for (const auto& n : names)
      if (name.rfind(n, 0) == 0) return true;
    return false;
  }
};

struct IncludeRule {
  std::vector<std::string> dirs;  // relative to the source tree, scanned recursively
  Forbidden forbidden;
  std::string why;
};

const Forbidden kMiddleware{{"iceoryx_", "iox/", "fastdds/", "fastrtps/", "fastcdr/"},
                            {"afm.h", "afmPubSubTypes.h", "afmTypeObject.h", "afmCdrAux."}};

std::vector<IncludeRule> Rules() {
  return {
      {{"libs"}, kMiddleware, "libs/ never includes iceoryx or Fast DDS (or the generated IDL types)"},
      {{"libs"}, {{"afm/transport/"}, {}}, "libs/ sits below transport/"},
      {{"libs/control"}, {{"afm/physics/"}, {}}, "a controller sees measurements only, never the plant"},
      {{"libs/loop"}, {{"afm/scan/", "afm/doctor/"}, {}}, "the loop and its ports sit below scan"},
      {{"libs/recording"}, {{"afm/doctor/", "afm/scan/"}, {}}, "the recording format needs no doctor"},
      {{"transport"}, {{"afm/scan/"}, {}}, "transport implements the loop's ports, never libs/scan"},
      {{"libs/scan", "services/plant", "services/scan", "services/controller"},
       {{"afm/doctor/"}, {}},
       "recordings come from afm_recording; only the tuner and the CLI run the doctor"},
      {{"libs/web"},
       {{"afm/scan/", "afm/jobs/"}, {"httplib.h"}},
       "the web view's pure part sees no HTTP server and no scan code (cli/cmd_web.cpp adapts)"},
  };
}

bool IsSource(const fs::path& p) {
  static const std::vector<std::string> ext = {".hpp", ".h", ".hh", ".cpp", ".cc", ".cxx", ".ipp", ".inl"};
  return std::find(ext.begin(), ext.end(), p.extension().string()) != ext.end();
}

// "file:line: #include <path>" for every forbidden include of the rule under root.
std::vector<std::string> Violations(const fs::path& root, const IncludeRule& r, size_t* files_seen) {
  std::vector<std::string> out;
  for (const auto& d : r.dirs) {
    const fs::path dir = root / d;
    if (!fs::is_directory(dir)) {
      out.push_back(d + ": no such directory (update the rule)");
      continue;
    }
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.is_regular_file() && IsSource(e.path())) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      ++*files_seen;
      std::ifstream in(f);
      std::string line;
      for (int n = 1; std::getline(in, line); ++n) {
        const std::string inc = IncludedPath(line);
        if (!inc.empty() && r.forbidden.Matches(inc))
          out.push_back(fs::relative(f, root).string() + ":" + std::to_string(n) + ": #include " + inc);
      }
    }
  }
  return out;
}

TEST(IncludeRules, DirectiveParsing) {
  EXPECT_EQ(IncludedPath("#include \"afm/scan/sim.hpp\""), "afm/scan/sim.hpp");
  EXPECT_EQ(IncludedPath("  #  include <iox/vector.hpp>  // why"), "iox/vector.hpp");
  EXPECT_EQ(IncludedPath("// #include \"afm/doctor/doctor.hpp\""), "");
  EXPECT_EQ(IncludedPath("#define X 1"), "");
  EXPECT_TRUE(kMiddleware.Matches("iceoryx_posh/popo/publisher.hpp"));
  EXPECT_TRUE(kMiddleware.Matches("fastdds/dds/domain/DomainParticipant.hpp"));
  EXPECT_TRUE(kMiddleware.Matches("afmPubSubTypes.h"));
  EXPECT_TRUE(kMiddleware.Matches("afm.h"));
  EXPECT_FALSE(kMiddleware.Matches("afm/frames.hpp"));
  EXPECT_FALSE(kMiddleware.Matches("afm/scan/afm_helpers.hpp"));
}

// A rule finds a planted violation (names the file and line) and nothing in a clean file.
TEST(IncludeRules, FindsPlantedViolation) {
  const fs::path root = fs::temp_directory_path() / "afm_include_rules_test";
  fs::remove_all(root);
  fs::create_directories(root / "transport" / "src");
  std::ofstream(root / "transport" / "src" / "ok.cpp") << "#include \"afm/loop/ports.hpp\"\n";
  std::ofstream(root / "transport" / "src" / "bad.cpp") << "// ports\n#include \"afm/loop/ports.hpp\"\n#include <afm/scan/sim.hpp>\n";
  size_t seen = 0;
  const auto v = Violations(root, {{"transport"}, {{"afm/scan/"}, {}}, "test"}, &seen);
  EXPECT_EQ(seen, 2u);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0], "transport/src/bad.cpp:3: #include afm/scan/sim.hpp");
  fs::remove_all(root);
}

TEST(IncludeRules, SourceTreeFollowsThem) {
  const fs::path root = AFM_SOURCE_DIR;
  for (const auto& r : Rules()) {
    size_t seen = 0;
    const auto v = Violations(root, r, &seen);
    EXPECT_GT(seen, 0u) << "no source file under the rule's directories (" << r.why << ")";
    std::ostringstream msg;
    for (const auto& s : v) msg << "\n  " << s;
    EXPECT_TRUE(v.empty()) << r.why << ":" << msg.str();
  }
}

// AFM_LINK_CLOSURE: "target=dep,dep,... target=..." (every afm_* library the target links,
// directly or through others).
std::map<std::string, std::vector<std::string>> LinkClosure() {
  std::map<std::string, std::vector<std::string>> m;
  std::stringstream all(AFM_LINK_CLOSURE);
  std::string entry;
  while (all >> entry) {
    const size_t eq = entry.find('=');
    if (eq == std::string::npos) continue;
    std::vector<std::string>& deps = m[entry.substr(0, eq)];
    std::stringstream ds(entry.substr(eq + 1));
    std::string d;
    while (std::getline(ds, d, ','))
      if (!d.empty()) deps.push_back(d);
  }
  return m;
}

TEST(LinkRules, TargetsLinkOnlyBelowThem) {
  struct LinkRule {
    std::string target, forbidden, why;
  };
  const std::vector<LinkRule> rules = {
      {"afm_transport", "afm_scan", "transport implements the loop's ports, never libs/scan"},
      {"afm_transport", "afm_doctor", "transport needs no doctor"},
      {"afm_scan", "afm_doctor", "libs/scan reads and writes recordings through afm_recording"},
      {"afm_recording", "afm_doctor", "the recording format needs no doctor"},
      {"afm_loop", "afm_scan", "the loop sits below scan"},
      {"afm_control", "afm_physics", "a controller sees measurements only"},
      {"afm-plant", "afm_doctor", "only afm-tuner runs the doctor"},
      {"afm-scan", "afm_doctor", "only afm-tuner runs the doctor"},
      {"afm-controller", "afm_doctor", "only afm-tuner runs the doctor"},
  };
  const auto closure = LinkClosure();
  for (const auto& r : rules) {
    auto it = closure.find(r.target);
    ASSERT_NE(it, closure.end()) << r.target << " is not in AFM_LINK_CLOSURE (tests/CMakeLists.txt)";
    const auto& deps = it->second;
    EXPECT_EQ(std::find(deps.begin(), deps.end(), r.forbidden), deps.end()) << r.target << " links " << r.forbidden << ": " << r.why;
  }
  // The closure is transitive: transport reaches physics through afm_loop only.
  const auto& transport = closure.at("afm_transport");
  EXPECT_NE(std::find(transport.begin(), transport.end(), "afm_physics"), transport.end());
}

}  // namespace
