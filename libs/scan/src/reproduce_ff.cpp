// Reproduction item 4a (thesis 6.6): retrace set-point error with and without feedforward.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::Feedforward() {
  Figure f;
  f.title = "Retrace set-point error with and without feedforward (I, 6 dB margin), middle line";
  struct FfCase {
    std::string id, label;
    Json sample;
    double speed;
  };
  const std::vector<FfCase> cases = {
      {"feedforward", "sinusoidal grating 100 nm, 2 um pitch, 10 um/s", Json{{"builtin", "grating_sin"}}, 10.0},
      {"feedforward_steps", "530 nm steps, 10 um/s", SampleSteps(530, -2.5), 10.0}};
  for (const auto& c : cases) {
    JobSpec js;
    js.sample = c.sample;
    js.size_um = 10;
    js.lines = o.quick ? 2 : 4;
    js.pixels = 512;
    js.speed_um_s = c.speed;
    js.seed = o.seed;
    js.controller = i6;
    auto r0 = RunJob(js, v, "ff off " + c.id);
    if (!r0.ok()) return r0.status();
    js.options = {{"feedforward", true}};
    auto r1 = RunJob(js, v, "ff on " + c.id);
    if (!r1.ok()) return r1.status();
    const double e0 = r0->MaxErrA(kRetrace), e1 = r1->MaxErrA(kRetrace);
    const bool main = c.id == "feedforward";
    rep.rows.push_back(Row(c.id, "retrace maximum set-point error without / with feedforward, " + c.label, "ratio", NAN, e0 / e1,
                           main ? ">= 2" : "",
                           "without " + FormatFixed(e0, 1) + " A, with " + FormatFixed(e1, 1) +
                               " A. The thesis states no number (6.6: useful when the trace response is well behaved)." +
                               (main ? ""
                                     : " Sharp edges have content near the crossover, where the replay cannot help "
                                       "(error S (1 - conj T) d).")));
    rep.details[c.id] = {{"without", r0->r.summary}, {"with", r1->r.summary}};
    Panel p;
    p.title = c.label;
    p.xlabel = "x (um)";
    p.ylabel = "set-point error (A)";
    const int row = r0->r.images[kRetrace][kError].ny / 2;
    const double toA = 1e10 / r0->spm;
    p.series = {
        MkSeries("without feedforward", RowX(r0->r.images[kRetrace][kError]), RowOf(r0->r.images[kRetrace][kError], row, toA), "#d62728"),
        MkSeries("with feedforward", RowX(r1->r.images[kRetrace][kError]), RowOf(r1->r.images[kRetrace][kError], row, toA), "#1f77b4")};
    f.panels.push_back(p);
  }
  rep.figures.push_back({"feedforward.svg", f});
  return Status::Ok();
}

}  // namespace afm::scan::repro
