// afm-recording/1 reader and writer: round trip, the three nominal forms, and refusal of
// malformed files with a message naming the line or field (model-doctor issue, "Recording").
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "afm/recording/recording.hpp"

namespace fs = std::filesystem;
using afm::recording::LoadRecording;
using afm::recording::Recording;

namespace {

std::string TmpDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("afm_recording_" + name);
  fs::create_directories(d);
  return d.string();
}

void WriteFile(const std::string& path, const std::string& text) {
  std::ofstream o(path);
  o << text;
}

std::string Sidecar(const std::string& extra = "", const std::string& nominal = R"({"gain": 2.0, "offset": 0.5})") {
  return std::string(R"({"format": "afm-recording/1", "sample_rate_hz": 1000, "data": "rec.csv",
    "input": "u_V", "output": "y_V", "experiment": "test")") +
         extra + R"(, "nominal": )" + nominal + "}";
}

// Writes sidecar + CSV into a fresh directory and loads it.
afm::Result<Recording> Load(const std::string& name, const std::string& sidecar, const std::string& csv) {
  const std::string d = TmpDir(name);
  WriteFile(d + "/rec.json", sidecar);
  WriteFile(d + "/rec.csv", csv);
  return LoadRecording(d + "/rec.json");
}

std::string GoodCsv(int rows = 100) {
  std::string s = "t_s,u_V,y_V,other\n";
  for (int i = 0; i < rows; ++i) {
    char b[128];
    std::snprintf(b, sizeof b, "%.6f,%.3f,%.3f,7\n", i * 1e-3, std::sin(i * 0.1), 2.0 * std::sin(i * 0.1) + 0.5);
    s += b;
  }
  return s;
}

}  // namespace

TEST(DoctorRecording, ReadsColumnsByNameWithExtraColumnsAndTime) {
  auto r = Load("good", Sidecar(R"(, "time": "t_s")"), GoodCsv());
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->size(), 100u);
  EXPECT_DOUBLE_EQ(r->sample_rate_hz, 1000.0);
  EXPECT_NEAR(r->u[10], std::sin(1.0), 1e-3);
  EXPECT_NEAR(r->y[10], 2.0 * std::sin(1.0) + 0.5, 1e-3);
  EXPECT_EQ(r->t.size(), 100u);
  EXPECT_DOUBLE_EQ(r->nominal.gain, 2.0);
  EXPECT_DOUBLE_EQ(r->nominal.offset, 0.5);
  EXPECT_EQ(r->nominal_form, "modal");
}

TEST(DoctorRecording, ProfileAndTransferFunctionNominalForms) {
  auto r = Load("profile", Sidecar("", R"({"profile": "thesis-rig"})"), GoodCsv());
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_DOUBLE_EQ(r->nominal.gain, 0.3);  // thesis 6.5: DC gain 0.3 V/V
  EXPECT_EQ(r->nominal.poles.size(), 5u);  // 10th order (thesis 6.9.2)
  auto t = Load("tf", Sidecar("", R"({"transfer_function": {"gain": 1.5, "poles": [{"f_hz": 100, "zeta": 0.1}]}})"), GoodCsv());
  ASSERT_TRUE(t.ok()) << t.message();
  EXPECT_DOUBLE_EQ(t->nominal.gain, 1.5);
  EXPECT_EQ(t->nominal.poles.size(), 1u);
}

TEST(DoctorRecording, RoundTripThroughWriter) {
  Recording rec;
  rec.sample_rate_hz = 60000;
  rec.input_name = "vz_V";
  rec.output_name = "psd_V";
  rec.experiment = "round trip";
  rec.nominal.gain = 0.3;
  for (int i = 0; i < 500; ++i) {
    rec.u.push_back(0.001 * i);
    rec.y.push_back(-0.25 + 1e-7 * i * i);
  }
  const std::string d = TmpDir("roundtrip");
  ASSERT_TRUE(afm::recording::WriteRecording(d + "/r.json", rec, {{"extra", std::vector<double>(500, 3.0)}}).ok());
  auto back = LoadRecording(d + "/r.json");
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->size(), 500u);
  for (int i = 0; i < 500; i += 37) {
    EXPECT_NEAR(back->u[i], rec.u[i], 1e-12);
    EXPECT_NEAR(back->y[i], rec.y[i], 1e-9);
  }
  EXPECT_EQ(back->time_name, "t_s");
  EXPECT_DOUBLE_EQ(back->nominal.gain, 0.3);
}

TEST(DoctorRecording, MissingColumnNamesTheColumnAndLine) {
  auto r = Load("missing", Sidecar(), "t_s,u_V,z_V\n0,1,2\n");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("\"y_V\""), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("line 1"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("output"), std::string::npos) << r.message();
}

TEST(DoctorRecording, NonNumericCellNamesLineAndColumn) {
  std::string csv = GoodCsv();
  csv += "0.2,abc,1.0,7\n";
  auto r = Load("nonnum", Sidecar(), csv);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("line 102"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("u_V"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("abc"), std::string::npos) << r.message();
}

TEST(DoctorRecording, NanIsRefusedWithItsLine) {
  std::string csv = GoodCsv(10) + "0.010,0.5,nan,7\n" + GoodCsv(80).substr(GoodCsv(80).find('\n') + 1);
  auto r = Load("nan", Sidecar(), csv);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("line 12"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("y_V"), std::string::npos) << r.message();
}

TEST(DoctorRecording, TimeGoingBackIsRefusedWithItsLine) {
  std::string csv = "t_s,u_V,y_V\n";
  for (int i = 0; i < 100; ++i) csv += std::to_string(i == 50 ? 0.040 : i * 1e-3) + ",0,0\n";
  auto r = Load("timeback", Sidecar(R"(, "time": "t_s")"), csv);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("line 52"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("time goes back"), std::string::npos) << r.message();
}

TEST(DoctorRecording, TimeDisagreeingWithTheSampleRateIsRefused) {
  std::string csv = "t_s,u_V,y_V\n";
  for (int i = 0; i < 100; ++i) csv += std::to_string(i * 2e-3) + ",0,0\n";  // 500 Hz, sidecar says 1 kHz
  auto r = Load("timerate", Sidecar(R"(, "time": "t_s")"), csv);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("sample_rate_hz"), std::string::npos) << r.message();
}

TEST(DoctorRecording, UnknownNominalFormNamesTheField) {
  auto r = Load("nominal", Sidecar("", R"({"poles_and_stuff": 3})"), GoodCsv());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find(".nominal"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("unknown nominal form"), std::string::npos) << r.message();
  auto p = Load("nominal2", Sidecar("", R"({"profile": "no-such-rig"})"), GoodCsv());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.message().find("nominal.profile"), std::string::npos) << p.message();
  auto g = Load("nominal3", Sidecar("", R"({"gain": 1, "polez": []})"), GoodCsv());
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.message().find("polez"), std::string::npos) << g.message();
}

TEST(DoctorRecording, WrongFormatAndRowLengthAreRefused) {
  std::string sc = Sidecar();
  sc.replace(sc.find("afm-recording/1"), 15, "afm-recording/9");
  auto f = Load("format", sc, GoodCsv());
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.message().find("format"), std::string::npos) << f.message();
  auto r = Load("rowlen", Sidecar(), GoodCsv() + "1,2\n");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("line 102"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("cells"), std::string::npos) << r.message();
}

TEST(DoctorRecording, StreamsLongFilesInLinearTime) {
  // 1e6 rows must read in well under the time a quadratic reader would need (seconds, not hours).
  const std::string d = TmpDir("long");
  {
    std::FILE* f = std::fopen((d + "/rec.csv").c_str(), "w");
    std::fprintf(f, "u_V,y_V\n");
    for (int i = 0; i < 1000000; ++i) std::fprintf(f, "%d.5,%d.25\n", i % 97, i % 89);
    std::fclose(f);
  }
  WriteFile(d + "/rec.json", Sidecar());
  const auto t0 = std::chrono::steady_clock::now();
  auto r = LoadRecording(d + "/rec.json");
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->size(), 1000000u);
  EXPECT_DOUBLE_EQ(r->u[999999], 999999 % 97 + 0.5);
  EXPECT_LT(s, 5.0) << "reading 1e6 rows took " << s << " s";
}
