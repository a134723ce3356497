// The edge checks of the core library: the JSON intake (size and nesting depth checked by a
// non-recursive pre-scan before nlohmann parses) and the path policy (names from requests reach
// only regular files inside the allowed folders; nothing throws, nothing blocks on a FIFO).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"

using namespace afm;
namespace fs = std::filesystem;

namespace {

std::string Nested(int depth, char open, char close) {
  std::string s;
  for (int i = 0; i < depth; ++i) s += open == '{' ? std::string("{\"a\":") : std::string(1, open);
  s += "1";
  for (int i = 0; i < depth; ++i) s += close;
  return s;
}

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("afm-edge-test-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return fs::weakly_canonical(p).string();
}

}  // namespace

TEST(JsonIntake, DeepArraysAndObjectsAreRefusedBeforeTheParserSeesThem) {
  const JsonLimits lim{64u << 20, 64};
  for (char open : {'[', '{'}) {
    const std::string text = Nested(100000, open, open == '[' ? ']' : '}');
    const auto r = ParseJsonText(text, lim, "job");
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.message(), "job: nesting depth 100000 exceeds the limit 64");
    EXPECT_EQ(MeasureJson(text).max_depth, 100000);
  }
  // Unbalanced (never closed) is measured too: the parser never builds it.
  EXPECT_EQ(MeasureJson(std::string(200000, '[')).max_depth, 200000);
  EXPECT_FALSE(ParseJsonText(std::string(200000, '['), lim, "job").ok());
}

TEST(JsonIntake, ExactlyTheLimitIsAcceptedOneMoreIsRefused) {
  const JsonLimits lim{1u << 20, 64};
  const auto at = ParseJsonText(Nested(64, '[', ']'), lim, "job");
  ASSERT_TRUE(at.ok()) << at.message();
  EXPECT_EQ(at->dump(), Nested(64, '[', ']'));
  const auto over = ParseJsonText(Nested(65, '{', '}'), lim, "job");
  ASSERT_FALSE(over.ok());
  EXPECT_EQ(over.message(), "job: nesting depth 65 exceeds the limit 64");
  // Size: max_bytes is accepted, one more byte refused (naming field, size and limit).
  const std::string doc = "[\"" + std::string(98, 'x') + "\"]";  // 102 bytes
  ASSERT_EQ(doc.size(), 102u);
  EXPECT_TRUE(ParseJsonText(doc, JsonLimits{102, 4}, "request_json").ok());
  const auto big = ParseJsonText(doc, JsonLimits{101, 4}, "request_json");
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.message(), "request_json: size 102 bytes exceeds the limit 101 bytes");
}

TEST(JsonIntake, BracketsInStringsAndCommentsDoNotCount) {
  EXPECT_EQ(MeasureJson(R"({"a": "[[[[{{{{", "b": "\"[[[\\"})").max_depth, 1);
  EXPECT_EQ(MeasureJson("// [[[[\n[ /* {{{{ */ 1]", true).max_depth, 1);
  // Without comments allowed the brackets after a slash count (the parser refuses the slash):
  // four never closed, then one more.
  EXPECT_EQ(MeasureJson("// [[[[\n[1]", false).max_depth, 5);
  const auto r = ParseJsonText("// note\n{\"a\": [1, 2]}", JsonLimits{}, "f", true);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ((*r)["a"][1], 2);
  EXPECT_NE(ParseJsonText("{not json", JsonLimits{}, "job").message().find("job: not JSON"), std::string::npos);
  std::string why;
  EXPECT_FALSE((JsonLimits{1u << 20, 0}).IsValid(&why));
  EXPECT_NE(why.find("max_depth"), std::string::npos);
}

TEST(JsonIntake, ReadJsonFileRefusesDeepFilesFifosAndFolders) {
  const std::string d = TempDir("files");
  std::ofstream(d + "/deep.json") << Nested(10001, '[', ']');
  const auto deep = ReadJsonFile(d + "/deep.json");
  ASSERT_FALSE(deep.ok());
  EXPECT_EQ(deep.message(), d + "/deep.json: nesting depth 10001 exceeds the limit 64");
  ASSERT_EQ(mkfifo((d + "/fifo.json").c_str(), 0600), 0);
  const auto t0 = std::chrono::steady_clock::now();
  const auto fifo = ReadJsonFile(d + "/fifo.json");  // no writer: a blocking open would hang here
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  ASSERT_FALSE(fifo.ok());
  EXPECT_NE(fifo.message().find("not a regular file"), std::string::npos) << fifo.message();
  EXPECT_FALSE(ReadJsonFile(d).ok());
  EXPECT_EQ(ReadJsonFile(d + "/missing.json").code(), StatusCode::kNotFound);
  std::ofstream(d + "/ok.json") << "{\"a\": 1} // comment\n";
  EXPECT_TRUE(ReadJsonFile(d + "/ok.json").ok());
  const auto capped = ReadRegularFile(d + "/ok.json", 5, "height map");
  ASSERT_FALSE(capped.ok());
  EXPECT_NE(capped.message().find("height map: " + d + "/ok.json: size"), std::string::npos) << capped.message();
}

TEST(PathPolicy, NamesResolveOnlyToRegularFilesInsideTheAllowedFolders) {
  const std::string d = TempDir("policy");
  fs::create_directories(d + "/data/sub");
  fs::create_directories(d + "/profiles");
  fs::create_directories(d + "/secret");
  std::ofstream(d + "/profiles/p.json") << "{}";
  std::ofstream(d + "/secret/s.json") << "{}";
  std::ofstream(d + "/data/big.csv") << std::string(2000, '1');
  fs::create_symlink(d + "/secret/s.json", d + "/data/link.json");
  ASSERT_EQ(mkfifo((d + "/data/fifo.csv").c_str(), 0600), 0);
  const PathPolicy p = PathPolicy::Make({d + "/data", d + "/profiles"}, d + "/data", 1000);
  const auto ok = p.ResolveFile(d + "/profiles/p.json", "job.profile");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_EQ(*ok, d + "/profiles/p.json");
  // A ".." climbing out, a link pointing out, a FIFO, a folder, a missing file, a file over the
  // cap: refused, each naming the field.
  for (const std::string& bad : {d + "/data/../secret/s.json", d + "/data/link.json", d + "/data/fifo.csv", d + "/data/sub",
                                 d + "/data/none.csv", d + "/data/big.csv", std::string("../../../../etc/passwd")}) {
    const auto r = p.ResolveFile(bad, "job.sample.path");
    EXPECT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.message().rfind("job.sample.path: ", 0), 0u) << r.message();
  }
  // Names the file system cannot take (a 300-character component, a 5000-character path, a NUL):
  // refused as values, never an exception.
  for (const std::string& odd : {std::string(300, 'p'), std::string(5000, 'q'), std::string("a\0b", 3), std::string()})
    EXPECT_NO_THROW(EXPECT_FALSE(p.ResolveFile(odd, "job.profile").ok()));
  // Writes: folders inside the data folder only.
  EXPECT_TRUE(p.ResolveWriteDir(d + "/data/recordings", "experiment.record_dir").ok());
  EXPECT_FALSE(p.ResolveWriteDir(d + "/data/../secret", "experiment.record_dir").ok());
  EXPECT_FALSE(p.ResolveWriteDir(d + "/database", "experiment.record_dir").ok());  // a prefix is not inside
  EXPECT_FALSE(p.ResolveWriteDir("/tmp", "experiment.record_dir").ok());
}

TEST(PathPolicy, SafeIdsAreSingleFileNames) {
  for (const char* good : {"a", "job-1_x.2", "A9"}) EXPECT_TRUE(IsSafeId(good)) << good;
  for (const std::string& bad : {std::string(), std::string(".hidden"), std::string("../x"), std::string("a/b"), std::string(64, 'a'),
                                 std::string("a b"), std::string("a\0b", 3)})
    EXPECT_FALSE(IsSafeId(bad)) << bad;
}

// A refusal quotes a client's value or key whole only when it is short: a 1 MiB colour map name
// or field name is named by its first 64 characters and its length, never echoed back whole.
TEST(JsonIntake, RefusalsOfHugeValuesAndKeysStayShort) {
  const std::string huge(1 << 20, 'v');
  {
    const afm::Json j = {{"colormap", huge}};  // the reader keeps a reference
    afm::JsonReader r(j, "job.options.image_png");
    r.choice("colormap", {"gwyddion", "viridis"});
    ASSERT_FALSE(r.status().ok());
    EXPECT_LT(r.status().message().size(), 300u) << r.status().message().substr(0, 300);
    EXPECT_NE(r.status().message().find("(1048576 characters) is not one of \"gwyddion\", \"viridis\""), std::string::npos);
  }
  {
    const afm::Json j = {{huge, 1}};
    afm::JsonReader r(j, "job.options.image_png");
    r.reject_unknown();
    ASSERT_FALSE(r.status().ok());
    EXPECT_LT(r.status().message().size(), 300u) << r.status().message().substr(0, 300);
    EXPECT_NE(r.status().message().find("unknown field (a key of 1048576 characters)"), std::string::npos);
  }
  {  // short ones are quoted whole, as before
    const afm::Json j = {{"colormap", "jet"}};
    afm::JsonReader r(j, "job.options.image_png");
    r.choice("colormap", {"gwyddion"});
    EXPECT_EQ(r.status().message(), "job.options.image_png.colormap: \"jet\" is not one of \"gwyddion\"");
  }
}
