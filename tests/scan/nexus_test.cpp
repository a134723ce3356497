// scan.nxs (afm/scan/nexus.hpp, issue 15), read back with an independent reader (h5dump of
// Debian's hdf5-tools): every image of both directions holds the same float32 values as its
// .gsf; the NeXus classes and the NXafm definition are named; the same job gives the same bytes.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/scan/image.hpp"
#include "cli_helpers.hpp"

namespace fs = std::filesystem;

using afm_test::Cmd;
using afm_test::Sh;
using afm_test::Slurp;

TEST(Nexus, EveryImageEqualsItsGsfAndTheFileIsReproducible) {
  ASSERT_EQ(Sh("command -v h5dump").rc, 0) << "h5dump missing (deploy/setup.sh installs hdf5-tools)";
  const std::string afm = std::string(AFM_BIN_DIR) + "/afm";
  const std::string dir = fs::temp_directory_path() / ("afm-nexus-test-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string job = std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json";
  ASSERT_EQ(Sh(afm + " sim --job " + job + " --out " + dir + "/a").rc, 0);
  ASSERT_EQ(Sh(afm + " sim --job " + job + " --out " + dir + "/b").rc, 0);
  const std::string nxs = dir + "/a/scan.nxs";
  ASSERT_TRUE(fs::exists(nxs));
  EXPECT_TRUE(Slurp(nxs) == Slurp(dir + "/b/scan.nxs")) << "the same job must give the same bytes";
  int images = 0;
  for (const char* d : {"trace", "retrace"})
    for (int c = 0; c < afm::scan::kChannels; ++c) {
      const std::string name = std::string(d) + "_" + afm::scan::ChannelName(static_cast<afm::scan::Channel>(c));
      const std::string bin = dir + "/" + name + ".bin";
      const Cmd h = Sh("h5dump -d /entry/" + name + "/data -b LE -o " + bin + " " + nxs);
      ASSERT_EQ(h.rc, 0) << h.out;
      const std::string values = Slurp(bin), gsf = Slurp(dir + "/a/" + name + ".gsf");
      ASSERT_GT(values.size(), 0u) << name;
      ASSERT_GE(gsf.size(), values.size());
      // The .gsf ends with its XRes x YRes float32 values (LE): the same bytes.
      EXPECT_TRUE(gsf.compare(gsf.size() - values.size(), values.size(), values) == 0) << name;
      ++images;
    }
  EXPECT_EQ(images, 2 * afm::scan::kChannels);
  const Cmd header = Sh("h5dump -A " + nxs);
  ASSERT_EQ(header.rc, 0) << header.out.substr(0, 2000);
  for (const char* s : {"\"NXentry\"", "\"NXinstrument\"", "\"NXsample\"", "\"NXdata\"", "\"NXcollection\"", "\"signal\"", "\"axes\""})
    EXPECT_NE(header.out.find(s), std::string::npos) << s;
  EXPECT_NE(Sh("h5dump -d /entry/definition " + nxs).out.find("\"NXafm\""), std::string::npos);
  EXPECT_NE(Sh("h5dump -d /entry/scan_mode " + nxs).out.find("\"contact mode\""), std::string::npos);
  // The provenance: the job as given, and the summary (its seed).
  const Cmd prov = Sh("h5dump -d /entry/afm_provenance/job_json " + nxs);
  EXPECT_NE(prov.out.find("si_steps_530"), std::string::npos) << prov.out.substr(0, 1000);
  fs::remove_all(dir);
}
