// NeXus/HDF5 output of a job (afm/scan/nexus.hpp). HDF5 C API; every call's result checked
// (a negative id or status ends the write with the step that failed).
#include "afm/scan/nexus.hpp"

#include <hdf5.h>

#include <cstdio>
#include <vector>

namespace afm::scan {
namespace {

// Closes an HDF5 id with its own function at scope exit.
struct Id {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Id(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~Id() {
    if (id >= 0 && close) close(id);
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  bool ok() const { return id >= 0; }
};

class Writer {
 public:
  explicit Writer(const std::string& path) : path_(path) {}
  Status status() const { return st_; }
  bool Fail(const std::string& what) {
    if (st_.ok()) st_ = Status::Io("nexus: " + path_ + ": " + what);
    return false;
  }
  // Group creation / dataset creation properties without modification times (reproducible bytes).
  hid_t Gcpl() {
    hid_t p = H5Pcreate(H5P_GROUP_CREATE);
    if (p >= 0) H5Pset_obj_track_times(p, 0);
    return p;
  }
  hid_t Dcpl() {
    hid_t p = H5Pcreate(H5P_DATASET_CREATE);
    if (p >= 0) H5Pset_obj_track_times(p, 0);
    return p;
  }
  bool AttrString(hid_t obj, const char* name, const std::string& value) {
    Id type(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!type.ok() || H5Tset_size(type.id, value.empty() ? 1 : value.size()) < 0 || H5Tset_strpad(type.id, H5T_STR_NULLTERM) < 0)
      return Fail(std::string("string type for attribute ") + name);
    Id space(H5Screate(H5S_SCALAR), H5Sclose);
    Id a(H5Acreate2(obj, name, type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.ok() || H5Awrite(a.id, type.id, value.c_str()) < 0) return Fail(std::string("attribute ") + name);
    return true;
  }
  bool AttrStrings(hid_t obj, const char* name, const std::vector<std::string>& values) {
    size_t w = 1;
    for (const auto& v : values) w = std::max(w, v.size() + 1);
    std::vector<char> buf(w * values.size(), '\0');
    for (size_t i = 0; i < values.size(); ++i) values[i].copy(&buf[i * w], values[i].size());
    Id type(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!type.ok() || H5Tset_size(type.id, w) < 0) return Fail(std::string("string type for attribute ") + name);
    const hsize_t n = values.size();
    Id space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    Id a(H5Acreate2(obj, name, type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    if (!a.ok() || H5Awrite(a.id, type.id, buf.data()) < 0) return Fail(std::string("attribute ") + name);
    return true;
  }
  // A group with its NX_class.
  hid_t Group(hid_t parent, const char* name, const char* nx_class) {
    Id gcpl(Gcpl(), H5Pclose);
    const hid_t g = H5Gcreate2(parent, name, H5P_DEFAULT, gcpl.id, H5P_DEFAULT);
    if (g < 0) {
      Fail(std::string("group ") + name);
      return -1;
    }
    AttrString(g, "NX_class", nx_class);
    return g;
  }
  bool String(hid_t parent, const char* name, const std::string& value) {
    Id type(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!type.ok() || H5Tset_size(type.id, value.empty() ? 1 : value.size()) < 0) return Fail(std::string("string type for ") + name);
    Id space(H5Screate(H5S_SCALAR), H5Sclose);
    Id dcpl(Dcpl(), H5Pclose);
    Id d(H5Dcreate2(parent, name, type.id, space.id, H5P_DEFAULT, dcpl.id, H5P_DEFAULT), H5Dclose);
    if (!d.ok() || H5Dwrite(d.id, type.id, H5S_ALL, H5S_ALL, H5P_DEFAULT, value.c_str()) < 0) return Fail(std::string("dataset ") + name);
    return true;
  }
  bool Number(hid_t parent, const char* name, double v, const char* units) {
    Id space(H5Screate(H5S_SCALAR), H5Sclose);
    Id dcpl(Dcpl(), H5Pclose);
    Id d(H5Dcreate2(parent, name, H5T_IEEE_F64LE, space.id, H5P_DEFAULT, dcpl.id, H5P_DEFAULT), H5Dclose);
    if (!d.ok() || H5Dwrite(d.id, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, &v) < 0) return Fail(std::string("dataset ") + name);
    return units == nullptr || AttrString(d.id, "units", units);
  }
  // float32 array of rank 1 or 2 (dims in C order), little-endian in the file.
  bool Floats(hid_t parent, const char* name, const std::vector<float>& v, const std::vector<hsize_t>& dims, const char* units) {
    Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
    Id dcpl(Dcpl(), H5Pclose);
    Id d(H5Dcreate2(parent, name, H5T_IEEE_F32LE, space.id, H5P_DEFAULT, dcpl.id, H5P_DEFAULT), H5Dclose);
    if (!d.ok() || H5Dwrite(d.id, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) < 0)
      return Fail(std::string("dataset ") + name);
    return AttrString(d.id, "units", units);
  }

 private:
  std::string path_;
  Status st_;
};

}  // namespace

Status WriteNexus(const std::string& path, const Job& job, const SimResult& r) {
  Writer w(path);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors come back as values, not printed
  Id file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!file.ok()) return Status::Io("nexus: cannot create " + path);
  w.AttrString(file.id, "default", "entry");
  w.AttrString(file.id, "creator", "afm (contact-mode AFM instrument stack), afm/scan/nexus.hpp");
  w.AttrString(file.id, "NeXus_repository", "https://fairmat-nfdi.github.io/nexus_definitions (contributed NXafm, NXspm)");
  unsigned maj = 0, min = 0, rel = 0;
  H5get_libversion(&maj, &min, &rel);
  char v[32];
  std::snprintf(v, sizeof v, "%u.%u.%u", maj, min, rel);
  w.AttrString(file.id, "HDF5_Version", v);
  Id entry(w.Group(file.id, "entry", "NXentry"), H5Gclose);
  if (!entry.ok()) return w.status();
  w.AttrString(entry.id, "default", "trace_height");
  w.String(entry.id, "definition", "NXafm");
  w.String(entry.id, "experiment_technique", "AFM");
  w.String(entry.id, "scan_mode", "contact mode");
  w.String(entry.id, "title",
           "afm sim: " + job.profile_name + ", controller " + job.controller.value("name", std::string("?")) + ", seed " +
               std::to_string(job.seed));
  {
    Id inst(w.Group(entry.id, "instrument", "NXinstrument"), H5Gclose);
    if (inst.ok()) w.String(inst.id, "name", job.profile_name);
  }
  {
    Id sample(w.Group(entry.id, "sample", "NXsample"), H5Gclose);
    if (sample.ok()) w.String(sample.id, "name", job.sample.name);
  }
  const char* dn[2] = {"trace", "retrace"};
  for (int d = 0; d < 2; ++d)
    for (int c = 0; c < kChannels; ++c) {
      const Image& im = r.images[d][c];
      const std::string name = std::string(dn[d]) + "_" + ChannelName(static_cast<Channel>(c));
      Id g(w.Group(entry.id, name.c_str(), "NXdata"), H5Gclose);
      if (!g.ok()) return w.status();
      w.AttrString(g.id, "signal", "data");
      w.AttrStrings(g.id, "axes", {"y", "x"});
      std::vector<float> z(im.z.begin(), im.z.end());  // float32, as the .gsf
      w.Floats(g.id, "data", z, {static_cast<hsize_t>(im.ny), static_cast<hsize_t>(im.nx)}, ChannelUnit(static_cast<Channel>(c)));
      std::vector<float> x(im.nx), y(im.ny);
      for (int i = 0; i < im.nx; ++i) x[i] = static_cast<float>((i + 0.5) * im.x_real_m / im.nx);
      for (int j = 0; j < im.ny; ++j) y[j] = static_cast<float>((j + 0.5) * im.y_real_m / std::max(1, im.ny));
      w.Floats(g.id, "x", x, {static_cast<hsize_t>(im.nx)}, "m");
      w.Floats(g.id, "y", y, {static_cast<hsize_t>(im.ny)}, "m");
    }
  {
    Id p(w.Group(entry.id, "afm_provenance", "NXcollection"), H5Gclose);
    if (p.ok()) {
      w.String(p.id, "job_json", job.doc.dump());
      w.String(p.id, "profile_name", job.profile_name);
      w.String(p.id, "controller_json", job.EffectiveControllerSpec().dump());
      w.Number(p.id, "seed", static_cast<double>(job.seed), nullptr);
      w.String(p.id, "summary_json", r.summary.dump());
    }
  }
  AFM_RETURN_IF_ERROR(w.status());
  if (H5Fflush(file.id, H5F_SCOPE_GLOBAL) < 0) return Status::Io("nexus: cannot flush " + path);
  return Status::Ok();
}

}  // namespace afm::scan
