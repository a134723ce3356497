#include "afm/scan/io.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "afm/core/validate.hpp"

namespace afm::scan {
namespace {
void PutLe32(std::string* s, uint32_t v) {
  for (int k = 0; k < 4; ++k) s->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
void PutBe32(std::string* s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
Status WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  if (!f) return Status::Io("cannot open " + path + " for writing: " + std::strerror(errno));
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.close();  // the last buffer's write is checked too (disk full)
  if (!f) return Status::Io("write failed: " + path + ": " + std::strerror(errno));
  return Status::Ok();
}
// Header values must stay on one line.
std::string OneLine(std::string v) {
  for (char& c : v)
    if (c == '\n' || c == '\r' || c == '\0') c = ' ';
  return v;
}
}  // namespace

std::string GsfBytes(const Image& im, const std::string& z_unit, const std::string& title, const GsfKeys& extra) {
  std::string h = "Gwyddion Simple Field 1.0\n";
  h += "XRes = " + std::to_string(im.nx) + "\n";
  h += "YRes = " + std::to_string(im.ny) + "\n";
  h += "XReal = " + FormatNumber(im.x_real_m, 10) + "\n";
  h += "YReal = " + FormatNumber(im.y_real_m > 0 ? im.y_real_m : im.x_real_m / im.nx, 10) + "\n";
  h += "XYUnits = m\n";
  h += "ZUnits = " + OneLine(z_unit) + "\n";
  h += "Title = " + OneLine(title) + "\n";
  for (const auto& [k, v] : extra) h += OneLine(k) + " = " + OneLine(v) + "\n";
  const size_t pad = 4 - (h.size() % 4);  // 1..4 NULs
  h.append(pad, '\0');
  h.reserve(h.size() + 4 * im.z.size());
  for (double v : im.z) {
    const float f = static_cast<float>(v);
    uint32_t u;
    std::memcpy(&u, &f, 4);
    PutLe32(&h, u);
  }
  return h;
}

Status WriteGsf(const std::string& path, const Image& im, const std::string& z_unit, const std::string& title, const GsfKeys& extra) {
  return WriteBytes(path, GsfBytes(im, z_unit, title, extra));
}

uint32_t Crc32(const uint8_t* d, size_t n, uint32_t crc) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ d[i]) & 0xff] ^ (crc >> 8);
  return ~crc;
}

uint32_t Adler32(const uint8_t* d, size_t n) {
  uint32_t a = 1, b = 0;
  for (size_t i = 0; i < n; ++i) {
    a = (a + d[i]) % 65521u;
    b = (b + a) % 65521u;
  }
  return (b << 16) | a;
}

std::string PngContainer(uint32_t w, uint32_t h, uint8_t color_type, const std::string& zlib_stream) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  auto chunk = [&](const char* type, const std::string& data) {
    PutBe32(&png, static_cast<uint32_t>(data.size()));
    std::string td(type, 4);
    td += data;
    png += td;
    PutBe32(&png, Crc32(reinterpret_cast<const uint8_t*>(td.data()), td.size()));
  };
  std::string ihdr;
  PutBe32(&ihdr, w);
  PutBe32(&ihdr, h);
  ihdr.push_back('\x08');  // 8 bits per sample
  ihdr.push_back(static_cast<char>(color_type));
  ihdr += std::string("\x00\x00\x00", 3);  // deflate, adaptive filters, no interlace
  chunk("IHDR", ihdr);
  chunk("IDAT", zlib_stream);
  chunk("IEND", "");
  return png;
}

std::string PngBytes(const std::vector<uint8_t>& gray, int w, int h) {
  // Raw scanlines: filter byte 0 + row.
  std::string raw;
  raw.reserve(static_cast<size_t>(h) * (w + 1));
  for (int r = 0; r < h; ++r) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(gray.data()) + static_cast<size_t>(r) * w, w);
  }
  std::string z;
  z.push_back(static_cast<char>(0x78));
  z.push_back(static_cast<char>(0x01));
  size_t pos = 0;
  do {
    const size_t len = std::min<size_t>(65535, raw.size() - pos);
    const bool final = pos + len == raw.size();
    z.push_back(final ? 1 : 0);
    z.push_back(static_cast<char>(len & 0xff));
    z.push_back(static_cast<char>(len >> 8));
    z.push_back(static_cast<char>(~len & 0xff));
    z.push_back(static_cast<char>((~len >> 8) & 0xff));
    z.append(raw, pos, len);
    pos += len;
  } while (pos < raw.size());
  PutBe32(&z, Adler32(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()));

  return PngContainer(static_cast<uint32_t>(w), static_cast<uint32_t>(h), 0, z);
}

Status WritePngPreview(const std::string& path, const Image& im) {
  const Image lv = PlaneLevel(im);
  double lo = 1e300, hi = -1e300;
  for (double v : lv.z) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  std::vector<uint8_t> g(lv.z.size(), 0);
  const double span = hi - lo;
  // Row 0 (the first scanned line) at the top, as Gwyddion shows the .gsf.
  for (int r = 0; r < lv.ny; ++r)
    for (int i = 0; i < lv.nx; ++i) {
      const double v = lv.at(i, r);
      const double t = span > 0 ? (v - lo) / span : 0.5;
      g[static_cast<size_t>(r) * lv.nx + i] = static_cast<uint8_t>(std::lround(std::clamp(t, 0.0, 1.0) * 255.0));
    }
  return WriteBytes(path, PngBytes(g, lv.nx, lv.ny));
}

}  // namespace afm::scan
