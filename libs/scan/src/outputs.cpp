// WriteOutputs(): the job folder's files (.gsf, PNG previews, summary.json, line profile CSV/SVG).
#include <algorithm>
#include <cstdio>

#include "afm/core/plot.hpp"
#include "afm/scan/image_png.hpp"
#include "afm/scan/io.hpp"
#include "afm/scan/nexus.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {
Status WriteOutputs(const SimSetup& s, const SimResult& r, const std::string& dir) { return WriteOutputs(s.job, r, dir); }

Status WriteOutputs(const Job& job, const SimResult& r, const std::string& dir) {
  GsfKeys keys;
  keys.push_back({"Seed", std::to_string(job.seed)});
  keys.push_back({"JobSchema", kJobSchema});
  const Json flat = job.doc.flatten();
  for (auto it = flat.begin(); it != flat.end(); ++it) {
    std::string v = it->is_string() ? it->get<std::string>() : it->dump();
    keys.push_back({"job" + it.key(), v});
  }
  const char* dn[2] = {"trace", "retrace"};
  for (int d = 0; d < 2; ++d)
    for (int c = 0; c < kChannels; ++c) {
      const std::string base = dir + "/" + dn[d] + "_" + ChannelName(static_cast<Channel>(c));
      const std::string title = std::string(dn[d]) + " " + ChannelName(static_cast<Channel>(c));
      AFM_RETURN_IF_ERROR(WriteGsf(base + ".gsf", r.images[d][c], ChannelUnit(static_cast<Channel>(c)), title, keys));
      if (c == kHeightVz || c == kError || c == kHeightZ) {
        ImagePngOptions po = job.image_png;
        const Image& im = r.images[d][c];
        char size[96];
        std::snprintf(size, sizeof size, "  %.3g x %.3g \xc2\xb5m, %d x %d px", im.x_real_m * 1e6, im.y_real_m * 1e6, im.nx, im.ny);
        po.title = title + " (" + job.profile_name + ")" + size;
        po.unit = ChannelUnit(static_cast<Channel>(c));
        AFM_RETURN_IF_ERROR(WriteImagePng(base + ".png", im, po));
      }
    }
  AFM_RETURN_IF_ERROR(WriteJsonFile(dir + "/summary.json", r.summary));
  if (!job.auto_tune_report.is_null()) AFM_RETURN_IF_ERROR(WriteJsonFile(dir + "/auto_tune.json", job.auto_tune_report));
  AFM_RETURN_IF_ERROR(WriteNexus(dir + "/" + kNexusFileName, job, r));  // every channel in one NeXus/HDF5 file
  // Middle line profile: image (trace, retrace) against the truth.
  const Image& ht = r.images[kTrace][kHeightVz];
  const int row = ht.ny / 2;
  std::vector<double> x, tr, re, tt, et, er;
  for (int i = 0; i < ht.nx; ++i) {
    x.push_back((i + 0.5) * ht.x_real_m / ht.nx * 1e6);
    tr.push_back(ht.at(i, row) * 1e9);
    re.push_back(r.images[kRetrace][kHeightVz].at(i, row) * 1e9);
    tt.push_back(r.images[kTrace][kTruth].at(i, row) * 1e9);
    et.push_back(r.images[kTrace][kError].at(i, row));
    er.push_back(r.images[kRetrace][kError].at(i, row));
  }
  // Align the truth to the image's mean for display.
  double mi = 0, mt = 0;
  for (size_t i = 0; i < tr.size(); ++i) {
    mi += tr[i];
    mt += tt[i];
  }
  const double off = (mi - mt) / std::max<size_t>(1, tr.size());
  std::vector<double> tt_al(tt);
  for (double& v : tt_al) v += off;
  AFM_RETURN_IF_ERROR(WriteCsv(dir + "/line_profile.csv",
                               {"x_um", "trace_height_nm", "retrace_height_nm", "truth_nm", "trace_error_V", "retrace_error_V"},
                               {x, tr, re, tt, et, er}));
  Figure fig;
  fig.title =
      "afm sim: line " + std::to_string(row) + " (" + job.profile_name + ", " + job.controller.value("name", std::string("?")) + ")";
  Panel p1{.title = "height (control voltage x k_zp) against the sample", .xlabel = "x (um)", .ylabel = "height (nm)"};
  p1.series = {{"trace", x, tr, "#1f77b4"}, {"retrace", x, re, "#d62728"}, {"sample (truth, offset)", x, tt_al, "#2ca02c", true}};
  Panel p2{.title = "deflection error psd - set-point", .xlabel = "x (um)", .ylabel = "error (V)"};
  p2.series = {{"trace", x, et, "#1f77b4"}, {"retrace", x, er, "#d62728"}};
  fig.panels = {p1, p2};
  return WriteSvg(dir + "/line_profile.svg", fig);
}

}  // namespace afm::scan
