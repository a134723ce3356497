// Status codes of the physics refusals (core/status.hpp, issue 10 "Errors with codes"): bad
// profile fields are kInvalidArgument with a message naming the field and its range, a code
// from a nested parser survives the path prefix, an unknown profile is kNotFound, a corrupt
// height map is kDataLoss, an unwritable file kIo, an unsupported model kUnimplemented.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "afm/physics/bending_psd.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sample.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

Result<Profile> Modified(const std::string& builtin, const std::string& section, const std::string& key, const Json& value) {
  auto base = LoadProfile(builtin);
  if (!base.ok()) return base.status();
  Json doc = base->doc;
  doc[section][key] = value;
  return ParseProfile(doc, "test");
}

std::string TempPath(const std::string& name) { return (std::filesystem::temp_directory_path() / ("afm_refusal_codes_" + name)).string(); }

}  // namespace

TEST(RefusalCodes, ModalProfileFieldOutOfRangeIsInvalidArgumentNamingFieldAndRange) {
  // Within the JSON reader's range, refused by ModalPlantParams::Validate (xy bandwidth above
  // the 60 kHz sample rate).
  auto v = Modified("thesis-rig", "modal", "xy_bandwidth_hz", 70000.0);
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.code(), StatusCode::kInvalidArgument) << v.message();
  EXPECT_EQ(v.message(), "modal plant: xy_bandwidth_hz out of range (0, sample rate)");
  // Refused by the JSON reader, with the JSON path.
  auto j = Modified("thesis-rig", "modal", "sample_rate_hz", 50.0);
  ASSERT_FALSE(j.ok());
  EXPECT_EQ(j.code(), StatusCode::kInvalidArgument) << j.message();
  EXPECT_NE(j.message().find("test.modal.sample_rate_hz"), std::string::npos) << j.message();
}

TEST(RefusalCodes, NestedValidateKeepsItsCodeUnderThePathPrefix) {
  // CantileverParams::Validate refuses, CantileverParams::FromJson puts the JSON path in front.
  auto base = LoadProfile("appendix-a");
  ASSERT_TRUE(base.ok()) << base.message();
  Json doc = base->doc;
  doc["physical"]["cantilever"]["given_f1_hz"] = 15000.0;
  auto p = ParseProfile(doc, "test");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.code(), StatusCode::kInvalidArgument) << p.message();
  EXPECT_EQ(p.message().rfind("test.physical.cantilever: cantilever: given_stiffness_n_per_m must be given "
                              "together with given_f1_hz",
                              0),
            0u)
      << p.message();
  // An effect's field table (effect.hpp ValidateFields).
  BendingPsdParams b;
  b.f_hz = 0.5;
  const Status s = b.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("f_hz = 0.5 out of range [1, 100000] Hz"), std::string::npos) << s.message();
}

TEST(RefusalCodes, UnknownProfileIsNotFound) {
  auto p = LoadProfile("no-such-profile");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.code(), StatusCode::kNotFound) << p.message();
  EXPECT_NE(p.message().find("neither a built-in profile"), std::string::npos) << p.message();
}

TEST(RefusalCodes, HeightMapFilesMissingCorruptAndUnwritable) {
  auto missing = ReadGsf(TempPath("absent.gsf"));
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.code(), StatusCode::kNotFound) << missing.message();

  // A GSF whose header promises 4 x 4 floats and whose data stops after 3 of them.
  HeightMap m;
  m.nx = m.ny = 4;
  m.dx = m.dy = 1e-9;
  m.z.assign(16, 1e-9);
  const std::string path = TempPath("truncated.gsf");
  ASSERT_TRUE(WriteGsf(path, m).ok());
  ASSERT_TRUE(ReadGsf(path).ok());
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 13 * 4);
  auto cut = ReadGsf(path);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.code(), StatusCode::kDataLoss) << cut.message();
  EXPECT_NE(cut.message().find("data truncated"), std::string::npos) << cut.message();
  std::remove(path.c_str());

  const std::string csv = TempPath("ragged.csv");
  {
    std::ofstream f(csv);
    f << "0, 10, 20\n30, 40\n";
  }
  auto ragged = ReadHeightMapCsv(csv, 1e-6, 1e-6, 0, 0, 1e-9);
  ASSERT_FALSE(ragged.ok());
  EXPECT_EQ(ragged.code(), StatusCode::kDataLoss) << ragged.message();
  std::remove(csv.c_str());

  const Status w = WriteGsf(TempPath("no-such-dir") + "/map.gsf", m);
  EXPECT_EQ(w.code(), StatusCode::kIo) << w.message();
}

TEST(RefusalCodes, ReferenceIntegratorRefusesEffectsItDoesNotModel) {
  auto base = LoadProfile("appendix-a");
  ASSERT_TRUE(base.ok()) << base.message();
  PhysicalPlantParams p = base->physical;
  p.detector_noise_rms_m = 1e-11;
  auto r = PhysicalReference::Create(p, nullptr, 1e-8);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.code(), StatusCode::kUnimplemented) << r.message();
  auto t = PhysicalReference::Create(base->physical, nullptr, 1.0);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.code(), StatusCode::kInvalidArgument) << t.message();
  EXPECT_NE(t.message().find("rtol out of range [1e-14, 1e-3]"), std::string::npos) << t.message();
}
