// Sweeps (afm/scan/sweep.hpp, issue 15): the points of cross and zip sweeps, ranges and seeded
// draws, refusals that name the field; and `afm sweep` (the local engine): the table holds every
// point, each point's files are those of `afm sim` run on its job alone, an interrupted sweep
// resumes without running the finished points again.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "afm/scan/sweep.hpp"
#include "cli_helpers.hpp"

using namespace afm;
using namespace afm::scan;
namespace fs = std::filesystem;

using afm_test::Cmd;
using afm_test::Sh;
using afm_test::Slurp;

namespace {

Json Base() {
  auto j = ReadJsonFile(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  EXPECT_TRUE(j.ok()) << j.message();
  return *j;
}

Json Doc(const Json& axes) { return {{"schema", "afm-sweep/1"}, {"base", Base()}, {"axes", axes}}; }

}  // namespace

TEST(Sweep, CrossVariesTheLastAxisFastestAndSetsTheFields) {
  auto s = Sweep::FromJson(Doc({{{"field", "/controller/params/ki"}, {"values", {300, 700}}},
                                {{"field", "/scan/speed_um_s"}, {"range", {{"from", 5}, {"to", 20}, {"count", 3}}}}}));
  ASSERT_TRUE(s.ok()) << s.message();
  auto p = s->Points();
  ASSERT_TRUE(p.ok()) << p.message();
  ASSERT_EQ(p->size(), 6u);
  EXPECT_EQ((*p)[0].params[0], 300);
  EXPECT_EQ((*p)[0].params[1], 5.0);
  EXPECT_EQ((*p)[1].params[1], 12.5);
  EXPECT_EQ((*p)[3].params[0], 700);
  EXPECT_EQ((*p)[5].job["scan"]["speed_um_s"], 20.0);
  EXPECT_EQ((*p)[5].job["controller"]["params"]["ki"], 700);
  EXPECT_EQ((*p)[5].job["seed"], Base()["seed"]);  // the base's own seed unless swept
}

TEST(Sweep, ZipLogRangesAndSeededDraws) {
  Json axes = {{{"field", "/scan/speed_um_s"}, {"range", {{"from", 1}, {"to", 100}, {"count", 3}, {"log", true}}}},
               {{"field", "/seed"}, {"random", {{"min", 0}, {"max", 1000}, {"count", 3}, {"integer", true}}}}};
  Json d = Doc(axes);
  d["combine"] = "zip";
  d["seed"] = 42;
  auto s = Sweep::FromJson(d);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(s->PointCount(), 3u);
  EXPECT_NEAR(s->axes[0].values[1].get<double>(), 10.0, 1e-12);
  auto again = Sweep::FromJson(d);
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(s->axes[1].values[k].is_number_integer());
    EXPECT_EQ(s->axes[1].values[k], again->axes[1].values[k]);  // the same seed, the same draws
    EXPECT_GE(s->axes[1].values[k].get<int64_t>(), 0);
    EXPECT_LE(s->axes[1].values[k].get<int64_t>(), 1000);
  }
  d["seed"] = 43;
  auto other = Sweep::FromJson(d);
  EXPECT_NE(other->axes[1].values, s->axes[1].values);
}

TEST(Sweep, HostileSweepsAreRefusedNamingTheField) {
  auto bad = [](const Json& d, const char* expect) {
    auto s = Sweep::FromJson(d);
    std::string msg = s.ok() ? "" : s.message();
    if (s.ok()) {
      auto p = s->Points();
      msg = p.ok() ? "" : p.message();
    }
    EXPECT_NE(msg.find(expect), std::string::npos) << "expected '" << expect << "' in: " << msg;
  };
  bad(Doc({{{"field", "controller/params/ki"}, {"values", {1}}}}), "sweep.axes[0].field");
  bad(Doc({{{"field", "/schema"}, {"values", {"x"}}}}), "cannot be swept");
  bad(Doc({{{"field", "/seed"}, {"values", {1}}, {"range", {{"from", 0}, {"to", 1}, {"count", 2}}}}}), "exactly one");
  bad(Doc({{{"field", "/seed"}, {"values", Json::array()}}}), "sweep.axes[0].values");
  bad(Doc({{{"field", "/scan/speed_um_s"}, {"range", {{"from", 0}, {"to", 1}, {"count", 1}}}}}), "count");
  bad(Doc({{{"field", "/scan/speed_um_s"}, {"range", {{"from", 0}, {"to", 1}, {"count", 3}, {"log", true}}}}}), "log");
  bad(Doc({{{"field", "/seed"}, {"values", {1}}}, {{"field", "/seed"}, {"values", {2}}}}), "swept twice");
  Json many = Json::array();
  for (int k = 0; k < 6; ++k) many.push_back({{"field", "/x" + std::to_string(k)}, {"range", {{"from", 0}, {"to", 1}, {"count", 10}}}});
  bad(Doc(many), "more than 100000");
  Json z = Doc({{{"field", "/seed"}, {"values", {1, 2}}}, {{"field", "/scan/lines"}, {"values", {4}}}});
  z["combine"] = "zip";
  bad(z, "same length");
  // A point whose job is refused: the point and the job's field are named.
  bad(Doc({{{"field", "/scan/speed_um_s"}, {"values", {10, -5}}}}), "sweep point 1");
  bad(Doc({{{"field", "/scan/speed_um_s"}, {"values", {10, -5}}}}), "speed_um_s");
  bad(Doc({{{"field", "/controller/params/ki/deeper"}, {"values", {1}}}}), "sweep point 0");
  Json w = Doc({{{"field", "/seed"}, {"values", {1}}}});
  w["schema"] = "afm-sweep/9";
  bad(w, "sweep.schema");
  w = Doc({{{"field", "/seed"}, {"values", {1}}}});
  w["figures"] = {"max"};
  bad(w, "sweep.figures[0]");
  w = Doc({{{"field", "/seed"}, {"values", {1}}}});
  w["extra"] = 1;
  bad(w, "extra");
}

TEST(Sweep, FiguresAndCells) {
  const Json s = {{"scan", {{"trace", {{"max_setpoint_error_A", 12.5}}}}}, {"contact_losses", 3}, {"ok", true}, {"name", "x"}};
  EXPECT_EQ(SweepFigure(s, "/scan/trace/max_setpoint_error_A"), 12.5);
  EXPECT_EQ(SweepFigure(s, "/contact_losses"), 3.0);
  EXPECT_EQ(SweepFigure(s, "/ok"), 1.0);
  EXPECT_TRUE(std::isnan(SweepFigure(s, "/name")));
  EXPECT_TRUE(std::isnan(SweepFigure(s, "/missing/deep")));
  EXPECT_TRUE(std::isnan(SweepFigure(s, "not a pointer")));
  for (double v : {0.1, 1.0 / 3.0, 12.5, 1e-300, -2.5e17}) EXPECT_EQ(std::strtod(SweepCell(Json(v)).c_str(), nullptr), v);
  EXPECT_EQ(SweepCell(Json("thesis-rig")), "thesis-rig");
  EXPECT_EQ(SweepCell(Json(700)), "700");
}

TEST(SweepCommand, LocalEngineEqualsEachPointRunAloneAndResumes) {
  const std::string afm = std::string(AFM_BIN_DIR) + "/afm";
  const std::string dir = fs::temp_directory_path() / ("afm-sweep-test-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ofstream f(dir + "/sweep.json");
    f << Json{{"schema", "afm-sweep/1"},
              {"base", std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json"},
              {"axes", {{{"field", "/controller/params/ki"}, {"values", {300, 700}}}, {{"field", "/seed"}, {"values", {3, 4}}}}}}
             .dump();
  }
  Cmd c = Sh(afm + " sweep " + dir + "/sweep.json --out " + dir + "/out --jobs 2 --quiet");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("4 points: 4 run now, 0 done before, 0 failed"), std::string::npos) << c.out;
  auto table = ReadJsonFile(dir + "/out/sweep.json");
  ASSERT_TRUE(table.ok()) << table.message();
  ASSERT_EQ((*table)["points"].size(), 4u);
  const std::string csv = Slurp(dir + "/out/sweep.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;
  EXPECT_TRUE(fs::exists(dir + "/out/sweep.svg"));
  // Point 3 (ki 700, seed 4) run alone gives the same files.
  const std::string p3 = dir + "/out/points/p00003";
  EXPECT_EQ((*table)["points"][3]["params"]["/controller/params/ki"], 700);
  EXPECT_EQ((*table)["points"][3]["params"]["/seed"], 4);
  ASSERT_EQ(Sh(afm + " sim --job " + p3 + "/point-job.json --out " + dir + "/alone").rc, 0);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir + "/alone")) {
    const std::string name = e.path().filename().string();
    EXPECT_EQ(Slurp(e.path().string()), Slurp(p3 + "/" + name)) << name;
    ++files;
  }
  EXPECT_GE(files, 19);
  EXPECT_NEAR((*table)["points"][3]["figures"]["/scan/trace/max_setpoint_error_A"].get<double>(),
              (*ReadJsonFile(dir + "/alone/summary.json"))["scan"]["trace"]["max_setpoint_error_A"].get<double>(), 0.0);
  // Resume: a point that did not finish runs again, the others are skipped.
  fs::remove(dir + "/out/points/p00001/point.json");
  c = Sh(afm + " sweep " + dir + "/sweep.json --out " + dir + "/out --jobs 2 --quiet");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_NE(c.out.find("4 points: 1 run now, 3 done before, 0 failed"), std::string::npos) << c.out;
  EXPECT_EQ(Slurp(dir + "/out/sweep.csv"), csv);
  // A changed axis changes the points' jobs: nothing is taken for done.
  {
    std::ofstream f(dir + "/sweep.json");
    f << Json{{"schema", "afm-sweep/1"},
              {"base", std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json"},
              {"axes", {{{"field", "/controller/params/ki"}, {"values", {300, 701}}}, {{"field", "/seed"}, {"values", {3, 4}}}}}}
             .dump();
  }
  c = Sh(afm + " sweep " + dir + "/sweep.json --out " + dir + "/out --jobs 2 --quiet");
  EXPECT_NE(c.out.find("4 points: 2 run now, 2 done before"), std::string::npos) << c.out;
  // A hostile sweep is refused before anything runs.
  {
    std::ofstream f(dir + "/bad.json");
    f << R"({"schema": "afm-sweep/1", "base": "missing-job.json", "axes": [{"field": "/seed", "values": [1]}]})";
  }
  c = Sh(afm + " sweep " + dir + "/bad.json --out " + dir + "/bad");
  EXPECT_EQ(c.rc, 2) << c.out;
  EXPECT_NE(c.out.find("sweep.base"), std::string::npos) << c.out;
  // Hostile engine options: refused naming the option and its range, before Slurm is asked.
  const std::pair<std::string, std::string> refused[] = {
      {"--engine cluster", "--engine: 'cluster' unknown (allowed local, instrument, slurm)"},
      {"--engine slurm --partition 'a;rm -rf'", "--partition: 'a;rm -rf' is not a partition name"},
      {"--engine slurm --partition " + std::string(65, 'p'), "--partition: at most 64 characters"},
      {"--engine slurm --time-min -1", "time-min"},
      {"--engine slurm --mem-mb 1e12", "mem-mb"},
      {"--engine slurm --retries 11", "retries"},
      {"--engine slurm --out \"" + dir + "/it's\"", "holds a quote or a control character"},
  };
  for (const auto& [args, want] : refused) {
    c = Sh(afm + " sweep " + dir + "/sweep.json --quiet --out " + dir + "/refused " + args);
    EXPECT_EQ(c.rc, 2) << args << ": " << c.out;
    EXPECT_NE(c.out.find(want), std::string::npos) << args << ": " << c.out;
  }
  c = Sh(afm + " sweep cancel " + dir + "/out");  // a local sweep: no array to cancel
  EXPECT_EQ(c.rc, 1) << c.out;
  EXPECT_NE(c.out.find("no Slurm array in flight"), std::string::npos) << c.out;
  fs::remove_all(dir);
}
