// PNG figures people read (afm/scan/image_png.hpp, issue 15): the file decodes with zlib (an
// inflater we did not write) to the raster we rendered; the long side is at least 512 px
// whatever the pixel count, the physical aspect kept; the image area holds the colour map of the
// levelled values; the colour bar runs from the maximum (top) to the minimum; the title and the
// labels are drawn in the font; bad options are refused naming the field.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <string>

#include "afm/scan/image_png.hpp"
#include "afm/scan/job.hpp"

using namespace afm;
using namespace afm::scan;

namespace {

// A tilted plane plus a centred square step of 100 nm: levelling removes the tilt.
Image Steps(int nx, int ny, double x_m, double y_m) {
  Image im;
  im.nx = nx, im.ny = ny, im.x_real_m = x_m, im.y_real_m = y_m;
  for (int r = 0; r < ny; ++r)
    for (int i = 0; i < nx; ++i) {
      const bool in = i >= nx / 4 && i < 3 * nx / 4 && r >= ny / 4 && r < 3 * ny / 4;
      im.z.push_back(1e-9 * (0.3 * i + 0.1 * r) + (in ? 100e-9 : 0.0));
    }
  return im;
}

uint32_t Be32(const std::string& s, size_t p) {
  return (uint32_t(uint8_t(s[p])) << 24) | (uint32_t(uint8_t(s[p + 1])) << 16) | (uint32_t(uint8_t(s[p + 2])) << 8) |
         uint32_t(uint8_t(s[p + 3]));
}

// Decodes an 8-bit RGB PNG with filters None/Up (what the writer uses) through zlib's inflate.
bool DecodeRgb(const std::string& png, int* w, int* h, std::vector<uint8_t>* rgb) {
  if (png.compare(0, 8, std::string("\x89PNG\r\n\x1a\n", 8)) != 0) return false;
  std::string idat;
  for (size_t p = 8; p + 12 <= png.size();) {
    const uint32_t n = Be32(png, p);
    const std::string type = png.substr(p + 4, 4);
    if (type == "IHDR") {
      *w = static_cast<int>(Be32(png, p + 8));
      *h = static_cast<int>(Be32(png, p + 12));
      if (png[p + 16] != 8 || png[p + 17] != 2) return false;
    }
    if (type == "IDAT") idat += png.substr(p + 8, n);
    const uint32_t crc = crc32(0, reinterpret_cast<const Bytef*>(png.data() + p + 4), n + 4);
    if (crc != Be32(png, p + 8 + n)) return false;
    p += 12 + n;
  }
  const size_t stride = static_cast<size_t>(*w) * 3;
  std::string raw((stride + 1) * *h, '\0');
  uLongf len = raw.size();
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &len, reinterpret_cast<const Bytef*>(idat.data()), idat.size()) != Z_OK ||
      len != raw.size())
    return false;
  rgb->assign(stride * *h, 0);
  for (int r = 0; r < *h; ++r) {
    const char f = raw[r * (stride + 1)];
    for (size_t i = 0; i < stride; ++i) {
      uint8_t v = static_cast<uint8_t>(raw[r * (stride + 1) + 1 + i]);
      if (f == 2 && r > 0)
        v = static_cast<uint8_t>(v + (*rgb)[(r - 1) * stride + i]);
      else if (f != 0 && f != 2)
        return false;
      (*rgb)[r * stride + i] = v;
    }
  }
  return true;
}

Rgb At(const ImageFigure& f, int x, int y) {
  const size_t p = (static_cast<size_t>(y) * f.width + x) * 3;
  return {f.rgb[p], f.rgb[p + 1], f.rgb[p + 2]};
}

}  // namespace

TEST(ImagePng, FileDecodesToTheRenderedRaster) {
  const Image im = Steps(128, 64, 10e-6, 10e-6);
  ImagePngOptions o;
  o.title = "trace height_vz";
  auto f = RenderImageFigure(im, o);
  ASSERT_TRUE(f.ok()) << f.message();
  int w = 0, h = 0;
  std::vector<uint8_t> rgb;
  ASSERT_TRUE(DecodeRgb(PngBytesRgb(f->rgb, f->width, f->height), &w, &h, &rgb));
  EXPECT_EQ(w, f->width);
  EXPECT_EQ(h, f->height);
  EXPECT_TRUE(rgb == f->rgb);
}

TEST(ImagePng, SmallScansAreUpsampledToAtLeast512PxWithTheirPhysicalAspect) {
  // 128 x 64 pixels over 10 x 10 um: shown square, 512 x 512.
  auto f = RenderImageFigure(Steps(128, 64, 10e-6, 10e-6), {});
  ASSERT_TRUE(f.ok()) << f.message();
  EXPECT_EQ(f->image_w, 512);
  EXPECT_EQ(f->image_h, 512);
  // 8 x 4 pixels over 20 x 10 um: 512 x 256, each pixel a 64 x 64 block of one colour.
  auto g = RenderImageFigure(Steps(8, 4, 20e-6, 10e-6), {});
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->image_w, 512);
  EXPECT_EQ(g->image_h, 256);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) EXPECT_EQ(At(*g, g->image_x + 64 + x, g->image_y + y), At(*g, g->image_x + 64, g->image_y));
  // A large scan keeps its pixel count.
  auto big = RenderImageFigure(Steps(1024, 1024, 10e-6, 10e-6), {});
  ASSERT_TRUE(big.ok());
  EXPECT_EQ(big->image_w, 1024);
}

TEST(ImagePng, ImageAreaIsTheColourMapOfTheLevelledHeights) {
  for (const char* cmap : {"gwyddion", "viridis", "gray"}) {
    ImagePngOptions o;
    o.colormap = cmap;
    const Image im = Steps(64, 64, 5e-6, 5e-6);
    auto f = RenderImageFigure(im, o);
    ASSERT_TRUE(f.ok()) << f.message();
    // The step (100 nm) dominates the levelled range: its centre is in the upper part of the
    // map, the corners in the lower part.
    const Rgb top = *ColorMap(cmap, 1.0), bottom = *ColorMap(cmap, 0.0);
    const Rgb centre = At(*f, f->image_x + f->image_w / 2, f->image_y + f->image_h / 2);
    const Rgb corner = At(*f, f->image_x + 2, f->image_y + 2);
    auto dist = [](Rgb a, Rgb b) { return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]); };
    EXPECT_LT(dist(centre, top), dist(centre, bottom)) << cmap;
    EXPECT_LT(dist(corner, bottom), dist(corner, top)) << cmap;
    // The range shown: from 0 (the lowest point) to about the step height.
    EXPECT_DOUBLE_EQ(f->z_min, 0.0);
    EXPECT_NEAR(f->z_max, 100e-9, 30e-9) << cmap;
    // The colour bar: the map's maximum at its top row, its minimum at the bottom row.
    EXPECT_EQ(At(*f, f->bar_x + f->bar_w / 2, f->bar_y), top) << cmap;
    EXPECT_EQ(At(*f, f->bar_x + f->bar_w / 2, f->bar_y + f->bar_h - 1), bottom) << cmap;
  }
}

TEST(ImagePng, ViridisIsMatplotlibsAtItsControlPointsAndMonotoneInLightness) {
  EXPECT_EQ(*ColorMap("viridis", 0.0), (Rgb{0x44, 0x01, 0x54}));
  EXPECT_EQ(*ColorMap("viridis", 0.5), (Rgb{0x21, 0x91, 0x8c}));
  EXPECT_EQ(*ColorMap("viridis", 1.0), (Rgb{0xfd, 0xe7, 0x25}));
  // Lightness (Rec. 709 luma) rises along both maps: high is bright, as a height reads.
  for (const char* m : {"viridis", "gwyddion"}) {
    double last = -1;
    for (int k = 0; k <= 100; ++k) {
      const Rgb c = *ColorMap(m, k / 100.0);
      const double y = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
      EXPECT_GE(y, last - 0.5) << m << " at " << k / 100.0;
      last = y;
    }
  }
}

TEST(ImagePng, TitleAndLabelsAreDrawnInTheFont) {
  if (!TextAvailable()) GTEST_SKIP() << "DejaVu Sans not installed (deploy/setup.sh installs fonts-dejavu-core)";
  const Image im = Steps(64, 64, 5e-6, 5e-6);
  ImagePngOptions with, without;
  with.title = "trace height_vz (thesis-rig)";
  auto a = RenderImageFigure(im, with);
  auto b = RenderImageFigure(im, without);
  ASSERT_TRUE(a.ok() && b.ok());
  // Dark pixels in the title band above the image.
  int dark = 0;
  for (int y = 0; y < a->image_y - 2; ++y)
    for (int x = 0; x < a->width; ++x) dark += At(*a, x, y)[0] < 100;
  EXPECT_GT(dark, 100);
  EXPECT_GT(a->image_y, b->image_y);  // the title takes room
  // Tick labels right of the bar.
  dark = 0;
  for (int y = a->bar_y; y < a->bar_y + a->bar_h; ++y)
    for (int x = a->bar_x + a->bar_w + 7; x < a->width; ++x) dark += At(*a, x, y)[0] < 100;
  EXPECT_GT(dark, 50);
}

TEST(ImagePng, BadOptionsAreRefusedNamingTheField) {
  auto o = ImagePngOptions::FromJson(Json{{"colormap", "jet"}}, "job.options.image_png");
  ASSERT_FALSE(o.ok());
  EXPECT_NE(o.message().find("job.options.image_png.colormap"), std::string::npos) << o.message();
  auto s = ImagePngOptions::FromJson(Json{{"min_long_side_px", 1e9}}, "job.options.image_png");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("min_long_side_px"), std::string::npos) << s.message();
  auto u = ImagePngOptions::FromJson(Json{{"colour", "viridis"}}, "job.options.image_png");
  EXPECT_FALSE(u.ok());
  Image empty;
  EXPECT_FALSE(RenderImageFigure(empty, {}).ok());
  // An unknown map name is refused.
  EXPECT_FALSE(ColorMap("nope", 0.5).ok());
}
