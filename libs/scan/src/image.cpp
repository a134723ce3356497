#include "afm/scan/image.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"

namespace afm::scan {

const char* ChannelName(Channel c) {
  switch (c) {
    case kHeightVz:
      return "height";
    case kHeightZ:
      return "height_true_z";
    case kError:
      return "error";
    case kLateral:
      return "lateral";
    case kTruth:
      return "sample_truth";
    default:
      return "?";
  }
}
const char* ChannelUnit(Channel c) { return (c == kError || c == kLateral) ? "V" : "m"; }

ImageAssembler::ImageAssembler(const RasterParams& p, double kzp, double vz_ref, double z_ref)
    : p_(p), kzp_(kzp), vz_ref_(vz_ref), z_ref_(z_ref) {
  const double a = p.angle_deg * kPi / 180.0;
  cos_ = std::cos(a);
  sin_ = std::sin(a);
  const size_t n = static_cast<size_t>(p.pixels) * p.lines;
  for (auto& d : sum_)
    for (auto& c : d) c.assign(n, 0.0);
  for (auto& c : count_) c.assign(n, 0);
}

void ImageAssembler::OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame&, const physics::PlantOutput& o) noexcept {
  ++samples_;
  if (was_contact_ && !o.in_contact) ++losses_;
  if (!o.in_contact) ++lost_samples_;
  was_contact_ = o.in_contact;
  if (o.in_contact && o.force_N > max_force_) max_force_ = o.force_N;
  if (f.direction != frames::kDirTrace && f.direction != frames::kDirRetrace) return;
  if (f.line < 0 || f.line >= p_.lines) return;
  const int d = f.direction == frames::kDirTrace ? kTrace : kRetrace;
  const double e = f.psd_V - f.setpoint_V;
  PassStats& s = stats_[d];
  ++s.samples;
  s.sum_sq_error_V2 += e * e;
  if (std::fabs(e) > s.max_abs_error_V) s.max_abs_error_V = std::fabs(e);
  const double u = ((f.x_m - p_.center_x_m) * cos_ + (f.y_m - p_.center_y_m) * sin_) / p_.size_x_m + 0.5;
  if (!(u >= 0.0 && u < 1.0)) return;
  const int i = std::min(p_.pixels - 1, static_cast<int>(u * p_.pixels));
  const size_t k = static_cast<size_t>(f.line) * p_.pixels + i;
  sum_[d][kHeightVz][k] += -kzp_ * (f.vz_height_V - vz_ref_);
  sum_[d][kHeightZ][k] += -(f.z_m - z_ref_);
  sum_[d][kError][k] += e;
  sum_[d][kLateral][k] += f.lateral_psd_V;
  sum_[d][kTruth][k] += o.height_m;
  ++count_[d][k];
}

void ImageAssembler::FillRow(Dir d, Channel c, int r, double* out) const {
  const int nx = p_.pixels;
  const size_t row = static_cast<size_t>(r) * nx;
  for (int i = 0; i < nx; ++i) {
    out[i] = 0.0;
    const uint32_t n = count_[d][row + i];
    if (n) {
      out[i] = sum_[d][c][row + i] / n;
      continue;
    }
    // Nearest imaged pixel of the line (left preferred on ties).
    for (int off = 1; off < nx; ++off) {
      if (i - off >= 0 && count_[d][row + i - off]) {
        out[i] = sum_[d][c][row + i - off] / count_[d][row + i - off];
        break;
      }
      if (i + off < nx && count_[d][row + i + off]) {
        out[i] = sum_[d][c][row + i + off] / count_[d][row + i + off];
        break;
      }
    }
  }
}

std::vector<double> ImageAssembler::Row(Dir d, Channel c, int line) const {
  std::vector<double> v(static_cast<size_t>(p_.pixels), 0.0);
  if (line >= 0 && line < p_.lines) FillRow(d, c, line, v.data());
  return v;
}

AssemblerTally ImageAssembler::tally() const {
  AssemblerTally t;
  t.stats = stats_;
  t.contact_losses = losses_;
  t.lost_samples = lost_samples_;
  t.samples = samples_;
  t.was_contact = was_contact_;
  t.max_force_N = max_force_;
  return t;
}

void ImageAssembler::Restore(const AssemblerTally& t) {
  stats_ = t.stats;
  losses_ = t.contact_losses;
  lost_samples_ = t.lost_samples;
  samples_ = t.samples;
  was_contact_ = t.was_contact;
  max_force_ = t.max_force_N;
}

Status ImageAssembler::RestoreRow(Dir d, Channel c, int line, const std::vector<double>& values) {
  if (line < 0 || line >= p_.lines || values.size() != static_cast<size_t>(p_.pixels))
    return Status::InvalidArgument("restored row: line " + std::to_string(line) + " with " + std::to_string(values.size()) +
                                   " pixels (the raster has " + std::to_string(p_.lines) + " lines of " + std::to_string(p_.pixels) + ")");
  const size_t row = static_cast<size_t>(line) * p_.pixels;
  for (int i = 0; i < p_.pixels; ++i) {
    sum_[d][c][row + i] = values[i];
    count_[d][row + i] = 1;  // sum / 1: the restored value exactly
  }
  return Status::Ok();
}

Image ImageAssembler::Take(Dir d, Channel c) const {
  Image im;
  im.nx = p_.pixels;
  im.ny = p_.lines;
  im.x_real_m = p_.size_x_m;
  im.y_real_m = p_.size_y_m;
  im.z.assign(static_cast<size_t>(im.nx) * im.ny, 0.0);
  for (int r = 0; r < im.ny; ++r) FillRow(d, c, r, im.z.data() + static_cast<size_t>(r) * im.nx);
  return im;
}

Image PlaneLevel(const Image& in) {
  // Normal equations for z = a + b i + c r.
  double s1 = 0, si = 0, sr = 0, sii = 0, srr = 0, sir = 0, sz = 0, siz = 0, srz = 0;
  for (int r = 0; r < in.ny; ++r)
    for (int i = 0; i < in.nx; ++i) {
      const double z = in.at(i, r);
      s1 += 1;
      si += i;
      sr += r;
      sii += double(i) * i;
      srr += double(r) * r;
      sir += double(i) * r;
      sz += z;
      siz += i * z;
      srz += r * z;
    }
  // Solve 3x3 by Cramer's rule.
  const double A[3][3] = {{s1, si, sr}, {si, sii, sir}, {sr, sir, srr}};
  const double B[3] = {sz, siz, srz};
  auto det3 = [](const double M[3][3]) {
    return M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
           M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
  };
  const double D = det3(A);
  double coef[3] = {sz / std::max(1.0, s1), 0, 0};
  if (std::fabs(D) > 1e-30 * std::max(1.0, std::fabs(s1 * sii * srr))) {
    for (int k = 0; k < 3; ++k) {
      double M[3][3];
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) M[a][b] = (b == k) ? B[a] : A[a][b];
      coef[k] = det3(M) / D;
    }
  } else if (in.ny == 1 || in.nx == 1) {
    coef[0] = sz / s1;
  }
  Image out = in;
  for (int r = 0; r < in.ny; ++r)
    for (int i = 0; i < in.nx; ++i) out.z[static_cast<size_t>(r) * in.nx + i] -= coef[0] + coef[1] * i + coef[2] * r;
  return out;
}

namespace {
struct Run {
  int a, b;  // [a, b) pixels
  bool top;
};

double MeanOver(const Image& im, int r, int a, int b) {
  double s = 0;
  for (int i = a; i < b; ++i) s += im.at(i, r);
  return b > a ? s / (b - a) : 0.0;
}

// 10-90 % rise width (pixels) of an edge between levels lo (before, in +x) and hi (after) within
// [a, b); returns NaN when a crossing is missing.
double RiseWidth(const Image& im, int r, int a, int b, double lo, double hi) {
  const double l10 = lo + 0.1 * (hi - lo), l90 = lo + 0.9 * (hi - lo);
  const bool up = hi > lo;
  auto cross = [&](double lvl) {
    for (int i = a + 1; i < b; ++i) {
      const double z0 = im.at(i - 1, r), z1 = im.at(i, r);
      const bool c = up ? (z0 < lvl && z1 >= lvl) : (z0 > lvl && z1 <= lvl);
      if (c) return (i - 1) + (lvl - z0) / (z1 - z0);
    }
    return 0.0 / 0.0;
  };
  const double x10 = cross(l10), x90 = cross(l90);
  return x90 - x10;
}
}  // namespace

StepMetrics MeasureSteps(const Image& im, const Image& truth, bool retrace, int margin) {
  StepMetrics m;
  const int nx = im.nx;
  if (margin <= 0) margin = std::max(2, nx / 40);
  const double dx = im.x_real_m / nx;
  double gmin = 1e300, gmax = -1e300;
  for (double z : truth.z) {
    gmin = std::min(gmin, z);
    gmax = std::max(gmax, z);
  }
  const double grange = gmax - gmin;
  if (!(grange > 1e-10)) return m;
  double hsum_i = 0, hsum_t = 0;
  int hn = 0;
  double sr_i = 0, sr_t = 0, sf_i = 0, sf_t = 0;
  int nr = 0, nf = 0;
  double ct = 0, cb = 0;
  int nct = 0, ncb = 0;
  for (int r = 0; r < im.ny; ++r) {
    double lmin = 1e300, lmax = -1e300;
    for (int i = 0; i < nx; ++i) {
      lmin = std::min(lmin, truth.at(i, r));
      lmax = std::max(lmax, truth.at(i, r));
    }
    if (lmax - lmin < 0.2 * grange) continue;
    const double mid = 0.5 * (lmin + lmax);
    std::vector<Run> runs;
    for (int i = 0; i < nx; ++i) {
      const bool t = truth.at(i, r) > mid;
      if (runs.empty() || runs.back().top != t)
        runs.push_back({i, i + 1, t});
      else
        runs.back().b = i + 1;
    }
    if (runs.size() < 2) continue;
    // Plateaus: runs shrunk by the margin next to edges.
    std::vector<Run> pl(runs.size());
    for (size_t k = 0; k < runs.size(); ++k) {
      pl[k] = runs[k];
      if (k > 0) pl[k].a += margin;
      if (k + 1 < runs.size()) pl[k].b -= margin;
    }
    double ti = 0, tt = 0, bi = 0, bt = 0;
    int nti = 0, nbi = 0;
    for (size_t k = 0; k < pl.size(); ++k) {
      const Run& p = pl[k];
      if (p.b - p.a < 1) continue;
      const double mi = MeanOver(im, r, p.a, p.b), mt = MeanOver(truth, r, p.a, p.b);
      const int w = p.b - p.a;
      if (p.top) {
        ti += mi * w;
        tt += mt * w;
        nti += w;
      } else {
        bi += mi * w;
        bt += mt * w;
        nbi += w;
      }
      // Creep on plateaus long enough to see it, bounded by edges on the scan-entry side.
      if (w >= 8) {
        const bool entered_by_edge = retrace ? (k + 1 < pl.size()) : (k > 0);
        if (entered_by_edge) {
          double first = 0, last = 0;
          for (int q = 0; q < 3; ++q) {
            const int i_first = retrace ? p.b - 1 - q : p.a + q;
            const int i_last = retrace ? p.a + q : p.b - 1 - q;
            first += im.at(i_first, r) - truth.at(i_first, r);
            last += im.at(i_last, r) - truth.at(i_last, r);
          }
          const double c = std::fabs(first - last) / 3.0;
          if (p.top) {
            ct += c;
            ++nct;
          } else {
            cb += c;
            ++ncb;
          }
        }
      }
    }
    if (nti > 0 && nbi > 0) {
      hsum_i += ti / nti - bi / nbi;
      hsum_t += tt / nti - bt / nbi;
      ++hn;
    }
    // Edges between consecutive plateaus.
    for (size_t k = 0; k + 1 < pl.size(); ++k) {
      const Run& p0 = pl[k];
      const Run& p1 = pl[k + 1];
      if (p0.b - p0.a < 1 || p1.b - p1.a < 1) continue;
      ++m.edges;
      const int a = (p0.a + p0.b) / 2, b = (p1.a + p1.b + 1) / 2;
      const double lo_i = MeanOver(im, r, p0.a, p0.b), hi_i = MeanOver(im, r, p1.a, p1.b);
      const double lo_t = MeanOver(truth, r, p0.a, p0.b), hi_t = MeanOver(truth, r, p1.a, p1.b);
      const double wi = RiseWidth(im, r, a, b, lo_i, hi_i), wt = RiseWidth(truth, r, a, b, lo_t, hi_t);
      if (!(wi > 0) || !(wt > 0)) continue;
      const double si = 0.8 * std::fabs(hi_i - lo_i) / (wi * dx), st = 0.8 * std::fabs(hi_t - lo_t) / (wt * dx);
      if (!p0.top) {
        sr_i += si;
        sr_t += st;
        ++nr;
      } else {
        sf_i += si;
        sf_t += st;
        ++nf;
      }
    }
  }
  if (hn > 0) {
    m.height_image_m = hsum_i / hn;
    m.height_true_m = hsum_t / hn;
    m.height_rel_error = m.height_true_m != 0 ? (m.height_image_m - m.height_true_m) / m.height_true_m : 0;
  }
  if (nr > 0) {
    m.slope_rise_image = sr_i / nr;
    m.slope_rise_true = sr_t / nr;
    m.slope_rise_rel_error = (m.slope_rise_image - m.slope_rise_true) / m.slope_rise_true;
  }
  if (nf > 0) {
    m.slope_fall_image = sf_i / nf;
    m.slope_fall_true = sf_t / nf;
    m.slope_fall_rel_error = (m.slope_fall_image - m.slope_fall_true) / m.slope_fall_true;
  }
  if (nct) m.creep_top_m = ct / nct;
  if (ncb) m.creep_bottom_m = cb / ncb;
  return m;
}

Json StepMetrics::ToJson() const {
  return Json{{"edges", edges},
              {"step_height_image_nm", height_image_m * 1e9},
              {"step_height_true_nm", height_true_m * 1e9},
              {"step_height_rel_error", height_rel_error},
              {"slope_rising_image", slope_rise_image},
              {"slope_rising_true", slope_rise_true},
              {"slope_rising_rel_error", slope_rise_rel_error},
              {"slope_falling_image", slope_fall_image},
              {"slope_falling_true", slope_fall_true},
              {"slope_falling_rel_error", slope_fall_rel_error},
              {"creep_top_nm", creep_top_m * 1e9},
              {"creep_bottom_nm", creep_bottom_m * 1e9}};
}

}  // namespace afm::scan
