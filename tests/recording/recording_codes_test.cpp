// Status codes of afm-recording/1 refusals (core/status.hpp, issue 10 "Errors with codes"):
// a missing sidecar or data file is kNotFound, a sidecar field that names no column or a wrong
// format is kInvalidArgument (the message names the field), a truncated or corrupt data file is
// kDataLoss, an unwritable destination kIo; a nested loader's code survives the path prefix.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "afm/recording/recording.hpp"

namespace fs = std::filesystem;
using afm::StatusCode;
using afm::recording::LoadRecording;
using afm::recording::Recording;

namespace {

std::string Dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("afm_recording_codes_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

void Write(const std::string& path, const std::string& text) {
  std::ofstream o(path);
  o << text;
}

std::string Sidecar(const std::string& output = "y_V", const std::string& nominal = R"({"gain": 2.0})") {
  return R"({"format": "afm-recording/1", "sample_rate_hz": 1000, "data": "rec.csv", "input": "u_V", "output": ")" + output +
         R"(", "nominal": )" + nominal + "}";
}

std::string Csv(int rows) {
  std::string s = "u_V,y_V\n";
  for (int i = 0; i < rows; ++i) {
    char b[64];
    std::snprintf(b, sizeof b, "%.4f,%.4f\n", std::sin(0.1 * i), 2.0 * std::sin(0.1 * i));
    s += b;
  }
  return s;
}

afm::Result<Recording> Load(const std::string& name, const std::string& sidecar, const std::string* csv) {
  const std::string d = Dir(name);
  Write(d + "/rec.json", sidecar);
  if (csv) Write(d + "/rec.csv", *csv);
  return LoadRecording(d + "/rec.json");
}

}  // namespace

TEST(RecordingCodes, GoodRecordingLoads) {
  const std::string csv = Csv(200);
  auto r = Load("good", Sidecar(), &csv);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->size(), 200u);
}

TEST(RecordingCodes, MissingFilesAreNotFound) {
  auto s = LoadRecording(Dir("nosidecar") + "/rec.json");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kNotFound) << s.message();
  auto d = Load("nodata", Sidecar(), nullptr);
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.code(), StatusCode::kNotFound) << d.message();
  EXPECT_NE(d.message().find(".data: cannot open"), std::string::npos) << d.message();
}

TEST(RecordingCodes, TruncatedOrCorruptDataIsDataLoss) {
  // Cut in the middle of the last row (a writer stopped mid-line).
  std::string cut = Csv(200);
  cut.resize(cut.size() - 8);
  auto t = Load("truncated", Sidecar(), &cut);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.code(), StatusCode::kDataLoss) << t.message();
  EXPECT_NE(t.message().find("line 201"), std::string::npos) << t.message();
  const std::string empty;
  auto e = Load("empty", Sidecar(), &empty);
  ASSERT_FALSE(e.ok());
  EXPECT_EQ(e.code(), StatusCode::kDataLoss) << e.message();
  const std::string text = Csv(50) + "0.1,abc\n" + Csv(50).substr(8);
  auto n = Load("text", Sidecar(), &text);
  ASSERT_FALSE(n.ok());
  EXPECT_EQ(n.code(), StatusCode::kDataLoss) << n.message();
  EXPECT_NE(n.message().find("not a number"), std::string::npos) << n.message();
}

TEST(RecordingCodes, SidecarFieldsThatDoNotFitAreInvalidArgumentNamingTheField) {
  const std::string csv = Csv(200);
  auto c = Load("column", Sidecar("z_V"), &csv);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.code(), StatusCode::kInvalidArgument) << c.message();
  EXPECT_NE(c.message().find("(named by "), std::string::npos) << c.message();
  EXPECT_NE(c.message().find(".output)"), std::string::npos) << c.message();
  std::string sc = Sidecar();
  sc.replace(sc.find("afm-recording/1"), 15, "afm-recording/9");
  auto f = Load("format", sc, &csv);
  ASSERT_FALSE(f.ok());
  EXPECT_EQ(f.code(), StatusCode::kInvalidArgument) << f.message();
  EXPECT_NE(f.message().find("format"), std::string::npos) << f.message();
  // The nominal names a profile that does not exist: LoadProfile's kNotFound under the prefix.
  auto p = Load("profile", Sidecar("y_V", R"({"profile": "no-such-rig"})"), &csv);
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.code(), StatusCode::kNotFound) << p.message();
  EXPECT_NE(p.message().find(".nominal.profile: "), std::string::npos) << p.message();
}

TEST(RecordingCodes, UnwritableDestinationIsIo) {
  const std::string csv = Csv(200);
  auto r = Load("source", Sidecar(), &csv);
  ASSERT_TRUE(r.ok()) << r.message();
  const afm::Status w = afm::recording::WriteRecording(Dir("dest") + "/no-such-dir/out.json", *r, {}, false);
  EXPECT_EQ(w.code(), StatusCode::kIo) << w.message();
}
