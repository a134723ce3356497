// File formats: .gsf header and size (read back by the physics reader), PNG signature, chunk
// CRCs and zlib Adler-32.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "afm/physics/sample.hpp"
#include "afm/scan/io.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Image Ramp(int nx, int ny) {
  Image im;
  im.nx = nx;
  im.ny = ny;
  im.x_real_m = 10e-6;
  im.y_real_m = 5e-6;
  for (int r = 0; r < ny; ++r)
    for (int i = 0; i < nx; ++i) im.z.push_back(1e-9 * (i + 100 * r));
  return im;
}
uint32_t Be32(const std::string& s, size_t p) {
  return (uint32_t(uint8_t(s[p])) << 24) | (uint32_t(uint8_t(s[p + 1])) << 16) | (uint32_t(uint8_t(s[p + 2])) << 8) |
         uint32_t(uint8_t(s[p + 3]));
}
}  // namespace

TEST(Gsf, HeaderPaddingAndData) {
  const Image im = Ramp(7, 3);
  const std::string b = GsfBytes(im, "m", "trace height", {{"Seed", "42"}, {"job/scan/lines", "3"}});
  ASSERT_EQ(b.rfind("Gwyddion Simple Field 1.0\n", 0), 0u);
  const size_t nul = b.find('\0');
  ASSERT_NE(nul, std::string::npos);
  const std::string header = b.substr(0, nul);
  for (const char* k : {"XRes = 7\n", "YRes = 3\n", "XReal = 1e-05\n", "YReal = 5e-06\n", "XYUnits = m\n", "ZUnits = m\n",
                        "Title = trace height\n", "Seed = 42\n", "job/scan/lines = 3\n"})
    EXPECT_NE(header.find(k), std::string::npos) << k;
  // 1..4 NULs, data starts at a multiple of 4, exactly XRes * YRes float32 follow.
  const size_t data = nul + (4 - nul % 4);
  for (size_t k = nul; k < data; ++k) EXPECT_EQ(b[k], '\0');
  EXPECT_EQ(data % 4, 0u);
  EXPECT_EQ(b.size() - data, 7u * 3u * 4u);
  float v;
  std::memcpy(&v, b.data() + data + 4 * (2 * 7 + 5), 4);  // little-endian host
  EXPECT_FLOAT_EQ(v, float(1e-9 * (5 + 200)));
}

TEST(Gsf, ReadBackByPhysicsReader) {
  const Image im = Ramp(16, 4);
  const std::string path = ::testing::TempDir() + "/scan_io_test.gsf";
  ASSERT_TRUE(WriteGsf(path, im, "m", "t", {{"Seed", "1"}}).ok());
  auto m = physics::ReadGsf(path);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->nx, 16);
  EXPECT_EQ(m->ny, 4);
  EXPECT_NEAR(m->dx * m->nx, 10e-6, 1e-15);
  EXPECT_NEAR(m->dy * m->ny, 5e-6, 1e-15);
  EXPECT_NEAR(m->At(3, 2), 1e-9 * 203, 1e-15);
}

TEST(Png, SignatureChunksCrcAndAdler) {
  const int w = 300, h = 250;  // raw data > 65535 bytes: several stored blocks
  std::vector<uint8_t> g(w * h);
  for (int k = 0; k < w * h; ++k) g[k] = uint8_t(k * 7);
  const std::string png = PngBytes(g, w, h);
  ASSERT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t p = 8;
  std::string idat;
  std::vector<std::string> types;
  while (p < png.size()) {
    const uint32_t len = Be32(png, p);
    const std::string type = png.substr(p + 4, 4);
    types.push_back(type);
    const uint32_t crc = Be32(png, p + 8 + len);
    EXPECT_EQ(crc, Crc32(reinterpret_cast<const uint8_t*>(png.data() + p + 4), len + 4)) << type;
    if (type == "IDAT") idat += png.substr(p + 8, len);
    if (type == "IHDR") {
      EXPECT_EQ(Be32(png, p + 8), uint32_t(w));
      EXPECT_EQ(Be32(png, p + 12), uint32_t(h));
    }
    p += 12 + len;
  }
  EXPECT_EQ(p, png.size());
  ASSERT_EQ(types.front(), "IHDR");
  ASSERT_EQ(types.back(), "IEND");
  // Inflate the stored blocks and compare with the scanlines.
  ASSERT_EQ(uint8_t(idat[0]), 0x78);
  EXPECT_EQ(((uint8_t(idat[0]) << 8) | uint8_t(idat[1])) % 31, 0);  // zlib header check
  std::string raw;
  size_t q = 2;
  bool final = false;
  while (!final) {
    final = idat[q] & 1;
    EXPECT_EQ((uint8_t(idat[q]) >> 1) & 3, 0);  // BTYPE stored
    const uint16_t len = uint8_t(idat[q + 1]) | (uint8_t(idat[q + 2]) << 8);
    const uint16_t nlen = uint8_t(idat[q + 3]) | (uint8_t(idat[q + 4]) << 8);
    EXPECT_EQ(uint16_t(~len), nlen);
    raw += idat.substr(q + 5, len);
    q += 5 + len;
  }
  ASSERT_EQ(raw.size(), size_t(h) * (w + 1));
  EXPECT_EQ(Be32(idat, q), Adler32(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()));
  EXPECT_EQ(uint8_t(raw[(w + 1) * 5 + 1 + 9]), uint8_t((5 * w + 9) * 7));
}

TEST(Png, KnownCrcAndAdlerValues) {
  const std::string s = "123456789";
  EXPECT_EQ(Crc32(reinterpret_cast<const uint8_t*>(s.data()), s.size()), 0xCBF43926u);  // CRC-32 check value
  const std::string w = "Wikipedia";
  EXPECT_EQ(Adler32(reinterpret_cast<const uint8_t*>(w.data()), w.size()), 0x11E60398u);
}

TEST(PlaneLevel, RemovesATiltedPlane) {
  Image im = Ramp(20, 10);
  const Image lv = PlaneLevel(im);
  for (double z : lv.z) EXPECT_NEAR(z, 0.0, 1e-18);
}
