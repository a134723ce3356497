// The job's images as one NeXus/HDF5 file (issue 15): scan.nxs beside the .gsf files, every
// channel of both directions with the job, the profile, the controller and the summary as
// provenance. Layout after the FAIRmat contributed application definitions NXafm (extends NXspm),
// as published at fairmat-nfdi.github.io/nexus_definitions (read December 2026; not validated
// against the NXDL here). docs/nexus.md lists the fields filled and ours that have no NeXus name.
//
//   /                        attrs: default = "entry", creator, HDF5_Version, NeXus_repository
//   /entry         NXentry   definition = "NXafm", experiment_technique = "AFM",
//                            scan_mode = "contact mode", title; attr default = "trace_height"
//     instrument   NXinstrument  name (the profile)
//     sample       NXsample      name (the sample of the job)
//     <dir>_<ch>   NXdata        data [ny][nx] float32 (the .gsf's values; attr units m or V),
//                                x [nx], y [ny] (pixel centres, m); attrs signal = "data",
//                                axes = ["y", "x"]; for dir trace|retrace and ch of
//                                afm/scan/image.hpp (height, height_true_z, error, lateral,
//                                sample_truth)
//     afm_provenance NXcollection job_json, profile_name, controller_json, seed, summary_json
// Object modification times are not stored: the same job gives the same bytes (the instrument's
// file equals afm sim's).
#pragma once
#include <string>

#include "afm/core/status.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

inline constexpr const char* kNexusFileName = "scan.nxs";
Status WriteNexus(const std::string& path, const Job& job, const SimResult& r);

}  // namespace afm::scan
