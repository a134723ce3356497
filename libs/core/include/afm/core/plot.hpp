// Curves for people: CSV tables and SVG line plots (no external plotting dependency).
// A Figure holds one or more panels; each panel has axes (linear or log10) and series.
#pragma once
#include <string>
#include <vector>

#include "afm/core/status.hpp"

namespace afm {

// Series and Panel are aggregates: Series{label, x, y, color, dashed} and
// Panel{.title = .., .xlabel = .., .ylabel = ..} build them in place (field order is part of the
// interface; every field has a default, so any trailing ones may be left out).
struct Series {
  std::string label{};
  std::vector<double> x{}, y{};
  std::string color{};  // empty: automatic palette
  bool dashed = false;
  bool markers = false;  // draw points instead of a line
};

struct Panel {
  std::string title{}, xlabel{}, ylabel{};
  bool logx = false, logy = false;
  std::vector<Series> series{};
  // Optional fixed ranges (NaN: automatic).
  double xmin = 0.0 / 0.0, xmax = 0.0 / 0.0, ymin = 0.0 / 0.0, ymax = 0.0 / 0.0;
  // Vertical / horizontal reference lines.
  std::vector<double> vlines{}, hlines{};
};

struct Figure {
  std::string title;
  std::vector<Panel> panels;  // stacked vertically
  int width_px = 900;
  int panel_height_px = 380;
};

Status WriteSvg(const std::string& path, const Figure& fig);

// CSV with one header line; columns of equal length.
Status WriteCsv(const std::string& path, const std::vector<std::string>& header, const std::vector<std::vector<double>>& columns);

}  // namespace afm
