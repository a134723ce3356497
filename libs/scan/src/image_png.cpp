// The figure PNG of afm/scan/image_png.hpp: layout, colour maps, FreeType text, RGB PNG.
#include "afm/scan/image_png.hpp"

#include <ft2build.h>
#include FT_FREETYPE_H
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <sstream>

#include "afm/scan/io.hpp"

namespace afm::scan {
namespace {

struct Stop {
  double t;
  double r, g, b;  // 0..1
};
// Gwyddion-like: black, dark brown, orange, pale yellow, white.
const Stop kGwyddion[] = {
    {0.0, 0.0, 0.0, 0.0}, {0.25, 0.30, 0.12, 0.04}, {0.5, 0.75, 0.38, 0.10}, {0.75, 0.98, 0.75, 0.38}, {1.0, 1.0, 1.0, 1.0}};
// matplotlib's viridis at t = 0, 1/8, ..., 1.
const Stop kViridis[] = {{0.000, 0x44 / 255.0, 0x01 / 255.0, 0x54 / 255.0}, {0.125, 0x47 / 255.0, 0x2d / 255.0, 0x7b / 255.0},
                         {0.250, 0x3b / 255.0, 0x52 / 255.0, 0x8b / 255.0}, {0.375, 0x2c / 255.0, 0x72 / 255.0, 0x8e / 255.0},
                         {0.500, 0x21 / 255.0, 0x91 / 255.0, 0x8c / 255.0}, {0.625, 0x28 / 255.0, 0xae / 255.0, 0x80 / 255.0},
                         {0.750, 0x5e / 255.0, 0xc9 / 255.0, 0x62 / 255.0}, {0.875, 0xad / 255.0, 0xdc / 255.0, 0x30 / 255.0},
                         {1.000, 0xfd / 255.0, 0xe7 / 255.0, 0x25 / 255.0}};
const Stop kGray[] = {{0.0, 0, 0, 0}, {1.0, 1, 1, 1}};

template <size_t N>
Rgb Interp(const Stop (&s)[N], double t) {
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  size_t k = 0;
  while (k + 2 < N && t > s[k + 1].t) ++k;
  const double u = (t - s[k].t) / (s[k + 1].t - s[k].t);
  auto ch = [&](double a, double b) { return static_cast<uint8_t>(std::lround(255.0 * (a + u * (b - a)))); };
  return {ch(s[k].r, s[k + 1].r), ch(s[k].g, s[k + 1].g), ch(s[k].b, s[k + 1].b)};
}

// ---- text ---------------------------------------------------------------------------------------
std::string FontPath() {
  const char* e = std::getenv("AFM_FONT");
  return e != nullptr && *e != '\0' ? e : "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
}

// One FreeType face for the process (FreeType objects are not thread safe: every use locks).
struct Font {
  std::mutex mu;
  FT_Library lib = nullptr;
  FT_Face face = nullptr;
  bool tried = false;
  bool Load() {
    if (tried) return face != nullptr;
    tried = true;
    if (FT_Init_FreeType(&lib) != 0) return false;
    if (FT_New_Face(lib, FontPath().c_str(), 0, &face) != 0) {
      face = nullptr;
      std::fprintf(stderr, "afm: font %s not found: PNG figures without text (install fonts-dejavu-core or set AFM_FONT)\n",
                   FontPath().c_str());
      return false;
    }
    return true;
  }
};
Font& TheFont() {
  static Font f;
  return f;
}

std::vector<uint32_t> Utf8(const std::string& s) {
  std::vector<uint32_t> out;
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    int n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    if (n == 0 || i + n > s.size()) {
      out.push_back('?');
      ++i;
      continue;
    }
    uint32_t cp = n == 1 ? c : c & (0x7f >> n);
    for (int k = 1; k < n; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + k]) & 0x3f);
    out.push_back(cp);
    i += n;
  }
  return out;
}

struct Canvas {
  int w, h;
  std::vector<uint8_t> px;
  Canvas(int w_, int h_) : w(w_), h(h_), px(static_cast<size_t>(w_) * h_ * 3, 255) {}
  void Set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    uint8_t* p = &px[(static_cast<size_t>(y) * w + x) * 3];
    p[0] = c[0], p[1] = c[1], p[2] = c[2];
  }
  void Blend(int x, int y, Rgb c, int alpha) {
    if (x < 0 || y < 0 || x >= w || y >= h || alpha <= 0) return;
    uint8_t* p = &px[(static_cast<size_t>(y) * w + x) * 3];
    for (int k = 0; k < 3; ++k) p[k] = static_cast<uint8_t>((p[k] * (255 - alpha) + c[k] * alpha + 127) / 255);
  }
  void Rect(int x, int y, int rw, int rh, Rgb c) {
    for (int j = y; j < y + rh; ++j)
      for (int i = x; i < x + rw; ++i) Set(i, j, c);
  }
};

// Width in pixels of s at size px (0 without the font).
int TextWidth(const std::string& s, int size_px) {
  Font& f = TheFont();
  std::lock_guard<std::mutex> l(f.mu);
  if (!f.Load()) return 0;
  FT_Set_Pixel_Sizes(f.face, 0, static_cast<FT_UInt>(size_px));
  long adv = 0;
  for (uint32_t cp : Utf8(s))
    if (FT_Load_Char(f.face, cp, FT_LOAD_DEFAULT) == 0) adv += f.face->glyph->advance.x;
  return static_cast<int>(adv >> 6);
}

// Draws s with its baseline at y, starting at x.
void DrawText(Canvas* c, int x, int y, const std::string& s, int size_px, Rgb color) {
  Font& f = TheFont();
  std::lock_guard<std::mutex> l(f.mu);
  if (!f.Load()) return;
  FT_Set_Pixel_Sizes(f.face, 0, static_cast<FT_UInt>(size_px));
  long pen = static_cast<long>(x) << 6;
  for (uint32_t cp : Utf8(s)) {
    if (FT_Load_Char(f.face, cp, FT_LOAD_RENDER) != 0) continue;
    const FT_GlyphSlot g = f.face->glyph;
    const FT_Bitmap& b = g->bitmap;
    const int x0 = static_cast<int>(pen >> 6) + g->bitmap_left, y0 = y - g->bitmap_top;
    for (unsigned r = 0; r < b.rows; ++r)
      for (unsigned q = 0; q < b.width; ++q) c->Blend(x0 + static_cast<int>(q), y0 + static_cast<int>(r), color, b.buffer[r * b.pitch + q]);
    pen += g->advance.x;
  }
}

// A value in a readable unit: heights in nm / um / mm by the span, voltages in mV / V.
struct Scale {
  double factor;
  std::string unit;
};
Scale ScaleFor(const std::string& unit, double span) {
  if (unit == "m") {
    if (span < 1e-6) return {1e9, "nm"};
    if (span < 1e-3) return {1e6, "\xc2\xb5m"};
    return {1e3, "mm"};
  }
  if (unit == "V" && span < 1.0) return {1e3, "mV"};
  return {1.0, unit};
}

std::string Fmt(double v) {
  char b[32];
  const double a = std::fabs(v);
  std::snprintf(b, sizeof b, a >= 100 || a == 0 ? "%.0f" : a >= 10 ? "%.1f" : a >= 1 ? "%.2f" : "%.3f", v);
  return b;
}

// 1, 2 or 5 x 10^n not above x.
double NiceBelow(double x) {
  if (!(x > 0)) return 0;
  const double e = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * e <= x) return m * e;
  return e;
}

}  // namespace

Result<Rgb> ColorMap(const std::string& name, double t) {
  if (name == "gwyddion") return Interp(kGwyddion, t);
  if (name == "viridis") return Interp(kViridis, t);
  if (name == "gray") return Interp(kGray, t);
  return Status::InvalidArgument("colormap: '" + name.substr(0, 64) + "' unknown (allowed gwyddion, viridis, gray)");
}

bool TextAvailable() {
  Font& f = TheFont();
  std::lock_guard<std::mutex> l(f.mu);
  return f.Load();
}

std::string PngBytesRgb(const std::vector<uint8_t>& rgb, int w, int h) {
  const size_t stride = static_cast<size_t>(w) * 3;
  std::string raw;
  raw.reserve(static_cast<size_t>(h) * (stride + 1));
  for (int r = 0; r < h; ++r) {
    const uint8_t* row = rgb.data() + static_cast<size_t>(r) * stride;
    const uint8_t* up = r > 0 ? row - stride : nullptr;
    uint64_t none = 0, upsum = 0;
    for (size_t i = 0; i < stride; ++i) {
      none += row[i] < 128 ? row[i] : 256 - row[i];
      const uint8_t d = static_cast<uint8_t>(row[i] - (up ? up[i] : 0));
      upsum += d < 128 ? d : 256 - d;
    }
    const bool use_up = up != nullptr && upsum < none;
    raw.push_back(use_up ? '\2' : '\0');
    for (size_t i = 0; i < stride; ++i) raw.push_back(static_cast<char>(use_up ? static_cast<uint8_t>(row[i] - up[i]) : row[i]));
  }
  uLongf zn = compressBound(static_cast<uLong>(raw.size()));
  std::string z(zn, '\0');
  if (compress2(reinterpret_cast<Bytef*>(z.data()), &zn, reinterpret_cast<const Bytef*>(raw.data()), static_cast<uLong>(raw.size()), 9) !=
      Z_OK)
    z.clear();  // cannot happen with compressBound's size; an empty IDAT makes the file unreadable, not wrong
  z.resize(zn);
  return PngContainer(static_cast<uint32_t>(w), static_cast<uint32_t>(h), 2, z);
}

Result<ImageFigure> RenderImageFigure(const Image& im, const ImagePngOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate("image_png"));
  if (im.nx < 1 || im.ny < 1 || im.z.size() != static_cast<size_t>(im.nx) * im.ny)
    return Status::InvalidArgument("image_png: the image has no pixels or a wrong size");
  const Image lv = PlaneLevel(im);
  double lo = 1e300, hi = -1e300;
  for (double v : lv.z)
    if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (lo > hi) lo = hi = 0;
  // Display size: the long side at least min_long_side_px (and at least the pixel count), the
  // physical aspect when the image has one.
  const double aspect = im.x_real_m > 0 && im.y_real_m > 0 ? im.y_real_m / im.x_real_m : static_cast<double>(im.ny) / im.nx;
  const int L = std::max({o.min_long_side_px, im.nx, im.ny});
  int W = L, H = L;
  if (aspect <= 1)
    H = std::max(1, static_cast<int>(std::lround(L * aspect)));
  else
    W = std::max(1, static_cast<int>(std::lround(L / aspect)));
  const bool text = TextAvailable();
  const int title_px = std::max(14, L / 28), tick_px = std::max(11, L / 40);
  const int margin = std::max(12, L / 40);
  const int top = o.title.empty() ? margin : margin + title_px + margin / 2;
  const int bar_gap = margin, bar_w = std::max(12, L / 24);
  const Scale zs = ScaleFor(o.unit, hi - lo);
  const bool is_height = o.unit == "m";
  // Tick labels: heights from 0 (the lowest point), other channels their levelled values.
  const double shift = is_height ? lo : 0.0;
  std::vector<std::string> labels = {Fmt((hi - shift) * zs.factor), Fmt((0.5 * (lo + hi) - shift) * zs.factor),
                                     Fmt((lo - shift) * zs.factor)};
  int label_w = 0;
  for (const auto& s : labels) label_w = std::max(label_w, TextWidth(s, tick_px));
  label_w = std::max(label_w, TextWidth(zs.unit, tick_px));
  const int right = bar_gap + bar_w + 6 + (text ? label_w : 0) + margin;
  ImageFigure f;
  f.width = margin + W + right;
  f.height = top + H + margin;
  Canvas c(f.width, f.height);
  f.image_x = margin, f.image_y = top, f.image_w = W, f.image_h = H;
  const double span = hi - lo;
  for (int y = 0; y < H; ++y) {
    const int r = std::min(im.ny - 1, static_cast<int>(static_cast<int64_t>(y) * im.ny / H));
    for (int x = 0; x < W; ++x) {
      const int i = std::min(im.nx - 1, static_cast<int>(static_cast<int64_t>(x) * im.nx / W));
      const double v = lv.at(i, r);
      const double t = span > 0 ? (v - lo) / span : 0.5;
      c.Set(f.image_x + x, f.image_y + y, *ColorMap(o.colormap, std::isfinite(v) ? t : 0.0));
    }
  }
  // Colour bar (top: maximum) with a frame and three ticks.
  f.bar_x = f.image_x + W + bar_gap, f.bar_y = top, f.bar_w = bar_w, f.bar_h = H;
  for (int y = 0; y < H; ++y) {
    const Rgb col = *ColorMap(o.colormap, H > 1 ? 1.0 - static_cast<double>(y) / (H - 1) : 0.5);
    c.Rect(f.bar_x, f.bar_y + y, bar_w, 1, col);
  }
  const Rgb black{0, 0, 0}, white{255, 255, 255};
  c.Rect(f.bar_x - 1, f.bar_y - 1, bar_w + 2, 1, black);
  c.Rect(f.bar_x - 1, f.bar_y + H, bar_w + 2, 1, black);
  c.Rect(f.bar_x - 1, f.bar_y - 1, 1, H + 2, black);
  c.Rect(f.bar_x + bar_w, f.bar_y - 1, 1, H + 2, black);
  const int ty[3] = {f.bar_y, f.bar_y + H / 2, f.bar_y + H - 1};
  for (int k = 0; k < 3; ++k) {
    c.Rect(f.bar_x + bar_w, ty[k], 5, 1, black);
    const int base = k == 0 ? ty[k] + tick_px : k == 2 ? ty[k] : ty[k] + tick_px / 2;
    DrawText(&c, f.bar_x + bar_w + 7, base, labels[k], tick_px, black);
  }
  DrawText(&c, f.bar_x, f.bar_y - tick_px / 3, zs.unit, tick_px, black);
  // Scale bar on the image, bottom left: white with a black outline, its length above it.
  if (im.x_real_m > 0) {
    const Scale xs = ScaleFor("m", im.x_real_m);
    const double len_m = NiceBelow(0.25 * im.x_real_m * xs.factor) / xs.factor;
    const int len_px = static_cast<int>(std::lround(len_m / im.x_real_m * W));
    if (len_px >= 4) {
      const int bh = std::max(3, L / 128), bx = f.image_x + margin, by = f.image_y + H - margin - bh;
      c.Rect(bx - 1, by - 1, len_px + 2, bh + 2, black);
      c.Rect(bx, by, len_px, bh, white);
      char num[32];
      std::snprintf(num, sizeof num, "%g", len_m * xs.factor);
      const std::string s = std::string(num) + " " + xs.unit;
      const int sw = TextWidth(s, tick_px), sx = bx + (len_px - sw) / 2, sy = by - 4;
      for (int dy = -1; dy <= 1; ++dy)  // a dark halo: legible on any colour
        for (int dx = -1; dx <= 1; ++dx)
          if (dx != 0 || dy != 0) DrawText(&c, sx + dx, sy + dy, s, tick_px, black);
      DrawText(&c, sx, sy, s, tick_px, white);
    }
  }
  if (!o.title.empty()) DrawText(&c, f.image_x, margin + title_px, o.title, title_px, black);
  f.z_min = lo - shift;
  f.z_max = hi - shift;
  f.rgb = std::move(c.px);
  return f;
}

Status WriteImagePng(const std::string& path, const Image& im, const ImagePngOptions& o) {
  auto f = RenderImageFigure(im, o);
  if (!f.ok()) return f.status();
  std::ofstream out(path, std::ios::binary);
  const std::string b = PngBytesRgb(f->rgb, f->width, f->height);
  out.write(b.data(), static_cast<std::streamsize>(b.size()));
  if (!out) return Status::Io("cannot write " + path);
  return Status::Ok();
}

}  // namespace afm::scan
