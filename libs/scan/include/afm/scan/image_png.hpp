// An image as a person reads it (issue 15): the plane-levelled channel in a colour map, nearest
// upsampled so that its long side has at least min_long_side_px pixels whatever the scan's pixel
// count (physical aspect kept: a 128 x 64 scan of 10 x 10 um is shown square), a title, a colour
// bar with ticks in the channel's unit (nm / um / mm for heights, mV / V for voltages), and a
// scale bar (1, 2 or 5 x 10^n of the x unit, at most a quarter of the width) on the image.
// Text in DejaVu Sans (Debian fonts-dejavu-core) rendered with FreeType; without the font file the
// image, bar and ticks are drawn and the text is left out (TextAvailable() says which).
//
// Colour maps (ColorMap): "gwyddion" (default; black - brown - orange - pale yellow - white, in the
// manner of Gwyddion's default palette), "viridis" (perceptually uniform and colour-blind safe;
// matplotlib's, 9 control points), "gray". Values map linearly from the levelled minimum (0) to
// the maximum (1).
//
// File: 8-bit RGB PNG (colour type 2), zlib-compressed IDAT, per row the None or Up filter with
// the smaller sum of absolute values. The same inputs give the same bytes.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/image.hpp"

namespace afm::scan {

struct ImagePngOptions {
  std::string colormap = "gwyddion";  // "gwyddion" | "viridis" | "gray"
  std::string title;                  // first line of text above the image (UTF-8)
  std::string unit = "m";             // the image's z unit: "m", "V" or any other (shown as is)
  int min_long_side_px = 512;         // [16, 2048] (a scan of more pixels keeps its pixel count)
  // JSON (a job's "image_png"): {"colormap", "min_long_side_px"}; unknown keys refused.
  static Result<ImagePngOptions> FromJson(const Json& j, const std::string& path);
  Status Validate(const std::string& path) const;
};

using Rgb = std::array<uint8_t, 3>;
// The colour of t in [0, 1] (clamped) in a named map; InvalidArgument for an unknown name.
Result<Rgb> ColorMap(const std::string& name, double t);

// Whether the font (AFM_FONT, else /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf) loads.
bool TextAvailable();

// An 8-bit RGB raster (row-major, 3 bytes per pixel) as PNG bytes.
std::string PngBytesRgb(const std::vector<uint8_t>& rgb, int width, int height);

// The figure described above; also returns its raster and where the image area sits in it.
struct ImageFigure {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  int image_x = 0, image_y = 0, image_w = 0, image_h = 0;  // the image area
  int bar_x = 0, bar_y = 0, bar_w = 0, bar_h = 0;          // the colour bar (top: maximum)
  double z_min = 0, z_max = 0;                             // levelled range shown, image unit
};
Result<ImageFigure> RenderImageFigure(const Image& im, const ImagePngOptions& o);
Status WriteImagePng(const std::string& path, const Image& im, const ImagePngOptions& o);

}  // namespace afm::scan
