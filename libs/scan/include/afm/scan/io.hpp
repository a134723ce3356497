// Image files: Gwyddion Simple Field (.gsf) and a plane-levelled grayscale PNG preview.
// GSF: the text header "Gwyddion Simple Field 1.0\n" then "Key = Value\n" lines (XRes, YRes,
// XReal, YReal, XYUnits, ZUnits, Title, then the extra keys in the given order), then 1 to 4 NUL
// bytes so that the header length is a multiple of 4, then XRes * YRes little-endian IEEE float32
// values row by row (row 0 first). Values are written in the image's unit (m or V).
// PNG: 8-bit grayscale, the plane-levelled image mapped linearly from its minimum (black) to its
// maximum (white); zlib stream of stored (uncompressed) deflate blocks, CRC-32 per chunk and
// Adler-32 over the raw scanlines (RFC 1950/1951, PNG spec).
#pragma once
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/scan/image.hpp"

namespace afm::scan {

using GsfKeys = std::vector<std::pair<std::string, std::string>>;
// The bytes of a .gsf file (exposed for tests).
std::string GsfBytes(const Image& im, const std::string& z_unit, const std::string& title, const GsfKeys& extra);
Status WriteGsf(const std::string& path, const Image& im, const std::string& z_unit, const std::string& title, const GsfKeys& extra);

uint32_t Crc32(const uint8_t* data, size_t n, uint32_t crc = 0);
uint32_t Adler32(const uint8_t* data, size_t n);
// A PNG file around a zlib stream of filtered scanlines: signature, IHDR (8 bits per sample,
// color_type 0 grayscale or 2 RGB), one IDAT, IEND, each chunk with its CRC-32.
std::string PngContainer(uint32_t width, uint32_t height, uint8_t color_type, const std::string& zlib_stream);
// PNG of an 8-bit grayscale raster (row-major, width x height).
std::string PngBytes(const std::vector<uint8_t>& gray, int width, int height);
// Plane-levelled preview of an image.
Status WritePngPreview(const std::string& path, const Image& im);

}  // namespace afm::scan
