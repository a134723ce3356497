// ImagePngOptions of afm/scan/image_png.hpp: what a job may ask of its PNG figures (apart from
// the renderer, so that parsing a job needs no font library).
#include "afm/scan/image_png.hpp"

namespace afm::scan {

Status ImagePngOptions::Validate(const std::string& path) const {
  if (colormap != "gwyddion" && colormap != "viridis" && colormap != "gray")
    return Status::InvalidArgument(path + ".colormap: '" + colormap.substr(0, 64) + "' unknown (allowed gwyddion, viridis, gray)");
  if (!(min_long_side_px >= 16 && min_long_side_px <= 2048))
    return Status::InvalidArgument(
        path + ".min_long_side_px: out of range (allowed [16, 2048]: a client may not make the instrument render huge figures)");
  return Status::Ok();
}

Result<ImagePngOptions> ImagePngOptions::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object {\"colormap\", \"min_long_side_px\"}");
  ImagePngOptions o;
  JsonReader r(j, path);
  o.colormap = r.choice_or("colormap", o.colormap, {"gwyddion", "viridis", "gray"});
  o.min_long_side_px = r.integer_or("min_long_side_px", o.min_long_side_px, 16, 2048);
  return FinishFromJson(r, std::move(o), path);
}

}  // namespace afm::scan
